//! `index.json`: the [`Index`] of a complete set, which [`merge`] builds from the stats files
//! once every shard is what its stats file records (`goat-shards merge`, and a one-worker
//! `write`), and which `goat-shards ls` lists.

use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::hash::{self, HashAlgorithm};
use super::layout::{CARD_FILE, INDEX_FILE, SAMPLES_SUFFIX, STATS_SUFFIX};
use super::plan::{check_prefix, shard_name, stats_name};
use super::set;
use super::write::{read_stats, ShardStats};
use crate::error::{Error, Result};
use crate::io::write_atomic;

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
        let path = dir.join(INDEX_FILE);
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
    if !expected.contains(&s.shard) || s.samples_file != format!("{}{SAMPLES_SUFFIX}", s.shard) {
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
pub(super) fn merge_checked(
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
    // Why the directory gets no index.
    let refuse = |why: String| Err(Error::config("shard", why).at(out));
    let Some(first) = stats.first() else {
        return refuse(format!("no {prefix}-*{STATS_SUFFIX} file"));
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
        return refuse(format!(
            "{} was written with other inputs or options than {against}",
            s.shard
        ));
    }
    let have: std::collections::HashSet<usize> = stats.iter().map(|s| s.index).collect();
    let missing: Vec<String> = (0..plan_shards)
        .filter(|i| !have.contains(i))
        .map(|i| format!("{prefix}-{i:06}"))
        .collect();
    if !missing.is_empty() {
        let n = missing.len();
        return refuse(format!(
            "{n} of {plan_shards} shards are not complete: {}",
            missing.join(", ")
        ));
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
        return refuse(format!(
            "index.json not written: shards are not what their stats files record: {}",
            problems.join("; ")
        ));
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
    let readme = out.join(CARD_FILE);
    if card && readme.exists() && !super::parquet::is_own_card(&readme) {
        return Err(Error::config(
            "shard",
            "exists and is not a dataset card goat-shards wrote: nothing was indexed (move it \
             away to get the card the Hub reads, or write the shards to another --out)",
        )
        .with_problem(crate::error::Problem::NotOurs)
        .at(&readme));
    }
    write_atomic(
        &out.join(INDEX_FILE),
        &serde_json::to_vec_pretty(&index).expect("serialisable"),
    )?;
    if card {
        write_atomic(&readme, super::parquet::dataset_card(&index).as_bytes())?;
    }
    Ok(index)
}
