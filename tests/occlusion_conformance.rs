//! The left-right check against published occlusion masks in `../shared/data`: Middlebury 2014
//! Motorcycle-Q (`mask0nocc.png`, `mask1nocc.png`) and STTR's SceneFlow A-0032-0006 masks, with
//! 0 differing pixels each, in the library and through `goat-occgen lr`'s written files. Under CI
//! (`CI=true`) missing data is a failure.

mod common;

use common::{assert_contains, check_shared_data};
use std::path::Path;

use goat_data::formats::{self, ReadOptions};
use goat_data::{read_disparity, Convention, Limits, Rounding};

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
        let list = tmp.path().join("pairs.txt");
        std::fs::write(
            &list,
            "disparity/left/A-0032-0006.pfm disparity/right/A-0032-0006.pfm\n",
        )
        .unwrap();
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
            let (npy, _) =
                goat_data::eval::read_occlusion(&stem.with_extension("npy"), &Limits::default())
                    .unwrap();
            let png =
                goat_data::validate::read_mask(&stem.with_extension("png"), &Limits::default())
                    .unwrap();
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
