//! What goes in which shard: the run's [`ShardOptions`], the [`Plan`] (a pure function of the
//! manifest, the file sizes it names and the options), and the names of shards, stats files and
//! samples, with the keys that cannot name members ([`key_problems`]).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::layout::STATS_SUFFIX;
use super::HashAlgorithm;
use crate::augment::Pipeline;
use crate::batch::WorkerShare;
use crate::error::{Error, Result};
use crate::manifest::Entry;
use crate::occlusion::Convention;
use crate::Limits;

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

/// The defaults `goat-shards write` has: `shard-NNNNNN.tar` shards of at most 1,000 samples, one
/// copy each, no augmentation, seed 0, STTR's masks, BLAKE3, the whole run in one process.
impl Default for ShardOptions {
    fn default() -> Self {
        Self {
            prefix: "shard".into(),
            max_samples: 1000,
            max_bytes: None,
            pipeline: None,
            copies: 1,
            seed: 0,
            convention: Convention::Sttr,
            gzip: false,
            format: ShardFormat::default(),
            hash: HashAlgorithm::default(),
            share: WorkerShare::default(),
            overwrite: false,
            allow_outside_root: false,
            hold_before_rename: None,
        }
    }
}

/// What a shard file is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShardFormat {
    /// WebDataset: a tar of `KEY.FIELD` members (`.tar`, or `.tar.gz` with `gzip`).
    #[default]
    Webdataset,
    /// Parquet for Hugging Face `datasets` ([`parquet`](super::parquet)): one row per sample,
    /// the same bytes.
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
    format!("{prefix}-{index:06}{STATS_SUFFIX}")
}

/// The file name of shard `index` of a run with `opts`.
pub(super) fn file_name(opts: &ShardOptions, index: usize) -> String {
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

pub(super) fn key_invalid(key: &str) -> Option<&'static str> {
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

/// Refuses a prefix that is not a plain file name (shards live in the directory itself).
pub(super) fn check_prefix(prefix: &str) -> Result<()> {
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
