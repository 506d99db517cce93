//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `../shared/data` (or `$GOAT_SHARED_DATA`) when present. Absent, the caller skips with a
/// message, except under CI (`CI=true`), where that is a failure.
pub fn shared_data() -> Option<PathBuf> {
    let dir = std::env::var_os("GOAT_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    if dir.join("SOURCES.tsv").is_file() {
        return Some(dir);
    }
    assert!(
        std::env::var("CI").map_or(true, |v| v != "true"),
        "CI=true but the shared dataset samples are missing at {}",
        dir.display()
    );
    eprintln!(
        "skipping: no shared data at {} (set GOAT_SHARED_DATA)",
        dir.display()
    );
    None
}

/// Runs a command, echoing its output for failing tests, and returns it.
pub fn run(cmd: &mut Command) -> Output {
    let out = cmd.output().expect("binary runs");
    eprintln!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs `goat-occgen flip ROOT --out OUT -q EXTRA...` with `env` set, echoing its output.
pub fn flip(root: &Path, out: &Path, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_goat-occgen"));
    cmd.arg("flip")
        .arg(root)
        .arg("--out")
        .arg(out)
        .arg("-q")
        .args(extra);
    for (k, v) in env {
        cmd.env(k, v);
    }
    run(&mut cmd)
}

/// `flip` with `--json`: asserts exit status 0 and returns the summary.
pub fn flip_json(
    root: &Path,
    out: &Path,
    extra: &[&str],
    env: &[(&str, &str)],
) -> serde_json::Value {
    let mut args = vec!["--json"];
    args.extend_from_slice(extra);
    let o = flip(root, out, &args, env);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("JSON summary on stdout")
}
