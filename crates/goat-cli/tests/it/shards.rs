//! goat-shards end to end: byte-determinism at any thread count and across workers, resume after
//! a kill mid-shard, bad samples, augmented copies, verification, and reading with Python's
//! `webdataset` (no custom handlers).

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use common::{
    assert_contains, bin, files, python_with, read_json, run, spawn_until, stderr, stdout,
    synth_in_tempdir, ALL_LAYOUTS,
};
use tempfile::TempDir;

/// A temporary directory with `count` goat-synth scenes (all three layouts) in `ds`.
pub(crate) fn dataset(count: u32) -> (TempDir, PathBuf) {
    synth_in_tempdir(count, 160, 96, 40, ALL_LAYOUTS)
}

fn shards(root: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut c = bin("goat-shards");
    c.arg("write").arg(root).arg("--out").arg(out).args(extra);
    if !extra.contains(&"--max-samples") {
        c.args(["--max-samples", "4"]);
    }
    c
}

/// Tars and the index (directly in `dir`), by name.
fn outputs(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    files(dir, |p| {
        let n = p.to_string_lossy();
        p.components().count() == 1
            && (n.ends_with(".tar") || n.ends_with(".tar.gz") || n == "index.json")
    })
}

/// `goat-shards SUBCOMMAND DIR`, echoing its output.
fn shards_on(subcommand: &str, dir: &Path) -> Output {
    run(bin("goat-shards").arg(subcommand).arg(dir))
}

#[test]
fn deterministic_across_threads_and_workers() {
    let (tmp, root) = dataset(5);
    let a = tmp.path().join("a");
    let out = run(shards(&root, &a, &[]).env("RAYON_NUM_THREADS", "1"));
    assert_eq!(out.status.code(), Some(0));
    assert!(stdout(&out).contains("4 shards planned; 4 written"));
    let ta = outputs(&a);
    assert_eq!(ta.len(), 5);
    let b = tmp.path().join("b");
    assert_eq!(
        run(shards(&root, &b, &[]).env("RAYON_NUM_THREADS", "2"))
            .status
            .code(),
        Some(0)
    );
    assert!(outputs(&b) == ta, "1 and 2 threads give the same bytes");
    let c = tmp.path().join("c");
    for w in ["0", "1", "2"] {
        assert_eq!(
            run(&mut shards(&root, &c, &["--worker", w, "--workers", "3"]))
                .status
                .code(),
            Some(0)
        );
    }
    assert!(
        !c.join("index.json").exists(),
        "workers leave the index to merge"
    );
    let m = shards_on("merge", &c);
    assert_eq!(m.status.code(), Some(0));
    assert!(
        outputs(&c) == ta,
        "3 worker processes write exactly what one does"
    );
    // Untouched PNGs are copied byte for byte: the first member is the source file.
    let tar = std::fs::read(a.join("shard-000000.tar")).unwrap();
    let src = std::fs::read(root.join("kitti/training/image_2/000000_10.png")).unwrap();
    assert_eq!(&tar[512..512 + src.len()], &src[..]);
    // Verification passes, and catches a flipped byte.
    let v = shards_on("verify", &a);
    assert_eq!(v.status.code(), Some(0));
    let mut bad = tar.clone();
    bad[2000] ^= 0xff;
    std::fs::write(a.join("shard-000000.tar"), bad).unwrap();
    let junit = tmp.path().join("junit.xml");
    let v = run(bin("goat-validate").arg(&a).arg("--junit").arg(&junit));
    assert_eq!(v.status.code(), Some(1));
    assert!(stdout(&v).contains("error[shard]: shard-000000.tar: blake3"));
    assert!(stdout(&v).contains("does not match index.json"));
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert_contains(&xml, "tests=\"5\" failures=\"1\"");
}

#[test]
fn a_killed_run_resumes_to_the_same_bytes() {
    let (tmp, root) = dataset(3);
    let whole = tmp.path().join("whole");
    assert_eq!(
        run(&mut shards(&root, &whole, &["--max-samples", "1"]))
            .status
            .code(),
        Some(0)
    );
    let want = outputs(&whole);
    assert_eq!(want.len(), 10);
    // Kill while shard 2 is written but not yet renamed.
    let out = tmp.path().join("killed");
    let flags = ["--max-samples", "1", "--hold-before-rename-ms", "400"];
    let stats = out.join("shard-000002.stats.json");
    let mut child = spawn_until(&mut shards(&root, &out, &flags), &stats, 30);
    std::thread::sleep(Duration::from_millis(150));
    child.kill().unwrap();
    child.wait().unwrap();
    let names: Vec<PathBuf> = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    assert!(
        names.iter().any(|p| p.to_string_lossy().ends_with(".tmp")),
        "killed mid-shard: {names:?}"
    );
    assert!(!out.join("shard-000003.tar").exists());
    let r = run(&mut shards(&root, &out, &["--max-samples", "1"]));
    assert_eq!(r.status.code(), Some(0));
    assert_contains(&stdout(&r), "6 written, 3 already complete");
    assert!(
        outputs(&out) == want,
        "the resumed run ends with the uninterrupted run's bytes"
    );
    assert!(!std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .any(|e| e.file_name().to_string_lossy().ends_with(".tmp")));
}

#[test]
fn bad_samples_are_reported_and_copies_are_augmented() {
    let (tmp, root) = dataset(2);
    let p = root.join("sceneflow/disparity/TRAIN/A/0000/left/0001.pfm");
    let b = std::fs::read(&p).unwrap();
    std::fs::write(&p, &b[..b.len() - 10]).unwrap();
    let out = tmp.path().join("o");
    let r = run(&mut shards(&root, &out, &[]));
    assert_eq!(r.status.code(), Some(1));
    assert!(stderr(&r).contains("0001.pfm: pfm: truncated"));
    let stats = read_json(&out.join("shard-000001.stats.json"));
    assert_eq!(stats["failures"].as_array().unwrap().len(), 1);
    std::fs::write(&p, &b).unwrap();

    let pipeline = tmp.path().join("p.json");
    std::fs::write(&pipeline, r#"{"ops": [{"op": "chromatic", "asymmetric_prob": 0.5}, {"op": "random_crop", "size": [64, 128]}]}"#).unwrap();
    let aug = tmp.path().join("aug");
    let args = [
        "--augment",
        pipeline.to_str().unwrap(),
        "--copies",
        "2",
        "--seed",
        "3",
        "--max-samples",
        "100",
    ];
    assert_eq!(run(&mut shards(&root, &aug, &args)).status.code(), Some(0));
    let aug2 = tmp.path().join("aug2");
    assert_eq!(run(&mut shards(&root, &aug2, &args)).status.code(), Some(0));
    assert!(outputs(&aug) == outputs(&aug2));
    let index = read_json(&aug.join("index.json"));
    assert_eq!(index["samples"], 2 * 6);
    let tar = std::fs::read(aug.join("shard-000000.tar")).unwrap();
    let text = String::from_utf8_lossy(&tar);
    assert!(text.contains("000000_10_c0.left.png") && text.contains("000000_10_c1.json"));
    assert!(text.contains("\"op\":\"random_crop\""));
    let v = shards_on("verify", &aug);
    assert_eq!(v.status.code(), Some(0));
}

#[test]
fn pytorch_webdataset_reads_the_shards_unchanged() {
    let Some(mut py) = python_with("webdataset, numpy, PIL") else {
        return;
    };
    let (tmp, root) = dataset(3);
    let out = tmp.path().join("o");
    assert_eq!(run(&mut shards(&root, &out, &[])).status.code(), Some(0));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_shards.py");
    let r = run(py.arg(script).arg(&out).arg(&root));
    assert_eq!(r.status.code(), Some(0));
    assert!(stdout(&r).contains("checked 9 samples"));
}

#[test]
fn hashes_are_recorded_by_algorithm_and_samples_can_be_read_from_their_offsets() {
    use goat_data::shard::{hash::sample_hash, HashAlgorithm, SampleListing};
    let (tmp, root) = dataset(2);
    for (algo, name) in [
        (HashAlgorithm::Blake3, "blake3"),
        (HashAlgorithm::Sha256, "sha256"),
        (HashAlgorithm::None, "none"),
    ] {
        let out = tmp.path().join(name);
        let args = ["--hash", name, "--max-samples", "4"];
        assert_eq!(run(&mut shards(&root, &out, &args)).status.code(), Some(0));
        let index = read_json(&out.join("index.json"));
        assert_eq!(index["hash_algorithm"], name);
        let mut checked = 0;
        for s in index["shards"].as_array().unwrap() {
            let tar_bytes = std::fs::read(out.join(s["name"].as_str().unwrap())).unwrap();
            assert_eq!(
                s["hash"].as_str().map(String::from),
                algo.digest(&tar_bytes)
            );
            // Every sample read from its offsets: the same members the tar holds, and its hash.
            let listing: SampleListing = serde_json::from_slice(
                &std::fs::read(out.join(s["samples_file"].as_str().unwrap())).unwrap(),
            )
            .unwrap();
            let mut archive = tar::Archive::new(tar_bytes.as_slice());
            let mut members: Vec<(String, Vec<u8>)> = Vec::new();
            for e in archive.entries().unwrap() {
                let mut e = e.unwrap();
                let name = e.path().unwrap().to_string_lossy().into_owned();
                let mut data = Vec::new();
                std::io::Read::read_to_end(&mut e, &mut data).unwrap();
                members.push((name, data));
            }
            let mut i = 0;
            for r in &listing.samples {
                let (o, n) = (r.offset.unwrap() as usize, r.size.unwrap() as usize);
                assert!(o + n <= tar_bytes.len());
                let mut named = Vec::new();
                for (field, offset, size) in &r.members {
                    let (o, n) = (offset.unwrap() as usize, *size as usize);
                    let (want_name, want) = &members[i];
                    assert_eq!(want_name, &format!("{}.{field}", r.key));
                    assert_eq!(&tar_bytes[o..o + n], want.as_slice());
                    named.push((want_name.clone(), &tar_bytes[o..o + n]));
                    i += 1;
                }
                let h = sample_hash(algo, named.iter().map(|(a, b)| (a.as_str(), *b)));
                assert_eq!(h, r.hash);
                checked += 1;
            }
            assert_eq!(i, members.len());
        }
        assert_eq!(checked, index["samples"].as_u64().unwrap() as usize);
        let v = shards_on("verify", &out);
        assert_eq!(v.status.code(), Some(0), "{}", stdout(&v));
        // A flipped byte in a member is found by the file's hash and the sample's.
        if algo != HashAlgorithm::None {
            let first = out.join(index["shards"][0]["name"].as_str().unwrap());
            let mut b = std::fs::read(&first).unwrap();
            let n = b.len();
            b[n / 2] ^= 1;
            std::fs::write(&first, &b).unwrap();
            let v = shards_on("verify", &out);
            assert_eq!(v.status.code(), Some(1));
            let err = stderr(&v);
            assert_contains(&err, &format!("{name} "));
            assert_contains(&err, "its hash does not match its members");
        }
    }
    // An index written before BLAKE3 (no algorithm, `sha256` per shard) still verifies.
    let out = tmp.path().join("sha256");
    run(&mut shards(
        &root,
        &out,
        &["--hash", "sha256", "--max-samples", "4", "--overwrite"],
    ));
    let mut index = read_json(&out.join("index.json"));
    index.as_object_mut().unwrap().remove("hash_algorithm");
    for s in index["shards"].as_array_mut().unwrap() {
        let h = s["hash"].take();
        s.as_object_mut().unwrap().remove("hash");
        s.as_object_mut().unwrap().remove("samples_file");
        s["sha256"] = h;
    }
    std::fs::write(out.join("index.json"), serde_json::to_vec(&index).unwrap()).unwrap();
    let v = shards_on("verify", &out);
    assert_eq!(v.status.code(), Some(0), "{}", stdout(&v));
}

#[test]
fn tampered_sample_records_are_found_and_a_lost_one_is_rewritten() {
    let (tmp, root) = dataset(2);
    let out = tmp.path().join("o");
    assert_eq!(run(&mut shards(&root, &out, &[])).status.code(), Some(0));
    let listing = out.join("shard-000000.tar.samples.json");
    let good = std::fs::read(&listing).unwrap();
    let v: serde_json::Value = serde_json::from_slice(&good).unwrap();
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let edits: Vec<(&str, Edit)> = vec![
        (
            "records for",
            Box::new(|v| v["samples"] = serde_json::json!([])),
        ),
        (
            "in its place",
            Box::new(|v| {
                let s = v["samples"].as_array_mut().unwrap();
                s.reverse();
            }),
        ),
        (
            "members",
            Box::new(|v| v["samples"][0]["members"][0][1] = 0.into()),
        ),
        ("names shard", Box::new(|v| v["shard"] = "other.tar".into())),
        (
            "hash algorithm",
            Box::new(|v| v["hash_algorithm"] = "sha256".into()),
        ),
        (
            "does not hold",
            Box::new(|v| v["samples"][0]["size"] = 5.into()),
        ),
        (
            "its hash",
            Box::new(|v| v["samples"][0]["hash"] = "00".into()),
        ),
    ];
    for (want, edit) in edits {
        let mut t = v.clone();
        edit(&mut t);
        std::fs::write(&listing, serde_json::to_vec(&t).unwrap()).unwrap();
        let o = shards_on("verify", &out);
        assert_eq!(o.status.code(), Some(1), "{want}");
        assert!(stderr(&o).contains(want), "{want}: {}", stderr(&o));
    }
    // Deleted: the rerun writes the shard and its records again, the same bytes.
    std::fs::remove_file(&listing).unwrap();
    let r = run(&mut shards(&root, &out, &[]));
    assert_eq!(r.status.code(), Some(0));
    assert_contains(&stdout(&r), "1 written");
    assert_eq!(std::fs::read(&listing).unwrap(), good);
    assert_eq!(shards_on("verify", &out).status.code(), Some(0));
}

#[test]
fn weighted_mixtures_interleave_manifests_by_their_weights() {
    let (tmp, root) = dataset(3);
    let m = |layout: &str, name: &str| {
        let p = tmp.path().join(name);
        let o = common::manifest_scan(&root, &p, &["--layout", layout]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        p
    };
    let (sf, kitti) = (m("sceneflow", "sf.jsonl"), m("kitti", "k.jsonl"));
    let mix = |out: &Path| {
        let a = format!("{}:3", sf.display());
        let b = format!("{}:1", kitti.display());
        let args = [
            "--mix",
            &a,
            "--mix",
            &b,
            "--mix-samples",
            "8",
            "--max-samples",
            "4",
        ];
        run(&mut shards(&root, out, &args))
    };
    let out = tmp.path().join("mix");
    assert_eq!(mix(&out).status.code(), Some(0));
    let index = read_json(&out.join("index.json"));
    assert_eq!(index["samples"], 8);
    let mut datasets = Vec::new();
    let mut keys = std::collections::HashSet::new();
    for s in index["shards"].as_array().unwrap() {
        let listing = read_json(&out.join(s["samples_file"].as_str().unwrap()));
        for r in listing["samples"].as_array().unwrap() {
            assert!(keys.insert(r["key"].as_str().unwrap().to_string()), "{r}");
        }
        let tar_bytes = std::fs::read(out.join(s["name"].as_str().unwrap())).unwrap();
        let mut a = tar::Archive::new(tar_bytes.as_slice());
        for e in a.entries().unwrap() {
            let mut e = e.unwrap();
            if e.path().unwrap().to_string_lossy().ends_with(".json") {
                let mut b = Vec::new();
                std::io::Read::read_to_end(&mut e, &mut b).unwrap();
                let meta: serde_json::Value = serde_json::from_slice(&b).unwrap();
                datasets.push(meta["dataset"].as_str().unwrap().to_string());
            }
        }
    }
    // 3:1 over 8 samples: 6 SceneFlow (3 entries, each twice: `_r1` keys), 2 KITTI, interleaved.
    let sf_count = datasets.iter().filter(|d| d.contains("sceneflow")).count();
    assert_eq!(
        (sf_count, datasets.len() - sf_count),
        (6, 2),
        "{datasets:?}"
    );
    assert!(keys.iter().any(|k| k.ends_with("_r1")), "{keys:?}");
    assert_eq!(shards_on("verify", &out).status.code(), Some(0));
    // A pure function of its inputs: the same bytes again.
    let again = tmp.path().join("again");
    assert_eq!(mix(&again).status.code(), Some(0));
    assert!(outputs(&out) == outputs(&again));
    let bad = run(&mut shards(
        &root,
        &tmp.path().join("bad"),
        &["--mix", "x.jsonl:-1"],
    ));
    assert_eq!(bad.status.code(), Some(2));
    assert_contains(&stderr(&bad), "FILE:WEIGHT");
}

/// `--format parquet`: the same samples as the tar shards, byte for byte per member, read by
/// `datasets.load_dataset("parquet")` (features restored, random access) and pyarrow; the same
/// bytes from worker shares and any thread count; `verify` checks them and finds a flipped byte.
#[test]
fn parquet_shards_hold_the_tar_samples_and_datasets_reads_them() {
    let (tmp, root) = dataset(3);
    let tars = tmp.path().join("tar");
    assert_eq!(run(&mut shards(&root, &tars, &[])).status.code(), Some(0));
    let pq = tmp.path().join("pq");
    let o = run(shards(&root, &pq, &["--format", "parquet"]).env("RAYON_NUM_THREADS", "1"));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let parquet_files = |dir: &Path| {
        files(dir, |p| {
            let n = p.to_string_lossy();
            p.components().count() == 1 && (n.ends_with(".parquet") || n == "index.json")
        })
    };
    let want = parquet_files(&pq);
    assert_eq!(want.len(), 3 + 1, "9 samples in shards of 4, and the index");
    // Sample records and hashes equal the tar shards' (the cells are the members' bytes).
    let hashes = |dir: &Path, ext: &str| -> Vec<(String, Option<String>)> {
        let index = read_json(&dir.join("index.json"));
        index["shards"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|s| {
                assert!(s["name"].as_str().unwrap().ends_with(ext));
                let l: goat_data::shard::SampleListing = serde_json::from_slice(
                    &std::fs::read(dir.join(s["samples_file"].as_str().unwrap())).unwrap(),
                )
                .unwrap();
                l.samples.into_iter().map(|r| (r.key, r.hash))
            })
            .collect()
    };
    assert_eq!(hashes(&pq, ".parquet"), hashes(&tars, ".tar"));
    // Two threads, and three worker processes and a merge: the same bytes.
    let b = tmp.path().join("pq2");
    let o = run(shards(&root, &b, &["--format", "parquet"]).env("RAYON_NUM_THREADS", "2"));
    assert_eq!(o.status.code(), Some(0));
    assert!(parquet_files(&b) == want, "1 and 2 threads");
    let c = tmp.path().join("pq3");
    for w in ["0", "1", "2"] {
        let args = ["--format", "parquet", "--worker", w, "--workers", "3"];
        assert_eq!(run(&mut shards(&root, &c, &args)).status.code(), Some(0));
    }
    assert_eq!(shards_on("merge", &c).status.code(), Some(0));
    assert!(parquet_files(&c) == want, "3 workers and a merge");
    // The dataset card names the features and the files.
    let card = std::fs::read_to_string(pq.join("README.md")).unwrap();
    assert!(
        card.contains("data_files: \"*.parquet\"") && card.contains("dtype: image"),
        "{card}"
    );
    // verify reads every row; a flipped byte is found.
    let v = shards_on("verify", &pq);
    assert_eq!(v.status.code(), Some(0), "{}", stdout(&v));
    let first = pq.join("shard-000000.parquet");
    let mut bytes = std::fs::read(&first).unwrap();
    let at = bytes.len() / 2;
    bytes[at] ^= 0x55;
    std::fs::write(&first, &bytes).unwrap();
    let v = shards_on("verify", &pq);
    assert_eq!(v.status.code(), Some(1));
    assert_contains(&stderr(&v), "shard-000000.parquet: blake3");
    assert_contains(&stderr(&v), "its hash does not match its members");
    bytes[at] ^= 0x55;
    std::fs::write(&first, &bytes).unwrap();
    // --gzip is for tars.
    let o = run(&mut shards(
        &root,
        &tmp.path().join("x"),
        &["--format", "parquet", "--gzip"],
    ));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // Hugging Face datasets and pyarrow read every sample (offline: nothing is downloaded).
    let Some(mut py) = python_with("datasets, pyarrow, webdataset") else {
        return;
    };
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_parquet.py");
    let r = run(py
        .env("HF_HUB_OFFLINE", "1")
        .env("HF_DATASETS_CACHE", tmp.path().join("hf-cache"))
        .arg(script)
        .arg(&pq)
        .arg(&tars)
        .arg(&root));
    assert_eq!(r.status.code(), Some(0), "{}", stderr(&r));
    assert_contains(&stdout(&r), "checked 9 samples");
}
