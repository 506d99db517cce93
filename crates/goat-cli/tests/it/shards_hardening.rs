//! goat-shards against what breaks a shard set: a second plan on one `--out` (re-sharding, two
//! writers at once, `--overwrite` watched by a reader), shards that no longer match their stats
//! files at merge time, hand-built shards with valid hashes that hold what the writer refuses,
//! flags that would exhaust memory, keys that name nothing, and samples whose source was repaired.

use crate::common;

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use common::{
    assert_code, assert_contains, bin, files, read_json, run, spawn_until, stderr, stdout,
};
use goat_data::shard::hash::sample_hash;
use goat_data::shard::{verify, HashAlgorithm, SampleListing, SampleRecord, ShardProblem};

use super::shards::dataset;

fn shards(root: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut c = bin("goat-shards");
    c.arg("write").arg(root).arg("--out").arg(out).args(extra);
    c
}

/// The flags of the second of two workers over 2-sample shards.
const SECOND_OF_TWO: &[&str] = &["--max-samples", "2", "--worker", "1", "--workers", "2"];

fn goat_shards(subcommand: &str, dir: &Path) -> Output {
    run(bin("goat-shards").arg(subcommand).arg(dir))
}

/// The files directly in `dir` (not the locks below it), by name.
fn top(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    files(dir, |p| p.components().count() == 1)
}

/// The bytes of the `.tar` shards among `files`.
fn tars(files: &BTreeMap<PathBuf, Vec<u8>>) -> HashSet<Vec<u8>> {
    files
        .iter()
        .filter(|(p, _)| p.to_string_lossy().ends_with(".tar"))
        .map(|(_, b)| b.clone())
        .collect()
}

#[test]
fn another_plan_is_refused_before_anything_is_written_and_overwrite_replaces_the_set() {
    let (tmp, root) = dataset(3);
    let out = tmp.path().join("o");
    assert_code(&run(&mut shards(&root, &out, &["--max-samples", "4"])), 0);
    let before = top(&out);
    assert_eq!(tars(&before).len(), 3, "9 samples in shards of 4");
    // Re-sharding: refused, saying what differs, with not a byte changed.
    let o = run(&mut shards(&root, &out, &["--max-samples", "6"]));
    assert_code(&o, 2);
    assert_contains(&stderr(&o), "another plan");
    assert_contains(&stderr(&o), "max_samples 4 there, 6 in this run");
    assert!(top(&out) == before, "nothing was written");
    assert_code(&goat_shards("verify", &out), 0);

    // --overwrite replaces the set; a reader globbing shard-*.tar meanwhile never sees shards of
    // both sets.
    let fresh = tmp.path().join("fresh");
    assert_code(&run(&mut shards(&root, &fresh, &["--max-samples", "6"])), 0);
    let want = top(&fresh);
    let (old, new) = (tars(&before), tars(&want));
    assert!(old.is_disjoint(&new));
    let mut child = shards(
        &root,
        &out,
        &[
            "--max-samples",
            "6",
            "--overwrite",
            "--hold-before-rename-ms",
            "300",
        ],
    )
    .spawn()
    .unwrap();
    let (mut looks, mut saw_new) = (0, false);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        let mut kinds = HashSet::new();
        for e in std::fs::read_dir(&out).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if !(name.starts_with("shard-") && name.ends_with(".tar")) {
                continue;
            }
            // Renamed or removed since the listing: not part of what was seen.
            let Ok(b) = std::fs::read(e.path()) else {
                continue;
            };
            kinds.insert(if old.contains(&b) {
                "old"
            } else if new.contains(&b) {
                "new"
            } else {
                panic!("{name} is of neither set")
            });
        }
        assert!(
            kinds.len() <= 1,
            "a reader saw both sets at once: {kinds:?}"
        );
        saw_new |= kinds.contains("new");
        looks += 1;
        std::thread::sleep(Duration::from_millis(3));
    };
    assert!(status.success());
    assert!(looks > 10 && saw_new, "{looks} looks");
    assert!(
        top(&out) == want,
        "the directory is the new set alone, as a fresh run writes it"
    );
    assert_code(&goat_shards("verify", &out), 0);
}

#[test]
fn a_second_writer_with_another_plan_is_refused_while_the_first_runs() {
    let (tmp, root) = dataset(2);
    let out = tmp.path().join("o");
    let flags = ["--max-samples", "100", "--hold-before-rename-ms", "3000"];
    let plan = out.join("shard.plan.json");
    let mut first = spawn_until(&mut shards(&root, &out, &flags), &plan, 60);
    // Other shares (the same share is refused by its own lock): the plan is what refuses them.
    let second = run(&mut shards(&root, &out, SECOND_OF_TWO));
    assert_code(&second, 2);
    assert_contains(&stderr(&second), "another plan");
    let third = run(&mut shards(
        &root,
        &out,
        &[
            "--max-samples",
            "2",
            "--overwrite",
            "--worker",
            "2",
            "--workers",
            "3",
        ],
    ));
    assert_code(&third, 2);
    assert_contains(
        &stderr(&third),
        "while another goat-shards process works on it",
    );
    assert!(first.wait().unwrap().success(), "the first run is unharmed");
    assert_code(&goat_shards("verify", &out), 0);
    assert_eq!(
        read_json(&out.join("index.json"))["shards"]
            .as_array()
            .unwrap()
            .len(),
        1
    );
    // Once it is done, --overwrite replaces its set.
    let o = run(&mut shards(
        &root,
        &out,
        &["--max-samples", "2", "--overwrite"],
    ));
    assert_code(&o, 0);
    assert_eq!(
        read_json(&out.join("index.json"))["shards"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
    assert!(!out.join("shard-000003.tar").exists());
    assert_code(&goat_shards("verify", &out), 0);
}

#[test]
fn merge_checks_each_shard_against_its_stats_file() {
    let (tmp, root) = dataset(2);
    let out = tmp.path().join("o");
    for w in ["0", "1"] {
        let args = ["--max-samples", "2", "--worker", w, "--workers", "2"];
        assert_code(&run(&mut shards(&root, &out, &args)), 0);
    }
    let tar = out.join("shard-000001.tar");
    let stats = out.join("shard-000001.stats.json");
    let (good, good_stats) = (std::fs::read(&tar).unwrap(), std::fs::read(&stats).unwrap());
    let recorded = read_json(&stats)["hash"].as_str().unwrap().to_string();
    let other_hash = format!(
        "{}{}",
        if recorded.starts_with('0') { "1" } else { "0" },
        &recorded[1..]
    );
    let mut flipped = good.clone();
    flipped[700] ^= 1;
    type Break<'a> = Box<dyn Fn() + 'a>;
    let cases: Vec<(&str, Break)> = vec![
        (
            "cannot read shard-000001.tar",
            Box::new(|| std::fs::remove_file(&tar).unwrap()),
        ),
        (
            "1000 bytes, its stats file says",
            Box::new(|| std::fs::write(&tar, &good[..1000]).unwrap()),
        ),
        (
            "does not match its stats file's",
            Box::new(|| std::fs::write(&tar, &flipped).unwrap()),
        ),
        (
            "does not match its stats file's",
            Box::new(|| {
                let text = String::from_utf8(good_stats.clone()).unwrap();
                std::fs::write(&stats, text.replace(&recorded, &other_hash)).unwrap()
            }),
        ),
    ];
    for (want, break_it) in cases {
        break_it();
        let o = goat_shards("merge", &out);
        assert_code(&o, 2);
        assert_contains(&stderr(&o), "shard-000001.tar: ");
        assert_contains(&stderr(&o), want);
        assert!(!out.join("index.json").exists(), "{want}: no index written");
        std::fs::write(&tar, &good).unwrap();
        std::fs::write(&stats, &good_stats).unwrap();
    }
    assert_code(&goat_shards("merge", &out), 0);
    assert_code(&goat_shards("verify", &out), 0);
    // A rerun of its worker writes an edited shard again: its hash is checked, not its size only.
    std::fs::write(&tar, &flipped).unwrap();
    let o = run(&mut shards(&root, &out, SECOND_OF_TWO));
    assert_code(&o, 0);
    assert_contains(&stdout(&o), "1 written");
    assert_eq!(std::fs::read(&tar).unwrap(), good);
    assert_code(&goat_shards("merge", &out), 0);
}

/// The members of a tar, in order: name and data.
fn members_of(tar: &[u8]) -> Vec<(String, Vec<u8>)> {
    let mut a = tar::Archive::new(tar);
    a.entries()
        .unwrap()
        .map(|e| {
            let mut e = e.unwrap();
            let name = String::from_utf8(e.path_bytes().into_owned()).unwrap();
            let mut data = Vec::new();
            std::io::Read::read_to_end(&mut e, &mut data).unwrap();
            (name, data)
        })
        .collect()
}

/// A member's sample key and field, split as webdataset splits it (at the first dot of its
/// file name).
fn key_field(name: &str) -> (String, String) {
    let (dir, file) = name.rsplit_once('/').map_or(("", name), |(d, f)| (d, f));
    let (stem, field) = file.split_once('.').unwrap();
    let key = if dir.is_empty() {
        stem.to_string()
    } else {
        format!("{dir}/{stem}")
    };
    (key, field.to_string())
}

/// Writes `members` in place of shard `name` of `dir`, by hand, with valid hashes: the tar (the
/// writer's header fields, the names as given: nothing checks them), its sample records, and
/// its entry in index.json (bytes, hash, samples; the total is the sum again).
fn rebuild(dir: &Path, name: &str, members: &[(String, Vec<u8>)]) {
    let algo = HashAlgorithm::Blake3;
    let mut tar = Vec::new();
    let mut records: Vec<SampleRecord> = Vec::new();
    for (member, data) in members {
        let (key, field) = key_field(member);
        let start = tar.len() as u64;
        let mut h = tar::Header::new_gnu();
        h.set_size(data.len() as u64);
        h.set_mode(0o644);
        h.set_mtime(0);
        h.set_entry_type(tar::EntryType::Regular);
        let raw = &mut h.as_gnu_mut().unwrap().name;
        raw.fill(0);
        raw[..member.len()].copy_from_slice(member.as_bytes());
        h.set_cksum();
        tar.extend_from_slice(h.as_bytes());
        let offset = tar.len() as u64;
        tar.extend_from_slice(data);
        tar.resize(tar.len().div_ceil(512) * 512, 0);
        let end = tar.len() as u64;
        match records.last_mut() {
            Some(r) if r.key == key => {
                r.members.push((field, Some(offset), data.len() as u64));
                r.size = Some(end - r.offset.unwrap());
            }
            _ => records.push(SampleRecord {
                key,
                offset: Some(start),
                size: Some(end - start),
                members: vec![(field, Some(offset), data.len() as u64)],
                hash: None,
            }),
        }
    }
    tar.extend_from_slice(&[0; 1024]);
    for r in &mut records {
        let named: Vec<(String, &[u8])> = r
            .members
            .iter()
            .map(|(f, o, n)| {
                let o = o.unwrap() as usize;
                (format!("{}.{f}", r.key), &tar[o..o + *n as usize])
            })
            .collect();
        r.hash = sample_hash(algo, named.iter().map(|(n, d)| (n.as_str(), *d)));
    }
    std::fs::write(dir.join(name), &tar).unwrap();
    let listing = SampleListing {
        shard: name.to_string(),
        hash_algorithm: algo,
        samples: records,
    };
    let samples = listing.samples.len();
    std::fs::write(
        dir.join(format!("{name}.samples.json")),
        serde_json::to_vec(&listing).unwrap(),
    )
    .unwrap();
    let mut index = read_json(&dir.join("index.json"));
    for s in index["shards"].as_array_mut().unwrap() {
        if s["name"] == name {
            s["bytes"] = tar.len().into();
            s["hash"] = algo.digest(&tar).into();
            s["samples"] = samples.into();
        }
    }
    index["samples"] = (common::sum_of(&index["shards"], "samples") as u64).into();
    std::fs::write(dir.join("index.json"), index.to_string()).unwrap();
}

/// The problems `verify` finds in `dir`, with their shards.
fn problems(dir: &Path) -> Vec<(String, ShardProblem)> {
    let (_, issues) = verify(dir).unwrap();
    issues.into_iter().map(|i| (i.shard, i.problem)).collect()
}

#[test]
fn verify_rejects_hand_built_shards_holding_what_the_writer_refuses() {
    let (tmp, root) = dataset(2);
    let out = tmp.path().join("o");
    assert_code(&run(&mut shards(&root, &out, &["--max-samples", "3"])), 0);
    let (s0, s1) = ("shard-000000.tar", "shard-000001.tar");
    let good: Vec<Vec<(String, Vec<u8>)>> = [s0, s1]
        .iter()
        .map(|n| members_of(&std::fs::read(out.join(n)).unwrap()))
        .collect();
    let good_index = std::fs::read(out.join("index.json")).unwrap();
    // Rebuilt unchanged, by hand: verify passes (the helper itself is sound).
    rebuild(&out, s0, &good[0]);
    assert_eq!(problems(&out), vec![]);

    let (first_key, _) = key_field(&good[0][0].0);
    let renamed = |to: &str| -> Vec<(String, Vec<u8>)> {
        good[0]
            .iter()
            .map(|(n, d)| {
                let (k, f) = key_field(n);
                let n = if k == first_key {
                    format!("{to}.{f}")
                } else {
                    n.clone()
                };
                (n, d.clone())
            })
            .collect()
    };
    for evil in ["../../evil", "/abs/evil"] {
        rebuild(&out, s0, &renamed(evil));
        let found = problems(&out);
        assert!(!found.is_empty(), "{evil}");
        for (shard, p) in &found {
            assert_eq!(shard, s0);
            assert!(
                matches!(p, ShardProblem::BadKey { member, .. } if member.starts_with(evil)),
                "{evil}: {p:?}"
            );
        }
        let o = goat_shards("verify", &out);
        assert_code(&o, 1);
        assert_contains(&stderr(&o), &format!("member \"{evil}.left.png\""));
    }

    // A field twice in one sample (webdataset refuses it: "duplicate file name in tar file").
    let mut twice = good[0].clone();
    let left_at = twice
        .iter()
        .position(|(n, _)| n.ends_with(".left.png"))
        .unwrap();
    twice.insert(left_at + 1, twice[left_at].clone());
    rebuild(&out, s0, &twice);
    let found = problems(&out);
    assert!(
        found.iter().any(|(_, p)| matches!(p, ShardProblem::RepeatedField { field, count: 2, .. } if field == "left.png")),
        "{found:?}"
    );

    // Disparities: another size than the images, a NaN, a negative value.
    let disp_at = good[0]
        .iter()
        .position(|(n, _)| n.ends_with(".disp.npy"))
        .unwrap();
    let disp_name = good[0][disp_at].0.clone();
    let d = goat_data::formats::npy::decode_disparity(
        &good[0][disp_at].1,
        &goat_data::Limits::default(),
    )
    .unwrap();
    let (w, h) = (d.width(), d.height());
    let with_disp = |w: usize, values: &dyn Fn(&mut Vec<f32>)| {
        let mut data = vec![1.5f32; w * h];
        values(&mut data);
        let mut m = good[0].clone();
        m[disp_at].1 = goat_data::formats::npy::encode_f32_with(w, h, &data, |v| v);
        m
    };
    // Shard 0 rebuilt with `members` has exactly `problem`.
    let only = |members: Vec<(String, Vec<u8>)>, problem: ShardProblem| {
        rebuild(&out, s0, &members);
        assert_eq!(problems(&out), vec![(s0.to_string(), problem)]);
    };
    let member = disp_name.clone();
    let (found, expected) = ((w - 1, h), (w, h));
    only(
        with_disp(w - 1, &|_| {}),
        ShardProblem::MemberSize {
            member,
            found,
            expected,
        },
    );
    for (i, value, non_finite, negative, least) in [(3, f32::NAN, 1, 0, 0.0), (5, -2.5, 0, 1, -2.5)]
    {
        let member = disp_name.clone();
        only(
            with_disp(w, &|v| v[i] = value),
            ShardProblem::DisparityValues {
                member,
                non_finite,
                negative,
                least,
            },
        );
    }
    assert_code(&goat_shards("verify", &out), 1);

    // One sample in two shards.
    rebuild(&out, s0, &good[0]);
    let mut both = good[1].clone();
    both.extend(
        good[0]
            .iter()
            .filter(|(n, _)| key_field(n).0 == first_key)
            .cloned(),
    );
    rebuild(&out, s1, &both);
    assert_eq!(
        problems(&out),
        vec![(
            s1.to_string(),
            ShardProblem::KeyInTwoShards {
                key: first_key.clone(),
                first: s0.to_string(),
            }
        )]
    );
    rebuild(&out, s1, &good[1]);
    assert_eq!(problems(&out), vec![]);

    // index.json listing a shard twice, or a wrong total.
    let index = read_json(&out.join("index.json"));
    let mut twice = index.clone();
    let first = twice["shards"][0].clone();
    twice["shards"].as_array_mut().unwrap().push(first);
    std::fs::write(out.join("index.json"), twice.to_string()).unwrap();
    let n = index["shards"].as_array().unwrap().len();
    assert_eq!(
        problems(&out),
        vec![(
            s0.to_string(),
            ShardProblem::ListedTwice { first: 0, again: n }
        )]
    );
    let mut total = index.clone();
    let samples = index["samples"].as_u64().unwrap() as usize;
    total["samples"] = (samples + 1).into();
    std::fs::write(out.join("index.json"), total.to_string()).unwrap();
    assert_eq!(
        problems(&out),
        vec![(
            "index.json".to_string(),
            ShardProblem::Total {
                found: samples,
                expected: samples + 1,
            }
        )]
    );
    let o = goat_shards("verify", &out);
    assert_code(&o, 1);
    assert_contains(
        &stderr(&o),
        &format!("index.json says {} samples", samples + 1),
    );
    std::fs::write(out.join("index.json"), good_index).unwrap();
}

/// Negates every value of the little-endian PFM at `path`.
fn negate_pfm(path: &Path) {
    let mut b = std::fs::read(path).unwrap();
    let mut start = 0;
    for _ in 0..3 {
        start += b[start..].iter().position(|&c| c == b'\n').unwrap() + 1;
    }
    assert!(
        String::from_utf8_lossy(&b[..start]).contains("-1"),
        "little-endian"
    );
    for v in b[start..].chunks_exact_mut(4) {
        let x = -f32::from_le_bytes(v.try_into().unwrap());
        v.copy_from_slice(&x.to_le_bytes());
    }
    std::fs::write(path, b).unwrap();
}

#[test]
fn the_writer_refuses_negative_disparities_per_sample() {
    let (tmp, root) = dataset(1);
    let pfm = root.join("sceneflow/disparity/TRAIN/A/0000/left/0000.pfm");
    negate_pfm(&pfm);
    let out = tmp.path().join("o");
    let o = run(&mut shards(&root, &out, &[]));
    assert_code(&o, 1);
    assert_contains(&stderr(&o), "0000/left/0000.pfm: sample: ");
    assert_contains(&stderr(&o), "negative disparities");
    assert_eq!(read_json(&out.join("index.json"))["samples"], 2);
    assert_code(&goat_shards("verify", &out), 0);
}

/// `goat-shards ARGS` with at most 2 GB of address space and one thread: the refusals below
/// must come before anything large is allocated (without them the run aborts, or would grow
/// until the machine has no memory left).
fn bounded(args: &[&str]) -> Output {
    run(Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 2000000 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_goat-shards"))
        .args(args)
        .env("RAYON_NUM_THREADS", "1"))
}

#[test]
fn flags_that_would_exhaust_memory_are_refused_up_front() {
    let (tmp, root) = dataset(1);
    let r = root.to_str().unwrap();
    for copies in ["1000000000000", "1000000000"] {
        let out = tmp.path().join(format!("c{copies}"));
        let t = Instant::now();
        let o = bounded(&[
            "write",
            r,
            "--out",
            out.to_str().unwrap(),
            "--copies",
            copies,
        ]);
        assert_code(&o, 2);
        assert_contains(&stderr(&o), &format!("--copies {copies}: 3 samples x"));
        assert_contains(&stderr(&o), "more than the 67108864 a plan may hold");
        assert!(t.elapsed() < Duration::from_secs(30));
        assert!(!out.exists(), "refused before anything is written");
    }
    let m = tmp.path().join("m.jsonl");
    assert_code(&common::manifest_scan(&root, &m, &[]), 0);
    let mix = format!("{}:1", m.display());
    let out = tmp.path().join("mix");
    let o_str = out.to_str().unwrap();
    let mix_write = |samples: &str, extra: &[&str]| {
        let args = [
            "write",
            r,
            "--out",
            o_str,
            "--mix",
            &mix,
            "--mix-samples",
            samples,
        ];
        bounded(&[&args[..], extra].concat())
    };
    let o = mix_write("100000000", &[]);
    assert_code(&o, 2);
    assert_contains(&stderr(&o), "--mix-samples 100000000: ");
    assert_contains(&stderr(&o), "allocation limit");
    assert!(!out.exists());
    // What fits still runs.
    let o = mix_write("5", &["--copies", "2", "-q"]);
    assert_code(&o, 0);
    assert_eq!(read_json(&out.join("index.json"))["samples"], 10);
}

#[test]
fn a_manifest_whose_keys_are_all_refused_is_an_error_naming_them() {
    let (tmp, root) = dataset(1);
    let m = tmp.path().join("m.jsonl");
    assert_code(&common::manifest_scan(&root, &m, &["--layout", "kitti"]), 0);
    let mut e: serde_json::Value =
        serde_json::from_str(std::fs::read_to_string(&m).unwrap().lines().next().unwrap()).unwrap();
    e["key"] = "my scene/../x".into();
    std::fs::write(&m, format!("{e}\n")).unwrap();
    let out = tmp.path().join("o");
    let o = run(&mut shards(
        &root,
        &out,
        &["--manifest", m.to_str().unwrap()],
    ));
    assert_code(&o, 2);
    assert_contains(
        &stderr(&o),
        "key \"my scene/../x\" cannot name shard members",
    );
    assert!(!stderr(&o).contains("stats.json"), "{}", stderr(&o));
    assert!(!out.exists(), "refused before anything is written");
}

#[test]
fn a_failed_sample_is_retried_once_its_source_is_repaired() {
    let (tmp, root) = dataset(2);
    let clean = tmp.path().join("clean");
    assert_code(&run(&mut shards(&root, &clean, &["--max-samples", "4"])), 0);
    let p = root.join("sceneflow/disparity/TRAIN/A/0000/left/0001.pfm");
    let b = std::fs::read(&p).unwrap();
    std::fs::write(&p, &b[..b.len() - 10]).unwrap();
    let out = tmp.path().join("o");
    let o = run(&mut shards(&root, &out, &["--max-samples", "4"]));
    assert_code(&o, 1);
    assert_contains(&stderr(&o), "0001.pfm: pfm: truncated");
    // Still broken: tried again, and the failure is the current one.
    let o = run(&mut shards(&root, &out, &["--max-samples", "4"]));
    assert_code(&o, 1);
    assert_contains(&stdout(&o), "1 written, 1 already complete");
    std::fs::write(&p, &b).unwrap();
    let o = run(&mut shards(&root, &out, &["--max-samples", "4"]));
    assert_code(&o, 0);
    assert_contains(
        &stdout(&o),
        "1 written, 1 already complete; 2 samples written, 0 failed",
    );
    assert!(!stderr(&o).contains("truncated"), "{}", stderr(&o));
    let shards_of = |d: &Path| {
        files(d, |p| {
            let n = p.to_string_lossy();
            p.components().count() == 1 && (n.ends_with(".tar") || n == "index.json")
        })
    };
    assert!(
        shards_of(&out) == shards_of(&clean),
        "the repaired run ends with a clean run's bytes"
    );
}

/// Review findings: a prefix with a leading dot would hide the set from its own listing (stale
/// shards after a re-plan), so it is refused; a `.tar.gz` with a second gzip member (which
/// `tar xzf` and Python's `tarfile` read) is verified whole, not only its first member.
#[test]
fn dot_prefixes_are_refused_and_every_gzip_member_is_verified() {
    let t = tempfile::tempdir().unwrap();
    let root = t.path().join("ds");
    common::synth(&root, 2, 96, 64, 24, "sceneflow");
    for prefix in [".x", "..x", ".goat-locks"] {
        let out = t.path().join(format!("dot{prefix}"));
        let o = common::run(
            common::bin("goat-shards")
                .arg("write")
                .arg(&root)
                .arg("--out")
                .arg(&out)
                .args(["--prefix", prefix, "-q"]),
        );
        assert_eq!(o.status.code(), Some(2), "{prefix}");
        common::assert_contains(&common::stderr(&o), "not starting with a dot");
    }
    let out = t.path().join("gz");
    common::run_ok(
        common::bin("goat-shards")
            .arg("write")
            .arg(&root)
            .arg("--out")
            .arg(&out)
            .args(["--gzip", "-q"]),
    );
    common::run_ok(common::bin("goat-shards").arg("verify").arg(&out));
    // A second gzip member holding a member the writer would never write, appended to the
    // shard; the shard's recorded hash and size no longer match either, so verify must fail.
    let shard = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().ends_with(".tar.gz"))
        .unwrap();
    let mut extra = tar::Builder::new(Vec::new());
    let mut h = tar::Header::new_ustar();
    h.set_size(2);
    h.set_mode(0o644);
    h.set_cksum();
    extra.append_data(&mut h, "evil.json", &b"{}"[..]).unwrap();
    let tar = extra.into_inner().unwrap();
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut gz, &tar).unwrap();
    // The shard's own tar without its end-of-archive blocks as the first member, so that a
    // reader of every member (`tar xzf`, Python's `tarfile`) goes on into the second.
    let mut plain = Vec::new();
    std::io::Read::read_to_end(
        &mut flate2::read::GzDecoder::new(std::fs::read(&shard).unwrap().as_slice()),
        &mut plain,
    )
    .unwrap();
    while plain.len() >= 512 && plain[plain.len() - 512..].iter().all(|&b| b == 0) {
        plain.truncate(plain.len() - 512);
    }
    let mut first = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut first, &plain).unwrap();
    let mut bytes = first.finish().unwrap();
    bytes.extend(gz.finish().unwrap());
    std::fs::write(&shard, &bytes).unwrap();
    // The index made to agree with the new bytes (a hand-built shard with a valid hash).
    let index_path = out.join("index.json");
    let mut index: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&index_path).unwrap()).unwrap();
    let name = shard.file_name().unwrap().to_str().unwrap();
    for s in index["shards"].as_array_mut().unwrap() {
        if s["name"] == name {
            s["bytes"] = bytes.len().into();
            s["hash"] = HashAlgorithm::Blake3.digest(&bytes).unwrap().into();
        }
    }
    std::fs::write(&index_path, serde_json::to_vec_pretty(&index).unwrap()).unwrap();
    let o = common::run(common::bin("goat-shards").arg("verify").arg(&out));
    assert_eq!(o.status.code(), Some(1), "{}", common::stdout(&o));
    let report = common::stdout(&o) + &common::stderr(&o);
    assert!(report.contains("evil"), "{report}");
}

/// A user's `README.md` in `--out` is never replaced by a Parquet set's dataset card (refused
/// before any shard is written), nor removed by `--overwrite`; the card goat-shards wrote is.
#[test]
fn a_users_readme_is_never_replaced_by_the_dataset_card() {
    let t = tempfile::tempdir().unwrap();
    let root = t.path().join("ds");
    common::synth(&root, 2, 96, 64, 24, "sceneflow");
    let out = t.path().join("pq");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("README.md"), b"MY OWN NOTES").unwrap();
    let write = |extra: &[&str]| {
        common::run(
            common::bin("goat-shards")
                .arg("write")
                .arg(&root)
                .arg("--out")
                .arg(&out)
                .args(["--format", "parquet", "-q"])
                .args(extra),
        )
    };
    let o = write(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", common::stderr(&o));
    common::assert_contains(
        &common::stderr(&o),
        "is not a dataset card goat-shards wrote",
    );
    assert_eq!(
        std::fs::read(out.join("README.md")).unwrap(),
        b"MY OWN NOTES"
    );
    let parquet = |d: &Path| {
        std::fs::read_dir(d)
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .path()
                    .to_string_lossy()
                    .ends_with(".parquet")
            })
            .count()
    };
    assert_eq!(parquet(&out), 0, "nothing written");
    // Its own card: written, then replaced by a rerun and by --overwrite.
    std::fs::remove_file(out.join("README.md")).unwrap();
    assert_eq!(write(&[]).status.code(), Some(0));
    assert!(goat_data::shard::parquet::is_own_card(
        &out.join("README.md")
    ));
    assert_eq!(write(&["--overwrite"]).status.code(), Some(0));
    assert!(goat_data::shard::parquet::is_own_card(
        &out.join("README.md")
    ));
}
