//! goat-occgen lr: agreement with goat-synth's exact labels, and the batch tool's guarantees
//! (determinism at any thread count, resume after an interruption, bad frames reported).

use crate::common;

use common::{
    files, lr, manifest_scan, occgen_journal, read_json, stderr, stdout, synth_in_tempdir,
};
use tempfile::TempDir;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

use goat_data::synth::Scene;
use goat_data::{Convention, Label};

/// The rule tested: for a left pixel whose target `t = x − d` has no surface edge in the right
/// view within one column of `round(t)` (the question is then decidable from pixel-centre
/// ground truth), the Middlebury check must agree with the renderer's exact label:
/// exact Visible ⇒ Visible; exact Occluded with an occluder at least 1.5 px nearer ⇒ Occluded;
/// exact OutOfView ⇒ OutOfView.
#[test]
fn check_agrees_with_exact_labels_wherever_decidable() {
    let cfg = common::synth_config(320, 180, 5, 60.0);
    let (w, h) = (cfg.width, cfg.height);
    let (mut total, mut decidable, mut agree) = (0usize, 0usize, 0usize);
    let mut per_label = [0usize; 4];
    for i in 0..12 {
        let scene = Scene::random(&cfg, i);
        let r = scene.render();
        let (ll, _) = Convention::Middlebury
            .check()
            .run(&r.disp_left, &r.disp_right)
            .unwrap();
        for y in 0..h {
            for x in 0..w {
                total += 1;
                let exact = r.labels_left.get(x, y);
                let (_, d) = scene.left_winner(x as f64, y as f64);
                let t = x as f64 - d;
                let c = t.round() as i64;
                let decid = match exact {
                    Label::OutOfView => {
                        (t + 0.5).abs() > 1e-6 && (t - (w as f64 - 0.5)).abs() > 1e-6
                    }
                    _ => {
                        let ids: Vec<u8> = (c - 1..=c + 1)
                            .filter(|&j| j >= 0 && j < w as i64)
                            .map(|j| r.surface_right[y * w + j as usize])
                            .collect();
                        let no_edge = ids.len() == 3 && ids.iter().all(|&s| s == ids[0]);
                        no_edge
                            && (exact == Label::Visible
                                || scene.right_winner(t, y as f64).1 - d >= 1.5)
                    }
                };
                if !decid {
                    continue;
                }
                decidable += 1;
                per_label[exact as usize] += 1;
                let got = ll.get(x, y);
                assert_eq!(got, exact, "scene {i} ({x},{y}) t={t}");
                agree += 1;
            }
        }
    }
    let frac = decidable as f64 / total as f64;
    println!(
        "decidable {decidable} of {total} pixels ({:.2}%), agreement {agree}/{decidable}; visible {}, occluded {}, out of view {}",
        100.0 * frac,
        per_label[Label::Visible as usize],
        per_label[Label::Occluded as usize],
        per_label[Label::OutOfView as usize]
    );
    assert!(frac > 0.95, "{frac}");
    assert!(per_label[Label::Occluded as usize] > 10_000);
    assert!(per_label[Label::OutOfView as usize] > 1_000);
}

fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    files(dir, |p| {
        // Journals hold their order of completion, and GOAT lists the output directory's
        // name: everything else, summaries included, must be byte-identical.
        !p.components()
            .any(|c| c.as_os_str() == ".goat-occgen" || c.as_os_str() == ".goat-locks")
            && !p.to_string_lossy().ends_with(".list")
    })
}

/// [`tree`] without the summaries (whose names differ between worker shares).
fn masks(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut t = tree(dir);
    t.retain(|p, _| p.extension().is_none_or(|e| e != "json"));
    t
}

/// A temporary directory with 6 goat-synth scenes (SceneFlow and Middlebury layouts) in `ds`.
fn dataset() -> (TempDir, PathBuf) {
    synth_in_tempdir(6, 160, 96, 40, "sceneflow,middlebury")
}

fn occgen(root: &Path, out: &Path, threads: &str, extra: &[&str]) -> Output {
    let mut args = vec!["--format", "npy,png,middlebury"];
    args.extend_from_slice(extra);
    lr(root, out, &args, &[("RAYON_NUM_THREADS", threads)])
}

#[test]
fn deterministic_resumable_and_reports_bad_frames() {
    let (tmp, root) = dataset();
    let a = tmp.path().join("a");
    let out = occgen(&root, &a, "1", &[]);
    assert_eq!(out.status.code(), Some(0));
    assert!(stdout(&out).contains("12 frames (12 of this share): 12 written"));
    let ta = tree(&a);
    assert_eq!(
        ta.len(),
        12 * 2 * 3 + 1,
        "3 files per view, and the summary"
    );
    let list = std::fs::read_to_string(a.join("goat-occgen.list")).unwrap();
    assert_eq!(list.lines().count(), 12);
    for line in list.lines() {
        let cols: Vec<&str> = line.split(' ').collect();
        assert_eq!(cols.len(), 6);
        for c in cols {
            assert!(
                root.join(c).is_file(),
                "{c} must resolve from the dataset root"
            );
        }
    }
    // The npy masks decode as bool arrays of the right size.
    let m = goat_data::formats::npy::decode_mask(
        &std::fs::read(a.join("sceneflow/occlusion/TRAIN/A/0000/left/0000.npy")).unwrap(),
        &Default::default(),
    )
    .unwrap();
    assert_eq!((m.width(), m.height()), (160, 96));
    assert!(m.count() > 0);

    // Two threads: the same bytes.
    let b = tmp.path().join("b");
    assert_eq!(occgen(&root, &b, "2", &[]).status.code(), Some(0));
    assert!(tree(&b) == ta);

    // An interrupted run: the journal lost its last frames (and one line was cut mid-write).
    let journal = occgen_journal(&b);
    let text = std::fs::read_to_string(&journal).unwrap();
    let kept: Vec<&str> = text.lines().take(5).collect();
    std::fs::write(&journal, format!("{}\nsceneflow/disp", kept.join("\n"))).unwrap();
    let out = occgen(&root, &b, "2", &[]);
    assert!(stdout(&out).contains("7 written, 5 already done"));
    let tb = tree(&b);
    let differ: Vec<_> = tb
        .iter()
        .zip(&ta)
        .filter(|(x, y)| x != y)
        .map(|(x, _)| x.0.clone())
        .collect();
    assert!(
        tb.len() == ta.len() && differ.is_empty(),
        "a resumed run ends with the uninterrupted run's bytes: {differ:?}"
    );
    // The same parameters again: nothing to do. Other parameters: everything again.
    assert!(stdout(&occgen(&root, &b, "2", &[])).contains("0 written, 12 already done"));
    let out = occgen(&root, &b, "2", &["--convention", "sttr"]);
    assert!(stdout(&out).contains("12 written, 0 already done"));

    // Bad frames: a truncated PFM and a size mismatch are reported; the rest is written; exit 1.
    let bad = root.join("sceneflow/disparity/TRAIN/A/0000/left/0002.pfm");
    let bytes = std::fs::read(&bad).unwrap();
    std::fs::write(&bad, &bytes[..bytes.len() - 100]).unwrap();
    let small = goat_data::DisparityMap::filled(80, 96, 5.0);
    let mis = root.join("middlebury/training/Synth0004/disp1GT.pfm");
    goat_data::write_disparity(&mis, &small, &Default::default()).unwrap();
    let c = tmp.path().join("c");
    let out = occgen(&root, &c, "2", &[]);
    assert_eq!(out.status.code(), Some(1));
    let err = stderr(&out);
    assert!(err.contains("0002.pfm: pfm: truncated"), "{err}");
    assert!(
        err.contains("is 160x96 but the right one")
            && err.contains("Synth0004/disp1GT.pfm) is 80x96"),
        "{err}"
    );
    assert!(stdout(&out).contains("10 written, 0 already done, 2 failed"));
    let summary = read_json(&c.join("goat-occgen.json"));
    assert_eq!(summary["failed"], 2);
    assert_eq!(summary["errors"].as_array().unwrap().len(), 2);
    // Inputs are never modified.
    assert_eq!(std::fs::read(&bad).unwrap().len(), bytes.len() - 100);
}

#[test]
fn workers_split_the_frames_disjointly() {
    let (tmp, root) = dataset();
    let one = tmp.path().join("one");
    assert_eq!(occgen(&root, &one, "2", &[]).status.code(), Some(0));
    let many = tmp.path().join("many");
    for w in ["0", "1", "2"] {
        assert_eq!(
            occgen(&root, &many, "1", &["--worker", w, "--workers", "3"])
                .status
                .code(),
            Some(0)
        );
    }
    assert!(masks(&many) == masks(&one));
    assert!(many.join("goat-occgen.2-of-3.list").is_file());
}

#[test]
fn a_manifest_gives_the_same_masks_as_discovery() {
    let (tmp, root) = dataset();
    let m = tmp.path().join("m.jsonl");
    let out = manifest_scan(&root, &m, &["--layout", "sceneflow"]);
    assert_eq!(out.status.code(), Some(0));
    let a = tmp.path().join("a");
    assert_eq!(
        occgen(&root, &a, "2", &["--layout", "sceneflow"])
            .status
            .code(),
        Some(0)
    );
    let b = tmp.path().join("b");
    assert_eq!(
        occgen(&root, &b, "2", &["--manifest", m.to_str().unwrap()])
            .status
            .code(),
        Some(0)
    );
    let (ta, tb) = (masks(&a), masks(&b));
    assert_eq!(ta.len(), 6 * 2 * 3);
    assert!(ta == tb);
}

/// `goat-occgen left-only` on goat-synth's Middlebury and KITTI layouts: the Middlebury
/// scenes' masks are the library rule's labels (all three formats), where `lr` puts the left
/// mask; the KITTI frames (LiDAR-sparse) are each refused with their counts, the run going on
/// and exiting 1; a rerun resumes with the same summary; bad parameters exit 2.
#[test]
fn left_only_writes_the_rule_refuses_sparse_frames_and_resumes() {
    let (tmp, root) = synth_in_tempdir(3, 160, 96, 40, "middlebury,kitti");
    let out = tmp.path().join("lo");
    let run = |extra: &[&str]| {
        common::run(
            common::bin("goat-occgen")
                .arg("left-only")
                .arg(&root)
                .arg("--out")
                .arg(&out)
                .args(["--format", "npy,png,middlebury", "-q"])
                .args(extra),
        )
    };
    let o = run(&["--json"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let j = common::stdout_json(&o);
    assert_eq!(
        (&j["frames"], &j["done"], &j["failed"], &j["refused_sparse"]),
        (&6.into(), &3.into(), &3.into(), &3.into()),
        "{j}"
    );
    assert_eq!(j["rule"], "left-only");
    assert_eq!(j["params"]["threshold"], 1.0);
    assert_eq!(j["params"]["min_density"], 0.9);
    let err = stderr(&o);
    for i in 0..3 {
        common::assert_contains(
            &err,
            &format!("disp_occ_0/00000{i}_10.png: left-only: only "),
        );
    }
    common::assert_contains(&err, "below the 90.00% (13824 pixels)");
    let rule = goat_data::LeftOnly::default();
    let limits = goat_data::Limits::default();
    for i in 0..3 {
        let scene = format!("middlebury/training/Synth000{i}");
        let disp =
            goat_data::read_disparity(&root.join(&scene).join("disp0GT.pfm"), &Default::default())
                .unwrap()
                .0;
        let want = rule.run(&disp).unwrap();
        let stem = out.join(&scene).join("occ0");
        let (_, _, levels) =
            goat_data::formats::read_grey8(&stem.with_extension("nocc.png"), &limits).unwrap();
        assert_eq!(levels, want.middlebury_levels(), "{scene}");
        let npy = goat_data::formats::read_occlusion_mask(&stem.with_extension("npy"), &limits)
            .unwrap()
            .occluded;
        assert_eq!(npy, want.occlusion_mask(), "{scene}");
        assert!(stem.with_extension("png").is_file());
    }
    let summary = std::fs::read(out.join("goat-occgen-left-only.json")).unwrap();
    let again = run(&[]);
    assert_eq!(again.status.code(), Some(1));
    common::assert_contains(
        &stdout(&again),
        "6 frames (6 of this share): 0 written, 3 already done, 3 failed",
    );
    common::assert_contains(&stdout(&again), "3 frames refused as too sparse");
    assert_eq!(
        std::fs::read(out.join("goat-occgen-left-only.json")).unwrap(),
        summary
    );
    // A density the KITTI frames reach lets them through.
    let lenient = run(&["--min-density", "0.1", "--json"]);
    assert_eq!(lenient.status.code(), Some(0), "{}", stderr(&lenient));
    assert_eq!(common::stdout_json(&lenient)["done"], 6);
    // Out-of-range parameters are refused before anything runs.
    let bad = run(&["--min-density", "1.5"]);
    assert_eq!(bad.status.code(), Some(2));
    common::assert_contains(
        &stderr(&bad),
        "min_density must be between 0 and 1, got 1.5",
    );
    let bad = run(&["--threshold", "-1"]);
    assert_eq!(bad.status.code(), Some(2));
    common::assert_contains(&stderr(&bad), "--threshold must be a finite number >= 0");
}
