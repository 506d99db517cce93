//! Golden decode tests for the field's known decode traps (`docs/dataset-families.md`, "Decode
//! traps"): one named test each, on files built byte by byte here (not by our own encoders) or on
//! the real samples in `../shared/data`. Each states the trap, checks the right reading at stated
//! pixels, and asserts that the wrong reading gives a different, wrong value.

use crate::common;

use std::path::{Path, PathBuf};

use common::{assert_contains, bin, run, shared_data, stdout};
use goat_data::formats::{DisparityFormat, ReadOptions};
use goat_data::{read_disparity, DisparityMap};

/// An RGB PNG of `w` x `h` from its pixels, written with the `image` crate.
fn rgb_png(path: &Path, w: u32, h: u32, px: &[[u8; 3]]) {
    let img = image::RgbImage::from_fn(w, h, |x, y| image::Rgb(px[(y * w + x) as usize]));
    img.save(path).unwrap();
}

/// A 16-bit grey PNG of `w` x `h` from its values.
fn grey16_png(path: &Path, w: u32, h: u32, v: &[u16]) {
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(w, h, v.to_vec()).unwrap();
    img.save(path).unwrap();
}

/// A one-row 16-bit grey PNG of `v` named `name` in a new temporary directory.
fn grey16_row(name: &str, v: &[u16]) -> (tempfile::TempDir, PathBuf) {
    let (t, p) = temp_file(name);
    grey16_png(&p, v.len() as u32, 1, v);
    (t, p)
}

/// A one-row RGB PNG of `px` named `name` in a new temporary directory.
fn rgb_row(name: &str, px: &[[u8; 3]]) -> (tempfile::TempDir, PathBuf) {
    let (t, p) = temp_file(name);
    rgb_png(&p, px.len() as u32, 1, px);
    (t, p)
}

/// A path named `name` in a new temporary directory (kept while the guard lives).
fn temp_file(name: &str) -> (tempfile::TempDir, PathBuf) {
    let t = tempfile::tempdir().unwrap();
    let p = t.path().join(name);
    (t, p)
}

/// Asserts that pixel `i` of `d` is `want` within `tol`.
fn assert_near(d: &DisparityMap, i: usize, want: f64, tol: f64) {
    let got = f64::from(d.data()[i]);
    assert!((got - want).abs() < tol, "pixel {i}: {got}, want {want}");
}

fn read(path: &Path, format: DisparityFormat) -> DisparityMap {
    let opts = ReadOptions {
        format: Some(format),
        ..Default::default()
    };
    read_disparity(path, &opts)
        .unwrap_or_else(|e| panic!("{e}"))
        .0
}

/// Trap: FoundationStereo's FSD packs d = (R·255² + G·255 + B) / 1000 (its `Utils.py`
/// `depth_uint8_decoding`), base 255, not the base 256 of a plain 24-bit integer.
#[test]
fn fsd_disparity_packs_base_255_not_256() {
    let (_t, p) = rgb_row("0000.png", &[[1, 2, 3], [0, 1, 0], [0, 200, 17]]);
    let d = read(&p, DisparityFormat::FsdRgb);
    let right = [65.538f32, 0.255, 51.017];
    let wrong_256 = [66.051f32, 0.256, 51.217];
    for i in 0..3 {
        assert_near(&d, i, f64::from(right[i]), 1e-4);
        assert!((d.data()[i] - wrong_256[i]).abs() > 0.09e-2, "{i}");
    }
}

/// Trap: Falling Things' depth PNGs are 16-bit in units of 0.1 mm (10,000 per metre) with a 6 cm
/// baseline (its README), so d = fx · 0.06 · 10000 / v; read as millimetres the disparities are
/// ten times too small.
#[test]
fn falling_things_depth_is_tenth_millimetres_with_a_6_cm_baseline() {
    // 1 m, 2.5 m and no depth.
    let (_t, p) = grey16_row("000000.left.depth.png", &[10_000, 25_000, 0]);
    let fx = 768.1605834960938;
    let d = read(&p, DisparityFormat::FallingThingsDepth { fx });
    let want = [fx * 0.06, fx * 0.06 / 2.5];
    for i in 0..2 {
        assert_near(&d, i, want[i], 1e-3);
        let millimetres = fx * 0.06 * 1000.0 / [10_000.0, 25_000.0][i];
        assert!((f64::from(d.data()[i]) - millimetres).abs() > 1.0);
    }
    assert!(
        !d.data()[2].is_finite(),
        "0 is no depth, not an infinite disparity"
    );
    assert_eq!(d.valid_count(), 2);
}

/// Trap: Middlebury 2005/2006 store 8-bit disparities at a scale that depends on the size
/// (full 1, half 2, third 3; 2003's quarter size 4), and 0 means unknown, never "disparity 0".
#[test]
fn middlebury_2005_zero_is_unknown_and_scale_follows_the_size() {
    let (_t, p) = temp_file("disp1.png");
    image::GrayImage::from_raw(3, 1, vec![0, 90, 255])
        .unwrap()
        .save(&p)
        .unwrap();
    let third = read(&p, DisparityFormat::ScaledPng { scale: 3.0 });
    assert!(!third.data()[0].is_finite(), "0 = unknown");
    assert_eq!(&third.data()[1..], &[30.0, 85.0]);
    let half = read(&p, DisparityFormat::ScaledPng { scale: 2.0 });
    assert_eq!(&half.data()[1..], &[45.0, 127.5]);
    assert_ne!(
        third.data()[1],
        half.data()[1],
        "the wrong size's scale is a wrong value"
    );
    assert_eq!(third.valid_count(), 2);
}

/// Trap: Virtual KITTI 2's depth PNGs are centimetres capped at 65535 (655.35 m, the sky),
/// which has no disparity; read as a depth the sky would get a small, wrong, valid disparity.
#[test]
fn vkitti2_depth_cap_is_the_sky_not_a_depth() {
    let (_t, p) = grey16_row("depth_00000.png", &[100, 2_000, 65_535]);
    let fx = 725.0087;
    let d = read(&p, DisparityFormat::Vkitti2Depth { fx });
    let bf = 0.532_725 * fx;
    assert_near(&d, 0, bf, 1e-3);
    assert_near(&d, 1, bf / 20.0, 1e-3);
    assert!(!d.data()[2].is_finite(), "the far plane has no disparity");
    let as_depth = bf / 655.35;
    assert!(
        as_depth > 0.5 && as_depth < 0.6,
        "{as_depth}: the wrong reading is a valid number"
    );
}

/// Trap: TartanAir ships left depth in metres (`.npy`), and its disparity is d = 80 / z
/// (baseline 0.25 m x focal 320 px), on the real shared frame; the depth itself read as a
/// disparity is wrong everywhere.
#[test]
fn tartanair_left_depth_becomes_80_over_z() {
    let Some(root) = shared_data() else { return };
    let p = root.join("tartanair/000000/000000_left_depth.npy");
    let depth = read(&p, DisparityFormat::Npy);
    let disp = read(&p, DisparityFormat::DepthNpy { bf: 80.0 });
    assert_eq!((disp.width(), disp.height()), (640, 480));
    let mut checked = 0;
    for (i, (&z, &d)) in depth.data().iter().zip(disp.data()).enumerate() {
        if i % 997 != 0 {
            continue;
        }
        assert!((0.16..7.9).contains(&z), "{i}: depth {z} m");
        assert!((d - 80.0 / z).abs() <= 1e-5 * d, "{i}: {d} vs 80 / {z}");
        assert!((d - z).abs() > 1.0, "{i}");
        checked += 1;
    }
    println!("checked {checked} pixels of 1 TartanAir file");
    assert!(checked > 300);
}

/// Trap: TartanAir V2 packs float32 depth (metres) into an 8-bit RGBA PNG, which tartanairpy
/// reads as `cv2.imread(..., IMREAD_UNCHANGED).view("<f4")`: cv2 hands the channels over as B,
/// G, R, A, so the float's little-endian bytes are the file's `[B, G, R, A]`, not `[R, G, B, A]`;
/// d = 80 / z. A pixel written byte by byte here: 4.0 m is 0x40800000, little-endian
/// `[00, 00, 80, 40]`, so R = 0x80, G = 0, B = 0, A = 0x40.
#[test]
fn tartanair_v2_depth_is_a_float_in_cv2_byte_order() {
    let (_t, p) = temp_file("000000_lcam_front_depth.png");
    let px = [image::Rgba([0x80u8, 0x00, 0x00, 0x40]); 2];
    image::RgbaImage::from_fn(2, 1, |x, _| px[x as usize])
        .save(&p)
        .unwrap();
    let d = read(&p, DisparityFormat::DepthPngF32 { bf: 80.0 });
    assert_eq!(d.get(0, 0), 20.0, "80 / 4 m");
    // The file's own byte order would make the depth another number entirely.
    let wrong = f32::from_le_bytes([0x80, 0x00, 0x00, 0x40]);
    assert!((80.0 / wrong - 20.0).abs() > 1.0, "{wrong}");
    // As a plain image it is no disparity format goat-data guesses: refused, never misread.
    assert!(read_disparity(&p, &ReadOptions::default()).is_err());
}

/// Trap: DrivingStereo's half-size release stores v / 256 and its full-size one v / 128; on the
/// real half-size frame (881x400) the divisor 256 gives its stated range (4.6..68.7 px), 128
/// twice that, and goat-validate calls a manifest that reads it at 128 wrong.
#[test]
fn drivingstereo_half_size_maps_are_v_over_256() {
    let Some(root) = shared_data() else { return };
    let p = root.join("drivingstereo/2018-07-09-16-11-56-702/disparity.png");
    let half = read(&p, DisparityFormat::Png16 { divisor: 256.0 });
    let full = read(&p, DisparityFormat::Png16 { divisor: 128.0 });
    let range = |d: &DisparityMap| {
        let v = || d.data().iter().copied().filter(|v| v.is_finite());
        (v().fold(f32::MAX, f32::min), v().fold(f32::MIN, f32::max))
    };
    let (lo, hi) = range(&half);
    assert!(
        (lo - 4.6).abs() < 0.05 && (hi - 68.7).abs() < 0.05,
        "{lo}..{hi}"
    );
    assert_eq!(range(&full), (2.0 * lo, 2.0 * hi));
    // A manifest that says 128 for this half-size frame.
    let t = tempfile::tempdir().unwrap();
    let dir = root.join("drivingstereo/2018-07-09-16-11-56-702");
    let m = t.path().join("m.jsonl");
    let line = |scale: f32| {
        format!(
            "{{\"v\":1,\"key\":\"ds\",\"dataset\":\"drivingstereo\",\"left\":\"{0}/left.jpg\",\"right\":\"{0}/right.jpg\",\"disp_left\":\"{0}/disparity.png\",\"disp_format\":\"png16\",\"disp_scale\":{scale}}}\n",
            dir.display()
        )
    };
    // goat-validate of the manifest saying `scale`.
    let validate = |scale: f32| {
        std::fs::write(&m, line(scale)).unwrap();
        run(bin("goat-validate")
            .arg(&dir)
            .arg("--manifest")
            .arg(&m)
            .args(["--no-counts", "--allow-outside-root"]))
    };
    let o = validate(128.0);
    assert_eq!(o.status.code(), Some(1));
    assert_contains(
        &stdout(&o),
        "half-size release, whose maps are v / 256, not v / 128",
    );
    let o = validate(256.0);
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
}

/// Trap: KITTI 2015's `disp_occ_1` is the disparity of the *next* frame's left view (frame
/// `_11`, the scene-flow devkit), not the right view's; torchvision's `Kitti2015Stereo` returns
/// it as the right view's. goat-validate warns when a manifest uses it so.
#[test]
fn kitti_disp_occ_1_is_the_next_frame_not_the_right_view() {
    let (t, root) = common::synth_in_tempdir(1, 96, 64, 24, "kitti2015");
    let tr = root.join("kitti_2015/training");
    std::fs::create_dir_all(tr.join("disp_occ_1")).unwrap();
    std::fs::copy(
        tr.join("disp_occ_0/000000_10.png"),
        tr.join("disp_occ_1/000000_10.png"),
    )
    .unwrap();
    let scan = run(bin("goat-manifest").arg("scan").arg(&root));
    let mut e: serde_json::Value = serde_json::from_slice(&scan.stdout).unwrap();
    assert!(
        e["disp_right"].is_null(),
        "the scanner never takes disp_occ_1 for the right view"
    );
    e["disp_right"] = "kitti_2015/training/disp_occ_1/000000_10.png".into();
    let m = t.path().join("m.jsonl");
    std::fs::write(&m, e.to_string() + "\n").unwrap();
    let o = run(bin("goat-validate")
        .arg(&root)
        .arg("--manifest")
        .arg(&m)
        .args(["--no-counts", "--fail-on", "warning"]));
    assert_eq!(o.status.code(), Some(1));
    assert_contains(&stdout(&o), "disp_occ_1 is the disparity of the next frame");
}

/// Trap: Sintel's occlusion masks mark pixels occluded in the right view, whose disparity is
/// still ground truth: occlusion is not invalidity (every pixel of a Sintel disparity is valid).
#[test]
fn sintel_occlusion_is_not_invalidity() {
    let (_t, root) = common::synth_in_tempdir(1, 96, 64, 24, "sintel");
    let entries = goat_data::dataset::scan(&root).unwrap();
    let e = entries
        .iter()
        .find(|e| e.occ_left.is_some())
        .expect("a Sintel frame with occlusion");
    let opts = e.read_options(goat_data::Limits::default());
    let (d, _) = read_disparity(&root.join(e.disp_left.as_ref().unwrap()), &opts).unwrap();
    let occ = goat_data::formats::read_occlusion_mask(
        &root.join(e.occ_left.as_ref().unwrap()),
        &Default::default(),
    )
    .unwrap()
    .occluded;
    let occluded = occ.data().iter().filter(|&&o| o).count();
    assert!(occluded > 0, "the frame has occluded pixels");
    assert_eq!(
        d.valid_count(),
        d.width() * d.height(),
        "occluded pixels keep their disparity"
    );
    for (v, o) in d.data().iter().zip(occ.data()) {
        if *o {
            assert!(v.is_finite());
        }
    }
}

/// Trap: Spring stores disparity at twice the image resolution (3840x2160 for 1920x1080 views,
/// its `.dsp5` HDF5 files; spring_utils and OpenStereo take `[::2, ::2]`). Read at the stored
/// size, the map has another size than the image and its pixel (x, y) is the one at
/// (x/2, y/2) of the scene.
#[test]
fn spring_disparity_is_stored_at_twice_the_image_resolution() {
    // A 4x6 scene: disparity 10 + x + 7y at image pixel (x, y), stored 8x12 the way Spring's
    // tools write it (each stored pixel (2x + i, 2y + j) a sub-pixel of (x, y), here with a
    // small offset so the sub-pixels differ).
    let script = r#"
import sys, h5py, numpy as np
h, w = 4, 6
y, x = np.mgrid[0:2 * h, 0:2 * w]
d = 10 + x // 2 + 7 * (y // 2) + 0.25 * (x % 2) + 0.5 * (y % 2)
with h5py.File(sys.argv[1] + "/disp1_left_0001.dsp5", "w") as f:
    f.create_dataset("disparity", data=d.astype("float32"), compression="gzip")
"#;
    let Some(t) = common::python_wrote("h5py, numpy", script) else {
        return;
    };
    let p = t.path().join("disp1_left_0001.dsp5");
    let d = read(&p, DisparityFormat::SpringDsp5);
    assert_eq!((d.width(), d.height()), (6, 4), "the image's size");
    for y in 0..4 {
        for x in 0..6 {
            assert_eq!(d.get(x, y), (10 + x + 7 * y) as f32, "({x}, {y})");
        }
    }
    // The wrong reading: the stored map as it is.
    let full = read(&p, DisparityFormat::Hdf5);
    assert_eq!((full.width(), full.height()), (12, 8));
    assert_ne!(
        full.get(3, 1),
        d.get(3, 1),
        "stored (3, 1) is scene pixel (1, 0)"
    );
    assert_eq!(full.get(3, 1), d.get(1, 0) + 0.25 + 0.5);
}

/// Trap: SYNTHIA-SF's depth PNGs hold CARLA's 24-bit code `R + 256 G + 65536 B` (R the first
/// channel of an RGB read, as PIL gives it) over `2^24 - 1` of 1000 m; read with cv2's BGR order
/// the code, and so the depth, is another number. d = 0.6 × 847.630211643 / z. A pixel written
/// byte by byte: `[0x10, 0x27, 0x00]` is code 10000, 0.596 m.
#[test]
fn synthia_sf_depth_is_24_bit_rgb_in_r_g_b_order() {
    use goat_data::formats::depth::{SYNTHIA_SF_BASELINE_M, SYNTHIA_SF_FX};
    let (_t, p) = rgb_row("0000000.png", &[[0x10, 0x27, 0x00], [0, 0, 0]]);
    let bf = SYNTHIA_SF_FX * SYNTHIA_SF_BASELINE_M;
    let d = read(&p, DisparityFormat::DepthRgb24 { bf });
    let z = 10_000.0 / 16_777_215.0 * 1000.0;
    assert_eq!(d.get(0, 0), (bf / z) as f32, "{}", d.get(0, 0));
    assert!((d.get(0, 0) - 853.3).abs() < 0.1);
    assert_eq!(d.valid(1, 0), None, "depth 0: no disparity");
    // BGR order: code 0x102700 = 1058560, 63 m: 8 px instead of 853.
    let wrong = bf / (1_058_560.0 / 16_777_215.0 * 1000.0);
    assert!((wrong - f64::from(d.get(0, 0))).abs() > 800.0, "{wrong}");
    // Read as Sintel's RGB disparity it is no depth at all: 4R + G/64 = 64.6 px.
    let sintel = read(&p, DisparityFormat::SintelRgb);
    assert!((sintel.get(0, 0) - d.get(0, 0)).abs() > 700.0);
}

/// Trap: ApolloScape stores disparity ×200 in a 16-bit PNG ("the disparity value is 200 times
/// larger than groundtruth"); KITTI's v / 256 gives 200/256 = 0.78 of the truth. v = 10000 is
/// 50 px.
#[test]
fn apolloscape_disparity_is_v_over_200_not_256() {
    let (t, p) = grey16_row("171206_034559609_Camera_5.png", &[10_000, 0]);
    let d = read(&p, DisparityFormat::Png16 { divisor: 200.0 });
    assert_eq!(d.get(0, 0), 50.0);
    assert_eq!(d.valid(1, 0), None, "0: no ground truth");
    let kitti = read(&p, DisparityFormat::KittiPng);
    assert_eq!(
        kitti.get(0, 0),
        10_000.0 / 256.0,
        "the wrong divisor: 39.06 px"
    );
    // A scan of the release's tree says 200.
    let root = t.path().join("stereo_train_001");
    for (dir, name) in [
        ("camera_5", "T_Camera_5.jpg"),
        ("camera_6", "T_Camera_6.jpg"),
    ] {
        std::fs::create_dir_all(root.join(dir)).unwrap();
        image::RgbImage::new(2, 1)
            .save(root.join(dir).join(name))
            .unwrap();
    }
    std::fs::create_dir_all(root.join("disparity")).unwrap();
    grey16_png(&root.join("disparity/T_Camera_5.png"), 2, 1, &[10_000, 0]);
    let entries = goat_data::dataset::scan(t.path()).unwrap();
    assert_eq!(entries.len(), 1, "{entries:?}");
    assert_eq!(entries[0].dataset, "apolloscape");
    assert_eq!(entries[0].disp_scale, Some(200.0));
    assert_eq!(entries[0].split.as_deref(), Some("train"));
}

/// Trap: StereoCarla's depth PNG is in centimetres and its baseline is the right camera's
/// folder (`baseline_054` = 54 cm): d = B_cm · 1385.64 / z_cm (OpenStereo's reader). One left
/// frame pairs with every baseline, each its own sample with its own disparity; reading the
/// depth as metres, or with another camera's baseline, is wrong by that factor.
#[test]
fn stereocarla_baseline_comes_from_the_right_cameras_folder() {
    let t = tempfile::tempdir().unwrap();
    let town = t.path().join("normal/town01");
    for d in [
        "left/rgb",
        "left/depth",
        "baseline_010/rgb",
        "baseline_300/rgb",
    ] {
        std::fs::create_dir_all(town.join(d)).unwrap();
    }
    for d in ["left/rgb", "baseline_010/rgb", "baseline_300/rgb"] {
        image::RgbImage::new(2, 1)
            .save(town.join(d).join("000000.png"))
            .unwrap();
    }
    // 1385.64 cm: 1 px per cm of baseline.
    grey16_png(&town.join("left/depth/000000.png"), 2, 1, &[1386, 0]);
    let entries = goat_data::dataset::scan(t.path()).unwrap();
    assert_eq!(entries.len(), 2, "one sample per right camera: {entries:?}");
    let root = goat_data::paths::InputRoot::new(t.path(), false).unwrap();
    let mut got = Vec::new();
    for e in &entries {
        assert_eq!(e.dataset, "stereocarla");
        assert_eq!(e.left, Path::new("normal/town01/left/rgb/000000.png"));
        let (d, _) = read_disparity(
            &root.resolve(e.disp_left.as_ref().unwrap()).unwrap(),
            &e.read_options(goat_data::Limits::default()),
        )
        .unwrap();
        assert_eq!(d.valid(1, 0), None, "depth 0: no disparity");
        got.push((e.right.clone(), d.get(0, 0)));
    }
    let want = |cm: f64| (cm * 1385.64 / 1386.0) as f32;
    assert_eq!(got[0].1, want(10.0), "{got:?}");
    assert_eq!(got[1].1, want(300.0), "{got:?}");
    // As metres the same file gives a hundredth.
    assert!((got[0].1 - want(10.0) / 100.0).abs() > 9.0);
    // A manifest that gives the 300 cm camera the 10 cm baseline: goat-validate says so.
    let mut wrong = entries.clone();
    wrong[1].baseline = Some(0.1);
    let report = goat_data::validate::validate(t.path(), &wrong, &Default::default());
    // (The 2x1 frame's values warn beyond-width and non-finite either way.)
    let camera: Vec<&goat_data::validate::Issue> = report
        .issues
        .iter()
        .filter(|i| i.kind == "camera-mismatch")
        .collect();
    assert_eq!(camera.len(), 1, "{:?}", report.issues);
    assert_eq!(
        camera[0].key.as_deref(),
        Some("normal/town01/baseline_300/rgb/000000")
    );
    assert!(
        camera[0].message.contains("baseline 3 m"),
        "{}",
        camera[0].message
    );
    let clean = goat_data::validate::validate(t.path(), &entries, &Default::default());
    assert!(
        clean.issues.iter().all(|i| i.kind != "camera-mismatch"),
        "{:?}",
        clean.issues
    );
    // goat-inspect: detection reads the depth PNG as KITTI disparity (1386 / 256 = 5.41) and
    // says its path names depth; `--family stereocarla` asks for the baseline, then reads it.
    let depth = town.join("left/depth/000000.png");
    let inspect = |extra: &[&str]| {
        let o = bin("goat-inspect")
            .args(extra)
            .arg(&depth)
            .arg("--json")
            .output()
            .unwrap();
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        (o.status.code(), j)
    };
    let (code, j) = inspect(&[]);
    assert_eq!(code, Some(0));
    let f = &j["files"][0];
    assert_eq!(f["format"]["format"], "kitti-png", "{j}");
    assert_eq!(f["max"].as_f64(), Some(1386.0 / 256.0), "{j}");
    assert!(
        f["warnings"].to_string().contains("path names depth"),
        "{j}"
    );
    let (code, j) = inspect(&["--family", "stereocarla"]);
    assert_eq!(code, Some(1));
    let err = j["errors"][0]["error"].as_str().unwrap();
    assert!(
        err.contains("needs baseline") && err.contains("baseline_054"),
        "{err}"
    );
    // A family that does not exist is a usage error before any file is read.
    let o = run(bin("goat-inspect").args(["--family", "nope"]).arg(&depth));
    assert_eq!(o.status.code(), Some(2));
    assert_contains(&common::stderr(&o), "--family \"nope\": not a dataset name");
    let (code, j) = inspect(&["--family", "stereocarla", "--baseline", "3"]);
    assert_eq!(code, Some(0), "{j}");
    assert_eq!(j["files"][0]["format"]["format"], "depth-png-cm", "{j}");
    let max = j["files"][0]["max"].as_f64().unwrap();
    assert!((max - f64::from(want(300.0))).abs() < 1e-3, "{j}");
}

/// Trap: IRS reads its disparity EXR as stored, top row first (its loader flips PFM and NPY
/// rows, not EXR); flipping it as a PFM is read would put the top row at the bottom.
#[test]
fn irs_exr_disparity_is_not_flipped() {
    let (_t, p) = temp_file("d_00001.exr");
    {
        // Written with the exr crate, one channel `G` as IRS's loader reads it.
        use exr::prelude::*;
        let ch = AnyChannel::new("G", FlatSamples::F32(vec![10.0, 20.0]));
        let layer = Layer::new(
            (1, 2),
            LayerAttributes::named("disparity"),
            Encoding::UNCOMPRESSED,
            AnyChannels::sort(SmallVec::from_vec(vec![ch])),
        );
        Image::from_layer(layer).write().to_file(&p).unwrap();
    }
    let d = read(&p, DisparityFormat::Exr);
    assert_eq!((d.get(0, 0), d.get(0, 1)), (10.0, 20.0), "top row first");
    // Flipped as PFM rows are, the top pixel would read 20.
    assert_ne!(d.get(0, 0), d.get(0, 1));
}

/// A float32 `.npy` of shape (h, w) from its values, header written by hand (NumPy format 1.0).
fn npy_f32(path: &Path, h: usize, w: usize, v: &[f32]) {
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({h}, {w}), }}");
    let mut header = dict.into_bytes();
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(b' ');
    }
    header.push(b'\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((header.len() as u16).to_le_bytes());
    out.extend(header);
    for x in v {
        out.extend(x.to_le_bytes());
    }
    std::fs::write(path, out).unwrap();
}

/// Trap: Booster's `mask_00.png` is an occlusion mask (0 where the left pixel is occluded in
/// the right view, 255 where it is seen: stereoanywhere's loader, the NTIRE page's "occlusion
/// mask"), not the validity of `disp_00.npy`, whose own 0 means no ground truth. Taking the mask
/// for validity drops the ground truth of every occluded pixel.
#[test]
fn booster_mask_00_is_occlusion_not_validity() {
    let t = tempfile::tempdir().unwrap();
    let scene = t.path().join("train/balanced/Bathroom");
    for cam in ["camera_00", "camera_02"] {
        std::fs::create_dir_all(scene.join(cam)).unwrap();
        image::RgbImage::new(3, 1)
            .save(scene.join(cam).join("im0.png"))
            .unwrap();
    }
    npy_f32(&scene.join("disp_00.npy"), 1, 3, &[10.0, 20.0, 0.0]);
    image::GrayImage::from_raw(3, 1, vec![255, 0, 255])
        .unwrap()
        .save(scene.join("mask_00.png"))
        .unwrap();
    let entries = goat_data::dataset::scan(t.path()).unwrap();
    assert_eq!(entries.len(), 1, "{entries:?}");
    let e = &entries[0];
    assert_eq!(e.dataset, "booster");
    // The mask is neither validity nor a mask file of the entry's.
    assert_eq!(e.occ_left, None);
    assert_eq!(e.nocc_left, None);
    let (d, _) = read_disparity(
        &t.path().join(e.disp_left.as_ref().unwrap()),
        &e.read_options(goat_data::Limits::default()),
    )
    .unwrap();
    assert_eq!(d.valid(0, 0), Some(10.0));
    assert_eq!(
        d.valid(1, 0),
        Some(20.0),
        "the occluded pixel keeps its ground truth"
    );
    assert_eq!(d.valid(2, 0), None, "disp 0: no ground truth");
    // Read as validity, the mask would leave pixel 1 without its 20 px.
    let mask = goat_data::formats::read_grey8(&scene.join("mask_00.png"), &Default::default())
        .unwrap()
        .2;
    assert_eq!(mask[1], 0);
}

/// Writes a Dynamic Replica split `train/` below `root`: one sequence `seq` of one frame pair
/// (8x4 images, depth PNGs of float16 bits `depth`), its annotation file gzipped JSON with the
/// cameras: NDC focal length 50 (`intrinsics`), the right camera's T.x `t_right`.
fn dynamic_replica_tree(root: &Path, depth: &[u16], intrinsics: &str, t_right: f64, img: &str) {
    use std::io::Write;
    let split = root.join("train");
    std::fs::create_dir_all(split.join("seq/images")).unwrap();
    std::fs::create_dir_all(split.join("seq/depths")).unwrap();
    let mut frames = Vec::new();
    for (cam, t) in [("left", 0.0), ("right", t_right)] {
        image::RgbImage::new(8, 4)
            .save(split.join(format!("seq/images/seq_{cam}-0000.png")))
            .unwrap();
        grey16_png(
            &split.join(format!("seq/depths/seq_{cam}-0000.geometric.png")),
            8,
            4,
            depth,
        );
        frames.push(serde_json::json!({
            "sequence_name": "seq", "frame_number": 0, "frame_timestamp": 0.0,
            "camera_name": cam,
            "image": {"path": img.replace("CAM", cam), "size": [4, 8]},
            "depth": {"path": format!("seq/depths/seq_{cam}-0000.geometric.png"),
                      "scale_adjustment": 1.0, "mask_path": null},
            "viewpoint": {"R": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "T": [t, 0.0, 0.0],
                          "focal_length": [50.0, 50.0], "principal_point": [0.0, 0.0],
                          "intrinsics_format": intrinsics},
        }));
    }
    let f = std::fs::File::create(split.join("frame_annotations_train.jgz")).unwrap();
    let mut gz = flate2::write::GzEncoder::new(f, flate2::Compression::default());
    gz.write_all(serde_json::to_string(&frames).unwrap().as_bytes())
        .unwrap();
    gz.finish().unwrap();
}

/// Trap: Dynamic Replica's depth PNG holds the bits of a float16 (its
/// `_load_16big_png_depth`: `np.frombuffer(uint16 array, float16)`), not a depth in units of the
/// 16-bit value; the frames are listed in `frame_annotations_SPLIT.jgz`, whose PyTorch3D cameras
/// give d = fx · (T_right.x - T_left.x) / z with fx the NDC focal length times half the image's
/// smaller side (`ndc_isotropic`) or half its width (`ndc_norm_image_bounds`). Here fx = 50 · 2
/// = 100 px, baseline 0.1: bf = 10; float16 0x4000 is 2.0 m, 0x4400 4.0 m.
#[test]
fn dynamic_replica_depth_is_float16_bits_with_cameras_from_the_annotations() {
    let t = tempfile::tempdir().unwrap();
    let mut depth = vec![0x4000u16; 32];
    depth[1] = 0x4400;
    depth[2] = 0;
    dynamic_replica_tree(
        t.path(),
        &depth,
        "ndc_isotropic",
        0.1,
        "seq/images/seq_CAM-0000.png",
    );
    let entries = goat_data::dataset::scan(t.path()).unwrap();
    assert_eq!(entries.len(), 1, "{entries:?}");
    let e = &entries[0];
    assert_eq!(e.dataset, "dynamicreplica");
    assert_eq!(e.split.as_deref(), Some("train"));
    assert_eq!(e.left, Path::new("train/seq/images/seq_left-0000.png"));
    assert_eq!(e.right, Path::new("train/seq/images/seq_right-0000.png"));
    assert_eq!((e.fx, e.baseline), (Some(100.0), Some(0.1)));
    let root = goat_data::paths::InputRoot::new(t.path(), false).unwrap();
    let read = |p: &Option<std::path::PathBuf>| {
        read_disparity(
            &root.resolve(p.as_ref().unwrap()).unwrap(),
            &e.read_options(goat_data::Limits::default()),
        )
        .unwrap()
        .0
    };
    let d = read(&e.disp_left);
    assert_eq!(d.get(0, 0), 5.0, "10 / 2 m");
    assert_eq!(d.get(1, 0), 2.5, "10 / 4 m");
    assert_eq!(d.valid(2, 0), None, "depth 0: no disparity");
    assert_eq!(
        read(&e.disp_right).get(0, 0),
        5.0,
        "the left camera's scale for both views"
    );
    // The 16-bit value as a depth in some unit: 16384 for 2 m, nothing like 5 px.
    assert!((10.0 / 16384.0 - 5.0f64).abs() > 4.9);
    // ndc_norm_image_bounds rescales by half the width (8 / 2): fx 200, d = 10 px.
    let t2 = tempfile::tempdir().unwrap();
    dynamic_replica_tree(
        t2.path(),
        &depth,
        "ndc_norm_image_bounds",
        0.1,
        "seq/images/seq_CAM-0000.png",
    );
    assert_eq!(
        goat_data::dataset::scan(t2.path()).unwrap()[0].fx,
        Some(200.0)
    );
    // A frame path leaving the split directory is refused with the annotation file's name.
    let t3 = tempfile::tempdir().unwrap();
    dynamic_replica_tree(t3.path(), &depth, "ndc_isotropic", 0.1, "../../CAM.png");
    let err = goat_data::dataset::scan(t3.path()).unwrap_err().to_string();
    assert!(
        err.contains("frame_annotations_train.jgz") && err.contains("plain relative"),
        "{err}"
    );
}
