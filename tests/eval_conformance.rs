//! Metrics against the benchmarks' own rules on real files in `../shared/data`.
//!
//! Expected numbers were derived independently with `tools/reference/kitti2015_d1.py` and
//! `tools/reference/middlebury_evaldisp.py`, plain transcriptions of the KITTI devkit's and the
//! MiddEval3 SDK's definitions (see each script's docstring), run on the same files.

mod common;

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
