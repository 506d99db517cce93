//! One shard set per output directory and prefix: the plan record, and the locks that keep a
//! directory from ever holding shards of two plans (`docs/shards.md`, "One set per directory").
//!
//! Before it writes anything, `goat-shards write` records its plan in `{prefix}.plan.json`: the
//! parameters hash its stats files carry, a hash of which sample goes to which shard, the
//! samples of each shard, and the options in words. A later run, or another worker, whose plan
//! differs is refused before any shard byte is written. With `--overwrite` it replaces the set
//! instead: `index.json` goes first (no index names shards that are about to go), then the stats
//! files (nothing counts complete any more), the shards, their sample records and the
//! temporaries of dead runs; only then is the new plan recorded and the first new shard
//! written. A reader listing `{prefix}-*.tar` meanwhile sees part or all of one set, never
//! shards of two, and never one sample twice.
//!
//! Two lock files under `.goat-locks/` make this safe between processes:
//! `goat-shards-{prefix}.plan.lock`, held exclusively while a process compares and writes the
//! record (briefly), and `goat-shards-{prefix}.set.lock`, held shared by every writer and merge
//! of the set for as long as it runs. Replacing the set needs the set lock exclusively, so it is
//! refused while any other process works on the set.

use std::collections::BTreeSet;
use std::fs::File;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::layout::{CARD_FILE, INDEX_FILE, PLAN_SUFFIX, SAMPLES_SUFFIX, STATS_SUFFIX};
use super::write::read_stats;
use super::{HashAlgorithm, Index, Plan};
use crate::error::{Error, Result};
use crate::paths::{OutDir, LOCK_DIR};

/// What `{prefix}.plan.json` records of a shard set's plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanRecord {
    /// The parameters hash every stats file of the set carries (inputs and options).
    pub params: String,
    /// BLAKE3 of the plan itself: which sample (entry, copy) goes to which shard, in order.
    pub layout: String,
    /// The samples planned in each shard (a shard's written samples plus its failures).
    pub shard_samples: Vec<usize>,
    /// The inputs and options in words, to say what differs when a plan is refused.
    pub options: Value,
}

impl PlanRecord {
    /// The record of `plan`, made with parameters hash `params` and `options` (in words).
    pub fn new(plan: &Plan, params: String, options: Value) -> Self {
        let mut h = HashAlgorithm::Blake3.hasher();
        for shard in &plan.shards {
            h.update(&(shard.len() as u64).to_le_bytes());
            for p in shard {
                h.update(&(p.entry as u64).to_le_bytes());
                h.update(&(p.copy as u64).to_le_bytes());
            }
        }
        Self {
            params,
            layout: h.finish().unwrap_or_default(),
            shard_samples: plan.shards.iter().map(Vec::len).collect(),
            options,
        }
    }

    /// Shards in the plan.
    pub fn shards(&self) -> usize {
        self.shard_samples.len()
    }

    /// Samples in the plan.
    pub fn samples(&self) -> usize {
        self.shard_samples
            .iter()
            .fold(0usize, |n, &s| n.saturating_add(s))
    }

    /// Whether a run planning `other` may work on the set this records.
    pub fn same_plan(&self, other: &PlanRecord) -> bool {
        self.params == other.params && self.layout == other.layout
    }

    /// What differs in `run` (a run's plan) from this recorded one, in words.
    fn differences(&self, run: &PlanRecord) -> String {
        let mut d = Vec::new();
        if let (Some(a), Some(b)) = (self.options.as_object(), run.options.as_object()) {
            let keys: BTreeSet<&String> = a.keys().chain(b.keys()).collect();
            for k in keys {
                let (x, y) = (
                    a.get(k).unwrap_or(&Value::Null),
                    b.get(k).unwrap_or(&Value::Null),
                );
                if x != y {
                    d.push(format!("{k} {x} there, {y} in this run"));
                }
            }
        }
        if d.is_empty() {
            d.push(
                "the same options, but the source files' sizes now put other samples together \
                 (--max-bytes plans from them)"
                    .into(),
            );
        }
        d.join("; ")
    }
}

/// The file name of `prefix`'s plan record.
pub fn record_name(prefix: &str) -> String {
    format!("{prefix}{PLAN_SUFFIX}")
}

/// Reads `prefix`'s plan record in `dir`, if there is one.
pub fn read_record(dir: &Path, prefix: &str) -> Result<Option<PlanRecord>> {
    let path = dir.join(record_name(prefix));
    match std::fs::symlink_metadata(&path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(Error::io(&path, e)),
        Ok(m) if !m.is_file() => {
            return Err(Error::config("shard", "the plan record is not a regular file").at(&path))
        }
        Ok(_) => {}
    }
    let text = crate::io::read_text(&path)?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| Error::decode("shard", format!("plan record: {e}")).at(&path))
}

/// The part a file plays in `prefix`'s set, by its name, in the order a replacement removes
/// them; `None` for any other file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Part {
    /// `{prefix}-NNNNNN.stats.json`.
    Stats,
    /// `{prefix}-NNNNNN.tar`, `.tar.gz` or `.parquet`.
    Shard,
    /// `{shard}.samples.json`.
    Records,
    /// `.{one of those}.goat-shards-I-of-N.PID.N.tmp`, left by a dead run.
    Temporary,
}

fn part(prefix: &str, name: &str) -> Option<Part> {
    if let Some(rest) = name.strip_prefix('.') {
        let (file, _) = rest.split_once(".goat-shards-")?;
        return (rest.ends_with(".tmp") && part(prefix, file).is_some()).then_some(Part::Temporary);
    }
    let rest = name.strip_prefix(prefix)?.strip_prefix('-')?;
    let digits = rest.bytes().take_while(u8::is_ascii_digit).count();
    if digits < 6 {
        return None;
    }
    let shard = |ext: &str| matches!(ext, ".tar" | ".tar.gz" | ".parquet");
    match &rest[digits..] {
        STATS_SUFFIX => Some(Part::Stats),
        ext if shard(ext) => Some(Part::Shard),
        ext if ext.strip_suffix(SAMPLES_SUFFIX).is_some_and(shard) => Some(Part::Records),
        _ => None,
    }
}

/// Whether `name` is the name of a stats file of `prefix`'s set (`{prefix}-NNNNNN.stats.json`).
pub(crate) fn is_stats(prefix: &str, name: &str) -> bool {
    part(prefix, name) == Some(Part::Stats)
}

/// The files of `prefix`'s set in `dir`, with their parts, sorted.
fn set_files(dir: &Path, prefix: &str) -> Result<Vec<(Part, String)>> {
    let mut files = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let e = e.map_err(|e| Error::io(dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(p) = part(prefix, &name) {
            files.push((p, name));
        }
    }
    files.sort();
    Ok(files)
}

/// Whether `index.json` in `dir` lists shards of `prefix`, and any of them Parquet.
fn index_of(dir: &Path, prefix: &str) -> Option<(Index, bool)> {
    let index = Index::read(dir).ok()?;
    let ours = index
        .shards
        .iter()
        .any(|s| part(prefix, &s.name) == Some(Part::Shard));
    let parquet = index.shards.iter().any(|s| s.name.ends_with(".parquet"));
    ours.then_some((index, parquet))
}

/// What `dir` holds of `prefix` compared with the run's plan.
enum Recorded {
    /// The run's plan, or nothing yet; `write` when the record is still to be written (a new
    /// directory, or a set written before plan records whose stats files agree).
    Same { write: bool },
    /// Another plan, in words.
    Other(String),
}

fn recorded(dir: &Path, prefix: &str, run: &PlanRecord) -> Recorded {
    match read_record(dir, prefix) {
        Ok(Some(r)) if r.same_plan(run) => Recorded::Same { write: false },
        Ok(Some(r)) => Recorded::Other(format!(
            "{} records {} shards of {} samples, this run plans {} of {}: {}",
            record_name(prefix),
            r.shards(),
            r.samples(),
            run.shards(),
            run.samples(),
            r.differences(run)
        )),
        Err(e) => Recorded::Other(format!("its plan record cannot be read ({e})")),
        Ok(None) => unrecorded(dir, prefix, run),
    }
}

/// A set without a plan record (written before there were any): judged by its stats files,
/// its index, and whether shards are there at all.
fn unrecorded(dir: &Path, prefix: &str, run: &PlanRecord) -> Recorded {
    let Ok(files) = set_files(dir, prefix) else {
        return Recorded::Same { write: true };
    };
    let mut stats = 0;
    for (p, name) in &files {
        if *p != Part::Stats {
            continue;
        }
        stats += 1;
        match read_stats(&dir.join(name)) {
            Some(s) if s.params == run.params && s.plan_shards == run.shards() => {}
            Some(s) => {
                return Recorded::Other(format!(
                    "{name} is of a plan of {} shards with parameters {}, this run plans {} \
                     with {}",
                    s.plan_shards,
                    s.params,
                    run.shards(),
                    run.params
                ))
            }
            None => return Recorded::Other(format!("{name} cannot be read")),
        }
    }
    if let Some((index, _)) = index_of(dir, prefix) {
        if index.params != run.params {
            return Recorded::Other(format!(
                "index.json lists shards of parameters {}, this run's are {}",
                index.params, run.params
            ));
        }
    }
    if stats == 0 && files.iter().any(|(p, _)| *p == Part::Shard) {
        return Recorded::Other(format!(
            "{prefix} shards are there without a plan record or stats files"
        ));
    }
    Recorded::Same { write: true }
}

/// The shared hold on a shard set: while it lives, no other process replaces the set.
#[derive(Debug)]
pub struct SetLock {
    _file: File,
}

/// Opens lock file `goat-shards-{prefix}.{what}.lock` under `dir/.goat-locks/`, refusing a
/// symbolic link in its place (it is never written through one).
fn open_lock(dir: &Path, prefix: &str, what: &str) -> Result<(PathBuf, File)> {
    let locks = dir.join(LOCK_DIR);
    match std::fs::symlink_metadata(&locks) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => {
            return Err(Error::config("shard", "is not a directory (a symlink?)").at(&locks));
        }
        Err(_) => match std::fs::create_dir(&locks) {
            Err(e) if e.kind() != std::io::ErrorKind::AlreadyExists => {
                return Err(Error::io(&locks, e))
            }
            _ => {}
        },
    }
    let path = locks.join(format!("goat-shards-{prefix}.{what}.lock"));
    if std::fs::symlink_metadata(&path).is_ok_and(|m| !m.is_file()) {
        return Err(Error::config("shard", "a lock file must be a regular file").at(&path));
    }
    let file = crate::io::open_lock_file(&path)?;
    Ok((path, file))
}

/// Runs `f` while holding `prefix`'s plan lock in `dir` (exclusive, waited for: others hold it
/// only while they compare or replace).
fn with_plan_lock<T>(dir: &Path, prefix: &str, f: impl FnOnce() -> Result<T>) -> Result<T> {
    let (path, lock) = open_lock(dir, prefix, "plan")?;
    lock.lock().map_err(|e| Error::io(&path, e))?;
    let r = f();
    let _ = lock.unlock();
    r
}

/// Takes the set lock shared. Only a replacement holds it exclusively, and only while it holds
/// the plan lock, which the caller holds: so it is free.
fn hold_shared(path: &Path, file: &File) -> Result<()> {
    match file.try_lock_shared() {
        Ok(()) => Ok(()),
        Err(std::fs::TryLockError::WouldBlock) => Err(Error::config(
            "shard",
            "the shard set is being replaced by another process; run again when it is done",
        )
        .at(path)),
        Err(std::fs::TryLockError::Error(e)) => Err(Error::io(path, e)),
    }
}

/// Claims `out` for a writer of `run`'s plan under `prefix`, before it writes any shard: the
/// recorded plan must be the same (it is recorded when there is none yet), or, with
/// `overwrite`, the recorded set is replaced (removed, and `run` recorded) when no other
/// process works on it. Refused otherwise, saying what differs.
pub fn claim(out: &OutDir, prefix: &str, run: &PlanRecord, overwrite: bool) -> Result<SetLock> {
    let dir = out.path();
    with_plan_lock(dir, prefix, || {
        let (set_path, set) = open_lock(dir, prefix, "set")?;
        let record = |out: &OutDir| {
            out.write(
                Path::new(&record_name(prefix)),
                &serde_json::to_vec_pretty(run).expect("serialisable"),
            )
        };
        match recorded(dir, prefix, run) {
            Recorded::Same { write } => {
                hold_shared(&set_path, &set)?;
                if write {
                    record(out)?;
                }
            }
            Recorded::Other(what) if !overwrite => {
                return Err(Error::config(
                    "shard",
                    format!(
                        "--out holds a shard set of another plan ({what}); refused before \
                         anything is written: pass --overwrite to replace that set, or write to \
                         another --out"
                    ),
                )
                .at(dir))
            }
            Recorded::Other(what) => {
                if !crate::io::try_lock(&set, &set_path)? {
                    return Err(Error::config(
                        "shard",
                        format!(
                            "--overwrite cannot replace the shard set of another plan ({what}) \
                             while another goat-shards process works on it (lock {} is held)",
                            set_path.display()
                        ),
                    )
                    .at(dir));
                }
                remove_set(dir, prefix)?;
                record(out)?;
                set.unlock().map_err(|e| Error::io(&set_path, e))?;
                hold_shared(&set_path, &set)?;
            }
        }
        Ok(SetLock { _file: set })
    })
}

/// Holds `prefix`'s set in `dir` for a merge (so that no writer replaces it meanwhile).
pub fn hold(dir: &Path, prefix: &str) -> Result<SetLock> {
    with_plan_lock(dir, prefix, || {
        let (path, set) = open_lock(dir, prefix, "set")?;
        hold_shared(&path, &set)?;
        Ok(SetLock { _file: set })
    })
}

/// Removes `prefix`'s set from `dir`: `index.json` (and the Parquet dataset card merge wrote
/// beside it) when it lists the set's shards, then the stats files, shards, sample records and
/// temporaries. The caller holds the set lock exclusively, so no live process owns any of them.
fn remove_set(dir: &Path, prefix: &str) -> Result<()> {
    let remove = |p: PathBuf| match std::fs::remove_file(&p) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::io(&p, e)),
        _ => Ok(()),
    };
    if let Some((_, parquet)) = index_of(dir, prefix) {
        remove(dir.join(INDEX_FILE))?;
        // Only the card goat-shards wrote; a user's README.md stays.
        if parquet && super::parquet::is_own_card(&dir.join(CARD_FILE)) {
            remove(dir.join(CARD_FILE))?;
        }
    }
    for (_, name) in set_files(dir, prefix)? {
        remove(dir.join(name))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_parts_of_a_set_are_known_by_their_names() {
        let p = |n| part("shard", n);
        assert_eq!(p("shard-000003.stats.json"), Some(Part::Stats));
        assert_eq!(p("shard-000003.tar"), Some(Part::Shard));
        assert_eq!(p("shard-1000000.tar.gz"), Some(Part::Shard));
        assert_eq!(p("shard-000003.parquet.samples.json"), Some(Part::Records));
        assert_eq!(
            p(".shard-000003.tar.goat-shards-0-of-1.77.0.tmp"),
            Some(Part::Temporary)
        );
        for other in [
            "shard.plan.json",
            "index.json",
            "shard-03.tar",
            "shard-000003.txt",
            "shards-000003.tar",
            ".shard-000003.tar.other-0-of-1.1.0.tmp",
        ] {
            assert_eq!(p(other), None, "{other}");
        }
    }
}
