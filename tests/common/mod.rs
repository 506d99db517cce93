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
