//! Every tool's frame discovery over the same goat-synth trees (all layouts) sees the same frames
//! with the same scales: `goat-manifest scan`, `goat-validate`, `goat-shards write`,
//! `goat-occgen lr` and `flip`, and goat-augment's preview all take them from `dataset::scan`.

use crate::common;

use std::collections::BTreeSet;
use std::path::PathBuf;

use common::{
    bin, manifest_scan, read_json, run, stderr, stdout_json, synth_in_tempdir, ALL_LAYOUTS,
};
use goat_data::dataset::{self, both_view_frames, left_only_frames, PairLayout};
use goat_data::occgen::flip::ImagePair;

#[test]
fn every_tool_sees_the_frames_of_one_scan() {
    let (t, root) = synth_in_tempdir(3, 96, 64, 24, ALL_LAYOUTS);
    // Middlebury 2005 and 2003 scenes beside them (8-bit maps with their scales), as written
    // by hand from a goat-synth scene.
    let mb = root.join("middlebury/training/Synth0000");
    let (d, _) = goat_data::read_disparity(&mb.join("disp0GT.pfm"), &Default::default()).unwrap();
    for (dir, l, r, li, ri, scale) in [
        (
            "m2005/ArtHalf",
            "disp1.png",
            "disp5.png",
            "view1.png",
            "view5.png",
            2.0,
        ),
        (
            "m2003/teddy",
            "disp2.pgm",
            "disp6.pgm",
            "im2.ppm",
            "im6.ppm",
            4.0,
        ),
    ] {
        let dir = root.join(dir);
        std::fs::create_dir_all(&dir).unwrap();
        let opts = goat_data::WriteOptions {
            scale: Some(scale),
            ..Default::default()
        };
        for f in [l, r] {
            goat_data::write_disparity(&dir.join(f), &d, &opts).unwrap();
        }
        let img = goat_data::formats::read_image(&mb.join("im0.png"), &Default::default()).unwrap();
        for f in [li, ri] {
            goat_data::formats::write_image(&dir.join(f), &img).unwrap();
        }
    }

    let entries = dataset::scan(&root).unwrap();
    let keys: BTreeSet<String> = entries.iter().map(|e| e.key.clone()).collect();
    assert_eq!(
        entries.len(),
        3 * 3 + 2,
        "3 scenes in 3 layouts, 2 Middlebury 2003-2006"
    );

    // goat-manifest scan writes exactly the scan.
    let m = t.path().join("m.jsonl");
    let o = manifest_scan(&root, &m, &[]);
    assert_eq!(o.status.code(), Some(0));
    let manifest = goat_data::manifest::read(&m).unwrap();
    assert_eq!(manifest, entries);

    // goat-validate checks every one of them.
    let o = run(bin("goat-validate").arg(&root).arg("--json"));
    let report = stdout_json(&o);
    assert_eq!(report["samples"].as_u64(), Some(entries.len() as u64));

    // goat-occgen lr: the entries with both disparities, with the scan's scales, once each.
    let (pairs, errors) = both_view_frames(&root, PairLayout::Auto, None, None).unwrap();
    assert!(errors.is_empty());
    let both: BTreeSet<(PathBuf, PathBuf, Option<u32>)> = entries
        .iter()
        .filter_map(|e| {
            Some((
                e.disp_left.clone()?,
                e.disp_right.clone()?,
                e.disp_scale.map(|s| s as u32),
            ))
        })
        .collect();
    let lr: BTreeSet<(PathBuf, PathBuf, Option<u32>)> = pairs
        .iter()
        .map(|p| (p.left.clone(), p.right.clone(), p.scale.map(|s| s as u32)))
        .collect();
    assert_eq!(lr, both);
    assert_eq!(lr.len(), 3 * 2 + 2);
    assert!(lr
        .iter()
        .any(|(l, _, s)| l.ends_with("disp1.png") && *s == Some(2)));
    assert!(lr
        .iter()
        .any(|(l, _, s)| l.ends_with("disp2.pgm") && *s == Some(4)));
    // A manifest of the tree gives the same frames and the same mask names.
    let via_manifest = dataset::pairs_from_manifest(&manifest);
    let stems = |v: &[goat_data::pairs::DisparityPair]| -> BTreeSet<(PathBuf, PathBuf)> {
        v.iter()
            .map(|p| (p.out_left.clone(), p.out_right.clone()))
            .collect()
    };
    assert_eq!(stems(&via_manifest), stems(&pairs));

    // goat-occgen flip: every sample's image pair.
    let flip: BTreeSet<String> = ImagePair::from_manifest(&entries)
        .into_iter()
        .map(|p| p.key)
        .collect();
    assert_eq!(flip, keys);

    // goat-augment preview (KITTI): the KITTI samples with ground truth.
    let kitti: BTreeSet<String> = left_only_frames(&root)
        .unwrap()
        .into_iter()
        .map(|f| f.key)
        .collect();
    let want: BTreeSet<String> = entries
        .iter()
        .filter(|e| e.dataset == "goat-synth/kitti")
        .map(|e| e.key.clone())
        .collect();
    assert_eq!(kitti, want);
    assert_eq!(kitti.len(), 3);

    // goat-shards: one sample per entry, keyed by it.
    let out = t.path().join("shards");
    let o = run(bin("goat-shards")
        .arg("write")
        .arg(&root)
        .arg("--out")
        .arg(&out));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let index = read_json(&out.join("index.json"));
    assert_eq!(index["samples"].as_u64(), Some(entries.len() as u64));
}
