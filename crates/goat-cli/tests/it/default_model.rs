//! The bundled model (`models/goat-matcher.onnx`): it is exactly what its generator makes, and
//! flipped inference with it reaches the quality targets on the shared real data.

use crate::common;

use common::{python_script, python_with, repo};
use goat_data::formats::read_occlusion_mask;
use goat_data::{formats, Limits, ReadOptions};

#[test]
fn regenerating_the_bundled_model_gives_the_same_bytes() {
    if python_with("onnx").is_none() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("m.onnx");
    let o = python_script("tools/make_default_model.py", &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let fresh = std::fs::read(&out).unwrap();
    let committed = std::fs::read(repo().join("models/goat-matcher.onnx")).unwrap();
    assert!(fresh.len() > 10_000, "{} bytes", fresh.len());
    assert!(
        fresh == committed,
        "models/goat-matcher.onnx differs from what tools/make_default_model.py generates ({} vs {} bytes): regenerate and commit it",
        committed.len(),
        fresh.len()
    );
}

/// The quality targets, flipped inference + the default (Middlebury) convention:
/// Motorcycle-Q occluded-class IoU vs mask0nocc >= 0.45 and bad-2 <= 12 %; KITTI 000046_10
/// bad-3 vs disp_occ_0 <= 6 %.
#[test]
fn bundled_model_reaches_the_quality_targets_on_real_data() {
    let Some(data) = common::shared_data() else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let mut files = 0;

    // Middlebury 2014 Motorcycle-Q.
    let out = tmp.path().join("mb");
    let report = common::flip_json(&data.join("middlebury2014"), &out, &[], &[]);
    assert_eq!(report["written"], 1);
    let scene = data.join("middlebury2014/Motorcycle-Q");
    let pred = read_occlusion_mask(&out.join("Motorcycle-Q/im0.occ.npy"), &Limits::default())
        .unwrap()
        .occluded;
    let truth = read_occlusion_mask(&scene.join("mask0nocc.png"), &Limits::default()).unwrap();
    let (truth, known) = (truth.occluded, truth.known);
    let s = goat_data::metrics::OcclusionScores::of(&pred, &truth, known.as_ref()).unwrap();
    let iou = s.iou_occluded().unwrap();
    let (est, _) = formats::read_disparity(
        &out.join("Motorcycle-Q/im0.disp.pfm"),
        &ReadOptions::default(),
    )
    .unwrap();
    let (gt, _) =
        formats::read_disparity(&scene.join("disp0GT.pfm"), &ReadOptions::default()).unwrap();
    let (mut n, mut bad) = (0u64, 0u64);
    for (e, g) in est.data().iter().zip(gt.data()) {
        if g.is_finite() {
            n += 1;
            bad += ((e - g).abs() > 2.0) as u64;
        }
    }
    let bad2 = 100.0 * bad as f64 / n as f64;
    files += 5; // im0, im1, disp0GT, mask0nocc, and the model
    eprintln!("Motorcycle-Q: occluded IoU {iou:.4}, bad-2 {bad2:.2} % over {n} pixels");
    assert!(n > 300_000, "{n} ground-truth pixels");
    assert!(iou >= 0.45, "occluded-class IoU {iou:.4} < 0.45");
    assert!(bad2 <= 12.0, "bad-2 {bad2:.2} % > 12 %");

    // KITTI 2015 000046_10 (sparse LiDAR ground truth; the summary scores it).
    let out = tmp.path().join("kitti");
    let report = common::flip_json(&data.join("kitti2015/000046_10"), &out, &[], &[]);
    let agreement = report["agreement"].as_array().unwrap();
    assert_eq!(agreement.len(), 1);
    let bad3 = agreement[0]["bad3"].as_f64().unwrap();
    let pixels = agreement[0]["pixels"].as_u64().unwrap();
    files += 3;
    eprintln!("KITTI 000046_10: bad-3 {bad3:.2} % over {pixels} pixels");
    assert!(pixels > 50_000, "{pixels}");
    assert!(bad3 <= 6.0, "bad-3 {bad3:.2} % > 6 %");

    // ETH3D playground: no target, but it must run and agree far better than chance.
    let out = tmp.path().join("eth3d");
    let report = common::flip_json(&data.join("eth3d"), &out, &[], &[]);
    let bad3 = report["agreement"][0]["bad3"].as_f64().unwrap();
    files += 3;
    eprintln!("ETH3D playground: bad-3 {bad3:.2} %");
    assert!(bad3 < 25.0, "ETH3D bad-3 {bad3:.2} %");
    eprintln!("checked {files} files from {}", data.display());
}
