//! Metrics against the benchmarks' own rules on real files in `../shared/data`.
//!
//! Expected numbers were derived independently with `tools/reference/kitti2015_d1.py` and
//! `tools/reference/middlebury_evaldisp.py`, plain transcriptions of the KITTI devkit's and the
//! MiddEval3 SDK's definitions (see each script's docstring), run on the same files.

use crate::common;

use common::shared_data;

use goat_data::formats::{self, ReadOptions};
use goat_data::metrics::{kitti2015_d1, middlebury, Counts, MiddleburyOptions};
use goat_data::{read_disparity, DisparityMap, Limits};

#[test]
fn kitti_devkit_demo_d1_matches_the_devkit_definition() {
    let Some(root) = shared_data() else { return };
    let dir = root.join("kitti2015/devkit-demo");
    let (est, _) = read_disparity(&dir.join("disp_est.png"), &ReadOptions::default()).unwrap();
    let (gt, _) = read_disparity(&dir.join("disp_gt.png"), &ReadOptions::default()).unwrap();
    // The demo has no object map: every pixel is background, so foreground has no pixel.
    let d1 = kitti2015_d1(&est, &gt, None).unwrap();
    println!(
        "D1-bg {:?} D1-fg {:?} D1-all {:?}",
        d1.bg.percent(),
        d1.fg.percent(),
        d1.all.percent()
    );
    assert_eq!(
        d1.all,
        Counts {
            errors: 15164,
            pixels: 111_326
        }
    );
    assert_eq!(d1.bg, d1.all);
    assert_eq!(d1.fg, Counts::default());
    assert_eq!(
        d1.fg.percent(),
        None,
        "no foreground pixels in the demo: reported as none"
    );
    assert_eq!(
        d1.all_result,
        Counts {
            errors: 14967,
            pixels: 111_127
        }
    );
    assert!((d1.density() - 0.998212).abs() < 1e-6);
    assert!((d1.all.percent().unwrap() - 13.6213).abs() < 1e-4);
    println!("checked 2 KITTI files");
}

#[test]
fn motorcycle_evaldisp_all_and_nonocc() {
    let Some(root) = shared_data() else { return };
    let dir = root.join("middlebury2014/Motorcycle-Q");
    let (gt, _) = read_disparity(&dir.join("disp0GT.pfm"), &ReadOptions::default()).unwrap();
    let (w, h, mask) = formats::read_grey8(&dir.join("mask0nocc.png"), &Limits::default()).unwrap();
    // The prediction of tools/reference/middlebury_evaldisp.py: ground truth moved down one
    // row, with holes at row 0 and at occluded pixels.
    let mut pred = DisparityMap::filled(w, h, f32::INFINITY);
    for y in 1..h {
        for x in 0..w {
            if mask[y * w + x] != 128 {
                pred.set(x, y, gt.get(x, y - 1));
            }
        }
    }
    let opts = MiddleburyOptions {
        bad_threshold: 2.0,
        max_disp: 70.0,
        round: false,
    };
    let all = middlebury(&pred, &gt, None, &opts).unwrap();
    let noc = middlebury(&pred, &gt, Some(&mask), &opts).unwrap();
    println!("all {all:?}\nnonocc {noc:?}");
    assert_eq!((all.n, all.bad, all.invalid), (360_593, 4574, 43_489));
    assert_eq!((noc.n, noc.bad, noc.invalid), (319_078, 4574, 1974));
    for r in [all, noc] {
        assert!((r.avg_err().unwrap() - 0.297268).abs() < 1e-5);
        assert!((r.rms().unwrap() - 2.332912).abs() < 1e-5);
    }
    // Unknown ground truth is skipped: n over "all" is exactly the finite pixels.
    assert_eq!(all.n as usize, gt.valid_count());
    println!("checked 2 Middlebury files");
}

/// `goat-eval disp --benchmark eth3d` against `tools/reference/eth3d_eval.py`, a plain
/// transcription of ETH3D's evaluation program, on real ground truth: ETH3D playground (no mask:
/// all pixels) and Middlebury Motorcycle-Q with its real `mask0nocc.png` (all and non-occluded).
/// The prediction is the ground truth plus a deterministic error pattern, with holes and
/// out-of-range values (which ETH3D leaves unestimated).
#[test]
fn eth3d_metrics_equal_a_transcription_of_the_evaluation_program() {
    let Some(root) = shared_data() else { return };
    let t = tempfile::tempdir().unwrap();
    let mut checked = 0;
    for (gt_path, mask) in [
        (root.join("eth3d/playground/disp0.pfm"), None),
        (
            root.join("middlebury2014/Motorcycle-Q/disp0GT.pfm"),
            Some(root.join("middlebury2014/Motorcycle-Q/mask0nocc.png")),
        ),
    ] {
        let (gt, _) = read_disparity(&gt_path, &ReadOptions::default()).unwrap();
        let (w, h) = (gt.width(), gt.height());
        let mut pred = gt.clone();
        for y in 0..h {
            for x in 0..w {
                let g = gt.get(x, y);
                let g = if g.is_finite() { g } else { 10.0 };
                let v = if (x + 3 * y) % 23 == 0 {
                    f32::INFINITY
                } else if (x * 5 + y) % 101 == 0 {
                    2.5 * w as f32
                } else {
                    g + ((x * 7 + y * 13) % 11) as f32 * 0.37 - 1.8
                };
                pred.set(x, y, v);
            }
        }
        let pred_path = t.path().join(format!("pred{checked}.pfm"));
        std::fs::write(&pred_path, formats::pfm::encode_disparity(&pred).unwrap()).unwrap();
        let mut cmd = common::bin("goat-eval");
        cmd.args(["disp", "--benchmark", "eth3d", "--format", "json"])
            .arg(&pred_path)
            .arg(&gt_path);
        if let Some(m) = &mask {
            cmd.arg("--region").arg(m);
        }
        let ours = common::stdout_json(&common::run_ok(&mut cmd));
        let mut py = common::python();
        py.arg(common::repo().join("tools/reference/eth3d_eval.py"))
            .arg(&pred_path)
            .arg(&gt_path);
        if let Some(m) = &mask {
            py.arg(m);
        }
        let o = py.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let want: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let row = &ours["rows"][0];
        let regions: &[(&str, &str)] = if mask.is_some() {
            &[("all", "-all"), ("noc", "-noc")]
        } else {
            &[("all", "-all")]
        };
        for (region, suffix) in regions {
            let r = &want[region];
            let got = |c: &str| row[format!("{c}{suffix}")].as_f64().unwrap();
            let close = |a: f64, b: f64, what: &str| {
                assert!(
                    (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                    "{region} {what}: ours {a}, transcription {b}"
                )
            };
            close(
                got("coverage"),
                100.0 * r["coverage"].as_f64().unwrap(),
                "coverage",
            );
            for (i, t) in ["bad0.5", "bad1", "bad2", "bad4"].iter().enumerate() {
                close(got(t), 100.0 * r["bad"][i].as_f64().unwrap(), t);
            }
            close(got("avgerr"), r["avgerr"].as_f64().unwrap(), "avgerr");
            assert_eq!(
                got("rms"),
                r["rms"].as_f64().unwrap(),
                "{region} rms (f32 sqrt)"
            );
            for (i, q) in ["a50", "a90", "a95", "a99"].iter().enumerate() {
                assert_eq!(got(q), r["quantiles"][i].as_f64().unwrap(), "{region} {q}");
            }
            assert!(
                got("coverage") < 100.0 && got("coverage") > 90.0,
                "holes count"
            );
        }
        if mask.is_none() {
            assert!(
                row["coverage-noc"].is_null(),
                "no region: no non-occluded columns"
            );
        }
        println!(
            "eth3d metrics: {} ({w}x{h}) equal to the transcription",
            gt_path.display()
        );
        checked += 1;
    }
    assert_eq!(checked, 2);
}
