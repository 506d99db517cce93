//! `tools/export_goat` writes the goat-occgen spec into the ONNX metadata; goat-occgen reads it
//! back and configures its adapter from it. Checked without torch: a tiny stand-in model stamped
//! by the exporter's own spec code (tools/export_goat/goat_spec.py) echoes what it is fed.

use crate::common;

use common::python_script;
use goat_data::model::spec::{Range, SizePolicy};
use goat_data::model::{LoadOptions, OnnxModel, StereoModel};

#[test]
fn the_exporters_metadata_configures_the_adapter() {
    let tmp = tempfile::tempdir().unwrap();
    let model = tmp.path().join("goat-stand-in.onnx");
    let o = python_script(
        "crates/goat-cli/tests/python/make_spec_test_model.py",
        &model,
    );
    if !o.status.success() {
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            std::env::var("CI").map_or(true, |v| v != "true")
                && err.contains("No module named 'onnx'"),
            "{err}"
        );
        eprintln!("skipping: python3 has no onnx package (run tools/test.sh)");
        return;
    }
    let m = OnnxModel::load(
        &model,
        &LoadOptions {
            sessions: 1,
            ..Default::default()
        },
    )
    .unwrap();
    let spec = m.spec();
    assert_eq!(spec.name.as_deref(), Some("goat-t-iters12"));
    assert_eq!(spec.range, Range::Imagenet);
    assert_eq!(
        spec.size,
        SizePolicy::Resize {
            fixed: None,
            multiple: Some(16),
            max_pixels: None,
            max_side: Some(1280)
        }
    );
    assert!(m.has_occlusion());
    assert_eq!(m.describe()["spec_source"], "metadata");

    // The stand-in returns the left image's red channel and the right image's green channel as
    // the model saw them: ImageNet-normalised.
    let red = (1.0 - 0.485) / 0.229;
    let green = (128.0 / 255.0 - 0.456) / 0.224;
    let left = image::RgbImage::from_pixel(32, 16, image::Rgb([255, 0, 0]));
    let right = image::RgbImage::from_pixel(32, 16, image::Rgb([0, 128, 0]));
    let p = m.predict(&left, &right).unwrap();
    assert!(
        p.disparity.data().iter().all(|&v| (v - red).abs() < 1e-5),
        "{:?}",
        &p.disparity.data()[..4]
    );
    let occ = p.occlusion.unwrap();
    assert!(
        occ.iter().all(|&v| (v - green).abs() < 1e-5),
        "{:?}",
        &occ[..4]
    );

    // 40x20 is resized up to 48x32 for the model: the disparity comes back at 40x20, multiplied
    // by the width ratio 40/48; the occlusion keeps its values.
    let left = image::RgbImage::from_pixel(40, 20, image::Rgb([255, 0, 0]));
    let right = image::RgbImage::from_pixel(40, 20, image::Rgb([0, 128, 0]));
    let p = m.predict(&left, &right).unwrap();
    assert_eq!((p.disparity.width(), p.disparity.height()), (40, 20));
    let want = red * 40.0 / 48.0;
    assert!(
        p.disparity.data().iter().all(|&v| (v - want).abs() < 1e-4),
        "{:?}",
        &p.disparity.data()[..4]
    );
    assert!(p
        .occlusion
        .unwrap()
        .iter()
        .all(|&v| (v - green).abs() < 1e-4));
}
