//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::collections::BTreeMap;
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

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `python3` with the test environment's packages (tools/test.sh installs them into
/// `target/pydeps`).
pub fn python() -> Command {
    let mut c = Command::new("python3");
    c.env("PYTHONPATH", repo().join("target/pydeps"));
    c
}

/// Runs the repository's Python script `script` (relative to the root) on `path` with
/// [`python`], and returns its output.
pub fn python_script(script: &str, path: &Path) -> Output {
    python()
        .arg(repo().join(script))
        .arg(path)
        .output()
        .expect("python3 runs")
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

/// Runs `goat-occgen SUBCOMMAND ROOT --out OUT EXTRA...` with `env` set, echoing its output.
fn occgen(
    subcommand: &str,
    root: &Path,
    out: &Path,
    extra: &[&str],
    env: &[(&str, &str)],
) -> Output {
    let mut cmd = bin("goat-occgen");
    cmd.arg(subcommand)
        .arg(root)
        .arg("--out")
        .arg(out)
        .args(extra);
    for (k, v) in env {
        cmd.env(k, v);
    }
    run(&mut cmd)
}

/// Runs `goat-occgen flip ROOT --out OUT -q EXTRA...` with `env` set, echoing its output.
pub fn flip(root: &Path, out: &Path, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut args = vec!["-q"];
    args.extend_from_slice(extra);
    occgen("flip", root, out, &args, env)
}

/// Runs `goat-occgen lr ROOT --out OUT EXTRA...` with `env` set, echoing its output.
pub fn lr(root: &Path, out: &Path, extra: &[&str], env: &[(&str, &str)]) -> Output {
    occgen("lr", root, out, extra, env)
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
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    stdout_json(&o)
}

/// The binary `name` (any of the eight `goat-*` tools) as a command to configure.
pub fn bin(name: &str) -> Command {
    Command::new(match name {
        "goat-synth" => env!("CARGO_BIN_EXE_goat-synth"),
        "goat-inspect" => env!("CARGO_BIN_EXE_goat-inspect"),
        "goat-occgen" => env!("CARGO_BIN_EXE_goat-occgen"),
        "goat-validate" => env!("CARGO_BIN_EXE_goat-validate"),
        "goat-shards" => env!("CARGO_BIN_EXE_goat-shards"),
        "goat-eval" => env!("CARGO_BIN_EXE_goat-eval"),
        "goat-augment" => env!("CARGO_BIN_EXE_goat-augment"),
        "goat-manifest" => env!("CARGO_BIN_EXE_goat-manifest"),
        _ => unreachable!("{name}"),
    })
}

/// goat-synth's layouts when `--layout` is not given: all three.
pub const ALL_LAYOUTS: &str = "sceneflow,kitti,middlebury";

/// goat-synth's arguments for `count` scenes of `width` x `height` pixels with disparities
/// below `max_disparity`, in `layouts` (comma-separated), written to `dir`.
pub fn synth_args(
    dir: &Path,
    count: u32,
    width: u32,
    height: u32,
    max_disparity: u32,
    layouts: &str,
) -> Vec<String> {
    [
        "--out",
        dir.to_str().unwrap(),
        "--count",
        &count.to_string(),
        "--width",
        &width.to_string(),
        "--height",
        &height.to_string(),
        "--max-disparity",
        &max_disparity.to_string(),
        "--layout",
        layouts,
        "--quiet",
    ]
    .map(String::from)
    .to_vec()
}

/// Writes a goat-synth dataset ([`synth_args`]) to `dir`, asserting exit status 0.
pub fn synth(dir: &Path, count: u32, width: u32, height: u32, max_disparity: u32, layouts: &str) {
    run_ok(bin("goat-synth").args(synth_args(
        dir,
        count,
        width,
        height,
        max_disparity,
        layouts,
    )));
}

/// A new temporary directory with a goat-synth dataset ([`synth`]) in its folder `ds`; returns
/// both (the dataset lives as long as the directory).
pub fn synth_in_tempdir(
    count: u32,
    width: u32,
    height: u32,
    max_disparity: u32,
    layouts: &str,
) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let ds = tmp.path().join("ds");
    synth(&ds, count, width, height, max_disparity, layouts);
    (tmp, ds)
}

/// [`run`], asserting exit status 0.
pub fn run_ok(cmd: &mut Command) -> Output {
    let out = run(cmd);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    out
}

/// Runs `goat-manifest scan ROOT --out OUT EXTRA...`, echoing its output.
pub fn manifest_scan(root: &Path, out: &Path, extra: &[&str]) -> Output {
    run(bin("goat-manifest")
        .arg("scan")
        .arg(root)
        .arg("--out")
        .arg(out)
        .args(extra))
}

/// The journal of a goat-occgen run in `out` (the one file in `out/.goat-occgen`).
pub fn occgen_journal(out: &Path) -> PathBuf {
    std::fs::read_dir(out.join(".goat-occgen"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path()
}

/// Every file below `dir` with its bytes, by relative path; `keep` filters by relative path.
pub fn files(dir: &Path, keep: impl Fn(&Path) -> bool) -> BTreeMap<PathBuf, Vec<u8>> {
    walkdir::WalkDir::new(dir)
        .into_iter()
        .flatten()
        .filter(|e| e.file_type().is_file())
        .map(|e| e.path().strip_prefix(dir).unwrap().to_path_buf())
        .filter(|p| keep(p))
        .map(|p| {
            let b = std::fs::read(dir.join(&p)).unwrap();
            (p, b)
        })
        .collect()
}

/// A command's stderr, as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A command's stdout, as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A command's stdout, parsed as JSON.
pub fn stdout_json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

/// A JSON file, parsed.
pub fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// This process's peak resident memory (`VmHWM`) in bytes; 0 where `/proc` is missing.
pub fn peak_rss() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}
