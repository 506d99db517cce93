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
            let Ok(abs) = out.join(p) else {
                return false;
            };
            std::fs::symlink_metadata(&abs).is_ok_and(|m| {
                // A link must still lead to a file (its target may have moved away).
                let link = m.file_type().is_symlink();
                (m.is_file() || (link && abs.is_file())) && m.len() == *size
            })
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
/// dataset tree, a GOAT datapath, goat-synth's output): before a frame writes a file that is not
/// there yet, the file is claimed in `{dir}/{job}-claims-{I}-of-{N}.jsonl`. A later run (any
/// parameters, any share) may replace a file only when some claim, or a record of one of the
/// family's journals in `{dir}`, names it, so a file the user put there is never written over,
/// and a frame cut short by a kill still resumes.
pub(crate) struct Claims {
    /// Claims minus releases per file, over every claims file of the family, plus the files
    /// the family's journals record.
    owned: Mutex<HashMap<PathBuf, i64>>,
    file: Mutex<std::fs::File>,
    /// The directory of the claims and journals, and which of its files count.
    dir: PathBuf,
    family: Family,
    /// The family's files' total length when they were last read: they are read again on a
    /// miss only when it changed (a run over many files no claim names reads them once, not
    /// once per file).
    read_at: std::sync::atomic::AtomicU64,
}

/// Which files of a claims directory a [`Claims`] reads: claims files of jobs whose names start
/// with `claims`, and journals whose names start with `journals` (goat-occgen goat's are
/// `goat-*`, goat-synth's `scenes-*`).
#[derive(Clone, Copy)]
pub(crate) struct Family {
    /// Prefix of the claims files' jobs.
    pub claims: &'static str,
    /// Prefix of the journals whose records count as claims.
    pub journals: &'static str,
}

impl Claims {
    /// Reads every claim in `dir_name` of `out` of the `family`, and opens this share's claims
    /// of job `job` for appending.
    pub(crate) fn open(
        out: &OutDir,
        dir_name: &str,
        (family, job): (Family, &str),
        share: WorkerShare,
    ) -> Result<Self> {
        let path = out.own_file(&Path::new(dir_name).join(format!(
            "{job}-claims-{}-of-{}.jsonl",
            share.worker, share.workers
        )))?;
        let dir = out.path().join(dir_name);
        let read_at = std::sync::atomic::AtomicU64::new(family_length(&dir, family));
        let owned = read_claims(&dir, family);
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        Ok(Self {
            owned: Mutex::new(owned),
            file: Mutex::new(file),
            dir,
            family,
            read_at,
        })
    }

    /// Whether this run or an earlier one of the job family claimed `rel` (and did not
    /// release it). A file not claimed when this run started may have been claimed since by a
    /// worker sharing the directory (it claims before it creates): the claims are read again
    /// before the answer is no.
    pub(crate) fn owns(&self, rel: &Path) -> bool {
        let mut owned = self.owned.lock().unwrap_or_else(|p| p.into_inner());
        if owned.get(rel).is_some_and(|&n| n > 0) {
            return true;
        }
        use std::sync::atomic::Ordering;
        let now = family_length(&self.dir, self.family);
        if self.read_at.swap(now, Ordering::Relaxed) != now {
            *owned = read_claims(&self.dir, self.family);
        }
        owned.get(rel).is_some_and(|&n| n > 0)
    }

    /// Claims `files` (relative to the directory) before they are created. The line is
    /// written before any of them is (a kill afterwards leaves the claim, so the next run may
    /// finish the files).
    pub(crate) fn claim(&self, files: &[PathBuf]) -> Result<()> {
        self.append(&ClaimLine::Claim(files.to_vec()), files, 1)
    }

    /// Releases the claims of `files` that were never created (a frame that failed first), so a
    /// file the user puts there later is never taken for the job's.
    pub(crate) fn release(&self, files: &[PathBuf]) -> Result<()> {
        let line = ClaimLine::Release {
            release: files.to_vec(),
        };
        self.append(&line, files, -1)
    }

    /// Releases the claims of those of `files` that a failed frame never created (so a file
    /// the user puts there later is not taken for the job's).
    pub(crate) fn release_uncreated(&self, out: &OutDir, files: Vec<PathBuf>) -> Result<()> {
        let never: Vec<PathBuf> = files
            .into_iter()
            .filter(|f| {
                out.join(f)
                    .is_ok_and(|a| std::fs::symlink_metadata(a).is_err())
            })
            .collect();
        self.release(&never)
    }

    fn append(&self, line: &ClaimLine, files: &[PathBuf], delta: i64) -> Result<()> {
        if files.is_empty() {
            return Ok(());
        }
        let text = serde_json::to_string(line).expect("serialisable");
        let mut f = self.file.lock().unwrap_or_else(|p| p.into_inner());
        writeln!(f, "{text}").map_err(|e| Error::io(Path::new(".goat-occgen"), e))?;
        let mut owned = self.owned.lock().unwrap_or_else(|p| p.into_inner());
        for p in files {
            *owned.entry(p.clone()).or_default() += delta;
        }
        Ok(())
    }
}

/// Whether a file of `dir` named `name` is one [`read_claims`] reads for `family`.
fn of_family(name: &str, family: Family) -> bool {
    let claims = name.contains("-claims-");
    name.ends_with(".jsonl")
        && ((claims && name.starts_with(family.claims))
            || (!claims && name.starts_with(family.journals)))
}

/// The total length of the files of `family` in `dir` (claims and journals only grow).
fn family_length(dir: &Path, family: Family) -> u64 {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| of_family(&e.file_name().to_string_lossy(), family))
        .filter_map(|e| e.metadata().ok())
        .map(|m| m.len())
        .sum()
}

/// Claims minus releases per file in the claims files of `family` in `dir`, plus one per file
/// its journals record. A release follows its claim in the same file, so the sum over files
/// counts each file's claims that still stand, whatever order the files are read in.
fn read_claims(dir: &Path, family: Family) -> HashMap<PathBuf, i64> {
    let mut owned: HashMap<PathBuf, i64> = HashMap::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !of_family(&name, family) {
            continue;
        }
        let journal = !name.contains("-claims-");
        let Ok(text) = std::fs::read_to_string(e.path()) else {
            continue;
        };
        for line in text.lines() {
            if journal {
                // A journal's finished items are the job's own too (outputs of a run from
                // before claims were kept, or whose claims file was lost).
                if let Ok(r) = serde_json::from_str::<Record>(line) {
                    for (f, _) in r.files {
                        *owned.entry(f).or_default() += 1;
                    }
                }
                continue;
            }
            match serde_json::from_str::<ClaimLine>(line) {
                Ok(ClaimLine::Claim(files)) => {
                    for f in files {
                        *owned.entry(f).or_default() += 1;
                    }
                }
                Ok(ClaimLine::Release { release }) => {
                    for f in release {
                        *owned.entry(f).or_default() -= 1;
                    }
                }
                Err(_) => {}
            }
        }
    }
    owned
}

/// A line of a claims file: the files a frame is about to create, or those it released.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum ClaimLine {
    Claim(Vec<PathBuf>),
    Release { release: Vec<PathBuf> },
}
