//! The hardening promises of `docs/safety.md`, each tried as a hostile user would: paths that
//! escape the dataset root or `--out`, colliding outputs, worker processes sharing one output
//! directory (started together and staggered), kills that leave temporary files, journals that
//! lie, bad shard keys and names that file lists cannot hold.

use crate::common;

use std::collections::BTreeMap;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use common::{
    assert_code, assert_contains, bin, files, lr, occgen_journal, read_json, run, run_ok, stderr,
    stdout_json, synth, synth_args, synth_in_tempdir, ALL_LAYOUTS,
};
use tempfile::TempDir;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A new temporary directory with `count` small goat-synth scenes (96x64, disparities below 24)
/// in `layouts`, in its folder `ds`; returns both.
fn dataset(count: u32, layouts: &str) -> (TempDir, PathBuf) {
    synth_in_tempdir(count, 96, 64, 24, layouts)
}

/// Outputs that must be equal between runs: everything but journals, locks, per-share
/// summaries and lists (which name the share).
fn outputs(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    files(dir, |p| {
        let n = p.to_string_lossy();
        !n.starts_with(".goat-") && !n.ends_with(".json") && !n.ends_with(".list")
    })
}

fn temporaries(dir: &Path) -> Vec<PathBuf> {
    files(dir, |p| p.to_string_lossy().ends_with(".tmp"))
        .into_keys()
        .collect()
}

/// `root/d/l.npy` and `root/d/r.npy`: the disparities of a goat-synth frame, as NPY.
fn npy_pair(root: &Path, dir: &str) -> (PathBuf, PathBuf) {
    let src = root.join("sceneflow/disparity/TRAIN/A/0000");
    let (l, r) = (root.join(dir).join("l.npy"), root.join(dir).join("r.npy"));
    std::fs::create_dir_all(l.parent().unwrap()).unwrap();
    for (from, to) in [("left", &l), ("right", &r)] {
        let (map, _) =
            goat_data::read_disparity(&src.join(from).join("0000.pfm"), &Default::default())
                .unwrap();
        goat_data::write_disparity(to, &map, &Default::default()).unwrap();
    }
    (l.canonicalize().unwrap(), r.canonicalize().unwrap())
}

#[test]
fn list_and_manifest_paths_cannot_escape_the_root_or_out() {
    let (t, root) = dataset(1, "sceneflow");
    let (l, r) = npy_pair(&root, "d");
    let (ol, or) = npy_pair(&root, "../outside");
    let before: Vec<Vec<u8>> = [&l, &r, &ol, &or]
        .iter()
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    let unchanged = || {
        for (p, b) in [&l, &r, &ol, &or].iter().zip(&before) {
            assert_eq!(&std::fs::read(p).unwrap(), b, "{} was written", p.display());
        }
    };

    // Absolute paths inside the root: read, and the outputs mirror them under --out.
    let list = t.path().join("abs.txt");
    std::fs::write(&list, format!("{} {}\n", s(&l), s(&r))).unwrap();
    let out = t.path().join("out");
    let o = lr(&root, &out, &["--pairs", s(&list)], &[]);
    assert_code(&o, 0);
    unchanged();
    assert!(out.join("d/l.npy").is_file() && out.join("d/r.npy").is_file());

    // `..` and absolute paths outside the root: refused per frame, nothing written outside.
    let list = t.path().join("up.txt");
    std::fs::write(
        &list,
        format!("../outside/l.npy ../outside/r.npy\n{} {}\n", s(&ol), s(&or)),
    )
    .unwrap();
    let out2 = t.path().join("out2");
    let o = lr(&root, &out2, &["--pairs", s(&list)], &[]);
    assert_code(&o, 1);
    assert_contains(&stderr(&o), "outside the dataset root");
    assert!(stderr(&o).contains("--allow-outside-root"));
    unchanged();
    assert!(files(&out2, |p| p.extension().is_some_and(|e| e == "npy")).is_empty());

    // With the flag they are read, and their outputs still land under --out.
    let o = lr(
        &root,
        &out2,
        &["--pairs", s(&list), "--allow-outside-root"],
        &[],
    );
    assert_code(&o, 0);
    unchanged();
    assert!(out2.join("_outside/_up/outside/l.npy").is_file());
    let abs_stem = ol.canonicalize().unwrap();
    let abs_out = out2
        .join("_outside")
        .join(abs_stem.strip_prefix("/").unwrap());
    assert!(abs_out.is_file(), "{}", abs_out.display());

    // A manifest naming files outside the root: the same rule.
    let m = t.path().join("m.jsonl");
    let entry = serde_json::json!({"v": 1, "key": "x", "dataset": "d",
        "left": s(&ol), "right": s(&or), "disp_left": s(&ol), "disp_right": s(&or)});
    std::fs::write(&m, format!("{entry}\n")).unwrap();
    let out3 = t.path().join("out3");
    let o = lr(&root, &out3, &["--manifest", s(&m)], &[]);
    assert_code(&o, 1);
    assert!(stderr(&o).contains("outside the dataset root"));
    let o =
        run(bin("goat-shards").args(["write", s(&root), "--manifest", s(&m), "--out", s(&out3)]));
    assert_code(&o, 1);
    assert_contains(&stderr(&o), "outside the dataset root");
    unchanged();

    // A symlink inside --out that points outside is not followed for writing.
    let out4 = t.path().join("out4");
    std::fs::create_dir_all(&out4).unwrap();
    std::os::unix::fs::symlink(root.join("d"), out4.join("d")).unwrap();
    let list = t.path().join("abs.txt");
    let o = lr(&root, &out4, &["--pairs", s(&list)], &[]);
    assert_code(&o, 1);
    assert_contains(&stderr(&o), "outside the output directory");
    unchanged();
}

#[test]
fn colliding_outputs_are_refused_before_anything_is_written() {
    let (t, root) = dataset(1, "sceneflow");
    npy_pair(&root, "a");
    npy_pair(&root, "b");
    std::fs::copy(root.join("a/l.npy"), root.join("a.npy")).unwrap();
    std::fs::copy(root.join("b/l.npy"), root.join("b.npy")).unwrap();
    std::fs::copy(root.join("a/r.npy"), root.join("c.npy")).unwrap();
    let list = t.path().join("p.txt");
    std::fs::write(&list, "a.npy c.npy\nb.npy c.npy\n").unwrap();
    let out = t.path().join("out");
    let o = lr(&root, &out, &["--pairs", s(&list)], &[]);
    assert_code(&o, 2);
    assert_contains(&stderr(&o), "would both write");
    assert!(stderr(&o).contains("c.npy"));
    assert!(outputs(&out).is_empty());

    // An output directory inside the root whose outputs would land on an input.
    let out = root.join("o");
    npy_pair(&root, "o");
    npy_pair(&root, "o/o");
    let list = t.path().join("q.txt");
    std::fs::write(&list, "o/l.npy o/r.npy\no/o/l.npy o/o/r.npy\n").unwrap();
    let o = lr(&root, &out, &["--pairs", s(&list)], &[]);
    assert_code(&o, 2);
    assert_contains(&stderr(&o), "which is an input");
}

/// Starts `n` processes of `args` (with `--worker I --workers N`), the first `together` at
/// once and the rest `stagger_ms` apart, each holding its files `hold_ms` (shards) so their runs
/// overlap; waits for all and returns their outputs.
fn workers<A: AsRef<OsStr>>(
    program: &str,
    args: &[A],
    n: usize,
    stagger_ms: u64,
    hold_ms: &str,
) -> Vec<Output> {
    let nn = n.to_string();
    let children: Vec<_> = (0..n)
        .map(|w| {
            if w > 0 {
                std::thread::sleep(std::time::Duration::from_millis(stagger_ms));
            }
            let mut c = bin(program);
            c.args(args)
                .args(["--worker", &w.to_string(), "--workers", &nn]);
            if program == "goat-shards" {
                c.args(["--hold-before-rename-ms", hold_ms]);
            }
            c.env("RAYON_NUM_THREADS", "1")
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    children
        .into_iter()
        .map(|c| c.wait_with_output().unwrap())
        .collect()
}

/// `goat-occgen SUB ROOT --out DIR -q`'s arguments.
fn occgen_args(sub: &str, root: &Path, dir: &Path) -> Vec<String> {
    [sub, s(root), "--out", s(dir), "-q"]
        .map(String::from)
        .to_vec()
}

fn all_ok(outs: &[Output]) {
    for o in outs {
        assert_code(o, 0);
    }
}

/// `n` [`workers`] of `program` with `args(dir)`, for `(NAME, stagger_ms)`: into
/// `dir = parent/NAME-together` (all started at once) and `parent/NAME-staggered` (started
/// `stagger_ms` apart), all succeed, write the [`outputs`] one process wrote to `one`, and leave
/// no temporary file.
fn assert_workers_write_what_one_does(
    parent: &Path,
    (name, stagger_ms): (&str, u64),
    program: &str,
    n: usize,
    args: impl Fn(&Path) -> Vec<String>,
    one: &Path,
) {
    for (name, stagger) in [
        (format!("{name}-together"), 0),
        (format!("{name}-staggered"), stagger_ms),
    ] {
        let dir = parent.join(&name);
        all_ok(&workers(program, &args(&dir), n, stagger, "0"));
        assert!(outputs(&dir) == outputs(one), "{name}");
        assert!(temporaries(&dir).is_empty());
    }
}

#[test]
fn concurrent_workers_on_one_output_directory_equal_one_process() {
    let t = tempfile::tempdir().unwrap();

    // goat-synth: one process, then 3 workers at once, then 3 staggered.
    let one = t.path().join("synth1");
    let synth6 = |dir: &Path| synth_args(dir, 6, 96, 64, 24, ALL_LAYOUTS);
    run_ok(bin("goat-synth").args(synth6(&one)));
    assert_workers_write_what_one_does(t.path(), ("synth", 150), "goat-synth", 3, synth6, &one);
    let root = one;

    // goat-occgen lr.
    let lr1 = t.path().join("lr1");
    assert_code(&lr(&root, &lr1, &["-q"], &[]), 0);
    let lr_args = |dir: &Path| occgen_args("lr", &root, dir);
    assert_workers_write_what_one_does(t.path(), ("lr", 100), "goat-occgen", 3, lr_args, &lr1);

    // goat-shards: two workers, the second started while the first holds its temporary shard
    // (the Slurm array of the README), and two at once; then merge.
    let sh1 = t.path().join("sh1");
    let o =
        run(bin("goat-shards").args(["write", s(&root), "--out", s(&sh1), "--max-samples", "3"]));
    assert_code(&o, 0);
    for (name, stagger) in [("sh-together", 0), ("sh-staggered", 300)] {
        let dir = t.path().join(name);
        all_ok(&workers(
            "goat-shards",
            &["write", s(&root), "--out", s(&dir), "--max-samples", "3"],
            2,
            stagger,
            "800",
        ));
        let o = run(bin("goat-shards").args(["merge", s(&dir)]));
        assert_code(&o, 0);
        let tars = |d: &Path| {
            files(d, |p| {
                let n = p.to_string_lossy();
                n.ends_with(".tar") || n == "index.json"
            })
        };
        assert!(tars(&dir) == tars(&sh1), "{name}");
        assert!(tars(&dir).len() >= 4);
        assert!(temporaries(&dir).is_empty());
    }

    // The same share twice at once: the second is refused, the first finishes.
    let dir = t.path().join("sh-twice");
    let first = bin("goat-shards")
        .args(["write", s(&root), "--out", s(&dir), "--max-samples", "3"])
        .args(["--hold-before-rename-ms", "1500"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(400));
    let second =
        run(bin("goat-shards").args(["write", s(&root), "--out", s(&dir), "--max-samples", "3"]));
    assert_code(&second, 2);
    assert_contains(&stderr(&second), "already running");
    assert_eq!(first.wait_with_output().unwrap().status.code(), Some(0));
}

#[test]
fn a_killed_run_leaves_nothing_a_rerun_does_not_clean_and_summaries_match() {
    let (t, root) = dataset(6, "sceneflow");
    let clean = t.path().join("clean");
    let o = lr(&root, &clean, &["-q"], &[]);
    assert_code(&o, 0);

    // What kill -9 leaves: this share's temporary files, and a journal missing frames. Another
    // share's temporary file is not this run's to remove.
    let resumed = t.path().join("resumed");
    let o = lr(&root, &resumed, &["-q"], &[]);
    assert_code(&o, 0);
    let dir = resumed.join("sceneflow/occlusion/TRAIN/A/0000/left");
    let mine = dir.join(".0001.npy.goat-occgen-lr-0-of-1.4242.3.tmp");
    let theirs = dir.join(".0001.npy.goat-occgen-lr-1-of-2.4243.0.tmp");
    std::fs::write(&mine, b"partial").unwrap();
    std::fs::write(&theirs, b"partial").unwrap();
    let journal = occgen_journal(&resumed);
    let text = std::fs::read_to_string(&journal).unwrap();
    let kept: Vec<&str> = text.lines().take(2).collect();
    std::fs::write(&journal, kept.join("\n") + "\n{\"key\":\"cut").unwrap();
    let o = lr(&root, &resumed, &["--json", "-q"], &[]);
    assert_code(&o, 0);
    let r = stdout_json(&o);
    assert_eq!(
        (r["written"].as_u64(), r["skipped"].as_u64()),
        (Some(4), Some(2))
    );
    assert!(!mine.exists());
    assert!(theirs.exists());
    std::fs::remove_file(&theirs).unwrap();
    assert!(outputs(&resumed) == outputs(&clean));
    let summary = |d: &Path| std::fs::read(d.join("goat-occgen.json")).unwrap();
    assert_eq!(
        String::from_utf8(summary(&resumed)).unwrap(),
        String::from_utf8(summary(&clean)).unwrap(),
        "a resumed run's summary is the clean run's"
    );
    // Everything skipped: still the same summary (statistics from the journal).
    let o = lr(&root, &resumed, &["-q"], &[]);
    assert_code(&o, 0);
    assert_eq!(summary(&resumed), summary(&clean));

    // The journal is not trusted blindly: a deleted and a truncated mask are made again.
    let gone = dir.join("0002.npy");
    let cut = dir.join("0003.png");
    std::fs::remove_file(&gone).unwrap();
    let f = std::fs::OpenOptions::new().write(true).open(&cut).unwrap();
    f.set_len(10).unwrap();
    let o = lr(&root, &resumed, &["--json", "-q"], &[]);
    let r = stdout_json(&o);
    assert_eq!(r["written"].as_u64(), Some(2));
    assert!(outputs(&resumed) == outputs(&clean));
}

#[test]
fn shard_keys_that_collide_or_cannot_be_members_are_reported_per_sample() {
    let (t, root) = dataset(3, "kitti");
    let m = t.path().join("m.jsonl");
    let o = run(bin("goat-manifest").args(["scan", s(&root), "--out", s(&m)]));
    assert_code(&o, 0);
    let mut lines: Vec<serde_json::Value> = std::fs::read_to_string(&m)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    let extra = |key: &str| {
        let mut e = lines[0].clone();
        e["key"] = key.into();
        e
    };
    let added = [
        extra("x.y"),
        extra("x_y"),
        extra("/abs/key"),
        extra("nul\u{0}key"),
    ];
    lines.extend(added);
    let text: String = lines.iter().map(|l| format!("{l}\n")).collect();
    std::fs::write(&m, text).unwrap();

    let out = t.path().join("shards");
    let o =
        run(bin("goat-shards").args(["write", s(&root), "--manifest", s(&m), "--out", s(&out)]));
    assert_code(&o, 1);
    let err = stderr(&o);
    assert_contains(&err, "\"x_y\"");
    assert_contains(&err, "already has");
    assert_contains(&err, "\"/abs/key\"");
    assert_contains(&err, "nul\\0key");
    assert!(temporaries(&out).is_empty());
    let o = run(bin("goat-shards").args(["verify", s(&out)]));
    assert_eq!(
        o.status.code(),
        Some(0),
        "what write wrote, verify accepts: {}",
        stderr(&o)
    );
    let index = read_json(&out.join("index.json"));
    assert_eq!(index["samples"], 4);

    let o = run(bin("goat-validate").args([s(&root), "--manifest", s(&m), "--json"]));
    let report = String::from_utf8_lossy(&o.stdout);
    assert_contains(&report, "duplicate-key");
    assert_contains(&report, "x_y");
    assert_contains(&report, "invalid-key");

    // A shard truncated after it was finished is written again, not trusted.
    let tar = out.join("shard-000000.tar");
    let full = std::fs::read(&tar).unwrap();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&tar)
        .unwrap()
        .set_len(1000)
        .unwrap();
    let o =
        run(bin("goat-shards").args(["write", s(&root), "--manifest", s(&m), "--out", s(&out)]));
    assert_code(&o, 1);
    assert_eq!(std::fs::read(&tar).unwrap(), full);

    // index.json naming files outside the shard directory: reported, not read.
    let mut bad = index.clone();
    bad["shards"][0]["name"] = "../m.jsonl".into();
    bad["shards"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!({
        "name": "/etc/hostname", "samples": 1, "bytes": 1, "sha256": "00"}));
    std::fs::write(out.join("index.json"), bad.to_string()).unwrap();
    let o = run(bin("goat-shards").args(["verify", s(&out)]));
    assert_code(&o, 1);
    let all = format!("{}{}", String::from_utf8_lossy(&o.stdout), stderr(&o));
    assert_contains(&all, "../m.jsonl");
    assert_contains(&all, "outside the shard directory");
    assert_contains(&all, "/etc/hostname");
}

#[test]
fn names_a_file_list_cannot_hold_are_refused_and_the_masks_written() {
    let (t, root) = dataset(2, "middlebury");
    let scene = root.join("middlebury/training/Synth0001");
    let spaced = root.join("middlebury/training/Synth 0001");
    std::fs::rename(&scene, &spaced).unwrap();
    let out = t.path().join("out");
    let o = lr(&root, &out, &["-q"], &[]);
    assert_code(&o, 1);
    assert_contains(
        &stderr(&o),
        "Synth 0001/im0.png\": the name has white space",
    );
    assert!(out
        .join("middlebury/training/Synth 0001/occ0.npy")
        .is_file());
    let list = std::fs::read_to_string(out.join("goat-occgen.list")).unwrap();
    assert_eq!(list.lines().count(), 1);
    assert!(list.lines().all(|l| l.split(' ').count() == 6), "{list}");
}

#[test]
fn flip_confines_its_paths_and_its_workers_share_one_output_directory() {
    let (t, root) = dataset(3, "kitti");
    let kitti = root.join("kitti");
    let one = t.path().join("one");
    let o = common::flip(&kitti, &one, &[], &[("RAYON_NUM_THREADS", "2")]);
    assert_code(&o, 0);
    assert!(outputs(&one).len() >= 3 * 2 * 3);
    let flip_args = |dir: &Path| occgen_args("flip", &kitti, dir);
    assert_workers_write_what_one_does(t.path(), ("flip", 400), "goat-occgen", 2, flip_args, &one);

    // A pairs line that climbs out of the root: refused, nothing written beside the images.
    let outside = t.path().join("outside");
    std::fs::create_dir_all(&outside).unwrap();
    for side in ["image_2", "image_3"] {
        std::fs::copy(
            kitti.join(format!("training/{side}/000000_10.png")),
            outside.join(format!("{side}.png")),
        )
        .unwrap();
    }
    let list = t.path().join("p.txt");
    let pairs = "../../outside/image_2.png ../../outside/image_3.png\n";
    std::fs::write(&list, pairs).unwrap();
    let out = t.path().join("out");
    let flip_list = |extra: &[&str]| {
        let args = [&["--pairs", s(&list)], extra].concat();
        common::flip(&kitti, &out, &args, &[])
    };
    let o = flip_list(&[]);
    assert_code(&o, 1);
    assert_contains(&stderr(&o), "outside the dataset root");
    assert_eq!(std::fs::read_dir(&outside).unwrap().count(), 2);
    let o = flip_list(&["--allow-outside-root"]);
    assert_code(&o, 0);
    assert_eq!(std::fs::read_dir(&outside).unwrap().count(), 2);
    assert!(out
        .join("_outside/_up/_up/outside/image_2.disp.pfm")
        .is_file());
}

/// The second round of hostile cases (an independent review): frames listed twice, a changed
/// list resumed, summaries of odd-sized frames, planted symbolic links, shard prefixes and roots,
/// non-regular shards, a goat-synth rerun with other parameters, manifests naming files outside.
#[test]
fn the_review_s_cases_hold() {
    let (t, root) = dataset(2, "sceneflow");
    let d = "sceneflow/disparity/TRAIN/A/0000";
    // `goat-occgen lr --json` into `out` on a list of the frames `(left, right)` of `d`.
    let lr_list = |pairs: &[(&str, &str)], out: &Path| {
        let list: String = pairs
            .iter()
            .map(|(l, r)| format!("{d}/left/{l}.pfm {d}/right/{r}.pfm\n"))
            .collect();
        let p = t.path().join("list.txt");
        std::fs::write(&p, list).unwrap();
        lr(&root, out, &["--pairs", s(&p), "-q", "--json"], &[])
    };
    // One left disparity listed twice with different right ones: refused.
    let o = lr_list(
        &[("0000", "0000"), ("0000", "0001")],
        &t.path().join("twice"),
    );
    assert_code(&o, 2);
    assert_contains(&stderr(&o), "listed twice");
    // A frame whose inputs changed is not skipped on resume.
    let out = t.path().join("changed");
    let o = lr_list(&[("0000", "0000")], &out);
    assert_code(&o, 0);
    let o = lr_list(&[("0000", "0001")], &out);
    let r = stdout_json(&o);
    assert_eq!(r["written"], 1, "the journal's record was for other inputs");
    assert!(out.join(format!("{d}/right/0001.npy")).is_file());

    // A symlinked journal is refused, and its target is not written.
    let victim = t.path().join("victim.txt");
    std::fs::write(&victim, b"precious").unwrap();
    let out = t.path().join("journal-link");
    let o = lr_list(&[("0000", "0000")], &out);
    assert_code(&o, 0);
    let journal = occgen_journal(&out);
    std::fs::remove_file(&journal).unwrap();
    std::os::unix::fs::symlink(&victim, &journal).unwrap();
    let o = lr_list(&[("0000", "0000")], &out);
    assert_code(&o, 2);
    assert_contains(&stderr(&o), "symbolic link");
    assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
    // A symlinked directory inside --out: nothing is created through it.
    let elsewhere = t.path().join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    let out = t.path().join("dir-link");
    std::fs::create_dir_all(&out).unwrap();
    std::os::unix::fs::symlink(&elsewhere, out.join("sceneflow")).unwrap();
    let o = lr_list(&[("0000", "0000")], &out);
    assert_code(&o, 1);
    assert_eq!(std::fs::read_dir(&elsewhere).unwrap().count(), 0);

    // goat-shards: a prefix with a directory, --out = ROOT, and shards that are not regular
    // files of their recorded size.
    let sh = |extra: &[&str]| run(bin("goat-shards").args(["write", s(&root)]).args(extra));
    let o = sh(&["--out", s(&t.path().join("sh")), "--prefix", "sub/x"]);
    assert_code(&o, 2);
    assert_contains(&stderr(&o), "plain file name");
    let o = sh(&["--out", s(&root)]);
    assert_code(&o, 2);
    assert_contains(&stderr(&o), "must not be the dataset root");
    let shards = t.path().join("sh");
    assert_code(&sh(&["--out", s(&shards)]), 0);
    let mut index = read_json(&shards.join("index.json"));
    let status = Command::new("mkfifo")
        .arg(shards.join("fifo.tar"))
        .status()
        .unwrap();
    assert!(status.success());
    std::os::unix::fs::symlink("/dev/zero", shards.join("zero.tar")).unwrap();
    for name in ["fifo.tar", "zero.tar"] {
        index["shards"]
            .as_array_mut()
            .unwrap()
            .push(serde_json::json!({"name": name, "samples": 1, "bytes": 100, "sha256": "00"}));
    }
    std::fs::write(shards.join("index.json"), index.to_string()).unwrap();
    let o = run(bin("goat-shards").args(["verify", s(&shards)]));
    assert_code(&o, 1);
    let err = stderr(&o);
    assert_contains(&err, "fifo.tar");
    assert_contains(&err, "not a regular file");
    assert_contains(&err, "zero.tar");

    // goat-synth: a rerun with another size rewrites the scenes.
    let ds = t.path().join("synth");
    synth(&ds, 2, 96, 64, 24, "kitti");
    synth(&ds, 2, 128, 80, 24, "kitti");
    let img = goat_data::formats::read_image(
        &ds.join("kitti/training/image_2/000000_10.png"),
        &Default::default(),
    )
    .unwrap();
    assert_eq!((img.width(), img.height()), (128, 80));

    // goat-validate: a manifest naming a file outside the root.
    let m = t.path().join("m.jsonl");
    let e = serde_json::json!({"v": 1, "key": "x", "dataset": "d",
        "left": s(&victim), "right": "sceneflow/frames_cleanpass/TRAIN/A/0000/right/0000.png"});
    std::fs::write(&m, format!("{e}\n")).unwrap();
    let o = run(bin("goat-validate").args([s(&root), "--manifest", s(&m), "--json"]));
    assert!(String::from_utf8_lossy(&o.stdout).contains("outside-root"));
}

#[test]
fn resumed_summaries_of_odd_sized_frames_are_byte_identical() {
    // Fractions of 97x61 frames do not print in few digits: the journal must give back the
    // exact value (float round trip) for the summary to be the clean run's.
    let (t, root) = synth_in_tempdir(12, 97, 61, 20, "middlebury");
    let out = t.path().join("out");
    let once = || {
        let o = lr(&root, &out, &["-q"], &[]);
        assert_code(&o, 0);
        std::fs::read(out.join("goat-occgen.json")).unwrap()
    };
    let clean = once();
    assert_eq!(once(), clean);
}

/// `goat-manifest scan ROOT --out OUT`.
fn scan_to(root: &Path, out: &Path) -> Output {
    run(bin("goat-manifest")
        .arg("scan")
        .arg(root)
        .arg("--out")
        .arg(out))
}

/// `goat-validate ROOT --junit OUT`.
fn junit_to(root: &Path, out: &Path) -> Output {
    run(bin("goat-validate").arg(root).arg("--junit").arg(out))
}

/// The bytes of every file below `dir`, to prove a refused run changed nothing.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    files(dir, |_| true)
}

/// Issue "Hardening, round 2", 1: no tool writes over one of its inputs, however the output is
/// spelled (the same path, a `..` spelling, a hard link), and two inputs mapping to one output
/// refuse the run before anything is written.
#[test]
fn no_tool_writes_over_its_inputs() {
    let (t, root) = dataset(2, "sceneflow,kitti2015");
    let before = snapshot(&root);
    let disp = root.join("kitti_2015/training/disp_occ_0/000000_10.png");
    assert!(disp.is_file());
    let dir = disp.parent().unwrap();
    // goat-inspect --colorize onto the KITTI disparity it reads, and --convert onto itself
    // through a `..` spelling and through a hard link.
    let template = format!("{}/{{stem}}.png", dir.display());
    let o = run(bin("goat-inspect")
        .arg("--colorize")
        .arg(&template)
        .arg(&disp));
    assert_code(&o, 2);
    assert_contains(&stderr(&o), "would write over the input");
    let dotted = dir.join("../disp_occ_0/000000_10.png");
    let o = run(bin("goat-inspect").arg("--convert").arg(&dotted).arg(&disp));
    assert_code(&o, 2);
    let link = t.path().join("hardlink.png");
    std::fs::hard_link(&disp, &link).unwrap();
    let o = run(bin("goat-inspect").arg("--convert").arg(&link).arg(&disp));
    assert_code(&o, 2);
    std::fs::remove_file(&link).unwrap();
    // goat-validate --junit and goat-manifest scan --out onto a dataset file.
    let pfm = root.join("sceneflow/disparity/TRAIN/A/0000/left/0000.pfm");
    let o = junit_to(&root, &pfm);
    assert_code(&o, 2);
    assert_contains(&stderr(&o), "--junit would write over the input");
    let png = root.join("kitti_2015/training/image_2/000000_10.png");
    let o = scan_to(&root, &png);
    assert_code(&o, 2);
    assert_eq!(snapshot(&root), before, "a refused run changed the dataset");
    // Two inputs with one stem: refused, naming both, nothing written.
    let (a, b) = (t.path().join("a/x.pfm"), t.path().join("b/x.pfm"));
    for p in [&a, &b] {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::copy(&pfm, p).unwrap();
    }
    let out = t.path().join("colour");
    std::fs::create_dir_all(&out).unwrap();
    let template = format!("{}/{{stem}}.png", out.display());
    let o = run(bin("goat-inspect")
        .arg("--colorize")
        .arg(&template)
        .arg(&a)
        .arg(&b));
    assert_code(&o, 2);
    assert_contains(
        &stderr(&o),
        &format!(
            "{} (--colorize) and {} (--colorize)",
            a.display(),
            b.display()
        ),
    );
    assert!(snapshot(&out).is_empty(), "nothing is written");
}

/// goat-synth never replaces a file it did not write into its output (a user's image under a
/// layout's real name), while its own outputs resume and can be overwritten.
#[test]
fn synth_never_replaces_a_users_file() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("ds");
    let mine = out.join("kitti_2015/training/image_2/000000_10.png");
    std::fs::create_dir_all(mine.parent().unwrap()).unwrap();
    std::fs::write(&mine, b"my own image").unwrap();
    let args = synth_args(&out, 2, 96, 64, 24, "kitti2015");
    let o = run(bin("goat-synth").args(&args));
    assert_code(&o, 1);
    assert_contains(&stderr(&o), "was not written by goat-synth");
    assert_eq!(std::fs::read(&mine).unwrap(), b"my own image");
    // Scene 1 was written; a rerun resumes it (and keeps refusing scene 0).
    let scene1 = out.join("kitti_2015/training/image_2/000001_10.png");
    let first = std::fs::read(&scene1).unwrap();
    assert_code(&run(bin("goat-synth").args(&args)), 1);
    std::fs::remove_file(&mine).unwrap();
    run_ok(bin("goat-synth").args(&args));
    // Its own files can be overwritten, and come out the same.
    run_ok(bin("goat-synth").args(&args).arg("--overwrite"));
    assert_eq!(std::fs::read(&scene1).unwrap(), first);
}

/// `goat-augment preview ROOT FLAGS --out OUT`.
fn preview(root: &Path, out: &Path, flags: &[&OsStr]) -> Output {
    run(bin("goat-augment")
        .arg("preview")
        .arg(root)
        .args(flags)
        .arg("--out")
        .arg(out))
}

/// A run refused at its start leaves nothing behind: a preview whose crop exceeds the images.
#[test]
fn a_refused_preview_leaves_nothing_behind() {
    let (t, root) = dataset(1, "kitti2015");
    let pipeline = t.path().join("crop.json");
    std::fs::write(
        &pipeline,
        r#"{"ops": [{"op": "random_crop", "size": [500, 900]}]}"#,
    )
    .unwrap();
    let out = t.path().join("preview");
    let o = preview(&root, &out, &["--pipeline".as_ref(), pipeline.as_os_str()]);
    assert_code(&o, 2);
    assert!(
        !out.exists() || snapshot(&out).is_empty(),
        "{:?}",
        snapshot(&out).keys()
    );
}

/// A secret outside the dataset root, a symlink to it inside, and a manifest naming it: every
/// tool that takes a root or a manifest refuses to read it, and no byte of it reaches a report.
fn outside_secret() -> (TempDir, PathBuf, PathBuf) {
    let (t, root) = dataset(1, "kitti2015");
    let secret = t.path().join("secret.png");
    std::fs::write(&secret, b"SECRETBYTES-not-an-image").unwrap();
    let disp = root.join("kitti_2015/training/disp_occ_0/000000_10.png");
    std::fs::remove_file(&disp).unwrap();
    std::os::unix::fs::symlink(&secret, &disp).unwrap();
    let manifest = t.path().join("m.jsonl");
    let scan = run(bin("goat-manifest").arg("scan").arg(&root));
    let mut text = String::from_utf8(scan.stdout).unwrap();
    text += &format!(
        "{{\"v\":1,\"key\":\"evil\",\"dataset\":\"kitti2015\",\"left\":\"{0}\",\"right\":\"{0}\",\"disp_left\":\"{0}\"}}\n",
        secret.display()
    );
    std::fs::write(&manifest, text).unwrap();
    (t, root, manifest)
}

#[test]
fn validate_augment_and_eval_are_confined_to_the_root() {
    let (t, root, manifest) = outside_secret();
    let junit = t.path().join("junit.xml");
    let o = run(bin("goat-validate")
        .arg(&root)
        .arg("--manifest")
        .arg(&manifest)
        .arg("--junit")
        .arg(&junit));
    assert_code(&o, 1);
    let report = String::from_utf8_lossy(&o.stdout).into_owned() + &stderr(&o);
    assert_contains(&report, "outside-root");
    assert_contains(&report, "--allow-outside-root");
    let xml = std::fs::read_to_string(&junit).unwrap();
    for text in [&report, &xml] {
        assert!(!text.contains("SECRET"), "{text}");
    }
    // The scan of the tree names the symlink and leaves its sample out.
    let o = run(bin("goat-validate").arg(&root));
    assert!(!(String::from_utf8_lossy(&o.stdout) + stderr(&o).as_str()).contains("SECRET"));
    let out = t.path().join("preview");
    let plain = t.path().join("plain.json");
    std::fs::write(&plain, r#"{"ops": []}"#).unwrap();
    // A preview with `flags` (flag, path) exits `code`, naming the root and never the secret.
    let refused = |flags: [(&str, &Path); 2], code| {
        let args: Vec<&OsStr> = flags
            .iter()
            .flat_map(|(f, p)| [f.as_ref(), p.as_os_str()])
            .collect();
        let o = preview(&root, &out, &args);
        assert_code(&o, code);
        assert_contains(&stderr(&o), "outside the dataset root");
        assert!(!stderr(&o).contains("SECRET"));
    };
    refused([("--manifest", &manifest), ("--pipeline", &plain)], 1);
    let secret = t.path().join("secret.png");
    refused([("--left", &secret), ("--right", &secret)], 2);
    // goat-eval disp with the manifest: the outside ground truth is an error item, not read.
    let pred = t.path().join("pred");
    std::fs::create_dir_all(&pred).unwrap();
    let real = root.join("kitti_2015/training/disp_noc_0/000000_10.png");
    std::fs::copy(&real, pred.join("evil.png")).unwrap();
    let o = run(bin("goat-eval")
        .arg("disp")
        .arg(&pred)
        .arg(&root)
        .arg("--manifest")
        .arg(&manifest));
    assert_ne!(o.status.code(), Some(0));
    assert_contains(&stderr(&o), "outside the dataset root");
    assert!(!stderr(&o).contains("SECRET"));
}

/// goat-manifest scan names a file that resolves outside the root (exit 1), and a root that
/// matches nothing is an error (exit 2).
#[test]
fn manifest_scan_reports_what_it_leaves_out() {
    let (t, root, _) = outside_secret();
    let o = run(bin("goat-manifest").arg("scan").arg(&root));
    assert_code(&o, 1);
    assert_contains(
        &stderr(&o),
        "disp_occ_0/000000_10.png: resolves outside the dataset root",
    );
    let empty = t.path().join("empty");
    std::fs::create_dir_all(empty.join("nothing")).unwrap();
    let o = run(bin("goat-manifest").arg("scan").arg(&empty));
    assert_code(&o, 2);
    assert_contains(&stderr(&o), "no sample found");
}

/// The exit status survives a reader that goes away: with a bad file among 30 PFMs and stdout
/// closed after one byte, every one of 50 runs ends non-zero.
#[test]
fn exit_status_survives_a_closed_pipe() {
    let (t, root) = dataset(1, "sceneflow");
    let pfm = root.join("sceneflow/disparity/TRAIN/A/0000/left/0000.pfm");
    let bad = t.path().join("bad.pfm");
    std::fs::write(&bad, b"Pf\n4 4\n-1\nshort").unwrap();
    let mut args = vec![bad.clone()];
    for i in 0..30 {
        let p = t.path().join(format!("{i}.pfm"));
        std::fs::copy(&pfm, &p).unwrap();
        args.push(p);
    }
    for _ in 0..50 {
        let mut child = bin("goat-inspect")
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut stdout = child.stdout.take().unwrap();
        let mut one = [0u8; 1];
        let _ = std::io::Read::read(&mut stdout, &mut one);
        drop(stdout);
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(1), "{status:?}");
    }
}

/// Flags whose value would make a tool allocate without bound are refused up front, naming the
/// flag and the bound; a typo in `--pass` is an error, not ignored.
#[test]
fn unbounded_flags_and_typos_are_refused_at_the_start() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("big");
    let o = run(bin("goat-synth").arg("--out").arg(&out).args([
        "--count",
        "1000000000",
        "--width",
        "32",
        "--height",
        "32",
        "--max-disparity",
        "8",
        "--quiet",
    ]));
    assert_code(&o, 2);
    assert_contains(&stderr(&o), "--count 1000000000 would hold");
    assert!(!out.exists(), "nothing is created");
    let (t, root) = dataset(1, "sceneflow");
    let o = run(bin("goat-occgen")
        .args(["goat", "sceneflow"])
        .arg(&root)
        .arg("--out")
        .arg(t.path().join("g"))
        .args(["--pass", "frames_finalpas"]));
    assert_code(&o, 2);
    assert_contains(
        &stderr(&o),
        "\"frames_finalpas\" is not a SceneFlow image directory",
    );
}

/// A manifest path with a NUL byte never reaches a GOAT list (the frame is left out of it, the
/// name quoted); goat-validate's error about a broken `_camera_settings.json` names the file.
#[test]
fn control_characters_and_broken_calibration_are_named() {
    let (t, root) = dataset(2, "sceneflow,fallingthings");
    let scan = run_ok(
        bin("goat-manifest")
            .arg("scan")
            .arg(&root)
            .args(["--layout", "sceneflow"]),
    );
    let text = String::from_utf8(scan.stdout).unwrap();
    let mut lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let left = lines[0]["left"]
        .as_str()
        .unwrap()
        .replace(".png", "\u{0}x.png");
    lines[0]["left"] = left.into();
    let manifest = t.path().join("nul.jsonl");
    let body: String = lines.iter().map(|l| l.to_string() + "\n").collect();
    std::fs::write(&manifest, body).unwrap();
    let out = t.path().join("lr");
    let o = lr(&root, &out, &["--manifest", s(&manifest), "-q"], &[]);
    assert_code(&o, 1);
    assert_contains(&stderr(&o), "the name has a control character");
    let list = std::fs::read(out.join("goat-occgen.list")).unwrap();
    assert!(!list.contains(&0), "a NUL byte in the list");
    assert_eq!(
        list.iter().filter(|&&b| b == b'\n').count(),
        lines.len() - 1
    );
    // Falling Things' fx from a broken camera settings file.
    let settings = root.join("fat/mixed/kitchen_0/_camera_settings.json");
    std::fs::write(
        &settings,
        r#"{"camera_settings": [{"name": "Left", "intrinsic_settings": {"fx": NaN}}]}"#,
    )
    .unwrap();
    let o = run(bin("goat-validate").arg(&root).arg("--no-counts"));
    assert_code(&o, 1);
    let report = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_contains(&report, "needs fx, which the entry lacks");
    assert_contains(&report, "fat/mixed/kitchen_0/_camera_settings.json");
    assert!(!report.contains("got NaN"), "{report}");
}

/// Review findings on the first fix: a `..` through a directory that does not exist yet still
/// names the input; a whole tree's files (goat-synth.json, shard sidecars) are inputs of a scan
/// or a validation, while their own earlier report or manifest may be replaced.
#[test]
fn outputs_through_missing_directories_and_tree_files_are_inputs_too() {
    let (t, root) = dataset(1, "kitti2015,middlebury2014");
    let before = snapshot(&root);
    let disp = root.join("kitti_2015/training/disp_occ_0/000000_10.png");
    let o = run(bin("goat-inspect")
        .arg("--colorize")
        .arg(root.join("kitti_2015/training/nx/../disp_occ_0/000000_10.png"))
        .arg(&disp));
    assert_code(&o, 2);
    let p = root.join("nonexist/../middlebury2014");
    let pfm = std::fs::read_dir(root.join("middlebury2014"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path()
        .join("disp0.pfm");
    let spelled = p.join(pfm.strip_prefix(root.join("middlebury2014")).unwrap());
    assert_code(&junit_to(&root, &spelled), 2);
    for target in [root.join("goat-synth.json"), spelled.clone()] {
        let o = scan_to(&root, &target);
        assert_code(&o, 2);
        assert_code(&junit_to(&root, &target), 2);
    }
    assert!(!root.join("nonexist").exists() || snapshot(&root.join("nonexist")).is_empty());
    let mut after = snapshot(&root);
    after.retain(|k, _| !k.starts_with("nonexist"));
    assert_eq!(after, before, "a refused run changed the dataset");
    // Their own earlier outputs inside the tree may be replaced: reruns work.
    let m = root.join("manifest.jsonl");
    for _ in 0..2 {
        run_ok(
            bin("goat-manifest")
                .arg("scan")
                .arg(&root)
                .arg("--out")
                .arg(&m),
        );
    }
    let j = root.join("report.xml");
    for _ in 0..2 {
        let o = run(bin("goat-validate")
            .arg(&root)
            .args(["--no-counts", "--junit"])
            .arg(&j));
        assert_ne!(o.status.code(), Some(2), "{}", stderr(&o));
    }
    // A camera settings file and a preview's pipeline are inputs.
    let cam = t.path().join("cam.png");
    std::fs::write(
        &cam,
        r#"{"camera_settings": [{"name": "Left", "intrinsic_settings": {"fx": 700}}]}"#,
    )
    .unwrap();
    let o = run(bin("goat-inspect")
        .arg("--camera-settings")
        .arg(&cam)
        .arg("--colorize")
        .arg(&cam)
        .arg(&disp));
    assert_code(&o, 2);
    assert!(std::fs::read_to_string(&cam)
        .unwrap()
        .contains("camera_settings"));
}

/// goat-synth resumes and overwrites its own files even when its claims file is gone (its
/// journal still names them), and workers sharing one output never refuse each other's files.
#[test]
fn synth_owns_what_its_journal_records_and_workers_share_claims() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("s");
    let args = synth_args(&out, 3, 96, 64, 24, "kitti2015,fallingthings");
    run_ok(bin("goat-synth").args(&args));
    for e in std::fs::read_dir(out.join(".goat-synth")).unwrap() {
        let p = e.unwrap().path();
        if p.to_string_lossy().contains("-claims-") {
            std::fs::remove_file(p).unwrap();
        }
    }
    std::fs::remove_file(out.join("kitti_2015/training/image_2/000001_10.png")).unwrap();
    run_ok(bin("goat-synth").args(&args));
    run_ok(bin("goat-synth").args(&args).arg("--overwrite"));
    // Three workers at once on one output, several times: every share succeeds (they all
    // write Falling Things' one `_camera_settings.json`).
    for round in 0..4 {
        let shared = t.path().join(format!("w{round}"));
        let args = synth_args(&shared, 9, 96, 64, 24, "kitti2015,fallingthings");
        let children: Vec<_> = (0..3)
            .map(|i| {
                bin("goat-synth")
                    .args(&args)
                    .args(["--worker", &i.to_string(), "--workers", "3"])
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for c in children {
            let o = c.wait_with_output().unwrap();
            assert_eq!(
                o.status.code(),
                Some(0),
                "{}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
    }
}

/// goat-occgen lr (like flip and left-only) never replaces a file of `--out` that no claim or
/// journal of that directory names: a user's file at a mask's path keeps its bytes (its frame
/// is reported, exit 1), a user's file under the list's name refuses the run before anything is
/// written; the tool's own files resume and are overwritten as before.
#[test]
fn occgen_never_replaces_a_users_file_in_out() {
    let (t, root) = dataset(2, "sceneflow");
    let first = t.path().join("first");
    assert_code(&lr(&root, &first, &["-q"], &[]), 0);
    let made = files(&first, |p| p.to_string_lossy().ends_with(".npy"));
    let mask = made.keys().next().expect("a mask").clone();
    // The same masks into a directory where the user has a file at one of their paths.
    let out = t.path().join("out");
    let mine = out.join(&mask);
    std::fs::create_dir_all(mine.parent().unwrap()).unwrap();
    std::fs::write(&mine, b"the user's file").unwrap();
    let o = lr(&root, &out, &["-q"], &[]);
    assert_code(&o, 1);
    assert_contains(&stderr(&o), "exists and was not written by goat-occgen");
    assert_eq!(std::fs::read(&mine).unwrap(), b"the user's file");
    // Its own files: a rerun resumes, --overwrite rewrites them.
    std::fs::remove_file(&mine).unwrap();
    assert_code(&lr(&root, &out, &["-q"], &[]), 0);
    assert_eq!(std::fs::read(&mine).unwrap(), made[&mask]);
    assert_code(&lr(&root, &out, &["-q", "--overwrite"], &[]), 0);
    // A user's file under the list's name: refused before any frame runs.
    let out2 = t.path().join("out2");
    std::fs::create_dir_all(&out2).unwrap();
    std::fs::write(out2.join("goat-occgen.list"), b"my list").unwrap();
    let o = lr(&root, &out2, &["-q"], &[]);
    assert_code(&o, 2);
    assert_eq!(
        std::fs::read(out2.join("goat-occgen.list")).unwrap(),
        b"my list"
    );
    assert!(files(&out2, |p| p.to_string_lossy().ends_with(".npy")).is_empty());
}

/// `--out ROOT/new/..` is the dataset root: refused before anything is created (no `ROOT/new`
/// left behind).
#[test]
fn an_out_spelled_through_a_new_directory_is_still_the_root() {
    let (t, root) = dataset(1, "sceneflow");
    let before = snapshot(&root);
    let o = lr(&root, &root.join("nx/.."), &["-q"], &[]);
    assert_code(&o, 2);
    assert_contains(&stderr(&o), "--out must not be the dataset root");
    assert!(!root.join("nx").exists(), "nothing is created");
    assert_eq!(snapshot(&root), before);
    drop(t);
}

/// A sample naming a file that is not UTF-8 cannot be written into a manifest (JSON): the scan
/// leaves it out, names it, and exits 1; the other samples are listed (it panicked before).
#[test]
fn scan_names_and_leaves_out_samples_whose_file_names_are_not_utf8() {
    use std::os::unix::ffi::OsStrExt;
    let (_t, root) = dataset(3, "middlebury2014");
    let mb = root.join("middlebury2014");
    let bad = mb.join(OsStr::from_bytes(b"Synth\xff-perfect"));
    std::fs::rename(mb.join("Synth0001-perfect"), &bad).unwrap();
    let o = common::run(common::bin("goat-manifest").arg("scan").arg(&root));
    common::assert_code(&o, 1);
    assert!(
        common::stderr(&o).contains("is not UTF-8"),
        "{}",
        common::stderr(&o)
    );
    let lines = common::stdout(&o).lines().count();
    assert_eq!(lines, 2, "the two other scenes: {}", common::stdout(&o));
    // goat-validate reads the same scan: it names the file too and finds the others clean.
    let o = common::run(common::bin("goat-validate").arg(&root));
    common::assert_code(&o, 1);
    assert!(
        common::stderr(&o).contains("is not UTF-8"),
        "{}",
        common::stderr(&o)
    );
}

/// A FIFO where a sample's image belongs is never opened (reading one blocks): the scan names it
/// and exits 1, and the other samples are listed; before, the sample vanished without a word.
#[test]
fn scan_names_fifos_in_the_tree_and_never_opens_them() {
    let (_t, root) = dataset(3, "middlebury2014");
    let right = root.join("middlebury2014/Synth0001-perfect/im1.png");
    std::fs::remove_file(&right).unwrap();
    let status = Command::new("mkfifo").arg(&right).status().unwrap();
    assert!(status.success());
    for tool in ["goat-manifest", "goat-validate"] {
        let mut c = common::bin(tool);
        if tool == "goat-manifest" {
            c.arg("scan");
        }
        let o = common::run(c.arg(&root));
        common::assert_code(&o, 1);
        let err = common::stderr(&o);
        assert!(
            err.contains("Synth0001-perfect/im1.png: not a regular file"),
            "{tool}: {err}"
        );
        if tool == "goat-manifest" {
            let lines = common::stdout(&o).lines().count();
            assert_eq!(lines, 2, "the two other scenes: {}", common::stdout(&o));
        }
    }
}

/// SYNTHIA-SF ships both views' depth: a frame with `DepthLeft` but no `DepthRight` (a partial
/// download) is an error naming the missing file, not a frame quietly read with one view.
#[test]
fn a_missing_synthia_sf_right_depth_is_named() {
    let (_t, root) = dataset(2, "synthiasf");
    let gone = root.join("synthiasf/SEQ1/DepthRight/0000001.png");
    std::fs::remove_file(&gone).unwrap();
    let o = common::run(common::bin("goat-validate").arg(&root));
    common::assert_code(&o, 1);
    let out = common::stdout(&o);
    assert!(
        out.contains("synthiasf/SEQ1/DepthRight/0000001.png: disp_right file does not exist"),
        "{out}"
    );
    assert!(
        out.contains("2 samples") && out.contains("1 errors"),
        "{out}"
    );
}
