//! goat-eval end to end on goat-synth data: exact predictions score perfectly, known
//! perturbations score as computed by hand, directory mode reports missing predictions.

use crate::common;

use common::{bin, lr, manifest_scan, run, stdout_json, synth_in_tempdir, ALL_LAYOUTS};
use tempfile::TempDir;

use std::path::{Path, PathBuf};
use std::process::Output;

use goat_data::{read_disparity, write_disparity, DisparityMap, ReadOptions};

fn eval(args: &[&str]) -> Output {
    run(bin("goat-eval").args(args))
}

/// A temporary directory with 3 goat-synth scenes (all three layouts) in `ds`.
fn dataset() -> (TempDir, PathBuf) {
    synth_in_tempdir(3, 160, 96, 40, ALL_LAYOUTS)
}

#[test]
fn kitti_d1_of_exact_and_shifted_predictions() {
    let (tmp, ds) = dataset();
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let gt_dir = ds.join("kitti/training/disp_occ_0");
    let noc_dir = ds.join("kitti/training/disp_noc_0");
    // Predictions: the exact dense disparity, and the same plus 4 px (always > 3 px and > 5 %,
    // as every disparity is below 40).
    let exact = tmp.path().join("exact");
    let shifted = tmp.path().join("shifted");
    for i in 0..3 {
        let (d, _) = read_disparity(
            &ds.join(format!("sceneflow/disparity/TRAIN/A/0000/left/{i:04}.pfm")),
            &ReadOptions::default(),
        )
        .unwrap();
        let plus = DisparityMap::new(
            d.width(),
            d.height(),
            d.data().iter().map(|v| v + 4.0).collect(),
        )
        .unwrap();
        for (dir, map) in [(&exact, &d), (&shifted, &plus)] {
            write_disparity(
                &dir.join(format!("{i:06}_10.pfm")),
                map,
                &Default::default(),
            )
            .unwrap();
        }
    }
    let out = eval(&[
        "disp",
        &s(&exact),
        &s(&gt_dir),
        "--benchmark",
        "kitti2015",
        "--region",
        &s(&noc_dir),
        "--format",
        "json",
    ]);
    assert_eq!(out.status.code(), Some(0));
    let doc = stdout_json(&out);
    let rows = doc["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4, "3 frames and the pooled row");
    assert_eq!(rows[3]["name"], "all frames");
    for r in rows {
        assert_eq!(r["d1-all"], 0.0);
        assert_eq!(r["d1-all-noc"], 0.0);
        assert!(r["d1-fg"].is_null(), "no object map: no foreground");
        assert_eq!(r["density"], 100.0);
    }
    let out = eval(&[
        "disp",
        &s(&shifted),
        &s(&gt_dir),
        "--benchmark",
        "kitti2015",
        "--format",
        "csv",
    ]);
    let csv = String::from_utf8(out.stdout).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|c| *c == "d1-all").unwrap();
    for line in csv.lines().skip(1) {
        assert_eq!(line.split(',').nth(col).unwrap(), "100", "{line}");
    }
    // Generic metrics: EPE exactly 4 (up to f32 rounding), bad-3 100 %, bad-5 0 %.
    let out = eval(&[
        "disp",
        &s(&shifted),
        &s(&gt_dir),
        "--bad",
        "3,5",
        "--format",
        "json",
    ]);
    let doc = stdout_json(&out);
    let pooled = &doc["rows"][3];
    assert!((pooled["epe"].as_f64().unwrap() - 4.0).abs() < 1e-3);
    assert_eq!(pooled["bad3"], 100.0);
    assert_eq!(pooled["bad5"], 0.0);

    // A missing prediction is reported, the rest evaluated, exit 1.
    std::fs::remove_file(exact.join("000001_10.pfm")).unwrap();
    let out = eval(&["disp", &s(&exact), &s(&gt_dir), "--benchmark", "kitti2015"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("000001_10: no prediction"));
    assert!(String::from_utf8_lossy(&out.stdout).contains("000002_10"));
}

#[test]
fn middlebury_and_occlusion_on_synthetic_scenes() {
    let (tmp, ds) = dataset();
    let scene = ds.join("middlebury/training/Synth0000");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    // The ground truth against itself: 0 bad, 0 invalid, avgErr 0, over all and non-occluded.
    let gt = s(&scene.join("disp0GT.pfm"));
    let out = eval(&[
        "disp",
        &gt,
        &gt,
        "--benchmark",
        "middlebury",
        "--region",
        &s(&scene.join("mask0nocc.png")),
        "--format",
        "json",
    ]);
    assert_eq!(out.status.code(), Some(0));
    let r = &stdout_json(&out)["rows"][0];
    for c in [
        "bad2-all",
        "invalid-all",
        "totbad-all",
        "avgerr-all",
        "bad2-nonocc",
        "avgerr-nonocc",
    ] {
        assert_eq!(r[c], 0.0, "{c}");
    }
    // Occlusion: the left-right check's mask against the exact labels' Middlebury mask.
    let occ = tmp.path().join("occ");
    let o = lr(
        &ds,
        &occ,
        &["--layout", "middlebury", "--format", "npy"],
        &[],
    );
    assert_eq!(o.status.code(), Some(0));
    let pred = occ.join("middlebury/training/Synth0000/occ0.npy");
    let out = eval(&[
        "occ",
        &s(&pred),
        &s(&scene.join("mask0nocc.png")),
        "--format",
        "json",
    ]);
    let r = &stdout_json(&out)["rows"][0];
    let iou = r["iou-occ"].as_f64().unwrap();
    assert!(iou > 0.9 && iou <= 1.0, "{iou}");
    assert_eq!(r["pixels"], 160.0 * 96.0);
    let out = eval(&["disp", &gt, &s(&scene.join("missing.pfm"))]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn evaluates_the_samples_of_a_manifest() {
    let (tmp, ds) = dataset();
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let m = tmp.path().join("m.jsonl");
    let out = manifest_scan(&ds, &m, &["--layout", "middlebury"]);
    assert_eq!(out.status.code(), Some(0));
    // Predictions named by key: the ground truth itself for two scenes, none for the third.
    let pred = tmp.path().join("pred");
    for i in 0..2 {
        let key = format!("middlebury/training/Synth{i:04}/im0");
        let gt = ds.join(format!("middlebury/training/Synth{i:04}/disp0GT.pfm"));
        let dst = pred.join(format!("{key}.pfm"));
        std::fs::create_dir_all(dst.parent().unwrap()).unwrap();
        std::fs::copy(gt, dst).unwrap();
    }
    let out = eval(&[
        "disp",
        &s(&pred),
        &s(&ds),
        "--manifest",
        &s(&m),
        "--benchmark",
        "middlebury",
        "--format",
        "json",
    ]);
    assert_eq!(out.status.code(), Some(1), "one sample has no prediction");
    assert!(String::from_utf8_lossy(&out.stderr).contains("Synth0002/im0: no prediction"));
    let doc = stdout_json(&out);
    let rows = doc["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3, "two frames and the pooled row");
    for r in rows {
        assert_eq!(r["bad2-all"], 0.0);
        assert_eq!(
            r["bad2-nonocc"], 0.0,
            "the manifest's mask0nocc is the region"
        );
    }
}
