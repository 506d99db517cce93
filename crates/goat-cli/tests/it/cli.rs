//! End-to-end tests of the binaries: exit codes, reports, conversion, determinism, resume.

use crate::common;

use common::{bin, files, run};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use goat_data::{read_disparity, DisparityMap, ReadOptions};

/// goat-synth on a small dataset; `extra` flags replace the defaults of the same name.
fn synth_cmd(out: &Path, extra: &[&str]) -> Command {
    let defaults = [
        ("--count", "5"),
        ("--width", "128"),
        ("--height", "72"),
        ("--max-disparity", "30"),
        ("--seed", "11"),
    ];
    let mut cmd = bin("goat-synth");
    cmd.args(["--out", out.to_str().unwrap()]);
    for (k, v) in defaults {
        if !extra.contains(&k) {
            cmd.args([k, v]);
        }
    }
    cmd.args(extra);
    cmd
}

/// Runs [`synth_cmd`].
fn synth(out: &Path, extra: &[&str]) -> Output {
    run(&mut synth_cmd(out, extra))
}

/// Every file under `dir` (relative path, bytes), sorted; summaries, worker locks and the
/// journal (whose lines come in completion order) left out.
fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    files(dir, |p| {
        !p.components()
            .any(|c| c.as_os_str() == goat_data::paths::LOCK_DIR || c.as_os_str() == ".goat-synth")
            && p.extension().is_none_or(|e| e != "json")
    })
}

#[test]
fn synth_is_deterministic_across_threads_and_workers_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a");
    let out = synth(&a, &[]);
    assert_eq!(out.status.code(), Some(0));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("5 written, 0 already complete"), "{stdout}");
    let ta = tree(&a);
    assert_eq!(ta.len(), 5 * (6 + 4 + 7), "files of 5 scenes in 3 layouts");

    let b = tmp.path().join("b");
    assert_eq!(synth(&b, &[]).status.code(), Some(0));
    let c = tmp.path().join("c");
    assert_eq!(
        run(synth_cmd(&c, &[]).env("RAYON_NUM_THREADS", "1"))
            .status
            .code(),
        Some(0)
    );
    assert!(
        tree(&b) == ta && tree(&c) == ta,
        "same seed, same bytes, any thread count"
    );

    let d = tmp.path().join("d");
    for w in ["0", "1", "2"] {
        assert_eq!(
            synth(&d, &["--worker", w, "--workers", "3"]).status.code(),
            Some(0)
        );
    }
    assert!(tree(&d) == ta, "three workers write exactly what one does");
    assert!(d.join("goat-synth.2-of-3.json").is_file());

    // A rerun keeps complete scenes; a deleted file makes its scene be written again.
    std::fs::remove_file(a.join("kitti/training/disp_occ_0/000003_10.png")).unwrap();
    let out = synth(&a, &[]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("1 written, 4 already complete"), "{stdout}");
    assert!(tree(&a) == ta);

    let seed2 = tmp.path().join("e");
    assert_eq!(synth(&seed2, &["--seed", "12"]).status.code(), Some(0));
    assert!(tree(&seed2) != ta);
}

#[test]
fn synth_rejects_bad_options_with_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let out = synth(tmp.path(), &["--max-disparity", "300"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("max disparity must be in [8, 250)"));
    let out = synth(tmp.path(), &["--worker", "3", "--workers", "3"]);
    assert_eq!(out.status.code(), Some(2));
    let out = run(bin("goat-synth").args(["--no-such-flag"]));
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn inspect_reports_converts_and_colours() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = tmp.path().join("ds");
    assert_eq!(synth(&ds, &["--count", "1"]).status.code(), Some(0));
    let pfm = ds.join("sceneflow/disparity/TRAIN/A/0000/left/0000.pfm");
    let kitti = ds.join("kitti/training/disp_occ_0/000000_10.png");
    let conv = tmp.path().join("conv");
    let out = run(bin("goat-inspect")
        .arg(&pfm)
        .arg(&kitti)
        .arg("--json")
        .arg("--convert")
        .arg(conv.join("{stem}.npy"))
        .arg("--colorize")
        .arg(conv.join("{stem}.color.png")));
    assert_eq!(out.status.code(), Some(0));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let files = doc["files"].as_array().unwrap();
    assert_eq!(files.len(), 2);
    assert_eq!(files[0]["format"]["format"], "pfm");
    assert_eq!(files[0]["valid_fraction"], 1.0);
    assert_eq!(files[1]["format"]["format"], "kitti-png");
    assert!(files[1]["valid_fraction"].as_f64().unwrap() < 0.35);
    let (orig, _) = read_disparity(&pfm, &ReadOptions::default()).unwrap();
    let (back, _) = read_disparity(&conv.join("0000.npy"), &ReadOptions::default()).unwrap();
    assert_eq!(orig, back);
    let (k, _) = read_disparity(&kitti, &ReadOptions::default()).unwrap();
    let (kb, _) = read_disparity(&conv.join("000000_10.npy"), &ReadOptions::default()).unwrap();
    assert_eq!(k, kb, "invalid pixels survive conversion");
    let img = image::open(conv.join("0000.color.png")).unwrap();
    assert_eq!((img.width(), img.height()), (128, 72));

    // PFM -> EXR -> KITTI PNG keeps values to KITTI's 1/256 precision.
    let exr = tmp.path().join("x.exr");
    let png = tmp.path().join("x.png");
    for (from, to) in [(&pfm, &exr), (&exr, &png)] {
        let out = run(bin("goat-inspect").arg(from).arg("--convert").arg(to));
        assert_eq!(out.status.code(), Some(0));
    }
    let (p, _) = read_disparity(&png, &ReadOptions::default()).unwrap();
    for (a, b) in p.data().iter().zip(orig.data()) {
        assert!((a - b).abs() <= 1.0 / 512.0 + 1e-6);
    }
}

#[test]
fn inspect_batch_reports_bad_files_keeps_going_and_exits_1() {
    let tmp = tempfile::tempdir().unwrap();
    let good = tmp.path().join("good.pfm");
    goat_data::write_disparity(&good, &DisparityMap::filled(8, 4, 3.5), &Default::default())
        .unwrap();
    let neg = tmp.path().join("subset.pfm");
    goat_data::write_disparity(&neg, &DisparityMap::filled(8, 4, -3.5), &Default::default())
        .unwrap();
    let bad = tmp.path().join("cut.pfm");
    let bytes = std::fs::read(&good).unwrap();
    std::fs::write(&bad, &bytes[..bytes.len() - 10]).unwrap();
    let out = run(bin("goat-inspect").arg(&bad).arg(&good).arg(&neg));
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("cut.pfm: pfm: truncated"), "{stderr}");
    assert!(stderr.contains("must be 128 bytes, got 118"), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("good.pfm") && stdout.contains("subset.pfm"),
        "{stdout}"
    );
    assert!(stdout.contains("negated"), "{stdout}");
    // Warnings alone pass, unless asked to fail.
    assert_eq!(run(bin("goat-inspect").arg(&neg)).status.code(), Some(0));
    assert_eq!(
        run(bin("goat-inspect").arg(&neg).arg("--fail-on-warning"))
            .status
            .code(),
        Some(1)
    );
    // Several inputs need {stem} in an output template: a usage error.
    let out = run(bin("goat-inspect")
        .arg(&good)
        .arg(&neg)
        .arg("--convert")
        .arg(tmp.path().join("o.npy")));
    // Refused before any file is read or written (exit 2, bad arguments).
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("{stem}"));
}

#[test]
fn inspect_reads_falling_things_depth_with_camera_settings_and_shares_files() {
    let tmp = tempfile::tempdir().unwrap();
    let settings = tmp.path().join("_camera_settings.json");
    std::fs::write(
        &settings,
        r#"{"camera_settings": [{"name": "Left", "intrinsic_settings": {"fx": 768.1605834960938}}]}"#,
    )
    .unwrap();
    // A depth of 1 m everywhere (10000 units of 0.1 mm) is 46.09 px of disparity.
    let depth = DisparityMap::filled(6, 4, (768.160_583_5_f64 * 0.06) as f32);
    let png = tmp.path().join("000000.left.depth.png");
    let bytes = goat_data::formats::falling_things::encode(&depth, 768.1605834960938).unwrap();
    std::fs::write(&png, bytes).unwrap();
    let out = run(bin("goat-inspect")
        .arg(&png)
        .arg("--camera-settings")
        .arg(&settings)
        .arg("--json"));
    assert_eq!(out.status.code(), Some(0));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["files"][0]["format"]["format"], "falling-things-depth");
    let max = doc["files"][0]["max"].as_f64().unwrap();
    assert!((max - 46.0896).abs() < 1e-3, "{max}");

    let other = tmp.path().join("other.pfm");
    goat_data::write_disparity(&other, &depth, &Default::default()).unwrap();
    let out = run(bin("goat-inspect").arg(&png).arg(&other).args([
        "--worker",
        "1",
        "--workers",
        "2",
        "--json",
    ]));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let files = doc["files"].as_array().unwrap();
    assert_eq!(files.len(), 1);
    assert!(files[0]["path"].as_str().unwrap().ends_with("other.pfm"));
}

#[test]
fn every_binary_documents_its_flags() {
    // Every command sets clap's `help_expected`, so a debug build (this test's) panics on any
    // argument without a help line; --help exercises every subcommand.
    let bins: [(&str, &[&str]); 8] = [
        ("goat-synth", &[]),
        ("goat-inspect", &[]),
        ("goat-occgen", &["lr"]),
        ("goat-eval", &["disp", "occ"]),
        ("goat-augment", &["preview", "stats"]),
        ("goat-manifest", &["scan", "check"]),
        ("goat-validate", &[]),
        ("goat-shards", &["write", "merge", "ls", "verify"]),
    ];
    let mut checked = 0;
    for (name, subs) in bins {
        let mut cmds: Vec<Vec<&str>> = vec![vec!["--help"]];
        cmds.extend(subs.iter().map(|s| vec![*s, "--help"]));
        for args in cmds {
            let out = bin(name).args(&args).output().unwrap();
            let text = String::from_utf8_lossy(&out.stdout);
            assert_eq!(out.status.code(), Some(0), "{name} {args:?}");
            assert!(text.contains("Usage:"), "{name} {args:?}: {text}");
            checked += 1;
        }
    }
    assert_eq!(checked, 8 + 11);
}
