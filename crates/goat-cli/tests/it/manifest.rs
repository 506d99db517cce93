//! Committed split manifests and goat-manifest scan/check.

use crate::common;

use std::collections::BTreeSet;
use std::path::Path;

use common::{bin, manifest_scan, run, stdout_json};
use goat_data::manifest;

fn split(name: &str) -> Vec<manifest::Entry> {
    manifest::read(&common::repo().join("manifests").join(name)).unwrap()
}

#[test]
fn committed_splits_have_their_public_counts() {
    let counts = [
        ("kitti2015-training.jsonl", 200),
        ("kitti2015-goat-train180.jsonl", 180),
        ("kitti2015-goat-val20.jsonl", 20),
        ("kitti2012-training.jsonl", 194),
        ("middeval3-trainingF.jsonl", 15),
        ("middeval3-trainingH.jsonl", 15),
        ("middeval3-trainingQ.jsonl", 15),
        ("eth3d-two-view-training.jsonl", 27),
    ];
    for (name, n) in counts {
        let s = split(name);
        assert_eq!(s.len(), n, "{name}");
        let keys: BTreeSet<&str> = s.iter().map(|e| e.key.as_str()).collect();
        assert_eq!(keys.len(), n, "{name}: unique keys");
    }
    // GOAT's 180/20 split partitions the 200 training frames.
    let all: BTreeSet<String> = split("kitti2015-training.jsonl")
        .into_iter()
        .map(|e| e.key)
        .collect();
    let train: BTreeSet<String> = split("kitti2015-goat-train180.jsonl")
        .into_iter()
        .map(|e| e.key)
        .collect();
    let val: BTreeSet<String> = split("kitti2015-goat-val20.jsonl")
        .into_iter()
        .map(|e| e.key)
        .collect();
    assert!(train.is_disjoint(&val));
    assert_eq!(train.union(&val).cloned().collect::<BTreeSet<_>>(), all);
    assert!(val.contains("training/image_2/000187_10"));
}

fn touch(root: &Path, rel: &str) {
    let p = root.join(rel);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, b"x").unwrap();
}

#[test]
fn scan_and_check_a_kitti_tree() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("kitti2015");
    for i in 0..200 {
        if i == 57 {
            continue; // a frame lost in the download
        }
        for d in ["image_2", "image_3", "disp_occ_0"] {
            touch(&root, &format!("training/{d}/{i:06}_10.png"));
        }
    }
    let scan = tmp.path().join("scan.jsonl");
    let out = manifest_scan(&root, &scan, &[]);
    assert_eq!(out.status.code(), Some(0));
    let entries = manifest::read(&scan).unwrap();
    assert_eq!(entries.len(), 199);
    assert_eq!(
        entries[0],
        split("kitti2015-training.jsonl")[0],
        "a scan writes what the split says"
    );
    let split_path = common::repo().join("manifests/kitti2015-training.jsonl");
    let out = run(bin("goat-manifest")
        .arg("check")
        .arg(&scan)
        .arg("--split")
        .arg(&split_path)
        .arg("--json"));
    assert_eq!(out.status.code(), Some(1));
    let c = stdout_json(&out);
    assert_eq!(c["matched"], 199);
    assert_eq!(
        c["missing"],
        serde_json::json!(["training/image_2/000057_10"])
    );
    assert_eq!(c["extra"], serde_json::json!([]));
    // Scanning twice gives the same bytes (stable order).
    let again = tmp.path().join("again.jsonl");
    manifest_scan(&root, &again, &[]);
    assert_eq!(
        std::fs::read(&scan).unwrap(),
        std::fs::read(&again).unwrap()
    );
}
