//! The left-right check against published occlusion masks in `../shared/data`: Middlebury 2014
//! Motorcycle-Q (`mask0nocc.png`, `mask1nocc.png`) and STTR's SceneFlow A-0032-0006 masks, with
//! 0 differing pixels each, in the library and through `goat-occgen lr`'s written files; and the
//! left-only rule (`LeftOnly`) against the same masks, MiddEval3's and goat-synth's exact labels,
//! with its misses classified by the right view's ground truth (`docs/left-only.md`). Under CI
//! (`CI=true`) missing data is a failure.

use crate::common;

use common::{assert_contains, check_shared_data};
use std::path::Path;

use goat_data::formats::{self, ReadOptions};
use goat_data::{read_disparity, Convention, LeftOnly, Limits, Problem, Rounding};

fn disp(p: &Path) -> goat_data::DisparityMap {
    read_disparity(p, &ReadOptions::default()).unwrap().0
}

/// STTR's published mask of one view of A-0032-0006 (grey levels, 0 = not occluded).
fn sttr_mask(dir: &Path, side: &str) -> Vec<u8> {
    let p = dir.join(format!("occlusion/{side}/A-0032-0006.png"));
    formats::read_grey8(&p, &Limits::default()).unwrap().2
}

/// Pixels where `ours` and a published 0/non-0 mask disagree.
fn differing(ours: &goat_data::Mask, official: &[u8]) -> usize {
    ours.data()
        .iter()
        .zip(official)
        .filter(|(a, b)| **a != (**b != 0))
        .count()
}

#[test]
fn middlebury_convention_reproduces_motorcycle_masks_exactly() {
    check_shared_data(2 * 368_277, "official mask pixels", |root, checked| {
        let dir = root.join("middlebury2014/Motorcycle-Q");
        let (l, r) = (
            disp(&dir.join("disp0GT.pfm")),
            disp(&dir.join("disp1GT.pfm")),
        );
        let (ll, lr) = Convention::Middlebury.check().run(&l, &r).unwrap();
        for (labels, mask) in [(&ll, "mask0nocc.png"), (&lr, "mask1nocc.png")] {
            let (w, h, official) =
                formats::read_grey8(&dir.join(mask), &Limits::default()).unwrap();
            assert_eq!((w, h), (741, 497));
            let ours = labels.middlebury_levels();
            let diff = ours.iter().zip(&official).filter(|(a, b)| a != b).count();
            println!("{mask}: {diff} of {} pixels differ", official.len());
            assert_eq!(diff, 0, "{mask}");
            *checked += official.len();
        }
        // A knob changed away from the preset measurably breaks the match (the test can fail).
        let mut floor = Convention::Middlebury.check();
        floor.rounding = Rounding::Floor;
        let (w, _, official) =
            formats::read_grey8(&dir.join("mask0nocc.png"), &Limits::default()).unwrap();
        let off = floor.run_left(&l, &r).unwrap().middlebury_levels();
        assert!(off.iter().zip(&official).filter(|(a, b)| a != b).count() > w);
    });
}

#[test]
fn sttr_convention_reproduces_sceneflow_masks_bit_for_bit() {
    check_shared_data(2 * 518_400, "pixels in 2 STTR masks", |root, checked| {
        let dir = root.join("sceneflow/A-0032-0006");
        let l = disp(&dir.join("disparity/left/A-0032-0006.pfm"));
        let r = disp(&dir.join("disparity/right/A-0032-0006.pfm"));
        let (ll, lr) = Convention::Sttr.check().run(&l, &r).unwrap();
        for (labels, side) in [(&ll, "left"), (&lr, "right")] {
            let official = sttr_mask(&dir, side);
            let ours = labels.occlusion_mask();
            let diff = differing(&ours, &official);
            let occ = ours.count() as f64 / official.len() as f64;
            println!(
                "{side}: {diff} of {} pixels differ; {:.2}% occluded",
                official.len(),
                100.0 * occ
            );
            assert_eq!(diff, 0, "{side}");
            *checked += official.len();
        }
    });
}

#[test]
fn goat_occgen_lr_writes_the_sceneflow_masks_bit_for_bit() {
    // The batch job end to end on the real files: PFM payloads checked as stored (bottom row
    // first), then the `.npy` and 1-bit PNG encoders, against STTR's published masks.
    check_shared_data(4 * 518_400, "pixels in 2 x 2 files", |root, checked| {
        let dir = root.join("sceneflow/A-0032-0006");
        let tmp = tempfile::tempdir().unwrap();
        let pair = "disparity/left/A-0032-0006.pfm disparity/right/A-0032-0006.pfm\n";
        let list = common::write_text(tmp.path(), "pairs.txt", pair);
        let out = tmp.path().join("out");
        let o = common::lr(
            &dir,
            &out,
            &[
                "--pairs",
                list.to_str().unwrap(),
                "--convention",
                "sttr",
                "-q",
            ],
            &[],
        );
        assert!(o.status.success());
        for side in ["left", "right"] {
            let official = sttr_mask(&dir, side);
            let stem = out.join(format!("disparity/{side}/A-0032-0006"));
            let read = |ext| {
                goat_data::formats::read_occlusion_mask(
                    &stem.with_extension(ext),
                    &Limits::default(),
                )
                .unwrap()
                .occluded
            };
            let (npy, png) = (read("npy"), read("png"));
            for (name, ours) in [("npy", &npy), ("png", &png)] {
                let diff = differing(ours, &official);
                println!("{side}.{name}: {diff} of {} pixels differ", official.len());
                assert_eq!(diff, 0, "{side}.{name}");
                *checked += official.len();
            }
        }
    });
}

/// Motorcycle-Q with its vertical disparity (`disp0GTy.pfm`, `disp1GTy.pfm`) taken into the
/// check, as the SDK's `computemask` can: how the masks change against the official ones
/// (which were made without it), through the library and through `goat-occgen lr --vertical`.
#[test]
fn vertical_disparity_on_motorcycle_changes_the_masks_by_a_counted_amount() {
    check_shared_data(2 * 368_277, "vertical-check pixels", |root, checked| {
        let dir = root.join("middlebury2014/Motorcycle-Q");
        let d = |n: &str| disp(&dir.join(n));
        let (l, r, ly, ry) = (
            d("disp0GT.pfm"),
            d("disp1GT.pfm"),
            d("disp0GTy.pfm"),
            d("disp1GTy.pfm"),
        );
        let check = Convention::Middlebury.check();
        let (vl, vr) = check.run_vertical(&l, &r, &ly, &ry).unwrap();
        let (pl, pr) = check.run(&l, &r).unwrap();
        let mut changed = Vec::new();
        for (labels, plain, mask) in [(&vl, &pl, "mask0nocc.png"), (&vr, &pr, "mask1nocc.png")] {
            let (_, _, official) =
                formats::read_grey8(&dir.join(mask), &Limits::default()).unwrap();
            let ours = labels.middlebury_levels();
            let diff = ours.iter().zip(&official).filter(|(a, b)| a != b).count();
            let plain_diff = plain
                .middlebury_levels()
                .iter()
                .zip(&official)
                .filter(|(a, b)| a != b)
                .count();
            let occ = |v: &[u8]| v.iter().filter(|&&x| x == 128).count();
            println!(
                "{mask} with vertical disparity: {diff} of {} pixels differ from the official mask (without: {plain_diff}); occluded {} vs official {}",
                official.len(),
                occ(&ours),
                occ(&official)
            );
            assert_eq!(plain_diff, 0);
            // At quarter size every vertical disparity is below half a pixel (-0.38..-0.06 left,
            // 0.08..0.35 right), so computemask's rounding keeps every match on its own row: the
            // masks stay exactly the official ones.
            assert_eq!(diff, 0, "{mask}");
            changed.push(diff);
            *checked += official.len();
        }
        let max_dy = |m: &goat_data::DisparityMap| {
            m.data()
                .iter()
                .filter(|v| v.is_finite())
                .fold(0f32, |a, v| a.max(v.abs()))
        };
        assert!(max_dy(&ly) < 0.5 && max_dy(&ry) < 0.5);
        assert!(max_dy(&ly) > 0.3, "the maps hold real vertical offsets");
        // At full size the same offsets are four times larger (the trainingF scene is 4x the
        // width): scaled so, they do move matches, and the masks change by a counted amount.
        let times4 = |m: &goat_data::DisparityMap| {
            goat_data::DisparityMap::new(
                m.width(),
                m.height(),
                m.data().iter().map(|v| v * 4.0).collect(),
            )
            .unwrap()
        };
        let (fl, _) = check
            .run_vertical(&l, &r, &times4(&ly), &times4(&ry))
            .unwrap();
        let moved = fl
            .middlebury_levels()
            .iter()
            .zip(pl.middlebury_levels())
            .filter(|(a, b)| **a != *b)
            .count();
        println!(
            "vertical disparity x4 (full-size magnitudes): {moved} of 368277 left labels change"
        );
        assert!(moved > 0 && moved < 368_277 / 4, "{moved}");

        // The same through goat-occgen lr --vertical on a copy of the scene (4 real maps read).
        let t = tempfile::tempdir().unwrap();
        let scene = t.path().join("data/Motorcycle");
        std::fs::create_dir_all(&scene).unwrap();
        for f in [
            "disp0GT.pfm",
            "disp1GT.pfm",
            "disp0GTy.pfm",
            "disp1GTy.pfm",
            "im0.png",
            "im1.png",
        ] {
            std::fs::copy(dir.join(f), scene.join(f)).unwrap();
        }
        let out = t.path().join("out");
        let o = common::lr(
            &t.path().join("data"),
            &out,
            &["--vertical", "--format", "middlebury", "--quiet"],
            &[],
        );
        assert!(o.status.success(), "{}", common::stderr(&o));
        let mut files = 0;
        for (mask, labels) in [("occ0", &vl), ("occ1", &vr)] {
            let p = out.join(format!("Motorcycle/{mask}.nocc.png"));
            let (_, _, written) = formats::read_grey8(&p, &Limits::default()).unwrap();
            assert_eq!(written, labels.middlebury_levels(), "{mask}");
            files += 1;
        }
        let summary = common::read_json(&out.join("goat-occgen.json"));
        assert_eq!(summary["vertical"], true);
        assert_eq!(files, 2);
        // A frame without the vertical maps fails, naming the file, and exits 1.
        std::fs::remove_file(scene.join("disp1GTy.pfm")).unwrap();
        let o = common::lr(
            &t.path().join("data"),
            &t.path().join("out2"),
            &["--vertical", "--quiet"],
            &[],
        );
        assert_eq!(o.status.code(), Some(1), "{}", common::stderr(&o));
        assert_contains(&common::stderr(&o), "disp1GTy.pfm");
        println!(
            "vertical check: changed {changed:?} pixels; 2 masks written by goat-occgen checked"
        );
    });
}

/// Occluded-class IoU of `labels` (occluded or out of view) against a truth's occluded pixels,
/// over the pixels it covers (`known`); with the truth's occluded pixels the rule misses (FN)
/// and the pixels it adds (FP).
fn occluded_iou(labels: &goat_data::LabelMap, occ: &[bool], known: &[bool]) -> (f64, usize, usize) {
    let (mut inter, mut union, mut missed, mut added) = (0, 0, 0, 0);
    for ((l, &o), &k) in labels.data().iter().zip(occ).zip(known) {
        if !k {
            continue;
        }
        let p = l.is_occluded();
        inter += usize::from(p && o);
        union += usize::from(p || o);
        missed += usize::from(o && !p);
        added += usize::from(p && !o);
    }
    (inter as f64 / union as f64, missed, added)
}

/// A real scene's left disparity with its published left mask, read under the mask's own
/// convention: occluded pixels, and the pixels it covers.
struct Truth {
    disp: goat_data::DisparityMap,
    occ: Vec<bool>,
    known: Vec<bool>,
}

/// Middlebury's `mask0nocc.png`: 128 occluded, 255 visible, 0 no ground truth (not scored).
fn middlebury_truth(dir: &Path) -> Truth {
    let (_, _, m) = formats::read_grey8(&dir.join("mask0nocc.png"), &Limits::default()).unwrap();
    Truth {
        disp: disp(&dir.join("disp0GT.pfm")),
        occ: m.iter().map(|&v| v == 128).collect(),
        known: m.iter().map(|&v| v != 0).collect(),
    }
}

/// STTR's 1-bit mask: non-zero occluded, every pixel scored.
fn sttr_truth(dir: &Path) -> Truth {
    let m = sttr_mask(dir, "left");
    Truth {
        disp: disp(&dir.join("disparity/left/A-0032-0006.pfm")),
        occ: m.iter().map(|&v| v != 0).collect(),
        known: vec![true; m.len()],
    }
}

/// The five real scenes with the occluded-class IoU the default rule scores on each
/// (`docs/left-only.md`, measured).
const LEFT_ONLY_REAL: [(&str, f64); 5] = [
    ("middlebury2014/Motorcycle-Q", 0.8762),
    ("middeval3/trainingQ/Adirondack", 0.9422),
    ("middeval3/trainingQ/Teddy", 0.9467),
    ("middeval3/trainingQ/Pipes", 0.9037),
    ("sceneflow/A-0032-0006", 0.9375),
];

#[test]
fn left_only_rule_scores_the_measured_iou_on_five_real_scenes() {
    // Pixels the five truths cover (Middlebury's no-ground-truth pixels left out).
    check_shared_data(1_742_645, "truth pixels scored", |root, checked| {
        let rule = LeftOnly::default();
        for (scene, want) in LEFT_ONLY_REAL {
            let dir = root.join(scene);
            let truth = if scene.starts_with("sceneflow") {
                sttr_truth(&dir)
            } else {
                middlebury_truth(&dir)
            };
            let labels = rule.run(&truth.disp).unwrap();
            let (iou, missed, added) = occluded_iou(&labels, &truth.occ, &truth.known);
            let occluded = truth
                .occ
                .iter()
                .zip(&truth.known)
                .filter(|(o, k)| **o && **k);
            println!(
                "{scene}: occluded-class IoU {iou:.4} ({} occluded in the truth; {missed} \
                 missed, {added} added)",
                occluded.count()
            );
            assert!((iou - want).abs() < 0.001, "{scene}: {iou:.4} vs {want}");
            *checked += truth.known.iter().filter(|&&k| k).count();
        }
    });
}

/// How one class of a truth's pixels fares under the left-only rule: its pixels, those the
/// rule gets wrong, and whether the left disparity can decide them at all.
#[derive(Debug, Default, Clone, Copy)]
struct Class {
    pixels: usize,
    wrong: usize,
}

/// The right view's reading of a truth (its convention's rule on both ground truths) and what
/// the left-only rule makes of each class of pixels: returns the classes (name, decidable from
/// the left disparity, counts) and the occluded-class IoU over the decidable pixels.
///
/// `middlebury`: target `round(x − d)`, out of view outside `0..W`, occluded when the target
/// has no ground truth or `|d_L − d_R| ≥ 1`; else STTR's: target `trunc(x − d)`, out of view
/// when `x − d ≤ 0`, `|Δ| > 1`, right disparities `≤ 0` unknown (never occluded).
fn classify(
    truth: &Truth,
    right: &goat_data::DisparityMap,
    labels: &goat_data::LabelMap,
    middlebury: bool,
) -> (Vec<(&'static str, bool, Class)>, f64) {
    let l = &truth.disp;
    let w = l.width();
    // The occluders' pixel centres alone (no half-pixel footprint): what the left ground truth
    // itself puts in front of a pixel.
    let centres = LeftOnly {
        end_extent: 0.0,
        ..LeftOnly::default()
    }
    .run(l)
    .unwrap();
    let names = [
        ("occluded: out of view", true),
        ("occluded: right target without ground truth", false),
        (
            "occluded: right ground truth farther (sees through the pixel)",
            false,
        ),
        ("occluded: occluder in the left ground truth", true),
        (
            "occluded: occluder missing from the left ground truth",
            false,
        ),
        (
            "visible: a left occluder the right ground truth lacks",
            false,
        ),
        ("visible", true),
    ];
    let mut classes = [Class::default(); 7];
    let (mut inter, mut union) = (0usize, 0usize);
    for y in 0..l.height() {
        for x in 0..w {
            let i = y * w + x;
            if !truth.known[i] {
                continue;
            }
            let d = l.get(x, y);
            let t = x as f64 - f64::from(if d.is_finite() { d } else { 0.0 });
            let c = if middlebury {
                t.round() as i64
            } else {
                t as i64
            };
            let in_view = if middlebury { c >= 0 } else { t > 0.0 } && c < w as i64;
            let dr = if in_view {
                right.get(c as usize, y)
            } else {
                f32::NAN
            };
            let known = dr.is_finite() && (middlebury || dr > 0.0);
            let delta = f64::from(dr) - f64::from(d);
            let big = |v: f64| if middlebury { v >= 1.0 } else { v > 1.0 };
            let found = || {
                let s0 = (c as f64 + f64::from(dr)).round() as i64;
                (s0 - 1..=s0 + 1)
                    .any(|s| (0..w as i64).contains(&s) && (l.get(s as usize, y) - dr).abs() < 1.0)
            };
            let k = if !truth.occ[i] {
                if centres.get(x, y).is_occluded() {
                    5
                } else {
                    6
                }
            } else if !in_view {
                0
            } else if !known {
                1
            } else if big(-delta) {
                2
            } else if found() {
                3
            } else {
                4
            };
            let predicted = labels.get(x, y).is_occluded();
            classes[k].pixels += 1;
            classes[k].wrong += usize::from(predicted != truth.occ[i]);
            if names[k].1 {
                inter += usize::from(predicted && truth.occ[i]);
                union += usize::from(predicted || truth.occ[i]);
            }
        }
    }
    let out = names
        .iter()
        .zip(classes)
        .map(|(&(n, decidable), c)| (n, decidable, c))
        .collect();
    (out, inter as f64 / union as f64)
}

/// The misses of the left-only rule on the two real scenes with right-view ground truth,
/// classified by it: most are pixels no left-only rule can decide (a target without right
/// ground truth, a right ground truth that sees through the pixel, an occluder the left ground
/// truth lacks, a left occluder the right one lacks); on the rest the rule scores IoU ≥ 0.95.
#[test]
fn left_only_misses_on_motorcycle_and_sceneflow_are_classified_by_the_right_view() {
    check_shared_data(2, "scenes classified", |root, checked| {
        for (scene, middlebury, want_decidable, want_undecidable_wrong) in [
            ("middlebury2014/Motorcycle-Q", true, 0.9596, 3703),
            ("sceneflow/A-0032-0006", false, 0.9793, 3460),
        ] {
            let dir = root.join(scene);
            let (truth, right) = if middlebury {
                (middlebury_truth(&dir), disp(&dir.join("disp1GT.pfm")))
            } else {
                (
                    sttr_truth(&dir),
                    disp(&dir.join("disparity/right/A-0032-0006.pfm")),
                )
            };
            let labels = LeftOnly::default().run(&truth.disp).unwrap();
            let (classes, decidable_iou) = classify(&truth, &right, &labels, middlebury);
            let (iou, missed, added) = occluded_iou(&labels, &truth.occ, &truth.known);
            println!("{scene}: IoU {iou:.4}, on decidable pixels {decidable_iou:.4}");
            let mut undecidable_wrong = 0;
            for (name, decidable, c) in &classes {
                println!(
                    "  {name}: {} pixels, {} wrong{}",
                    c.pixels,
                    c.wrong,
                    if *decidable { "" } else { " (undecidable)" }
                );
                if !decidable {
                    undecidable_wrong += c.wrong;
                }
            }
            let wrong: usize = classes.iter().map(|(_, _, c)| c.wrong).sum();
            assert_eq!(
                wrong,
                missed + added,
                "{scene}: every difference is classified"
            );
            println!("  {undecidable_wrong} of {wrong} differences undecidable from the left view");
            assert!(
                (decidable_iou - want_decidable).abs() < 0.001,
                "{scene}: {decidable_iou:.4}"
            );
            assert!(decidable_iou >= 0.95, "{scene}");
            let tolerance = want_undecidable_wrong / 100;
            assert!(
                undecidable_wrong.abs_diff(want_undecidable_wrong) <= tolerance,
                "{scene}: {undecidable_wrong}"
            );
            *checked += 1;
        }
    });
}

/// The left-only rule against goat-synth's exact labels (the renderer's analytic z-buffer at
/// pixel centres): 16 scenes, those of `goat-synth --seed 1` (640x360) and `--seed 2 --width
/// 960 --height 540`, 96 px maximum disparity; every scene's IoU at least 0.95, pooled at the
/// measured value.
#[test]
fn left_only_rule_meets_the_goal_on_goat_synth_exact_labels() {
    let rule = LeftOnly::default();
    let (mut inter, mut union, mut worst, mut scenes) = (0usize, 0usize, 1f64, 0);
    for (seed, w, h) in [(1, 640, 360), (2, 960, 540)] {
        let cfg = goat_data::synth::SynthConfig {
            width: w,
            height: h,
            seed,
            ..Default::default()
        };
        for i in 0..8 {
            let r = goat_data::synth::Scene::random(&cfg, i).render();
            let labels = rule.run(&r.disp_left).unwrap();
            let occ: Vec<bool> = r
                .labels_left
                .data()
                .iter()
                .map(|l| l.is_occluded())
                .collect();
            let known: Vec<bool> = r
                .labels_left
                .data()
                .iter()
                .map(|&l| l != goat_data::Label::Unknown)
                .collect();
            let (iou, missed, added) = occluded_iou(&labels, &occ, &known);
            let occluded = occ.iter().filter(|&&o| o).count();
            inter += occluded - missed;
            union += occluded + added;
            worst = worst.min(iou);
            scenes += 1;
            println!("seed {seed} scene {i} ({w}x{h}): IoU {iou:.4}");
        }
    }
    let pooled = inter as f64 / union as f64;
    println!("{scenes} goat-synth scenes: pooled IoU {pooled:.4}, worst {worst:.4}");
    assert_eq!(scenes, 16);
    assert!(worst >= 0.95, "{worst}");
    assert!((pooled - 0.9944).abs() < 0.001, "{pooled}");
}

/// Sparse ground truth is refused with its counts: KITTI 2015's LiDAR, DrivingStereo's,
/// Argoverse's, and ETH3D's half-empty map; each map of the dense scenes passes.
#[test]
fn left_only_rule_refuses_the_sparse_real_maps() {
    check_shared_data(4, "sparse maps refused", |root, checked| {
        for (file, below) in [
            ("kitti2015/000046_10/disp_occ_0/000046_10.png", 0.13),
            ("drivingstereo/2018-07-09-16-11-56-702/disparity.png", 0.26),
            (
                "argoverse/disparity_maps_v1.1/test/1/stereo_front_left_rect_disparity/disparity_1.png",
                0.01,
            ),
            ("eth3d/playground/disp0.pfm", 0.5),
        ] {
            let map = disp(&root.join(file));
            let e = LeftOnly::default().run(&map).unwrap_err();
            let Some(Problem::SparseGroundTruth {
                valid,
                pixels,
                required,
            }) = e.problem()
            else {
                panic!("{file}: {e}");
            };
            let density = valid as f64 / pixels as f64;
            println!("{file}: refused, {valid} of {pixels} pixels ({density:.4}); {e}");
            assert!(density < below && density > 0.0, "{file}: {density}");
            assert_eq!(pixels, (map.width() * map.height()) as u64);
            assert_eq!(required, (0.9 * pixels as f64).ceil() as u64);
            assert_contains(&e.to_string(), &format!("only {valid} of {pixels} pixels"));
            *checked += 1;
        }
    });
}
