//! The batch job every goat-occgen command runs: checked and locked directories, planned
//! outputs and their collision checks, claims, and the journaled frame loop.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;

use super::report::{Report, Tally};
use super::OutputFormats;
use crate::batch::{Progress, WorkerShare};
use crate::error::{Error, Result};
use crate::journal::{Claims, Family, Journal};
use crate::occlusion::LrCheck;
use crate::paths::{output_stem, InputRoot, OutDir};

/// The directory of the journals of goat-occgen under an output directory.
pub const JOURNAL_DIR: &str = ".goat-occgen";

/// Where a job takes its frames from (`--manifest`, `--pairs`, or neither).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameSource<'a> {
    /// A goat-manifest manifest (its paths relative to the dataset root).
    Manifest(&'a Path),
    /// A list file of the job's own format (paths relative to the dataset root).
    List(&'a Path),
    /// A scan of the dataset root.
    Scan,
}

impl<'a> FrameSource<'a> {
    /// The source the flags name: a manifest before a list, else a scan.
    pub fn new(list: Option<&'a Path>, manifest: Option<&'a Path>) -> Self {
        match (manifest, list) {
            (Some(m), _) => FrameSource::Manifest(m),
            (None, Some(l)) => FrameSource::List(l),
            (None, None) => FrameSource::Scan,
        }
    }
}

/// The journal format's version; part of every parameter hash, so journals of another format
/// are ignored (their frames are recomputed).
pub(super) const JOURNAL_VERSION: u32 = 2;

/// A stable hash of the parameters that change the outputs.
pub fn params_hash(check: &LrCheck, outputs: &OutputFormats) -> String {
    let text = serde_json::to_string(&(env!("CARGO_PKG_VERSION"), JOURNAL_VERSION, check, outputs))
        .expect("serialisable");
    crate::io::content_hash(&text)
}

pub(crate) fn elapsed_ns(t: Instant) -> u64 {
    t.elapsed().as_nanos() as u64
}

/// What became of one frame of a share.
pub(crate) enum Outcome<S> {
    /// Finished by an earlier run (statistics from the journal).
    Done(S),
    /// Computed now.
    Written(S),
    /// Failed, with the message.
    Failed(String),
}

impl<S> Outcome<S> {
    /// The statistics of a frame that is done, now or before.
    pub(crate) fn stats(&self) -> Option<&S> {
        match self {
            Outcome::Done(s) | Outcome::Written(s) => Some(s),
            Outcome::Failed(_) => None,
        }
    }
}

/// The input and output directories of a run, checked and locked.
pub(crate) struct Dirs {
    /// The dataset root.
    pub root: InputRoot,
    /// The output directory, locked for this share.
    pub out: OutDir,
}

impl Dirs {
    /// Resolves `root`, refuses an output directory that is the root, and takes the share's
    /// lock of `out` for `tool`.
    pub(crate) fn open(
        root: &Path,
        out: &Path,
        tool: &str,
        share: WorkerShare,
        allow_outside_root: bool,
    ) -> Result<Self> {
        let root = InputRoot::new(root, allow_outside_root)?;
        // Judged before anything is created: `--out ROOT/new/..` is the root, and must not
        // leave `ROOT/new` behind.
        let out_abs = crate::paths::resolve_output(out);
        if out_abs == root.canonical() {
            return Err(Error::config(
                "occgen",
                "--out must not be the dataset root (inputs are never written to)",
            )
            .at(out));
        }
        Ok(Self {
            out: OutDir::open(out, tool, share)?,
            root,
        })
    }

    /// [`Dirs::open`] for a job that writes into the dataset's own tree when asked (`goat`):
    /// the output directory may be the root, since that job never replaces a file it did not
    /// create (`goat.rs`, claims).
    pub(crate) fn open_shared(
        root: &Path,
        out: &Path,
        tool: &str,
        share: WorkerShare,
    ) -> Result<Self> {
        let root = InputRoot::new(root, false)?;
        Ok(Self {
            out: OutDir::open(out, tool, share)?,
            root,
        })
    }

    /// Whether an input could lie inside the output directory (so outputs must be checked
    /// against the inputs): the directories overlap, or inputs may lie anywhere.
    fn inputs_may_be_outputs(&self) -> bool {
        let (r, o) = (self.root.canonical(), self.out.path());
        self.root.allow_outside() || r.starts_with(o) || o.starts_with(r)
    }

    /// Makes a frame's output stem safe: relative to the root when the list named an absolute
    /// path inside it, and never leaving the output directory ([`output_stem`]).
    pub(crate) fn stem(&self, stem: &Path) -> PathBuf {
        output_stem(&self.root.relative(stem))
    }

    /// A path for a list file: relative to the root when it lies inside it.
    pub(crate) fn list_path(&self, p: &Path) -> PathBuf {
        self.root.relative(p)
    }

    /// An output (relative to the output directory) as a list names it: relative to the root.
    pub(crate) fn list_output(&self, rel: &Path) -> PathBuf {
        crate::pairs::relative_path(&self.out.path().join(rel), self.root.canonical())
    }

    /// Opens (creating) the journal of `job` (`lr`, `flip`, `goat-kitti2015`, ...) for the
    /// parameters `hash` and `share`; `overwrite` forgets what earlier runs finished.
    pub(crate) fn journal(
        &self,
        job: &str,
        hash: &str,
        share: WorkerShare,
        overwrite: bool,
    ) -> Result<Journal> {
        Journal::open(&self.out, JOURNAL_DIR, job, hash, share, overwrite)
    }
}

/// What a frame will read and write, known before anything runs.
pub(crate) struct Planned<'a> {
    /// The frame's key.
    pub key: &'a str,
    /// Inputs it cannot do without (as named, relative to the root): a frame whose required
    /// inputs do not resolve inside the root fails on its own and plans nothing.
    pub required: Vec<PathBuf>,
    /// Other inputs it names (images a list shows), which must not be written either.
    pub other: Vec<PathBuf>,
    /// Every file it may write, relative to the output directory.
    pub outputs: Vec<PathBuf>,
}

impl Planned<'_> {
    /// A fingerprint of the frame (key, inputs and outputs): a journal record counts only for
    /// the frame it was written for.
    pub(crate) fn fingerprint(&self) -> String {
        let text = serde_json::to_string(&(self.key, &self.required, &self.other, &self.outputs))
            .expect("serialisable");
        crate::io::content_hash(&text)
    }
}

/// Refuses a run whose frames would write one file twice (two frames, or one frame listed
/// twice), or write over one of the run's inputs; `run_files` are the run's own outputs (list,
/// summary), checked against the inputs too. Frames whose required inputs do not resolve
/// inside the root are left out of the check (they fail on their own, per frame).
pub(crate) fn check_outputs(dirs: &Dirs, frames: &[Planned], run_files: &[PathBuf]) -> Result<()> {
    let live: Vec<&Planned> = frames
        .iter()
        .filter(|f| f.required.iter().all(|i| dirs.root.resolve(i).is_ok()))
        .collect();
    let mut owner: HashMap<&Path, &str> = HashMap::new();
    for f in &live {
        for o in &f.outputs {
            if let Some(other) = owner.insert(o, f.key) {
                let which = if other == f.key {
                    format!("frame {other:?} is listed twice: both lines")
                } else {
                    format!("frames {other:?} and {:?}", f.key)
                };
                return Err(Error::config(
                    "occgen",
                    format!(
                        "{which} would both write {}; give them distinct paths (nothing was \
                         written)",
                        dirs.out.path().join(o).display()
                    ),
                ));
            }
        }
    }
    if !dirs.inputs_may_be_outputs() {
        return Ok(());
    }
    let inputs: HashMap<PathBuf, &str> = live
        .iter()
        .flat_map(|f| {
            f.required.iter().chain(&f.other).filter_map(|i| {
                std::fs::canonicalize(dirs.root.path().join(i))
                    .ok()
                    .map(|c| (c, f.key))
            })
        })
        .collect();
    let planned = live
        .iter()
        .flat_map(|f| f.outputs.iter().map(|o| (Some(f.key), o)))
        .chain(run_files.iter().map(|o| (None, o)));
    for (key, o) in planned {
        let target = dirs.out.path().join(o);
        let real = std::fs::canonicalize(&target).unwrap_or(target.clone());
        if let Some(owner) = inputs.get(&real) {
            let who = key.map_or("the run's own file".to_string(), |k| format!("frame {k:?}"));
            return Err(Error::config(
                "occgen",
                format!(
                    "{who} would write {}, which is an input of frame {owner:?}; inputs are \
                     never written (choose another --out; nothing was written)",
                    target.display()
                ),
            ));
        }
    }
    Ok(())
}

/// The frames of this share, each with its plan, from `items` and their `planned` (in order).
fn share_of<'a, T>(
    items: &'a [T],
    planned: &'a [Planned<'a>],
    share: WorkerShare,
) -> Vec<(&'a T, &'a Planned<'a>)> {
    items
        .iter()
        .zip(planned)
        .enumerate()
        .filter(|(i, _)| share.includes(*i as u64))
        .map(|(_, p)| p)
        .collect()
}

/// Each frame's key and [`Planned::fingerprint`], for [`run_frames`].
fn keys_of<T>(mine: &[(&T, &Planned)]) -> Vec<(String, String)> {
    mine.iter()
        .map(|(_, f)| (f.key.to_string(), f.fingerprint()))
        .collect()
}

/// Runs `frame` over the frames of this share (key and [`Planned::fingerprint`]) whose journal
/// record is not intact, in parallel; `frame(i)` returns the frame's statistics and the files it wrote. Frames are journaled as
/// they finish. Returns one outcome per frame, in order.
fn run_frames<S, F>(
    out: &OutDir,
    journal: &Journal,
    keys: &[(String, String)],
    progress: &dyn Progress,
    frame: F,
) -> Vec<Outcome<S>>
where
    S: Serialize + DeserializeOwned + Send,
    F: Fn(usize) -> Result<(S, Vec<PathBuf>)> + Sync,
{
    progress.start(keys.len() as u64);
    let outcomes = keys
        .par_iter()
        .enumerate()
        .map(|(i, (key, frame_print))| {
            let done = journal
                .finished(out, key, frame_print)
                .and_then(|v| serde_json::from_value::<S>(v.clone()).ok());
            let r = match done {
                Some(s) => Outcome::Done(s),
                None => match frame(i) {
                    Ok((s, files)) => {
                        let v = serde_json::to_value(&s).expect("serialisable");
                        journal.record(out, (key, frame_print), &files, v);
                        Outcome::Written(s)
                    }
                    Err(e) => Outcome::Failed(e.to_string()),
                },
            };
            progress.inc(1);
            r
        })
        .collect();
    progress.finish();
    outcomes
}

/// The names of a run's GOAT list and summary, `{job}{suffix}.list` and `{job}{suffix}.json`
/// ([`share_suffix`]).
pub(crate) fn run_file_names(job: &str, share: WorkerShare) -> [PathBuf; 2] {
    let suffix = share_suffix(share);
    ["list", "json"].map(|ext| PathBuf::from(format!("{job}{suffix}.{ext}")))
}

/// The suffix of per-worker summary files (`""` for a single worker, `.I-of-N` otherwise).
pub(crate) fn share_suffix(share: WorkerShare) -> String {
    if share.workers == 1 {
        String::new()
    } else {
        format!(".{}-of-{}", share.worker, share.workers)
    }
}

/// A share's frames run through the journal ([`run_share`]).
pub(crate) struct ShareRun<'a, T, S> {
    /// This share's frames, in order.
    pub mine: Vec<&'a T>,
    /// What became of each, in the same order.
    pub outcomes: Vec<Outcome<S>>,
    /// Their counts and messages (discovery errors first).
    pub tally: Tally,
}

impl<T, S> ShareRun<'_, T, S> {
    /// The frames that are done (now or before) with their statistics.
    pub(crate) fn done(&self) -> impl Iterator<Item = (&T, &S)> {
        self.mine
            .iter()
            .zip(&self.outcomes)
            .filter_map(|(f, o)| o.stats().map(|s| (*f, s)))
    }

    /// The summary's errors: the tally's, with `more` after them, the first 1000.
    pub(crate) fn errors(&mut self, more: Vec<String>) -> Vec<String> {
        let mut errors = std::mem::take(&mut self.tally.errors);
        errors.extend(more);
        errors.truncate(1000);
        errors
    }

    /// The run's report, once `summary` is written as pretty JSON to `name` under the output
    /// directory: the summary with this invocation's counts and `seconds`.
    pub(crate) fn report<Sum: Serialize, Sec>(
        &self,
        dirs: &Dirs,
        name: &Path,
        summary: Sum,
        seconds: Sec,
    ) -> Result<Report<Sum, Sec>> {
        let json = serde_json::to_vec_pretty(&summary).expect("serialisable");
        dirs.out.write(name, &json)?;
        Ok(Report {
            summary,
            written: self.tally.written,
            skipped: self.tally.skipped,
            seconds,
        })
    }
}

/// Claims the run's own files (lists, summary) that do not exist yet; one that exists is
/// replaced only where a claim or a journal of this output directory names it
/// (`docs/safety.md`: a tool never replaces a file it did not make).
pub(crate) fn claim_run_files(dirs: &Dirs, claims: &Claims, run_files: &[PathBuf]) -> Result<()> {
    let mut new_run_files = Vec::new();
    for f in run_files {
        let abs = dirs.out.join(f)?;
        if std::fs::symlink_metadata(&abs).is_ok() && !claims.owns(f) {
            return Err(not_ours(&abs, "nothing was written"));
        }
        if !abs.exists() {
            new_run_files.push(f.clone());
        }
    }
    claims.claim(&new_run_files)
}

/// The error for an existing file that no claim or journal of the output directory names.
fn not_ours(abs: &Path, what_happens: &str) -> Error {
    Error::config(
        "occgen",
        format!(
            "exists and was not written by goat-occgen (no claim or journal in {JOURNAL_DIR}/ \
             names it); {what_happens} (move it away, or choose another --out)"
        ),
    )
    .with_problem(crate::error::Problem::NotOurs)
    .at(abs)
}

/// A run of a job that writes mirrored outputs into `--out` (lr, flip, left-only), which may
/// hold a user's files: the job's journal name, the hash of its parameters, and the run's own
/// files (list, summary).
pub(crate) struct MirroredRun<'r> {
    job: &'r str,
    hash: &'r str,
    share: WorkerShare,
    overwrite: bool,
    run_files: &'r [PathBuf],
}

impl<'r> MirroredRun<'r> {
    /// The run of `job` with parameters `hash` over `share`; `overwrite` forgets what earlier
    /// runs finished.
    pub(crate) fn new(
        job: &'r str,
        hash: &'r str,
        share: WorkerShare,
        overwrite: bool,
        run_files: &'r [PathBuf],
    ) -> Self {
        Self {
            job,
            hash,
            share,
            overwrite,
            run_files,
        }
    }

    /// Checks the planned outputs and the run's files ([`check_outputs`]), opens the journal
    /// and the claims (every goat-occgen claim and journal of the directory counts, and the
    /// run's own files are claimed before any frame runs), then runs the share
    /// ([`run_share`]).
    pub(crate) fn run<'a, T, S, F>(
        &self,
        dirs: &Dirs,
        work: (&'a [T], &'a [Planned<'a>]),
        discovery: &[Error],
        progress: &dyn Progress,
        frame: F,
    ) -> Result<ShareRun<'a, T, S>>
    where
        T: Sync,
        S: Serialize + DeserializeOwned + Send,
        F: Fn(&T) -> Result<(S, Vec<PathBuf>)> + Sync,
    {
        check_outputs(dirs, work.1, self.run_files)?;
        let journal = dirs.journal(self.job, self.hash, self.share, self.overwrite)?;
        let family = Family {
            claims: "",
            journals: "",
        };
        let claims = Claims::open(&dirs.out, JOURNAL_DIR, (family, self.job), self.share)?;
        claim_run_files(dirs, &claims, self.run_files)?;
        let journal_and_claims = (&journal, Some(&claims));
        Ok(run_share(
            dirs,
            journal_and_claims,
            self.share,
            work,
            discovery,
            progress,
            frame,
        ))
    }
}

/// Runs `frame` once every output it may write is this directory's to write: an existing one
/// must be claimed (or journaled) already, the rest are claimed first; claims of files the
/// frame never created are released when it fails.
fn claimed_frame<S>(
    out: &OutDir,
    claims: &Claims,
    outputs: &[PathBuf],
    frame: impl FnOnce() -> Result<(S, Vec<PathBuf>)>,
) -> Result<(S, Vec<PathBuf>)> {
    let mut new = Vec::new();
    for f in outputs {
        let abs = out.join(f)?;
        // A directory that leads outside `--out` is the first thing to say.
        out.check_parent(&abs)?;
        if std::fs::symlink_metadata(&abs).is_ok() {
            if !claims.owns(f) {
                return Err(not_ours(&abs, "the frame is skipped"));
            }
        } else {
            new.push(f.clone());
        }
    }
    claims.claim(&new)?;
    let r = frame();
    if r.is_err() {
        claims.release_uncreated(out, new)?;
    }
    r
}

/// The journaled frame loop every job runs once its frames are planned and checked
/// ([`check_outputs`]) and its journal is open ([`Dirs::journal`]): runs `frame` over this
/// share's frames whose record is not intact ([`run_frames`]) and tallies the outcomes after
/// `discovery`'s errors.
pub(crate) fn run_share<'a, T, S, F>(
    dirs: &Dirs,
    (journal, claims): (&Journal, Option<&Claims>),
    share: WorkerShare,
    (items, planned): (&'a [T], &'a [Planned<'a>]),
    discovery: &[Error],
    progress: &dyn Progress,
    frame: F,
) -> ShareRun<'a, T, S>
where
    T: Sync,
    S: Serialize + DeserializeOwned + Send,
    F: Fn(&T) -> Result<(S, Vec<PathBuf>)> + Sync,
{
    let mine = share_of(items, planned, share);
    let outcomes = run_frames(&dirs.out, journal, &keys_of(&mine), progress, |i| {
        let (item, plan) = mine[i];
        match claims {
            Some(c) => claimed_frame(&dirs.out, c, &plan.outputs, || frame(item)),
            None => frame(item),
        }
    });
    let tally = Tally::of(&outcomes, discovery.iter().map(|e| e.to_string()).collect());
    ShareRun {
        mine: mine.into_iter().map(|(f, _)| f).collect(),
        outcomes,
        tally,
    }
}
