//! Writing shards ([`write_shards`]): each tar (or tar.gz, or Parquet file) built in parallel,
//! hashed while written and renamed into place, then its sample records
//! (`{shard}.samples.json`) and its stats file, which marks it complete, so a rerun skips
//! complete shards and a killed run resumes.

use std::io::{BufWriter, Write};
use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use super::hash::{self, HashAlgorithm, HashingWriter};
use super::index::merge_checked;
use super::layout::{CARD_FILE, SAMPLES_SUFFIX};
use super::plan::{
    check_plan_size, check_prefix, file_name, key_problems, plan, sample_key, stats_name,
    KeyProblem, Plan, Planned, ShardFormat, ShardOptions,
};
use super::sample::{build_sample, Members};
use super::set;
use crate::batch::Progress;
use crate::error::{Error, Result};
use crate::manifest::Entry;
use crate::paths::{InputRoot, OutDir};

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
    let samples_file = format!("{name}{SAMPLES_SUFFIX}");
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
            super::parquet::write(sink, samples, build, opts.hash).map_err(|e| e.at(tmp))?;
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
    if opts.format == ShardFormat::Parquet && !cfg!(feature = "parquet") {
        return Err(Error::feature_disabled("shard", "parquet"));
    }
    if opts.gzip && opts.format == ShardFormat::Parquet {
        return Err(Error::config(
            "shard",
            "gzip is for tar shards (--gzip); Parquet shards compress their columns themselves",
        ));
    }
    check_prefix(&opts.prefix)?;
    // The dataset card of a Parquet set is written by the merge; a README.md of the user's in
    // --out refuses the run before any shard is written, not after.
    let readme = out.join(CARD_FILE);
    if opts.format == ShardFormat::Parquet
        && readme.exists()
        && !super::parquet::is_own_card(&readme)
    {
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
