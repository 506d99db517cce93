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
        .unwrap_or_else(|| repo().join("../shared/data"));
    let present = dir.join("SOURCES.tsv").is_file();
    let missing = format!(
        "the shared dataset samples are missing at {}",
        dir.display()
    );
    let skip = format!("no shared data at {} (set GOAT_SHARED_DATA)", dir.display());
    available(present, &missing, &skip).then_some(dir)
}

/// Runs `check` on the shared data ([`shared_data`]; absent, the test skips) with a tally that
/// it adds the real files (or pixels) it checked to; then prints the tally with `what` and
/// asserts it is `want`, so that a test which read less than it should fails.
pub fn check_shared_data(want: usize, what: &str, check: impl FnOnce(&Path, &mut usize)) {
    let Some(root) = shared_data() else { return };
    let mut checked = 0;
    check(&root, &mut checked);
    println!("checked {checked} {what}");
    assert_eq!(checked, want, "{what}");
}

/// `present`, for something a test needs that may be missing here (shared data, a Python
/// package, Slurm): when it is missing, the caller skips, saying `skip` on stderr, except under
/// CI (`CI=true`), where the test fails saying `missing`.
pub fn available(present: bool, missing: &str, skip: &str) -> bool {
    if !present {
        assert!(
            std::env::var("CI").map_or(true, |v| v != "true"),
            "CI=true but {missing}"
        );
        eprintln!("skipping: {skip}");
    }
    present
}

/// The repository root (the workspace's: this crate is `crates/goat-cli`).
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Where the test environment's Python packages are: `$GOAT_PYDEPS`, by default `target/pydeps`
/// (where tools/test.sh installs them).
pub fn pydeps() -> PathBuf {
    std::env::var_os("GOAT_PYDEPS")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("target/pydeps"))
}

/// `python3` with the test environment's packages ([`pydeps`]).
pub fn python() -> Command {
    let mut c = Command::new("python3");
    c.env("PYTHONPATH", pydeps());
    c
}

/// [`python`] where it imports `modules` (`"h5py, numpy"`); where it does not, `None`: the
/// caller skips (a failure under CI, as [`available`] says).
pub fn python_with(modules: &str) -> Option<Command> {
    let present = python()
        .args(["-c", &format!("import {modules}")])
        .status()
        .is_ok_and(|s| s.success());
    let missing = format!("{modules}: not importable from {}", pydeps().display());
    let skip = format!("python3 cannot import {modules} (tools/test.sh installs it)");
    available(present, &missing, &skip).then(python)
}

/// A new temporary directory into which the Python `script` (run with [`python_with`]`(modules)`,
/// the directory its one argument) wrote its files; `None` where the modules cannot be
/// imported (the caller skips, as [`python_with`] says).
pub fn python_wrote(modules: &str, script: &str) -> Option<tempfile::TempDir> {
    let mut python = python_with(modules)?;
    let t = tempfile::tempdir().unwrap();
    let o = python.args(["-c", script]).arg(t.path()).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    Some(t)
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

/// Writes `text` to `dir/name` and returns its path: a list or config a test hands a tool.
pub fn write_text(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The sum of the number `field` over the array `v` (of a tool's JSON output).
pub fn sum_of(v: &serde_json::Value, field: &str) -> f64 {
    let items = v.as_array().unwrap();
    items.iter().map(|x| x[field].as_f64().unwrap()).sum()
}

/// Spawns `cmd` and waits until `file` exists, `seconds` at the most: a run caught part-way,
/// for tests that kill it or race another against it.
pub fn spawn_until(cmd: &mut Command, file: &Path, seconds: u64) -> std::process::Child {
    let child = cmd.spawn().unwrap();
    let t = std::time::Instant::now();
    while !file.exists() && t.elapsed() < std::time::Duration::from_secs(seconds) {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child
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

/// The frames with both views' ground truth below `root`, as goat-occgen lr finds them
/// ([`goat_data::dataset::both_view_frames`]: any layout, every pass, no scale).
pub fn both_view_pairs(root: &Path) -> Vec<goat_data::pairs::DisparityPair> {
    let layout = goat_data::dataset::PairLayout::Auto;
    goat_data::dataset::both_view_frames(root, layout, None, None)
        .unwrap()
        .0
}

/// The journal of a goat-occgen run in `out` (the one file in `out/.goat-occgen`).
pub fn occgen_journal(out: &Path) -> PathBuf {
    std::fs::read_dir(out.join(".goat-occgen"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| !p.to_string_lossy().contains("-claims-"))
        .expect("a journal")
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

/// Appends the PNG chunk `kind` holding `data` to `out`: its length, type, data and CRC.
pub fn png_chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend((data.len() as u32).to_be_bytes());
    out.extend(kind);
    out.extend(data);
    out.extend(png_crc(kind, data).to_be_bytes());
}

/// The CRC a PNG chunk of type `kind` holding `data` ends with (over the type and the data).
pub fn png_crc(kind: &[u8], data: &[u8]) -> u32 {
    let mut c = flate2::Crc::new();
    c.update(kind);
    c.update(data);
    c.sum()
}

/// Asserts `text` contains `want`, showing `text` where it does not.
pub fn assert_contains(text: &str, want: &str) {
    assert!(text.contains(want), "{want:?} is not in: {text}");
}

/// Asserts a command exited with status `code`, showing its stderr where it did not.
pub fn assert_code(o: &Output, code: i32) {
    assert_eq!(o.status.code(), Some(code), "{}", stderr(o));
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

/// goat-synth's configuration for scenes of `width` x `height` pixels with disparities below
/// `max_disparity`, from run seed `seed` (default object counts).
pub fn synth_config(
    width: usize,
    height: usize,
    seed: u64,
    max_disparity: f64,
) -> goat_data::synth::SynthConfig {
    goat_data::synth::SynthConfig {
        width,
        height,
        seed,
        max_disparity,
        ..Default::default()
    }
}

/// What the layout tests (`synth_layouts.rs`, `synth_more_layouts.rs`) share: the scenes they
/// write, goat-synth's render of each, and the files to compare with it.
pub mod layouts {
    use std::collections::{BTreeMap, BTreeSet};
    use std::path::{Path, PathBuf};

    use goat_data::synth::Rendered;

    /// Odd sides, as GOAT halves images (and a size no layout's arithmetic may assume even).
    pub const W: u32 = 97;
    pub const H: u32 = 61;
    /// Below half the width, as goat-synth requires; high enough that Falling Things depth
    /// (which cannot store disparities below about 7 px) keeps the objects.
    pub const MAXD: u32 = 40;
    /// Scenes per layout.
    pub const COUNT: u32 = 2;

    /// Scene `i` as goat-synth renders it (the configuration [`synth`] runs it with: seed 0,
    /// default object counts).
    pub fn truth(i: u64) -> Rendered {
        let cfg = super::synth_config(W as usize, H as usize, 0, f64::from(MAXD));
        goat_data::synth::Scene::random(&cfg, i).render()
    }

    /// Runs goat-synth on `dir` with `COUNT` scenes in `layouts` (plus `extra` arguments and the
    /// environment `env`), asserting exit status 0, and returns its summary.
    pub fn synth(dir: &Path, layouts: &str, extra: &[&str], env: &[(&str, &str)]) -> String {
        let mut cmd = super::bin("goat-synth");
        cmd.args(super::synth_args(dir, COUNT, W, H, MAXD, layouts))
            .args(extra)
            .envs(env.iter().copied());
        super::stdout(&super::run_ok(&mut cmd))
    }

    /// Every dataset file below `dir` with its bytes: worker locks, the journal and the run
    /// summary (`goat-synth*.json` at the root) left out.
    pub fn dataset_files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
        super::files(dir, |p| {
            let meta = p.components().any(|c| {
                c.as_os_str() == goat_data::paths::LOCK_DIR || c.as_os_str() == ".goat-synth"
            });
            let summary = p.components().count() == 1
                && p.to_string_lossy().starts_with("goat-synth")
                && p.extension().is_some_and(|e| e == "json");
            !meta && !summary
        })
    }

    /// The files `COUNT` scenes of a layout are: `names(i)` of each scene `i`, and `shared`.
    pub fn expected_files(
        names: impl Fn(u64) -> Vec<String>,
        shared: &[&str],
    ) -> BTreeSet<PathBuf> {
        (0..u64::from(COUNT))
            .flat_map(names)
            .chain(shared.iter().map(|s| s.to_string()))
            .map(PathBuf::from)
            .collect()
    }

    /// `prefix` followed by each of `suffixes`.
    pub fn suffixed(prefix: &str, suffixes: &[&str]) -> Vec<String> {
        suffixes.iter().map(|s| format!("{prefix}{s}")).collect()
    }

    /// `names` below `dir`.
    pub fn under(dir: &str, names: &[&str]) -> Vec<String> {
        suffixed(&format!("{dir}/"), names)
    }

    /// Asserts the decoded JPEG `got` has the render `want`'s size and is close to it (quality
    /// 95: not equal); `what` names it.
    pub fn assert_near(got: &image::RgbImage, want: &image::RgbImage, what: &str) {
        assert_eq!((got.width(), got.height()), (W, H), "{what}");
        let diff: f64 = got
            .as_raw()
            .iter()
            .zip(want.as_raw())
            .map(|(a, b)| f64::from(a.abs_diff(*b)))
            .sum::<f64>()
            / got.as_raw().len() as f64;
        assert!(diff < 6.0, "{what}: mean error {diff}");
    }
}
