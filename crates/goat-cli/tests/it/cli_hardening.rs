//! Hardening of the binaries' command lines: a closed stdout (`| head`) ends a run quietly with
//! exit 0 (as ripgrep does), other stdout failures exit 2 with one error, and numeric flags are
//! validated at parse time (exit 2, with a message naming the flag and the value).

use crate::common;

use common::{bin, manifest_scan, run, synth_in_tempdir, ALL_LAYOUTS};
use tempfile::TempDir;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// A temporary directory with a small goat-synth dataset (all three layouts) in `ds`.
fn dataset(count: u32) -> (TempDir, PathBuf) {
    synth_in_tempdir(count, 64, 48, 12, ALL_LAYOUTS)
}

/// The first file under `dir` with this extension, in sorted order.
fn first_with_ext(dir: &Path, ext: &str) -> PathBuf {
    walkdir::WalkDir::new(dir)
        .sort_by_file_name()
        .into_iter()
        .flatten()
        .map(|e| e.into_path())
        .find(|p| p.extension().is_some_and(|e| e == ext))
        .unwrap_or_else(|| panic!("no .{ext} under {}", dir.display()))
}

/// Runs `cmd` with stdout on a pipe whose read end is closed after `read` bytes came through
/// (0: before the tool writes anything), as `| head -c READ` does, and asserts that the tool
/// ended quietly: exit 0, nothing on stderr.
fn assert_quiet_on_closed_pipe(cmd: &mut Command, read: usize) {
    let what: String = format!("{cmd:?}").chars().take(300).collect();
    let out = if read == 0 {
        // A reader gone before the binary starts: its read end closed before the spawn, so the
        // first write fails whatever the timing (a pipe closed after the spawn may already hold
        // a small output whole).
        let (reader, writer) = std::io::pipe().expect("a pipe");
        drop(reader);
        cmd.stdin(Stdio::null())
            .stdout(writer)
            .stderr(Stdio::piped())
            .output()
            .expect("binary runs")
    } else {
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("binary runs");
        let mut stdout = child.stdout.take().expect("piped");
        let mut first = vec![0u8; read];
        stdout.read_exact(&mut first).expect("the first bytes");
        drop(stdout);
        child.wait_with_output().expect("exits")
    };
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    assert_eq!(out.status.code(), Some(0), "{what}: {stderr}");
    assert!(stderr.trim().is_empty(), "{what}: stderr {stderr:?}");
}

/// [`assert_quiet_on_closed_pipe`] on `make(0)`, then on `make(1)` with `--json` added.
fn assert_quiet_with_and_without_json(make: impl Fn(usize) -> Command) {
    for (i, json) in [false, true].into_iter().enumerate() {
        let mut cmd = make(i);
        if json {
            cmd.arg("--json");
        }
        assert_quiet_on_closed_pipe(&mut cmd, 0);
    }
}

#[test]
fn inspect_ends_quietly_when_the_reader_goes_away() {
    let (_tmp, root) = dataset(1);
    let pfm = first_with_ext(&root, "pfm");
    // 2000 reports (hundreds of KiB): far more than a pipe buffers, so the writes after the
    // reader has gone fail mid-output.
    let files = vec![pfm; 2000];
    assert_quiet_on_closed_pipe(bin("goat-inspect").args(&files), 100);
    assert_quiet_on_closed_pipe(bin("goat-inspect").arg("--json").args(&files), 100);
    assert_quiet_on_closed_pipe(bin("goat-inspect").args(&files), 0);
}

#[test]
fn synth_ends_quietly_when_the_reader_goes_away() {
    let tmp = tempfile::tempdir().unwrap();
    assert_quiet_with_and_without_json(|i| {
        let mut cmd = bin("goat-synth");
        // Not --quiet: the progress bar stays off because stderr is not a terminal.
        cmd.arg("--out")
            .arg(tmp.path().join(format!("ds{i}")))
            .args([
                "--count",
                "3",
                "--width",
                "64",
                "--height",
                "48",
                "--max-disparity",
                "12",
            ]);
        cmd
    });
}

#[test]
fn occgen_lr_ends_quietly_when_the_reader_goes_away() {
    let (tmp, root) = dataset(2);
    assert_quiet_with_and_without_json(|i| {
        let mut cmd = bin("goat-occgen");
        cmd.arg("lr")
            .arg(&root)
            .arg("--out")
            .arg(tmp.path().join(format!("masks{i}")));
        cmd
    });
}

#[test]
fn validate_ends_quietly_when_the_reader_goes_away() {
    let (_tmp, root) = dataset(2);
    assert_quiet_on_closed_pipe(bin("goat-validate").arg(&root).arg("--no-counts"), 0);
    assert_quiet_on_closed_pipe(
        bin("goat-validate")
            .arg(&root)
            .args(["--no-counts", "--json"]),
        0,
    );
}

#[test]
fn shards_end_quietly_when_the_reader_goes_away() {
    let (tmp, root) = dataset(2);
    let dir = tmp.path().join("shards");
    let write = |extra: &[&str]| {
        let mut c = bin("goat-shards");
        c.arg("write")
            .arg(&root)
            .arg("--out")
            .arg(&dir)
            .args(["--max-samples", "1", "-q"])
            .args(extra);
        c
    };
    assert_quiet_on_closed_pipe(&mut write(&[]), 0);
    // The rerun finds every shard complete and only prints.
    assert_quiet_on_closed_pipe(&mut write(&[]), 0);
    for sub in ["ls", "verify", "merge"] {
        assert_quiet_on_closed_pipe(bin("goat-shards").arg(sub).arg(&dir), 0);
    }
    // goat-validate on a shard directory.
    assert_quiet_on_closed_pipe(bin("goat-validate").arg(&dir), 0);
}

#[test]
fn eval_manifest_and_augment_end_quietly_when_the_reader_goes_away() {
    let (tmp, root) = dataset(2);
    let pfm = first_with_ext(&root, "pfm");
    for format in ["table", "json", "csv", "markdown"] {
        assert_quiet_on_closed_pipe(
            bin("goat-eval")
                .arg("disp")
                .arg(&pfm)
                .arg(&pfm)
                .args(["--format", format]),
            0,
        );
    }
    let mask = root.join("middlebury/training/Synth0000/mask0nocc.png");
    assert_eq!(
        run(bin("goat-eval").arg("occ").arg(&mask).arg(&mask))
            .status
            .code(),
        Some(0)
    );
    assert_quiet_on_closed_pipe(bin("goat-eval").arg("occ").arg(&mask).arg(&mask), 0);

    let manifest = tmp.path().join("m.jsonl");
    assert_eq!(manifest_scan(&root, &manifest, &[]).status.code(), Some(0));
    assert_quiet_on_closed_pipe(bin("goat-manifest").arg("scan").arg(&root), 0);
    assert_quiet_with_and_without_json(|_| {
        let mut c = bin("goat-manifest");
        c.arg("check").arg(&manifest).arg("--split").arg(&manifest);
        c
    });

    assert_quiet_on_closed_pipe(bin("goat-augment").arg("stats").arg(&root), 0);
    // No ops: GOAT's default chain crops 320x640, more than these samples.
    let pipeline = tmp.path().join("pipeline.json");
    std::fs::write(&pipeline, r#"{"ops": []}"#).unwrap();
    assert_quiet_on_closed_pipe(
        bin("goat-augment")
            .arg("preview")
            .arg(&root)
            .arg("--out")
            .arg(tmp.path().join("preview"))
            .arg("--pipeline")
            .arg(&pipeline)
            .args(["--limit", "1", "--variants", "1"]),
        0,
    );
}

/// Any other failure to write stdout (here a full disk) is one error and exit 2, not a panic.
#[cfg(target_os = "linux")]
#[test]
fn a_full_stdout_is_an_error_not_a_panic() {
    let (_tmp, root) = dataset(1);
    let pfm = first_with_ext(&root, "pfm");
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    let out = bin("goat-inspect")
        .arg(&pfm)
        .stdout(full)
        .output()
        .expect("binary runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with("goat-inspect: error: cannot write to stdout"),
        "{stderr}"
    );
}

/// `(binary and arguments before the flag, flag, value given, value named in the message)`.
const BAD_NUMBERS: &[(&str, &str, &str, &str)] = &[
    ("goat-synth --out x", "--count", "0", "0"),
    ("goat-synth --out x", "--count", "-3", "-3"),
    ("goat-synth --out x", "--seed", "1.5", "1.5"),
    ("goat-synth --out x", "--width", "0", "0"),
    ("goat-synth --out x", "--height", "nan", "nan"),
    ("goat-synth --out x", "--max-disparity", "nan", "nan"),
    ("goat-synth --out x", "--max-disparity", "-20", "-20"),
    ("goat-synth --out x", "--max-disparity", "inf", "inf"),
    ("goat-synth --out x", "--min-objects", "-1", "-1"),
    ("goat-synth --out x", "--max-objects", "two", "two"),
    ("goat-synth --out x", "--workers", "0", "0"),
    ("goat-synth --out x", "--worker", "-1", "-1"),
    ("goat-inspect f.pfm", "--color-max", "nan", "nan"),
    ("goat-inspect f.pfm", "--color-max", "0", "0"),
    ("goat-inspect f.pfm", "--scale", "0", "0"),
    ("goat-inspect f.pfm", "--scale", "-4", "-4"),
    ("goat-inspect f.pfm", "--fx", "inf", "inf"),
    ("goat-inspect f.pfm", "--fx", "-700", "-700"),
    ("goat-inspect f.pfm", "--out-scale", "nan", "nan"),
    ("goat-inspect f.pfm", "--workers", "0", "0"),
    ("goat-occgen lr r --out o", "--threshold", "nan", "nan"),
    ("goat-occgen lr r --out o", "--threshold", "-1", "-1"),
    ("goat-occgen lr r --out o", "--threshold", "inf", "inf"),
    ("goat-occgen lr r --out o", "--scale", "0", "0"),
    ("goat-occgen lr r --out o", "--workers", "0", "0"),
    ("goat-occgen flip r --out o", "--threshold", "nan", "nan"),
    ("goat-occgen flip r --out o", "--threads", "0", "0"),
    ("goat-occgen flip r --out o", "--sessions", "0", "0"),
    ("goat-shards write r --out o", "--max-samples", "0", "0"),
    ("goat-shards write r --out o", "--max-bytes", "0", "0"),
    ("goat-shards write r --out o", "--copies", "0", "0"),
    ("goat-shards write r --out o", "--seed", "nan", "nan"),
    ("goat-shards write r --out o", "--workers", "0", "0"),
    ("goat-eval disp p g", "--bad", "-1", "-1"),
    ("goat-eval disp p g", "--bad", "nan", "nan"),
    ("goat-eval disp p g", "--bad", "inf", "inf"),
    ("goat-eval disp p g", "--bad", "1,nan,3", "nan"),
    ("goat-eval disp p g", "--max-disp", "nan", "nan"),
    ("goat-eval disp p g", "--max-disp", "0", "0"),
    ("goat-eval disp p g", "--scale", "-2", "-2"),
    ("goat-augment preview r --out o", "--variants", "-1", "-1"),
    ("goat-augment preview r --out o", "--limit", "0", "0"),
    ("goat-augment preview r --out o", "--seed", "x", "x"),
];

#[test]
fn bad_numbers_are_usage_errors_naming_the_flag_and_the_value() {
    // Run where a wrongly accepted `--out x` could do no harm.
    let tmp = tempfile::tempdir().unwrap();
    for &(cmd, flag, value, named) in BAD_NUMBERS {
        let cmd: Vec<&str> = cmd.split(' ').collect();
        // Both spellings: `--flag=VALUE`, and `--flag VALUE` (a negative number is a value).
        for args in [
            vec![format!("{flag}={value}")],
            vec![flag.into(), value.into()],
        ] {
            let out = bin(cmd[0])
                .current_dir(tmp.path())
                .args(&cmd[1..])
                .args(&args)
                .output()
                .expect("binary runs");
            let stderr = String::from_utf8_lossy(&out.stderr);
            let what = format!("{cmd:?} {args:?}");
            assert_eq!(out.status.code(), Some(2), "{what}: {stderr}");
            let usage = format!("invalid value '{named}' for '{flag} <");
            assert!(stderr.contains(&usage), "{what}: {stderr}");
            let rule = format!("{flag} must be ");
            let got = format!(", got {named}\n");
            assert!(
                stderr.contains(&rule) && stderr.contains(&got),
                "{what}: {stderr}"
            );
        }
    }
}

#[test]
fn good_numbers_still_parse() {
    let (tmp, root) = dataset(1);
    let pfm = first_with_ext(&root, "pfm");
    // Zero where zero means something: an exact consistency check, bad-0, seed 0, no objects.
    let out = run(bin("goat-occgen")
        .arg("lr")
        .arg(&root)
        .arg("--out")
        .arg(tmp.path().join("masks"))
        .args(["--threshold", "0", "-q"]));
    assert_eq!(out.status.code(), Some(0));
    let out = run(bin("goat-eval").arg("disp").arg(&pfm).arg(&pfm).args([
        "--bad=0,0.5,3",
        "--max-disp",
        "1e3",
    ]));
    assert_eq!(out.status.code(), Some(0));
    let out = run(bin("goat-synth")
        .arg("--out")
        .arg(tmp.path().join("empty"))
        .args(["--count", "1", "--width", "64", "--height", "48"])
        .args([
            "--max-disparity",
            "12.5",
            "--min-objects",
            "0",
            "--max-objects",
            "0",
        ])
        .args(["--seed", "0", "--worker", "0", "--workers", "1", "-q"]));
    assert_eq!(out.status.code(), Some(0));
    let out = run(bin("goat-inspect").arg(&pfm).args([
        "--color-max",
        "20",
        "--fx",
        "720.5",
        "--scale",
        "4",
    ]));
    assert_eq!(out.status.code(), Some(0));
}
