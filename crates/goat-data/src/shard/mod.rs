//! `goat-shards`: WebDataset tar shards that PyTorch's `webdataset` reads unchanged.
//!
//! A sample becomes adjacent members `KEY.left.png`, `KEY.right.png`, `KEY.disp.npy` (float32
//! left disparity, **0.0 where there is no ground truth**), `KEY.valid.npy` (bool, written when
//! any pixel lacks ground truth), `KEY.disp_right.npy`, `KEY.occ.npy` (bool, true = occluded)
//! when known, and `KEY.json` (dataset, sources, size, convention, augmentation and seed). Keys
//! have no dots (webdataset splits a member name at the first dot of its file name).
//!
//! The [`Plan`] (which sample goes in which shard) is a pure function of the manifest, the file
//! sizes it names and the options, so `--worker I --workers N` processes write disjoint shards
//! with no coordination. A shard is written under a temporary name, hashed while written, and
//! renamed; its `.stats.json` is written after it and marks it complete, so a rerun skips
//! complete shards and a killed run resumes. [`merge`] builds `index.json` from the stats files.
//! Tar headers are fixed (mode 0644, mtime 0, no owner), so output bytes depend only on inputs,
//! options and seed, at any thread count.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use crate::augment::{Pipeline, StereoSample};
use crate::batch::{Progress, WorkerShare};
use crate::disparity::{DisparityMap, Mask};
use crate::error::{Error, Result};
use crate::formats::{self, npy};
use crate::io::{read_file, write_atomic};
use crate::manifest::Entry;
use crate::occlusion::Convention;
use crate::paths::{is_plain_relative, InputRoot, OutDir};
use crate::Limits;

pub mod hash;
pub mod mixture;
pub mod parquet;
pub mod set;

pub use hash::HashAlgorithm;
use hash::HashingWriter;

/// Options of a shard run.
#[derive(Debug, Clone)]
pub struct ShardOptions {
    /// Shard name prefix: shards are `{prefix}-{index:06}.tar`.
    pub prefix: String,
    /// Most samples per shard.
    pub max_samples: usize,
    /// Most (estimated, from the source files' sizes) bytes per shard.
    pub max_bytes: Option<u64>,
    /// Augmentation applied to every copy.
    pub pipeline: Option<Pipeline>,
    /// Copies per sample (each a reproducible variant when augmenting).
    pub copies: usize,
    /// Run seed of the augmentation.
    pub seed: u64,
    /// Convention of occlusion masks computed from both-view disparity (when the manifest names
    /// no mask).
    pub convention: Convention,
    /// Write `.tar.gz` shards instead of plain `.tar` (tar shards only: with
    /// [`ShardFormat::Parquet`] the run is refused).
    pub gzip: bool,
    /// WebDataset tar shards or Parquet files for Hugging Face `datasets`.
    pub format: ShardFormat,
    /// The integrity hash of shards and samples.
    pub hash: HashAlgorithm,
    /// This process's share of the shards.
    pub share: WorkerShare,
    /// Rewrite shards that are complete.
    pub overwrite: bool,
    /// Let the manifest's paths resolve outside the dataset root.
    pub allow_outside_root: bool,
    /// Testing: wait this long before renaming each finished shard into place.
    pub hold_before_rename: Option<std::time::Duration>,
}

/// What a shard file is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShardFormat {
    /// WebDataset: a tar of `KEY.FIELD` members (`.tar`, or `.tar.gz` with `gzip`).
    #[default]
    Webdataset,
    /// Parquet for Hugging Face `datasets` ([`parquet`]): one row per sample, the same bytes.
    Parquet,
}

/// One planned sample: manifest entry and copy number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Planned {
    /// Index in the manifest.
    pub entry: usize,
    /// Copy number, from 0.
    pub copy: usize,
}

/// Which samples go in which shard.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plan {
    /// Samples of each shard, in order.
    pub shards: Vec<Vec<Planned>>,
}

/// Plans the shards: samples in manifest order (copies adjacent), a new shard when the count or
/// the estimated size would pass its limit.
pub fn plan(root: &Path, entries: &[Entry], opts: &ShardOptions) -> Plan {
    let mut shards: Vec<Vec<Planned>> = Vec::new();
    let mut cur: Vec<Planned> = Vec::new();
    let mut bytes = 0u64;
    for (i, e) in entries.iter().enumerate() {
        let est: u64 = e
            .files()
            .iter()
            .map(|(_, p)| std::fs::metadata(root.join(p)).map_or(0, |m| m.len()))
            .sum();
        for copy in 0..opts.copies.max(1) {
            let full = cur.len() >= opts.max_samples.max(1)
                || opts
                    .max_bytes
                    .is_some_and(|m| !cur.is_empty() && bytes + est > m);
            if full {
                shards.push(std::mem::take(&mut cur));
                bytes = 0;
            }
            cur.push(Planned { entry: i, copy });
            bytes += est;
        }
    }
    if !cur.is_empty() {
        shards.push(cur);
    }
    Plan { shards }
}

/// The most samples (entries times copies) a plan may hold: it keeps one [`Planned`] per
/// sample, and that list must fit one buffer of the allocation limit ([`Limits::max_alloc`],
/// 1 GiB: 67,108,864 samples). Checked before anything is planned, so `--copies 1000000000`
/// is a clear refusal instead of memory exhausted.
pub fn max_planned_samples() -> usize {
    (Limits::default().max_alloc / std::mem::size_of::<Planned>() as u64) as usize
}

/// Refuses a run of `entries` samples with `copies` copies each whose plan would not fit
/// [`max_planned_samples`], naming `--copies` and the bound.
pub fn check_plan_size(entries: usize, copies: usize) -> Result<()> {
    let planned = entries as u128 * copies.max(1) as u128;
    let max = max_planned_samples();
    if planned > max as u128 {
        return Err(Error::limit(
            "shard",
            format!(
                "--copies {copies}: {entries} samples x {copies} copies = {planned} planned \
                 samples, more than the {max} a plan may hold (one {}-byte record each within \
                 the {}-byte allocation limit)",
                std::mem::size_of::<Planned>(),
                Limits::default().max_alloc
            ),
        ));
    }
    Ok(())
}

/// A shard's name.
pub fn shard_name(prefix: &str, index: usize, gzip: bool) -> String {
    format!("{prefix}-{index:06}.tar{}", if gzip { ".gz" } else { "" })
}

/// The stats file name of shard `index`.
pub fn stats_name(prefix: &str, index: usize) -> String {
    format!("{prefix}-{index:06}.stats.json")
}

/// The file name of shard `index` of a run with `opts`.
fn file_name(opts: &ShardOptions, index: usize) -> String {
    match opts.format {
        ShardFormat::Webdataset => shard_name(&opts.prefix, index, opts.gzip),
        ShardFormat::Parquet => format!("{}-{index:06}.parquet", opts.prefix),
    }
}

/// The webdataset key of a sample: the manifest key with dots replaced, plus the copy.
pub fn sample_key(e: &Entry, copy: usize, copies: usize) -> String {
    let k = e.key.replace('.', "_");
    if copies > 1 {
        format!("{k}_c{copy}")
    } else {
        k
    }
}

/// Why a manifest entry cannot become a sample: its key is not a usable member name, or two
/// entries end with the same key once dots are replaced.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum KeyProblem {
    /// The key cannot name tar members (empty, absolute, `.`/`..` or empty components, NUL or
    /// another control character).
    Invalid {
        /// The manifest key.
        key: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// The sample key equals the one of an earlier entry.
    Collides {
        /// The manifest key.
        key: String,
        /// The sample key both have.
        sample_key: String,
        /// The earlier entry's manifest key.
        first: String,
    },
}

impl std::fmt::Display for KeyProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            KeyProblem::Invalid { key, reason } => {
                write!(f, "key {key:?} cannot name shard members: {reason}")
            }
            KeyProblem::Collides {
                key,
                sample_key,
                first,
            } => write!(
                f,
                "key {key:?} becomes the sample key {sample_key:?}, which {first:?} already has \
                 (webdataset keys have no dots)"
            ),
        }
    }
}

fn key_invalid(key: &str) -> Option<&'static str> {
    if key.is_empty() {
        Some("it is empty")
    } else if key.chars().any(char::is_control) {
        Some("it has a NUL or another control character")
    } else if key.starts_with('/') || key.contains('\\') {
        Some("it is absolute or has a backslash")
    } else if key
        .split('/')
        .any(|c| c.is_empty() || c == "." || c == "..")
    {
        Some("it has an empty, `.` or `..` component")
    } else {
        None
    }
}

/// The entries that cannot become samples (by index), checked before anything is written: keys
/// that cannot name members, and keys that collide once sanitised (the first entry keeps the
/// key).
///
/// Copies need no keys of their own here: with copies every key is `{base}_c{copy}`, and the
/// last `_c` of such a key is the one before the copy number (digits hold no `_c`), so two
/// samples' keys are equal exactly when their bases and copies are. Memory is one key per
/// entry, whatever `--copies` is.
pub fn key_problems(entries: &[Entry], copies: usize) -> Vec<(usize, KeyProblem)> {
    let mut seen: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    let mut out = Vec::new();
    for (i, e) in entries.iter().enumerate() {
        if let Some(reason) = key_invalid(&e.key) {
            out.push((
                i,
                KeyProblem::Invalid {
                    key: e.key.clone(),
                    reason,
                },
            ));
            continue;
        }
        let k = sample_key(e, 0, copies);
        if let Some(&first) = seen.get(&k) {
            out.push((
                i,
                KeyProblem::Collides {
                    key: e.key.clone(),
                    sample_key: k,
                    first: entries[first].key.clone(),
                },
            ));
            continue;
        }
        seen.insert(k, i);
    }
    out
}

/// What a shard's stats file records; its presence marks the shard complete.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardStats {
    /// Shard file name.
    pub shard: String,
    /// Shard index.
    pub index: usize,
    /// Shards in the whole plan.
    pub plan_shards: usize,
    /// Samples written.
    pub samples: usize,
    /// Bytes of the tar.
    pub bytes: u64,
    /// The hash algorithm.
    pub hash_algorithm: HashAlgorithm,
    /// The hash of the shard file, hex (none without an algorithm).
    pub hash: Option<String>,
    /// The shard's sample records (`{shard}.samples.json`).
    pub samples_file: String,
    /// Samples left out, with the reason.
    pub failures: Vec<(String, String)>,
    /// Hash of the inputs and options (a rerun with other ones rewrites the shard).
    pub params: String,
}

fn npy_disp(d: &DisparityMap) -> Result<(Vec<u8>, Option<Vec<u8>>)> {
    // Shards store 0.0 for "no ground truth" (safe in losses), with the exact mask beside it.
    let bytes = npy::encode_f32_with(d.width(), d.height(), d.data(), |v| {
        if v.is_finite() {
            v
        } else {
            0.0
        }
    });
    let valid = (d.valid_count() < d.data().len())
        .then(|| npy::encode_mask(&d.validity()))
        .transpose()?;
    Ok((bytes, valid))
}

/// Refuses a disparity map with negative values: a shard holds disparities >= 0 (with 0.0 also
/// where there is no ground truth), and `verify` rejects any other. Negative maps are what the
/// SceneFlow DispNet/FlowNet2.0 "subset" stores (negated); training on them silently is worse
/// than a sample left out with its file named.
fn check_not_negative(d: &DisparityMap) -> Result<()> {
    let (count, least) = negatives(d.data());
    if count > 0 {
        return Err(Error::decode(
            "shard",
            format!(
                "{count} negative disparities (the least {least}); shards hold disparities >= 0 \
                 (the SceneFlow DispNet subset stores them negated)"
            ),
        ));
    }
    Ok(())
}

/// How many of `values` are negative (`-0.0` is not), and the least of them (0.0 if none).
fn negatives(values: &[f32]) -> (usize, f32) {
    values
        .iter()
        .filter(|v| **v < 0.0)
        .fold((0, 0.0f32), |(n, m), &v| (n + 1, m.min(v)))
}

/// A sample's tar members: field name (`left.png`, `disp.npy`, ...) and bytes, in order.
type Members = Vec<(String, Vec<u8>)>;

/// A sample's ground truth as read from its files, or computed (the occlusion masks, by the
/// run's convention, when the manifest names none).
struct Truth {
    disp_left: Option<DisparityMap>,
    disp_right: Option<DisparityMap>,
    occ_left: Option<Mask>,
    occ_right: Option<Mask>,
    convention: Option<Convention>,
}

/// Reads `e`'s disparities and masks, each limited to the images' size `size` (larger ones are
/// refused from their headers), and computes the masks from both disparities when none is named.
fn read_truth(
    root: &InputRoot,
    e: &Entry,
    size: (usize, usize),
    left_path: &Path,
    opts: &ShardOptions,
) -> Result<Truth> {
    let limits = Limits::default().within(size.0 as u32, size.1 as u32);
    let read = e.read_options(limits);
    let disp = |p: &Option<PathBuf>| {
        p.as_ref()
            .map(|p| {
                let path = root.resolve(p)?;
                let (d, _) = formats::read_disparity(&path, &read)?;
                check_not_negative(&d).map_err(|e| e.at(&path))?;
                Ok(d)
            })
            .transpose()
    };
    let mask = |p: &Option<PathBuf>| {
        p.as_ref()
            .map(|p| formats::read_occlusion_mask(&root.resolve(p)?, &limits).map(|m| m.occluded))
            .transpose()
    };
    let mut t = Truth {
        disp_left: disp(&e.disp_left)?,
        disp_right: disp(&e.disp_right)?,
        occ_left: mask(&e.occ_left)?,
        occ_right: mask(&e.occ_right)?,
        convention: e.occ_convention,
    };
    if t.occ_left.is_none() {
        if let (Some(l), Some(r)) = (&t.disp_left, &t.disp_right) {
            let (ll, lr) = opts
                .convention
                .check()
                .run(l, r)
                .map_err(|err| err.at(left_path))?;
            t.occ_left = Some(ll.occlusion_mask());
            t.occ_right = Some(lr.occlusion_mask());
            t.convention = Some(opts.convention);
        }
    }
    Ok(t)
}

/// Builds one sample's members (name suffix, bytes), in the order they are written.
fn build_sample(root: &InputRoot, e: &Entry, copy: usize, opts: &ShardOptions) -> Result<Members> {
    let (left_path, right_path) = (root.resolve(&e.left)?, root.resolve(&e.right)?);
    let limits = Limits::default();
    let left_bytes = crate::io::read_file_limited(&left_path, &limits)?;
    let right_bytes = crate::io::read_file_limited(&right_path, &limits)?;
    // Sizes from the headers first: a pair that disagrees is refused before anything large is
    // decoded.
    let size = |b: &[u8], p: &Path| {
        formats::image::header_size(b)
            .map(|(w, h)| (w as usize, h as usize))
            .map_err(|e| e.at(p))
    };
    let (ls, rs) = (
        size(&left_bytes, &left_path)?,
        size(&right_bytes, &right_path)?,
    );
    formats::image::check_pair_size("shard", (&left_path, ls), (&right_path, rs))?;
    let truth = read_truth(root, e, ls, &left_path, opts)?;
    let convention = truth.convention;
    let limits = Limits::default();
    let is_png = |b: &[u8]| b.starts_with(b"\x89PNG");
    let (left_png, right_png, s, log) = match &opts.pipeline {
        // Untouched PNGs are copied byte for byte, after decoding them once: a shard holds
        // only images that `verify` (and a reader) can decode.
        None if is_png(&left_bytes) && is_png(&right_bytes) => {
            for (b, p) in [(&left_bytes, &left_path), (&right_bytes, &right_path)] {
                formats::image::decode(b, &limits).map_err(|err| err.at(p))?;
            }
            (left_bytes, right_bytes, (truth, ls), Value::Null)
        }
        pipeline => {
            let decode = |b: &[u8], p: &Path| {
                formats::image::decode(b, &limits)
                    .map(|i| i.to_rgb8())
                    .map_err(|err| err.at(p))
            };
            let (l, r) = (
                decode(&left_bytes, &left_path)?,
                decode(&right_bytes, &right_path)?,
            );
            let mut s = StereoSample::new(l, r).map_err(|err| err.at(&left_path))?;
            s.disp_left = truth.disp_left;
            s.disp_right = truth.disp_right;
            s.occ_left = truth.occ_left;
            s.occ_right = truth.occ_right;
            s.check().map_err(|err| err.at(&left_path))?;
            let mut log = Value::Null;
            if let Some(p) = pipeline {
                let (out, l) = p.apply_owned(s, opts.seed, &format!("{}/copy{copy}", e.key))?;
                s = out;
                log = Value::Array(l);
            }
            let enc = |img: &::image::RgbImage| {
                formats::image::encode(
                    &::image::DynamicImage::ImageRgb8(img.clone()),
                    formats::image::ImageEncoding::Png,
                )
            };
            let size = s.size();
            let (lp, rp) = (enc(&s.left)?, enc(&s.right)?);
            let truth = Truth {
                disp_left: s.disp_left,
                disp_right: s.disp_right,
                occ_left: s.occ_left,
                occ_right: s.occ_right,
                convention,
            };
            (lp, rp, (truth, size), log)
        }
    };
    let (truth, size) = s;
    let meta = json!({
        "key": e.key,
        "dataset": e.dataset,
        "split": e.split,
        "source": {"left": e.left, "right": e.right, "disp_left": e.disp_left, "disp_right": e.disp_right, "occ_left": e.occ_left, "occ_right": e.occ_right},
        "width": size.0,
        "height": size.1,
        "occlusion_convention": convention,
        "no_ground_truth_value": 0.0,
        "copy": copy,
        "seed": opts.seed,
        "augmentation": log,
    });
    members(left_png, right_png, truth, size, &meta).map_err(|err| err.at(&left_path))
}

/// A sample's members in the order they are written: images, disparities (with validity),
/// masks, metadata.
fn members(
    left_png: Vec<u8>,
    right_png: Vec<u8>,
    truth: Truth,
    size: (usize, usize),
    meta: &Value,
) -> Result<Members> {
    let mut members = vec![
        ("left.png".to_string(), left_png),
        ("right.png".to_string(), right_png),
    ];
    if let Some(d) = &truth.disp_left {
        Error::check_sizes(
            "shard",
            ("disparity", (d.width(), d.height())),
            ("the image", size),
        )?;
        let (bytes, valid) = npy_disp(d)?;
        members.push(("disp.npy".into(), bytes));
        if let Some(v) = valid {
            members.push(("valid.npy".into(), v));
        }
    }
    // Every array has the images' size (`verify` rejects a member of another).
    let same = |what: &str, got: (usize, usize)| {
        Error::check_sizes("shard", (what, got), ("the image", size))
    };
    if let Some(d) = &truth.disp_right {
        same("right disparity", (d.width(), d.height()))?;
        members.push(("disp_right.npy".into(), npy_disp(d)?.0));
    }
    if let Some(m) = &truth.occ_left {
        same("left occlusion mask", (m.width(), m.height()))?;
        members.push(("occ.npy".into(), npy::encode_mask(m)?));
    }
    if let Some(m) = &truth.occ_right {
        same("right occlusion mask", (m.width(), m.height()))?;
        members.push(("occ_right.npy".into(), npy::encode_mask(m)?));
    }
    members.push((
        "json".into(),
        serde_json::to_vec(meta).expect("serialisable"),
    ));
    for d in [truth.disp_left, truth.disp_right].into_iter().flatten() {
        crate::io::recycle(d.into_data());
    }
    Ok(members)
}

fn tar_header(size: u64) -> tar::Header {
    let mut h = tar::Header::new_gnu();
    h.set_mode(0o644);
    h.set_mtime(0);
    h.set_uid(0);
    h.set_gid(0);
    h.set_size(size);
    h.set_entry_type(tar::EntryType::Regular);
    h
}

/// Where one sample lies in its shard and its hash (`{shard}.samples.json`, `docs/shards.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleRecord {
    /// The sample's key (its members are `KEY.FIELD`).
    pub key: String,
    /// Byte offset of its first member's header in the (uncompressed) tar; `None` in a
    /// `.tar.gz`, which cannot be read from an offset.
    pub offset: Option<u64>,
    /// Bytes from that header to the end of its last member's padding.
    pub size: Option<u64>,
    /// Its members in order: field, offset of the data (`None` in a `.tar.gz`), length.
    pub members: Vec<(String, Option<u64>, u64)>,
    /// [`hash::sample_hash`] of its members.
    pub hash: Option<String>,
}

/// The position of the builder's writer, when it is the file (not a compressor).
type Position<W> = dyn Fn(&tar::Builder<W>) -> Option<u64> + Sync;

/// Appends the samples that were built, in order; returns how many, their records, and the
/// failures.
fn append_samples<W: Write>(
    builder: &mut tar::Builder<W>,
    built: Vec<(String, Result<Members>)>,
    (algorithm, pos): (HashAlgorithm, &Position<W>),
    records: &mut Vec<SampleRecord>,
) -> std::io::Result<(usize, Vec<(String, String)>)> {
    let mut failures = Vec::new();
    let mut written = 0;
    for (key, r) in built {
        match r {
            Ok(members) => {
                let start = pos(builder);
                let mut listed = Vec::with_capacity(members.len());
                for (suffix, bytes) in &members {
                    let mut h = tar_header(bytes.len() as u64);
                    builder.append_data(&mut h, format!("{key}.{suffix}"), bytes.as_slice())?;
                    // The data ends at the last 512-byte block written (tar pads it).
                    let data =
                        pos(builder).map(|end| end - (bytes.len() as u64).div_ceil(512) * 512);
                    listed.push((suffix.clone(), data, bytes.len() as u64));
                }
                let names: Vec<String> =
                    members.iter().map(|(f, _)| format!("{key}.{f}")).collect();
                let hash = hash::sample_hash(
                    algorithm,
                    names
                        .iter()
                        .map(String::as_str)
                        .zip(members.iter().map(|(_, b)| b.as_slice())),
                );
                let end = pos(builder);
                records.push(SampleRecord {
                    key,
                    offset: start,
                    size: start.zip(end).map(|(s, e)| e - s),
                    members: listed,
                    hash,
                });
                written += 1;
            }
            Err(e) => failures.push((key, e.to_string())),
        }
    }
    Ok((written, failures))
}

/// Builds a shard's samples in batches and appends each batch while the next one is being
/// built, so the tar writing and hashing (sequential: one SHA-256 per shard) overlap the
/// parallel building instead of following it; only two batches are in memory, not the whole
/// shard. With one thread this is the plain sequence; the member order is the plan's either way.
fn append_pipelined<W: Write + Send>(
    builder: &mut tar::Builder<W>,
    samples: &[Planned],
    build: &(dyn Fn(&Planned) -> (String, Result<Members>) + Sync),
    hashing: (HashAlgorithm, &Position<W>),
    records: &mut Vec<SampleRecord>,
) -> std::io::Result<(usize, Vec<(String, String)>)> {
    let batch = 2 * rayon::current_num_threads();
    let build_batch = |b: &[Planned]| b.par_iter().map(build).collect::<Vec<_>>();
    let mut batches = samples.chunks(batch);
    let mut pending = batches.next().map(build_batch);
    let (mut written, mut failures) = (0, Vec::new());
    while let Some(ready) = pending.take() {
        let next = batches.next();
        let (built, appended) = rayon::join(
            || next.map(build_batch),
            || append_samples(builder, ready, hashing, records),
        );
        let (w, f) = appended?;
        written += w;
        failures.extend(f);
        pending = built;
    }
    Ok((written, failures))
}

/// Writes shard `index` (its samples built in parallel, see
/// [`append_pipelined`]) and then its stats file.
fn write_shard(
    root: &InputRoot,
    out: &OutDir,
    entries: &[Entry],
    plan: &Plan,
    index: usize,
    opts: &ShardOptions,
    params: &str,
) -> Result<ShardStats> {
    let build = |p: &Planned| {
        let e = &entries[p.entry];
        (
            sample_key(e, p.copy, opts.copies),
            build_sample(root, e, p.copy, opts),
        )
    };
    let samples = &plan.shards[index];
    let name = file_name(opts, index);
    let final_path = out.join(Path::new(&name))?;
    out.check_parent(&final_path)?;
    let tmp = crate::io::temp_path(&final_path, out.temp_tag());
    let r = write_shard_to(&build, samples, &tmp, opts);
    let (hash, bytes, written, failures, records) = match r {
        Ok(v) => v,
        Err(e) => {
            // A failed shard (a full disk) leaves nothing behind.
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
    };
    // For the resume test: hold the finished temporary shard before renaming it, so a test can
    // kill the process mid-shard at a known point.
    if let Some(d) = opts.hold_before_rename {
        std::thread::sleep(d);
    }
    std::fs::rename(&tmp, &final_path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(&final_path, e)
    })?;
    // The sample records, then the stats file, which marks the shard complete.
    let samples_file = format!("{name}.samples.json");
    let listing = SampleListing {
        shard: name.clone(),
        hash_algorithm: opts.hash,
        samples: records,
    };
    out.write(
        Path::new(&samples_file),
        &serde_json::to_vec(&listing).expect("serialisable"),
    )?;
    let stats = ShardStats {
        shard: name,
        index,
        plan_shards: plan.shards.len(),
        samples: written,
        bytes,
        hash_algorithm: opts.hash,
        hash,
        samples_file,
        failures,
        params: params.to_string(),
    };
    out.write(
        Path::new(&stats_name(&opts.prefix, index)),
        &serde_json::to_vec_pretty(&stats).expect("serialisable"),
    )?;
    Ok(stats)
}

/// `{shard}.samples.json`: where every sample of a shard lies, and its hash.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleListing {
    /// The shard's file name.
    pub shard: String,
    /// The algorithm of the samples' hashes.
    pub hash_algorithm: HashAlgorithm,
    /// Its samples, in order.
    pub samples: Vec<SampleRecord>,
}

/// What [`write_shard_to`] wrote: the file's hash, bytes, samples written, failures and the
/// samples' records.
type Written = (
    Option<String>,
    u64,
    usize,
    Vec<(String, String)>,
    Vec<SampleRecord>,
);

/// The tar (or tar.gz) of `samples` into `tmp`.
fn write_shard_to(
    build: &(dyn Fn(&Planned) -> (String, Result<Members>) + Sync),
    samples: &[Planned],
    tmp: &Path,
    opts: &ShardOptions,
) -> Result<Written> {
    // A new file, never one already there (a planted symbolic link is refused).
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(tmp)
        .map_err(|e| Error::io(tmp, e))?;
    let sink = HashingWriter {
        // `tar` copies member data through an 8 KiB buffer; a large buffer here turns those
        // pieces into 1 MiB writes instead of one system call per 8 KiB.
        inner: BufWriter::with_capacity(1 << 20, file),
        hash: opts.hash.hasher(),
        bytes: 0,
    };
    let io = |e: std::io::Error| Error::io(tmp, e);
    if opts.format == ShardFormat::Parquet {
        let (mut w, written, failures, records) =
            parquet::write(sink, samples, build, opts.hash).map_err(|e| e.at(tmp))?;
        w.flush().map_err(io)?;
        return Ok((w.hash.finish(), w.bytes, written, failures, records));
    }
    let mut records = Vec::new();
    // The hash is of the file's bytes: after compression when gzipped, where samples have no
    // offsets (a compressed stream is not read from the middle).
    let (mut w, written, failures) = if opts.gzip {
        // flate2's header carries no time or name, so compressed bytes are deterministic too.
        let mut builder = tar::Builder::new(flate2::write::GzEncoder::new(
            sink,
            flate2::Compression::fast(),
        ));
        let none = |_: &tar::Builder<_>| None;
        let (written, failures) = append_pipelined(
            &mut builder,
            samples,
            build,
            (opts.hash, &none),
            &mut records,
        )
        .map_err(io)?;
        let gz = builder.into_inner().map_err(io)?;
        (gz.finish().map_err(io)?, written, failures)
    } else {
        let mut builder = tar::Builder::new(sink);
        let at =
            |b: &tar::Builder<HashingWriter<BufWriter<std::fs::File>>>| Some(b.get_ref().bytes);
        let (written, failures) =
            append_pipelined(&mut builder, samples, build, (opts.hash, &at), &mut records)
                .map_err(io)?;
        (builder.into_inner().map_err(io)?, written, failures)
    };
    w.flush().map_err(io)?;
    Ok((w.hash.finish(), w.bytes, written, failures, records))
}

/// The outcome of [`write_shards`].
#[derive(Debug, Clone, Serialize)]
pub struct ShardReport {
    /// Shards in the plan.
    pub plan_shards: usize,
    /// Shards of this worker written now.
    pub written: usize,
    /// Shards of this worker already complete.
    pub skipped: usize,
    /// Samples written now.
    pub samples: usize,
    /// Samples that failed, with the reason.
    pub failures: Vec<(String, String)>,
}

impl ShardReport {
    /// The summary `goat-shards write` prints.
    pub fn render_text(&self) -> String {
        format!(
            "goat-shards: {} shards planned; {} written, {} already complete; {} samples written, {} failed\n",
            self.plan_shards,
            self.written,
            self.skipped,
            self.samples,
            self.failures.len()
        )
    }
}

impl crate::batch::BatchReport for ShardReport {
    fn errors(&self) -> Vec<String> {
        self.failures
            .iter()
            .map(|(k, e)| format!("sample {k} skipped: {e}"))
            .collect()
    }
}

/// The parameters hash of a run: the version, the manifest (`manifest`, rendered) and every
/// option that changes a shard's bytes.
fn params_hash(manifest: &str, opts: &ShardOptions) -> String {
    let text = serde_json::to_string(&(
        env!("CARGO_PKG_VERSION"),
        manifest,
        &opts.prefix,
        opts.max_samples,
        opts.max_bytes,
        &opts.pipeline,
        opts.copies,
        opts.seed,
        opts.convention,
        opts.gzip,
        opts.hash,
        opts.format,
    ))
    .expect("serialisable");
    crate::io::content_hash(&text)
}

/// The inputs and options of a run in words, as its plan record keeps them (to say what
/// differs when another plan is refused).
fn plan_options(manifest: &str, entries: usize, opts: &ShardOptions) -> Value {
    json!({
        "version": env!("CARGO_PKG_VERSION"),
        "manifest": format!("{entries} samples, hash {}", crate::io::content_hash(manifest)),
        "max_samples": opts.max_samples,
        "max_bytes": opts.max_bytes,
        "augment": opts.pipeline.as_ref().map(|p| {
            crate::io::content_hash(&serde_json::to_string(p).expect("serialisable"))
        }),
        "copies": opts.copies,
        "seed": opts.seed,
        "convention": opts.convention,
        "format": opts.format,
        "gzip": opts.gzip,
        "hash": opts.hash,
    })
}

pub(crate) fn read_stats(path: &Path) -> Option<ShardStats> {
    serde_json::from_slice(&std::fs::read(path).ok()?).ok()
}

/// Refuses a prefix that is not a plain file name (shards live in the directory itself).
fn check_prefix(prefix: &str) -> Result<()> {
    // A leading dot is refused too: names starting with one are the directory's own
    // bookkeeping (temporaries, `.goat-locks`), which the set's listing leaves out.
    if prefix.is_empty() || prefix.contains(['/', '\\']) || prefix.starts_with('.') {
        return Err(Error::config(
            "shard",
            format!(
                "--prefix must be a plain file name not starting with a dot, got {prefix:?} \
                 (shards live in the output directory itself)"
            ),
        ));
    }
    Ok(())
}

/// Whether shard `index`, as its stats file `s` records it, is complete for a run with
/// `params`: the same parameters, no failed sample (a failed one is retried: its source may
/// have been repaired since), the shard there as a regular file of the recorded size and hash
/// (a truncated, deleted or edited shard is written again), and its sample records there.
fn is_complete(dir: &Path, name: &str, s: &ShardStats, params: &str) -> bool {
    let regular =
        |n: &str| std::fs::symlink_metadata(dir.join(n)).is_ok_and(|m| m.is_file() && m.len() > 0);
    s.params == params
        && s.failures.is_empty()
        && s.shard == name
        && regular(&s.samples_file)
        && std::fs::symlink_metadata(dir.join(name)).is_ok_and(|m| m.len() == s.bytes)
        && hash::hash_file(s.hash_algorithm, &dir.join(name))
            .is_ok_and(|(len, h)| len == s.bytes && h == s.hash)
}

/// Writes this worker's shards of the plan under `out`, skipping complete ones (same
/// parameters) unless `overwrite`; with one worker also writes `index.json`.
///
/// The plan is compared with the one `out` records before any shard is written
/// ([`set::claim`]): another plan is refused, or with `overwrite` replaces the recorded set.
pub fn write_shards(
    root: &Path,
    out: &Path,
    entries: &[Entry],
    opts: &ShardOptions,
    progress: &dyn Progress,
) -> Result<ShardReport> {
    if opts.gzip && opts.format == ShardFormat::Parquet {
        return Err(Error::config(
            "shard",
            "gzip is for tar shards (--gzip); Parquet shards compress their columns themselves",
        ));
    }
    check_prefix(&opts.prefix)?;
    // The dataset card of a Parquet set is written by the merge; a README.md of the user's in
    // --out refuses the run before any shard is written, not after.
    let readme = out.join("README.md");
    if opts.format == ShardFormat::Parquet && readme.exists() && !parquet::is_own_card(&readme) {
        return Err(Error::config(
            "shard",
            "exists and is not a dataset card goat-shards wrote: nothing was written (move it \
             away, or write the shards to another --out)",
        )
        .with_problem(crate::error::Problem::NotOurs)
        .at(&readme));
    }
    check_plan_size(entries.len(), opts.copies)?;
    // Entries whose keys cannot name members, or collide once sanitised, are reported and left
    // out before anything is planned or written.
    let problems = key_problems(entries, opts.copies);
    let bad: std::collections::HashSet<usize> = problems.iter().map(|(i, _)| *i).collect();
    let kept: Vec<Entry> = entries
        .iter()
        .enumerate()
        .filter(|(i, _)| !bad.contains(i))
        .map(|(_, e)| e.clone())
        .collect();
    if kept.is_empty() {
        // Nothing left to plan: the keys are the error, not a missing stats file.
        let shown: Vec<String> = problems
            .iter()
            .take(5)
            .map(|(_, p)| p.to_string())
            .collect();
        return Err(Error::config(
            "shard",
            format!(
                "no sample left to write: all {} keys are refused: {}{}",
                problems.len(),
                shown.join("; "),
                if problems.len() > shown.len() {
                    "; ..."
                } else {
                    ""
                }
            ),
        ));
    }
    let root_dir = InputRoot::new(root, opts.allow_outside_root)?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    if std::fs::canonicalize(out).map_err(|e| Error::io(out, e))? == root_dir.canonical() {
        return Err(Error::config(
            "shard",
            "--out must not be the dataset root (inputs are never written to)",
        )
        .at(out));
    }
    // The lock of this share; temporary shards of this share's dead predecessors are removed,
    // other workers' are left alone.
    let out_dir = OutDir::open(out, "goat-shards", opts.share)?;
    let entries = kept.as_slice();
    let plan = plan(root, entries, opts);
    let manifest = crate::manifest::render(entries);
    let params = params_hash(&manifest, opts);
    let record = set::PlanRecord::new(
        &plan,
        params.clone(),
        plan_options(&manifest, entries.len(), opts),
    );
    drop(manifest);
    // Another plan is refused (or, with --overwrite, its set replaced) before any shard byte;
    // the set stays held until the run ends.
    let _set = set::claim(&out_dir, &opts.prefix, &record, opts.overwrite)?;
    let mine: Vec<usize> = (0..plan.shards.len())
        .filter(|&i| opts.share.includes(i as u64))
        .collect();
    progress.start(mine.len() as u64);
    let mut report = ShardReport {
        plan_shards: plan.shards.len(),
        written: 0,
        skipped: 0,
        samples: 0,
        failures: problems
            .iter()
            .map(|(_, p)| {
                let key = match p {
                    KeyProblem::Invalid { key, .. } | KeyProblem::Collides { key, .. } => key,
                };
                // Printed as it is: control characters escaped.
                (key.escape_debug().to_string(), p.to_string())
            })
            .collect(),
    };
    // Which shards are complete, checked in parallel (each is read whole to be hashed).
    let complete: Vec<bool> = mine
        .par_iter()
        .map(|&i| {
            !opts.overwrite
                && read_stats(&out_dir.path().join(stats_name(&opts.prefix, i)))
                    .is_some_and(|s| is_complete(out_dir.path(), &file_name(opts, i), &s, &params))
        })
        .collect();
    for (&i, done) in mine.iter().zip(complete) {
        if done {
            report.skipped += 1;
        } else {
            let s = write_shard(&root_dir, &out_dir, entries, &plan, i, opts, &params)?;
            report.written += 1;
            report.samples = report.samples.saturating_add(s.samples);
            report.failures.extend(s.failures);
        }
        progress.inc(1);
    }
    progress.finish();
    if opts.share.workers == 1 {
        // Every shard was just written or checked (size and hash) above.
        let checked: std::collections::HashSet<usize> = mine.into_iter().collect();
        merge_checked(out_dir.path(), &opts.prefix, &checked)?;
    }
    Ok(report)
}

/// `index.json`: every shard with its sample count, bytes and SHA-256.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Index {
    /// Shards, in order.
    pub shards: Vec<IndexEntry>,
    /// Samples in all shards.
    pub samples: usize,
    /// Parameters hash shared by all shards.
    pub params: String,
    /// The algorithm of the shards' and samples' hashes (an index that names none is SHA-256,
    /// the only one before).
    #[serde(default = "HashAlgorithm::legacy")]
    pub hash_algorithm: HashAlgorithm,
}

impl Index {
    /// Reads `dir/index.json`.
    pub fn read(dir: &Path) -> Result<Index> {
        let path = dir.join("index.json");
        serde_json::from_str(&crate::io::read_text(&path)?)
            .map_err(|e| Error::decode("shard", e.to_string()).at(&path))
    }

    /// The listing `goat-shards ls` prints: a line per shard, then the totals.
    pub fn render_text(&self) -> String {
        let mut out = String::new();
        for s in &self.shards {
            out += &format!(
                "{}  {:>6} samples  {:>12} bytes  {} {}\n",
                s.name,
                s.samples,
                s.bytes,
                self.hash_algorithm.name(),
                s.hash.as_deref().unwrap_or("-")
            );
        }
        out + &format!("{} shards, {} samples\n", self.shards.len(), self.samples)
    }
}

/// One shard of the index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IndexEntry {
    /// File name.
    pub name: String,
    /// Samples.
    pub samples: usize,
    /// Bytes.
    pub bytes: u64,
    /// The file's hash, hex, by the index's algorithm (`sha256` in indexes before BLAKE3).
    #[serde(alias = "sha256", default)]
    pub hash: Option<String>,
    /// Its sample records (`{shard}.samples.json`: offsets, sizes, hashes), when written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples_file: Option<String>,
}

/// Why [`merge`] does not index a shard: it is not what its stats file records.
#[derive(Debug, Clone, PartialEq)]
pub enum StatsProblem {
    /// The stats file names another file than the plan's for its shard.
    Name {
        /// The name it records.
        found: String,
        /// The plan's name for it.
        expected: String,
    },
    /// The shard or its sample records cannot be read (deleted, or not a regular file).
    Unreadable {
        /// The file.
        file: String,
        /// The I/O error.
        error: String,
    },
    /// The shard's size differs from the recorded one.
    Size {
        /// Bytes on disk.
        found: u64,
        /// Bytes its stats file records.
        recorded: u64,
    },
    /// The shard's hash differs from the recorded one (the shard, or the stats file, was
    /// edited).
    Hash {
        /// The algorithm.
        algorithm: HashAlgorithm,
        /// The digest of the bytes on disk.
        found: String,
        /// The digest its stats file records.
        recorded: String,
    },
    /// Its samples written and failed are not as many as the plan put in the shard.
    Samples {
        /// Written plus failed, as its stats file records them.
        recorded: usize,
        /// The plan's samples for the shard.
        planned: usize,
    },
    /// Another hash algorithm than the other shards'.
    Algorithm {
        /// Its algorithm.
        found: HashAlgorithm,
        /// The set's.
        expected: HashAlgorithm,
    },
}

impl std::fmt::Display for StatsProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Name { found, expected } => {
                write!(
                    f,
                    "its stats file names {found:?}, the plan's shard is {expected:?}"
                )
            }
            Self::Unreadable { file, error } => write!(f, "cannot read {file}: {error}"),
            Self::Size { found, recorded } => {
                write!(f, "{found} bytes, its stats file says {recorded}")
            }
            Self::Hash {
                algorithm,
                found,
                recorded,
            } => write!(
                f,
                "{} {found} does not match its stats file's {recorded}",
                algorithm.name()
            ),
            Self::Samples { recorded, planned } => write!(
                f,
                "its stats file counts {recorded} samples (written and failed), the plan {planned}"
            ),
            Self::Algorithm { found, expected } => write!(
                f,
                "hashed with {}, the other shards with {}",
                found.name(),
                expected.name()
            ),
        }
    }
}

/// Builds `index.json` from the stats files under `out`; fails naming the missing shards when
/// the plan is incomplete or the stats disagree on parameters, and naming each shard that is not
/// as its stats file records (deleted, truncated, another hash: every shard is hashed).
pub fn merge(out: &Path, prefix: &str) -> Result<Index> {
    check_prefix(prefix)?;
    if !std::fs::metadata(out)
        .map_err(|e| Error::io(out, e))?
        .is_dir()
    {
        return Err(Error::config("shard", "is not a directory").at(out));
    }
    // No writer replaces the set while it is merged.
    let _set = set::hold(out, prefix)?;
    merge_checked(out, prefix, &std::collections::HashSet::new())
}

/// What one stats file says, against the shard and records it names: `checked` when the
/// caller has just hashed the shard itself (this run wrote or verified it).
fn stats_problems(
    out: &Path,
    prefix: &str,
    s: &ShardStats,
    (planned, algorithm): (Option<usize>, HashAlgorithm),
    checked: bool,
) -> Vec<StatsProblem> {
    let mut problems = Vec::new();
    let expected: Vec<String> = [false, true]
        .into_iter()
        .map(|gz| shard_name(prefix, s.index, gz))
        .chain([format!("{prefix}-{:06}.parquet", s.index)])
        .collect();
    if !expected.contains(&s.shard) || s.samples_file != format!("{}.samples.json", s.shard) {
        // A name that is not the plan's is not read (it could lead anywhere).
        problems.push(StatsProblem::Name {
            found: s.shard.clone(),
            expected: expected[0].clone(),
        });
        return problems;
    }
    if s.hash_algorithm != algorithm {
        problems.push(StatsProblem::Algorithm {
            found: s.hash_algorithm,
            expected: algorithm,
        });
    }
    if let Some(planned) = planned {
        let recorded = s.samples.saturating_add(s.failures.len());
        if recorded != planned {
            problems.push(StatsProblem::Samples { recorded, planned });
        }
    }
    let unreadable = |file: &str, error: String| StatsProblem::Unreadable {
        file: file.to_string(),
        error,
    };
    match std::fs::symlink_metadata(out.join(&s.samples_file)) {
        Ok(m) if m.is_file() => {}
        Ok(_) => problems.push(unreadable(&s.samples_file, "not a regular file".into())),
        Err(e) => problems.push(unreadable(&s.samples_file, e.to_string())),
    }
    let path = out.join(&s.shard);
    let size = std::fs::symlink_metadata(&path).and_then(|m| {
        if m.is_file() {
            Ok(m.len())
        } else {
            Err(std::io::Error::other("not a regular file"))
        }
    });
    match size {
        Err(e) => problems.push(unreadable(&s.shard, e.to_string())),
        Ok(found) if found != s.bytes => problems.push(StatsProblem::Size {
            found,
            recorded: s.bytes,
        }),
        Ok(_) if checked => {}
        Ok(_) => match hash::hash_file(s.hash_algorithm, &path) {
            Err(e) => problems.push(unreadable(&s.shard, e.to_string())),
            Ok((found, _)) if found != s.bytes => problems.push(StatsProblem::Size {
                found,
                recorded: s.bytes,
            }),
            Ok((_, h)) if h != s.hash => problems.push(StatsProblem::Hash {
                algorithm: s.hash_algorithm,
                found: h.unwrap_or_default(),
                recorded: s.hash.clone().unwrap_or_default(),
            }),
            Ok(_) => {}
        },
    }
    problems
}

/// [`merge`] once the set is held: every shard but those in `checked` (written or hashed by
/// the caller) is hashed against its stats file before the index is written.
fn merge_checked(
    out: &Path,
    prefix: &str,
    checked: &std::collections::HashSet<usize>,
) -> Result<Index> {
    let mut stats: Vec<ShardStats> = Vec::new();
    for e in std::fs::read_dir(out)
        .map_err(|e| Error::io(out, e))?
        .flatten()
    {
        let name = e.file_name().to_string_lossy().into_owned();
        if set::is_stats(prefix, &name) {
            let s = read_stats(&e.path())
                .ok_or_else(|| Error::decode("shard", "unreadable stats file").at(&e.path()))?;
            if name != stats_name(prefix, s.index) {
                return Err(Error::decode(
                    "shard",
                    format!(
                        "records shard index {}, whose stats file is {}",
                        s.index,
                        stats_name(prefix, s.index)
                    ),
                )
                .at(&e.path()));
            }
            stats.push(s);
        }
    }
    stats.sort_by_key(|s| s.index);
    let Some(first) = stats.first() else {
        return Err(Error::config("shard", format!("no {prefix}-*.stats.json file")).at(out));
    };
    // The plan the directory records, when it records one (sets written before plan records
    // are judged by their first stats file).
    let record = set::read_record(out, prefix)?;
    let (plan_shards, params, against) = match &record {
        Some(r) => (r.shards(), r.params.clone(), set::record_name(prefix)),
        None => (first.plan_shards, first.params.clone(), first.shard.clone()),
    };
    if let Some(s) = stats
        .iter()
        .find(|s| s.params != params || s.plan_shards != plan_shards)
    {
        return Err(Error::config(
            "shard",
            format!(
                "{} was written with other inputs or options than {against}",
                s.shard
            ),
        )
        .at(out));
    }
    let have: std::collections::HashSet<usize> = stats.iter().map(|s| s.index).collect();
    let missing: Vec<String> = (0..plan_shards)
        .filter(|i| !have.contains(i))
        .map(|i| format!("{prefix}-{i:06}"))
        .collect();
    if !missing.is_empty() {
        return Err(Error::config(
            "shard",
            format!(
                "{} of {plan_shards} shards are not complete: {}",
                missing.len(),
                missing.join(", ")
            ),
        )
        .at(out));
    }
    let algorithm = first.hash_algorithm;
    let problems: Vec<String> = stats
        .par_iter()
        .flat_map_iter(|s| {
            let planned = record
                .as_ref()
                .and_then(|r| r.shard_samples.get(s.index).copied());
            stats_problems(
                out,
                prefix,
                s,
                (planned, algorithm),
                checked.contains(&s.index),
            )
            .into_iter()
            .map(|p| format!("{}: {p}", s.shard))
        })
        .collect();
    if !problems.is_empty() {
        return Err(Error::config(
            "shard",
            format!(
                "index.json not written: shards are not what their stats files record: {}",
                problems.join("; ")
            ),
        )
        .at(out));
    }
    let index = Index {
        samples: stats
            .iter()
            .fold(0usize, |n, s| n.saturating_add(s.samples)),
        shards: stats
            .iter()
            .map(|s| IndexEntry {
                name: s.shard.clone(),
                samples: s.samples,
                bytes: s.bytes,
                hash: s.hash.clone(),
                samples_file: Some(s.samples_file.clone()),
            })
            .collect(),
        params,
        hash_algorithm: algorithm,
    };
    // Parquet shards get the dataset card `datasets` and the Hub read their features from; a
    // README.md of the user's is never replaced (checked before the index is written).
    let card = index.shards.iter().any(|s| s.name.ends_with(".parquet"));
    let readme = out.join("README.md");
    if card && readme.exists() && !parquet::is_own_card(&readme) {
        return Err(Error::config(
            "shard",
            "exists and is not a dataset card goat-shards wrote: nothing was indexed (move it \
             away to get the card the Hub reads, or write the shards to another --out)",
        )
        .with_problem(crate::error::Problem::NotOurs)
        .at(&readme));
    }
    write_atomic(
        &out.join("index.json"),
        &serde_json::to_vec_pretty(&index).expect("serialisable"),
    )?;
    if card {
        write_atomic(&readme, parquet::dataset_card(&index).as_bytes())?;
    }
    Ok(index)
}

/// What is wrong with one shard of a shard directory.
#[derive(Debug, Clone, PartialEq)]
pub enum ShardProblem {
    /// `index.json` names it with a directory, a root or `..`; it was not read.
    OutsideDirectory,
    /// It cannot be read.
    Unreadable {
        /// The I/O error.
        error: String,
    },
    /// Its size differs from the index's.
    Size {
        /// Bytes on disk.
        found: u64,
        /// Bytes the index records.
        expected: u64,
    },
    /// Its hash differs from the index's.
    Hash {
        /// The algorithm.
        algorithm: HashAlgorithm,
        /// The digest of the bytes on disk.
        found: String,
        /// The digest the index records.
        expected: String,
    },
    /// A `.tar.gz` that does not decompress.
    NotGzip {
        /// The decoder's error.
        error: String,
    },
    /// A `.parquet` shard that does not read as the shards' schema.
    NotParquet {
        /// The reader's error.
        error: String,
    },
    /// Not a tar archive, or a broken entry in one.
    NotTar {
        /// The reader's error.
        error: String,
    },
    /// A member name without a field (`KEY.FIELD`).
    NoField {
        /// The member.
        member: String,
    },
    /// A member whose bytes do not decode as its field says.
    Member {
        /// The member.
        member: String,
        /// Why.
        error: String,
    },
    /// The members of one sample are not adjacent.
    NotAdjacent {
        /// The sample.
        key: String,
    },
    /// A sample without a field it must have.
    MissingField {
        /// The sample.
        key: String,
        /// The field (`left.png`, `right.png`, `json`).
        field: &'static str,
    },
    /// A sample holding one field twice (webdataset refuses such a sample: "duplicate file
    /// name in tar file").
    RepeatedField {
        /// The sample.
        key: String,
        /// The field.
        field: String,
        /// How many members carry it.
        count: usize,
    },
    /// A sample's record (`{shard}.samples.json`) does not match the shard.
    Record {
        /// The sample (empty when the records cannot be read).
        key: String,
        /// What is wrong.
        error: String,
    },
    /// The number of samples differs from the index's.
    Samples {
        /// Samples in the shard.
        found: usize,
        /// Samples the index records.
        expected: usize,
    },
    /// A member whose key the writer refuses: not a plain relative name (absolute, `..`,
    /// empty components, control characters) or with a dot.
    BadKey {
        /// The member.
        member: String,
        /// What is wrong with its key.
        reason: &'static str,
    },
    /// A member of another size than its sample's left image.
    MemberSize {
        /// The member.
        member: String,
        /// Its size (width, height).
        found: (usize, usize),
        /// The left image's.
        expected: (usize, usize),
    },
    /// Disparities a shard never holds: non-finite ones (the writer stores 0.0, with
    /// `valid.npy`, where there is no ground truth) or negative ones.
    DisparityValues {
        /// The member.
        member: String,
        /// Non-finite values.
        non_finite: usize,
        /// Negative values.
        negative: usize,
        /// The least negative value (0.0 when none is).
        least: f32,
    },
    /// `index.json` lists the shard more than once (it is checked once).
    ListedTwice {
        /// The position of its first listing in `shards`, from 0.
        first: usize,
        /// The position of this one.
        again: usize,
    },
    /// `index.json`'s sample total is not the sum of its shards' (the issue's shard is
    /// `index.json`).
    Total {
        /// The sum over its shards.
        found: usize,
        /// The total it records.
        expected: usize,
    },
    /// A sample key an earlier shard of the index holds too.
    KeyInTwoShards {
        /// The sample.
        key: String,
        /// The earlier shard.
        first: String,
    },
}

impl std::fmt::Display for ShardProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::OutsideDirectory => f.write_str(
                "index.json names a shard outside the shard directory (names must be plain \
                 file names); not read",
            ),
            Self::Unreadable { error } => f.write_str(error),
            Self::Size { found, expected } => {
                write!(f, "{found} bytes, index says {expected}")
            }
            Self::Hash {
                algorithm,
                found,
                expected,
            } => write!(
                f,
                "{} {found} does not match index.json's {expected}",
                algorithm.name()
            ),
            Self::NotGzip { error } => write!(f, "not gzip: {error}"),
            Self::NotTar { error } => write!(f, "not a tar: {error}"),
            Self::NotParquet { error } => write!(f, "not a goat-shards Parquet file: {error}"),
            Self::NoField { member } => write!(f, "member {member} has no field"),
            Self::Member { member, error } => write!(f, "{member}: {error}"),
            Self::NotAdjacent { key } => write!(f, "members of {key} are not adjacent"),
            Self::Record { key, error } => write!(f, "sample record {key}: {error}"),
            Self::MissingField { key, field } => write!(f, "sample {key} has no {field}"),
            Self::RepeatedField { key, field, count } => {
                write!(f, "sample {key} holds {field} {count} times")
            }
            Self::Samples { found, expected } => {
                write!(f, "{found} samples, index says {expected}")
            }
            Self::BadKey { member, reason } => {
                write!(
                    f,
                    "member {member:?}: its key cannot name shard members: {reason}"
                )
            }
            Self::MemberSize {
                member,
                found,
                expected,
            } => write!(
                f,
                "{member} is {}x{} but its sample's left image is {}x{}",
                found.0, found.1, expected.0, expected.1
            ),
            Self::DisparityValues {
                member,
                non_finite,
                negative,
                least,
            } => write!(
                f,
                "{member}: {non_finite} non-finite and {negative} negative disparities (the \
                 least {least}); shards hold finite disparities >= 0 (0.0 where there is no \
                 ground truth)"
            ),
            Self::ListedTwice { first, again } => write!(
                f,
                "index.json lists it twice (shards[{first}] and shards[{again}]); checked once"
            ),
            Self::Total { found, expected } => {
                write!(
                    f,
                    "index.json says {expected} samples, its shards hold {found}"
                )
            }
            Self::KeyInTwoShards { key, first } => {
                write!(f, "sample {key} is in {first} too")
            }
        }
    }
}

/// A problem and the shard it is in.
#[derive(Debug, Clone, PartialEq)]
pub struct ShardIssue {
    /// The shard's file name, as `index.json` gives it.
    pub shard: String,
    /// What is wrong.
    pub problem: ShardProblem,
}

impl std::fmt::Display for ShardIssue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.shard, self.problem)
    }
}

/// Checks a shard directory: every shard of `index.json` exists with its size and SHA-256, every
/// sample has its images and metadata, every member decodes. Returns the index and every
/// problem found, shard by shard.
pub fn verify(dir: &Path) -> Result<(Index, Vec<ShardIssue>)> {
    let index: Index =
        serde_json::from_slice(&read_file(&dir.join("index.json"))?).map_err(|e| {
            Error::decode("shard", format!("index.json: {e}")).at(&dir.join("index.json"))
        })?;
    // A shard listed twice would be read twice (its samples seen twice): reported, checked
    // once.
    let mut first_at: std::collections::HashMap<&str, usize> = std::collections::HashMap::new();
    let mut twice = Vec::new();
    let mut once = Vec::new();
    for (again, s) in index.shards.iter().enumerate() {
        match first_at.get(s.name.as_str()) {
            Some(&first) => twice.push(ShardIssue {
                shard: s.name.clone(),
                problem: ShardProblem::ListedTwice { first, again },
            }),
            None => {
                first_at.insert(&s.name, again);
                once.push(s);
            }
        }
    }
    let checked: Vec<(Vec<ShardProblem>, Vec<String>)> = once
        .par_iter()
        .map(|s| verify_shard(dir, s, index.hash_algorithm))
        .collect();
    let mut issues = Vec::new();
    let mut holder: std::collections::HashMap<String, &str> = std::collections::HashMap::new();
    for (s, (problems, keys)) in once.iter().zip(checked) {
        let issue = |problem| ShardIssue {
            shard: s.name.clone(),
            problem,
        };
        issues.extend(problems.into_iter().map(issue));
        for key in keys {
            match holder.get(&key) {
                Some(first) => issues.push(issue(ShardProblem::KeyInTwoShards {
                    key,
                    first: first.to_string(),
                })),
                None => {
                    holder.insert(key, &s.name);
                }
            }
        }
    }
    issues.extend(twice);
    // Saturating: a hand-edited count must not overflow the sum.
    let found: usize = once.iter().fold(0usize, |n, s| n.saturating_add(s.samples));
    if found != index.samples {
        issues.push(ShardIssue {
            shard: "index.json".into(),
            problem: ShardProblem::Total {
                found,
                expected: index.samples,
            },
        });
    }
    Ok((index, issues))
}

/// The bytes of shard `s` as a tar (decompressed when gzipped), with the problems of the file
/// itself; `None` when it cannot be read as a tar at all.
fn shard_tar(
    dir: &Path,
    s: &IndexEntry,
    algorithm: HashAlgorithm,
    out: &mut Vec<ShardProblem>,
) -> Option<Vec<u8>> {
    // index.json is input: a name with a directory, a root or `..` would make verify read a
    // file outside the shard directory, so it is refused unread.
    if !is_plain_relative(Path::new(&s.name)) || s.name.contains('/') {
        out.push(ShardProblem::OutsideDirectory);
        return None;
    }
    // Only a regular file of the size the index records is read (a FIFO, a device or a file
    // of another size is reported from its metadata).
    let read = crate::io::InputFile::open(&dir.join(&s.name)).and_then(|mut f| {
        if f.len() != s.bytes {
            return Ok(Err(f.len()));
        }
        let mut b = Vec::new();
        f.read_rest(&mut b)?;
        Ok(Ok(b))
    });
    let bytes = match read {
        Ok(Ok(b)) => b,
        Ok(Err(found)) => {
            out.push(ShardProblem::Size {
                found,
                expected: s.bytes,
            });
            return None;
        }
        Err(e) => {
            out.push(ShardProblem::Unreadable {
                error: e.to_string(),
            });
            return None;
        }
    };
    let found = algorithm.digest(&bytes);
    if found != s.hash {
        out.push(ShardProblem::Hash {
            algorithm,
            found: found.unwrap_or_default(),
            expected: s.hash.clone().unwrap_or_default(),
        });
    }
    if !s.name.ends_with(".gz") {
        return Some(bytes);
    }
    // Decompressed within the allocation limit: a small gzip bomb must not take the memory.
    let limit = Limits::default().max_alloc;
    let mut d = Vec::new();
    // Every gzip member, as `tar xzf` and Python's `tarfile` read them: members hidden after
    // the first are checked like the rest.
    let mut gz = std::io::Read::take(
        flate2::read::MultiGzDecoder::new(bytes.as_slice()),
        limit + 1,
    );
    match std::io::Read::read_to_end(&mut gz, &mut d) {
        Ok(_) if d.len() as u64 > limit => {
            out.push(ShardProblem::NotGzip {
                error: format!("decompresses to more than {limit} bytes, the allocation limit"),
            });
            None
        }
        Ok(_) => Some(d),
        Err(e) => {
            out.push(ShardProblem::NotGzip {
                error: e.to_string(),
            });
            None
        }
    }
}

/// A sample as its tar holds it: key, then its members (field, data offset, length).
type TarSample = (String, Vec<(String, u64, u64)>);

/// The samples of a shard as its tar holds them.
type TarSamples = [TarSample];

/// Checks a shard's sample records (`{shard}.samples.json`) against what its tar holds: the same
/// samples in the same order, each member at the offset and of the length recorded (offsets
/// `null` in a `.tar.gz`, present otherwise), each sample's hash by the index's algorithm.
fn verify_records(
    dir: &Path,
    (listing, shard, gz): (&str, &str, bool),
    (tar, samples): (&[u8], &TarSamples),
    algorithm: HashAlgorithm,
    out: &mut Vec<ShardProblem>,
) {
    let bad = |key: &str, error: String| ShardProblem::Record {
        key: key.to_string(),
        error,
    };
    if !is_plain_relative(Path::new(listing)) || listing.contains('/') {
        out.push(ShardProblem::OutsideDirectory);
        return;
    }
    let path = dir.join(listing);
    let parsed = crate::io::InputFile::open(&path)
        .and_then(|mut f| {
            let mut b = Vec::new();
            f.read_rest(&mut b)?;
            Ok(b)
        })
        .and_then(|b| {
            serde_json::from_slice::<SampleListing>(&b)
                .map_err(|e| Error::decode("shard", e.to_string()).at(&path))
        });
    let listing = match parsed {
        Ok(l) => l,
        Err(e) => {
            out.push(bad("", e.to_string()));
            return;
        }
    };
    if listing.shard != shard {
        out.push(bad(
            "",
            format!("names shard {:?}, not {shard:?}", listing.shard),
        ));
    }
    if listing.hash_algorithm != algorithm {
        out.push(bad(
            "",
            format!(
                "hash algorithm {} is not index.json's {}",
                listing.hash_algorithm.name(),
                algorithm.name()
            ),
        ));
    }
    if listing.samples.len() != samples.len() {
        out.push(bad(
            "",
            format!(
                "{} records for {} samples in the shard",
                listing.samples.len(),
                samples.len()
            ),
        ));
    }
    for (r, (key, members)) in listing.samples.iter().zip(samples) {
        if r.key != *key {
            out.push(bad(&r.key, format!("the shard has {key:?} in its place")));
            continue;
        }
        let recorded: Vec<(&str, Option<u64>, u64)> = r
            .members
            .iter()
            .map(|(f, o, n)| (f.as_str(), *o, *n))
            .collect();
        let actual: Vec<(&str, Option<u64>, u64)> = members
            .iter()
            .map(|(f, o, n)| (f.as_str(), (!gz).then_some(*o), *n))
            .collect();
        if recorded != actual {
            out.push(bad(
                &r.key,
                format!("members {recorded:?} but the shard has {actual:?}"),
            ));
            continue;
        }
        // The sample's own range holds its members (what a reader of the range needs).
        let span = r.offset.zip(r.size).map(|(o, n)| (o, o.saturating_add(n)));
        let inside = match span {
            Some((a, b)) => members.iter().all(|(_, o, n)| *o >= a && o + n <= b),
            None => gz,
        };
        if !inside {
            out.push(bad(
                &r.key,
                format!("its range {span:?} does not hold its members"),
            ));
        }
        let data = members.iter().map(|(f, o, n)| {
            let (o, n) = (*o as usize, *n as usize);
            (format!("{key}.{f}"), &tar[o..o + n])
        });
        let data: Vec<(String, &[u8])> = data.collect();
        let h = hash::sample_hash(algorithm, data.iter().map(|(n, d)| (n.as_str(), *d)));
        if h != r.hash {
            out.push(bad(&r.key, "its hash does not match its members".into()));
        }
    }
}

/// What [`check_member`] learns from a member that decodes.
#[derive(Debug, Default)]
struct MemberInfo {
    /// Its size (width, height), for images and arrays.
    size: Option<(usize, usize)>,
    /// For a disparity with values a shard never holds: non-finite ones, negative ones, the
    /// least.
    bad_values: Option<(usize, usize, f32)>,
}

/// Whether a member's bytes decode as its field says, and its size.
fn check_member(
    field: &str,
    data: &[u8],
    limits: &Limits,
) -> std::result::Result<MemberInfo, String> {
    let sized = |w: usize, h: usize| MemberInfo {
        size: Some((w, h)),
        bad_values: None,
    };
    match field {
        "left.png" | "right.png" => formats::image::decode(data, limits)
            .map(|i| sized(i.width() as usize, i.height() as usize))
            .map_err(|e| e.to_string()),
        "disp.npy" | "disp_right.npy" => npy::decode_disparity(data, limits)
            .map(|d| {
                // Decoding made NaN and -inf invalid (+inf): any non-finite value counts.
                let non_finite = d.data().iter().filter(|v| !v.is_finite()).count();
                let (negative, least) = negatives(d.data());
                MemberInfo {
                    bad_values: (non_finite + negative > 0)
                        .then_some((non_finite, negative, least)),
                    ..sized(d.width(), d.height())
                }
            })
            .map_err(|e| e.to_string()),
        "occ.npy" | "occ_right.npy" | "valid.npy" => npy::decode_mask(data, limits)
            .map(|m| sized(m.width(), m.height()))
            .map_err(|e| e.to_string()),
        "json" => serde_json::from_slice::<Value>(data)
            .map(|_| MemberInfo::default())
            .map_err(|e| e.to_string()),
        other => Err(format!("unknown field {other:?}")),
    }
}

/// Checks one member of sample `key` as [`check_member`] does, recording its size in `sizes`
/// and its problems in `out`.
fn check_one_member(
    (key, field, data): (&str, &str, &[u8]),
    limits: &Limits,
    sizes: &mut Vec<MemberSizeOf>,
    out: &mut Vec<ShardProblem>,
) {
    let member = format!("{key}.{field}");
    match check_member(field, data, limits) {
        Err(error) => out.push(ShardProblem::Member { member, error }),
        Ok(info) => {
            if let Some((non_finite, negative, least)) = info.bad_values {
                out.push(ShardProblem::DisparityValues {
                    member: member.clone(),
                    non_finite,
                    negative,
                    least,
                });
            }
            if let Some(size) = info.size {
                sizes.push((key.to_string(), field.to_string(), size));
            }
        }
    }
}

/// A member's sample key, field and size.
type MemberSizeOf = (String, String, (usize, usize));

/// Every member of a sample has its left image's size (the writer refuses any other).
fn check_member_sizes(sizes: &[MemberSizeOf], out: &mut Vec<ShardProblem>) {
    let left: std::collections::HashMap<&str, (usize, usize)> = sizes
        .iter()
        .filter(|(_, f, _)| f == "left.png")
        .map(|(k, _, s)| (k.as_str(), *s))
        .collect();
    for (key, field, size) in sizes {
        match left.get(key.as_str()) {
            Some(want) if field != "left.png" && size != want => {
                out.push(ShardProblem::MemberSize {
                    member: format!("{key}.{field}"),
                    found: *size,
                    expected: *want,
                })
            }
            _ => {}
        }
    }
}

/// Why the key of a member read from a shard is one the writer would never write: one that
/// cannot name members ([`key_invalid`]), or one with a dot (the writer replaces them).
fn shard_key_invalid(key: &str) -> Option<&'static str> {
    key_invalid(key).or_else(|| {
        key.contains('.')
            .then_some("it has a dot (the writer replaces them: webdataset keys have none)")
    })
}

/// Checks one shard; returns its problems and its samples' keys.
fn verify_shard(
    dir: &Path,
    s: &IndexEntry,
    algorithm: HashAlgorithm,
) -> (Vec<ShardProblem>, Vec<String>) {
    let mut out = Vec::new();
    let Some(tar_bytes) = shard_tar(dir, s, algorithm, &mut out) else {
        return (out, Vec::new());
    };
    if s.name.ends_with(".parquet") {
        return match parquet_samples(&dir.join(&s.name), &mut out) {
            Some((buf, samples)) => check_samples(dir, s, algorithm, (&buf, samples), out),
            None => (out, Vec::new()),
        };
    }
    let mut archive = tar::Archive::new(tar_bytes.as_slice());
    let entries = match archive.entries() {
        Ok(e) => e,
        Err(e) => {
            out.push(ShardProblem::NotTar {
                error: e.to_string(),
            });
            return (out, Vec::new());
        }
    };
    let limits = Limits::default();
    // Per sample: its key and its members (field, data offset in the tar, length).
    let mut samples: Vec<TarSample> = Vec::new();
    let mut sizes = Vec::new();
    for entry in entries {
        let mut entry = match entry {
            Ok(e) => e,
            Err(e) => {
                out.push(ShardProblem::NotTar {
                    error: format!("broken tar entry: {e}"),
                });
                break;
            }
        };
        let name = entry
            .path()
            .map(|p| p.to_string_lossy().into_owned())
            .unwrap_or_default();
        let (dirpart, file) = name
            .rsplit_once('/')
            .map_or(("", name.as_str()), |(a, b)| (a, b));
        let Some((stem, field)) = file.split_once('.') else {
            out.push(ShardProblem::NoField { member: name });
            continue;
        };
        let key = if dirpart.is_empty() {
            stem.to_string()
        } else {
            format!("{dirpart}/{stem}")
        };
        if let Some(reason) = shard_key_invalid(&key) {
            out.push(ShardProblem::BadKey {
                member: name.clone(),
                reason,
            });
        }
        let position = entry.raw_file_position();
        let mut data = Vec::new();
        let kind = entry.header().entry_type();
        if !kind.is_file() {
            // The writer writes regular members only (a link or directory carries no data).
            out.push(ShardProblem::Member {
                member: name.clone(),
                error: format!("a {kind:?} entry, not a regular file"),
            });
        } else if let Err(e) = std::io::Read::read_to_end(&mut entry, &mut data) {
            out.push(ShardProblem::Member {
                member: name.clone(),
                error: e.to_string(),
            });
        } else {
            check_one_member((&key, field, &data), &limits, &mut sizes, &mut out);
        }
        let member = (field.to_string(), position, data.len() as u64);
        match samples.last_mut() {
            Some((k, fields)) if *k == key => fields.push(member),
            _ => {
                if samples.iter().any(|(k, _)| *k == key) {
                    out.push(ShardProblem::NotAdjacent { key: key.clone() });
                }
                samples.push((key, vec![member]));
            }
        }
    }
    check_member_sizes(&sizes, &mut out);
    check_samples(dir, s, algorithm, (&tar_bytes, samples), out)
}

/// A Parquet shard's rows as [`verify_shard`] checks a tar's samples: their members laid end
/// to end in one buffer (at offsets in it), each member decoded as its field says.
fn parquet_samples(path: &Path, out: &mut Vec<ShardProblem>) -> Option<(Vec<u8>, Vec<TarSample>)> {
    let rows = match parquet::read_members(path) {
        Ok(r) => r,
        Err(e) => {
            out.push(ShardProblem::NotParquet {
                error: e.to_string(),
            });
            return None;
        }
    };
    let limits = Limits::default();
    let (mut buf, mut samples, mut sizes) = (Vec::new(), Vec::new(), Vec::new());
    for (key, members) in rows {
        if let Some(reason) = shard_key_invalid(&key) {
            out.push(ShardProblem::BadKey {
                member: key.clone(),
                reason,
            });
        }
        let mut fields = Vec::with_capacity(members.len());
        for (field, data) in members {
            check_one_member((&key, &field, &data), &limits, &mut sizes, out);
            fields.push((field, buf.len() as u64, data.len() as u64));
            buf.extend_from_slice(&data);
        }
        if samples.iter().any(|(k, _): &TarSample| *k == key) {
            out.push(ShardProblem::NotAdjacent { key: key.clone() });
        }
        samples.push((key, fields));
    }
    check_member_sizes(&sizes, out);
    Some((buf, samples))
}

/// The checks of a shard's samples once read (from a tar, or a Parquet file's rows laid out in
/// `data`): their records, their required fields, their count. Returns the problems and the
/// samples' keys.
fn check_samples(
    dir: &Path,
    s: &IndexEntry,
    algorithm: HashAlgorithm,
    (data, samples): (&[u8], Vec<TarSample>),
    mut out: Vec<ShardProblem>,
) -> (Vec<ShardProblem>, Vec<String>) {
    if let Some(listing) = &s.samples_file {
        // Offsets are recorded for plain tars only (a .tar.gz or Parquet is not read from one).
        let no_offsets = s.name.ends_with(".gz") || s.name.ends_with(".parquet");
        verify_records(
            dir,
            (listing, &s.name, no_offsets),
            (data, &samples),
            algorithm,
            &mut out,
        );
    }
    for (k, fields) in &samples {
        let mut seen: std::collections::BTreeMap<&str, usize> = Default::default();
        for (f, _, _) in fields {
            *seen.entry(f.as_str()).or_default() += 1;
        }
        for (field, count) in seen.into_iter().filter(|(_, n)| *n > 1) {
            out.push(ShardProblem::RepeatedField {
                key: k.clone(),
                field: field.to_string(),
                count,
            });
        }
        for field in ["left.png", "right.png", "json"] {
            if !fields.iter().any(|(f, _, _)| f == field) {
                out.push(ShardProblem::MissingField {
                    key: k.clone(),
                    field,
                });
            }
        }
    }
    if samples.len() != s.samples {
        out.push(ShardProblem::Samples {
            found: samples.len(),
            expected: s.samples,
        });
    }
    (out, samples.into_iter().map(|(k, _)| k).collect())
}
