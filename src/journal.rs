//! Resume journals of batch jobs: a JSON line per finished item (frame, scene) with the files it
//! wrote, their sizes, and the item's statistics; a rerun skips an item only when its record is
//! for the same item (fingerprint) and every file is still there with its size
//! (`docs/safety.md`, "Atomic writes and resume").

use std::collections::HashMap;
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};

use crate::batch::WorkerShare;
use crate::error::{Error, Result};
use crate::paths::OutDir;

/// One finished frame in a journal.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Record {
    key: String,
    /// `occgen::Planned::fingerprint` of the frame: a record counts only for the same inputs and
    /// outputs.
    frame: String,
    /// Files written (relative to the output directory) and their sizes in bytes.
    files: Vec<(PathBuf, u64)>,
    /// The frame's statistics, as the job defines them.
    stats: serde_json::Value,
}

/// The resume journal of one worker: which frames are done for one set of parameters, with
/// what they wrote and their statistics.
///
/// Lines are appended after a frame's files are all in place; only complete lines that parse
/// count, so a line cut by a kill is ignored and the frame recomputed.
pub(crate) struct Journal {
    done: HashMap<String, Record>,
    file: Mutex<std::fs::File>,
}

impl Journal {
    /// Opens (creating) the journal of job `job` for `hash` and `share` in directory `dir_name`
    /// of `out` (`.goat-occgen` for goat-occgen, `.goat-synth` for goat-synth); the
    /// journals of every share with that hash are read. `overwrite` forgets what earlier runs
    /// finished.
    pub(crate) fn open(
        out: &OutDir,
        dir_name: &str,
        job: &str,
        hash: &str,
        share: WorkerShare,
        overwrite: bool,
    ) -> Result<Self> {
        let prefix = format!("{job}-{hash}-");
        // Checked before anything is read or written: the journal directory must be a real
        // directory inside the output directory, and the journal no symbolic link.
        let path = out.own_file(&Path::new(dir_name).join(format!(
            "{prefix}{}-of-{}.jsonl",
            share.worker, share.workers
        )))?;
        let dir = out.path().join(dir_name);
        let mut done = HashMap::new();
        if !overwrite {
            let mut names: Vec<PathBuf> = std::fs::read_dir(&dir)
                .map(|rd| {
                    rd.flatten()
                        .map(|e| e.path())
                        .filter(|p| {
                            p.file_name()
                                .is_some_and(|n| n.to_string_lossy().starts_with(&prefix))
                        })
                        .collect()
                })
                .unwrap_or_default();
            names.sort();
            for p in names {
                let Ok(text) = std::fs::read_to_string(&p) else {
                    continue;
                };
                let complete = text.rsplit_once('\n').map_or("", |(a, _)| a);
                for line in complete.lines() {
                    if let Ok(r) = serde_json::from_str::<Record>(line) {
                        done.insert(r.key.clone(), r);
                    }
                }
            }
        }
        let mut file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        // A kill can leave a line without its newline; end it so the next record starts cleanly.
        let previous = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        if previous.last().is_some_and(|&b| b != b'\n') {
            file.write_all(b"\n").map_err(|e| Error::io(&path, e))?;
        }
        Ok(Self {
            done,
            file: Mutex::new(file),
        })
    }

    /// The statistics of `key` when an earlier run finished it and every file it wrote is
    /// still there with the size recorded (a deleted or truncated output is recomputed). A
    /// symbolic link a job made (`goat-occgen goat` places sources so) counts by its own size,
    /// never by its target's.
    pub(crate) fn finished(
        &self,
        out: &OutDir,
        key: &str,
        frame: &str,
    ) -> Option<&serde_json::Value> {
        let r = self.done.get(key).filter(|r| r.frame == frame)?;
        let intact = r.files.iter().all(|(p, size)| {
            out.join(p)
                .ok()
                .and_then(|p| std::fs::symlink_metadata(p).ok())
                .is_some_and(|m| (m.is_file() || m.file_type().is_symlink()) && m.len() == *size)
        });
        intact.then_some(&r.stats)
    }

    /// Records `key` as finished with `files` (relative to `out`) and `stats`. A failed write
    /// only costs a recomputation on the next run.
    pub(crate) fn record(
        &self,
        out: &OutDir,
        (key, frame): (&str, &str),
        files: &[PathBuf],
        stats: serde_json::Value,
    ) {
        let files = files
            .iter()
            .map(|p| {
                let size = out
                    .join(p)
                    .ok()
                    .and_then(|p| std::fs::symlink_metadata(p).ok())
                    .map_or(u64::MAX, |m| m.len());
                (p.clone(), size)
            })
            .collect();
        let r = Record {
            key: key.to_string(),
            frame: frame.to_string(),
            files,
            stats,
        };
        let line = serde_json::to_string(&r).expect("serialisable");
        let mut f = self.file.lock().unwrap_or_else(|p| p.into_inner());
        let _ = writeln!(f, "{line}");
    }
}

/// What a job has created in a directory it shares with files it must never replace (a
/// dataset tree, a GOAT datapath): before a frame writes a file that is not there yet, the
/// file is claimed in `{dir}/{job}-claims-{I}-of-{N}.jsonl`. A later run (any parameters, any
/// share) may replace a file only when some claim names it, so a file the user put there is
/// never written over, and a frame cut short by a kill still resumes.
pub(crate) struct Claims {
    owned: Mutex<std::collections::HashSet<PathBuf>>,
    file: Mutex<std::fs::File>,
}

impl Claims {
    /// Reads every claim in `dir_name` of `out` of a job whose name starts with `family`, and
    /// opens this share's claims of job `job` for appending.
    pub(crate) fn open(
        out: &OutDir,
        dir_name: &str,
        (family, job): (&str, &str),
        share: WorkerShare,
    ) -> Result<Self> {
        let path = out.own_file(&Path::new(dir_name).join(format!(
            "{job}-claims-{}-of-{}.jsonl",
            share.worker, share.workers
        )))?;
        let mut owned = std::collections::HashSet::new();
        let dir = out.path().join(dir_name);
        for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if !name.starts_with(family) || !name.contains("-claims-") {
                continue;
            }
            let Ok(text) = std::fs::read_to_string(e.path()) else {
                continue;
            };
            for line in text.lines() {
                if let Ok(files) = serde_json::from_str::<Vec<PathBuf>>(line) {
                    owned.extend(files);
                }
            }
        }
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        Ok(Self {
            owned: Mutex::new(owned),
            file: Mutex::new(file),
        })
    }

    /// Whether this run or an earlier one of the job family claimed `rel`.
    pub(crate) fn owns(&self, rel: &Path) -> bool {
        self.owned
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .contains(rel)
    }

    /// Claims `files` (relative to the directory) before they are created; written through
    /// to the disk, so the claim survives a kill that follows.
    pub(crate) fn claim(&self, files: &[PathBuf]) -> Result<()> {
        if files.is_empty() {
            return Ok(());
        }
        let line = serde_json::to_string(files).expect("serialisable");
        let mut f = self.file.lock().unwrap_or_else(|p| p.into_inner());
        writeln!(f, "{line}")
            .and_then(|()| f.sync_data())
            .map_err(|e| Error::io(Path::new(".goat-occgen"), e))?;
        self.owned
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .extend(files.iter().cloned());
        Ok(())
    }
}
