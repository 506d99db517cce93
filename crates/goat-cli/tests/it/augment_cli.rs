//! goat-augment end to end: the preview page links only images that exist and decode, the
//! preview is reproducible, and `stats` prints usable LAB statistics.

use crate::common;

use common::{bin, manifest_scan, run, synth_in_tempdir};

#[test]
fn preview_page_links_decodable_images_and_is_reproducible() {
    // goat-synth's default size and maximum disparity.
    let (tmp, ds) = synth_in_tempdir(2, 640, 360, 96, "sceneflow");
    let preview = |dir: &std::path::Path, extra: &[&str]| {
        run(bin("goat-augment")
            .arg("preview")
            .arg(&ds)
            .args(extra)
            .arg("--out")
            .arg(dir)
            .args(["--variants", "3", "--seed", "5"]))
    };
    let a = tmp.path().join("a");
    assert_eq!(preview(&a, &[]).status.code(), Some(0));
    let html = std::fs::read_to_string(a.join("index.html")).unwrap();
    let srcs: Vec<&str> = html
        .split("src=\"")
        .skip(1)
        .map(|s| &s[..s.find('"').unwrap()])
        .collect();
    // 2 samples x 4 variants x (left, right, disparity, occlusion) + the contact sheet.
    assert_eq!(srcs.len(), 2 * 4 * 4 + 1, "{srcs:?}");
    for s in &srcs {
        assert!(
            !s.contains('/') && !s.starts_with("http"),
            "links stay local: {s}"
        );
        let img = image::open(a.join(s)).unwrap_or_else(|e| panic!("{s}: {e}"));
        assert!(img.width() > 0);
    }
    assert!(
        html.contains("chromatic"),
        "captions carry the drawn parameters"
    );
    let b = tmp.path().join("b");
    assert_eq!(preview(&b, &[]).status.code(), Some(0));
    for s in &srcs {
        assert_eq!(
            std::fs::read(a.join(s)).unwrap(),
            std::fs::read(b.join(s)).unwrap(),
            "{s}"
        );
    }
    // Samples from a manifest preview too (keyed by the manifest's keys).
    let m = tmp.path().join("m.jsonl");
    assert_eq!(manifest_scan(&ds, &m, &[]).status.code(), Some(0));
    let c = tmp.path().join("c");
    let out = preview(&c, &["--manifest", m.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0));
    let html_c = std::fs::read_to_string(c.join("index.html")).unwrap();
    assert!(
        html_c.contains("sceneflow/frames_cleanpass/TRAIN/A/0000/left/0000"),
        "manifest keys are used"
    );
    assert!(html_c.matches("src=\"").count() > 2 * 4 * 3);
    // Stats of the synthetic images, usable as a lab_transfer target.
    let out = run(bin("goat-augment")
        .arg("stats")
        .arg(ds.join("sceneflow/frames_cleanpass")));
    assert_eq!(out.status.code(), Some(0));
    let stats: goat_data::augment::LabStats = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        stats.mean[0] > 0.0 && stats.mean[0] < 100.0 && stats.std[0] > 1.0,
        "{stats:?}"
    );
}
