//! `goat-occgen`: occlusion ground truth for whole datasets, and the batch job its commands
//! share (this module; `lr`, [`flip`], [`goat`] and [`left_only`] are the jobs).
//!
//! `lr` ([`run_lr`]) reads both disparity maps of a frame, runs the [`LrCheck`] and writes each
//! view's mask in the requested [`OutputFormats`] under the output directory, mirroring the
//! dataset's paths; `flip` ([`flip::run_flip`]) gets the two disparities from a stereo
//! model first. Frames run in parallel (rayon) and nothing per frame outlives it, so peak memory
//! does not grow with the number of frames.
//!
//! The job (`docs/safety.md` has the rules):
//! - Inputs resolve inside the dataset root ([`InputRoot`]); outputs stay inside `--out`
//!   ([`OutDir`]); before anything runs, every planned output is checked against every other
//!   one and against the inputs (`check_outputs`), so no two frames write one file and no
//!   input is ever written.
//! - Resume: the journal `.goat-occgen/{job}-{params}-{worker}-of-{workers}.jsonl` has a line per
//!   finished frame for one set of parameters (a hash of the knobs and the output formats): its
//!   key, its files with their sizes, and its statistics. A rerun skips a frame only when every
//!   file it lists is there with that size, and the summary is computed from the journal's
//!   statistics, so a resumed run writes the same summary as a clean one. Every output is
//!   written under a temporary name and renamed, and a frame is journaled only after all its
//!   files are in place.
//! - Workers: each `--worker I --workers N` process holds its share's lock; a start removes only
//!   the temporary files of its own share's dead predecessors.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::batch::{Progress, WorkerShare};
use crate::error::{Error, Result};
use crate::formats::{self, middlebury};
use crate::io::recycle;
use crate::labels::LabelMap;
use crate::occlusion::LrCheck;
use crate::paths::{output_stem, InputRoot, OutDir};

pub mod flip;
pub mod goat;
pub mod left_only;
mod lr;

pub(crate) use crate::journal::Journal;
use crate::journal::{Claims, Family};

/// The directory of the journals of goat-occgen under an output directory.
pub const JOURNAL_DIR: &str = ".goat-occgen";

pub use lr::{lr_frames, run_lr, LrOptions, LrReport, LrSummary, Timings};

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

/// Which files to write per view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct OutputFormats {
    /// `STEM.npy`: bool, true = occluded (GOAT's loaders read these).
    pub npy: bool,
    /// `STEM.png`: 1-bit PNG, white = occluded (STTR's format).
    pub png: bool,
    /// `STEM.nocc.png`: Middlebury levels, 255 visible, 128 occluded, 0 unknown.
    pub middlebury: bool,
}

impl Default for OutputFormats {
    fn default() -> Self {
        Self {
            npy: true,
            png: true,
            middlebury: false,
        }
    }
}

impl OutputFormats {
    /// The files of one view with output stem `stem`, in the order they are written.
    pub fn files(&self, stem: &Path) -> Vec<PathBuf> {
        [
            (self.npy, ".npy"),
            (self.png, ".png"),
            (self.middlebury, ".nocc.png"),
        ]
        .into_iter()
        .filter(|(on, _)| *on)
        .map(|(_, suffix)| with_suffix(stem, suffix))
        .collect()
    }
}

/// `stem` with `suffix` appended to its file name (`a/b` + `.npy` = `a/b.npy`).
pub(crate) fn with_suffix(stem: &Path, suffix: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_os_string();
    s.push(suffix);
    PathBuf::from(s)
}

/// Occluded-fraction statistics over frames.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FractionStats {
    /// Mean over frames.
    pub mean: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
}

impl FractionStats {
    /// One summary line: `{what}: mean 12.34% (min 1.23%, max 23.45%)`.
    pub fn render_line(&self, what: &str) -> String {
        format!(
            "{what}: mean {:.2}% (min {:.2}%, max {:.2}%)\n",
            100.0 * self.mean,
            100.0 * self.min,
            100.0 * self.max
        )
    }

    pub(crate) fn of(v: &[f64]) -> Option<Self> {
        (!v.is_empty()).then(|| Self {
            mean: v.iter().sum::<f64>() / v.len() as f64,
            min: v.iter().cloned().fold(f64::INFINITY, f64::min),
            max: v.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        })
    }
}

/// The occluded fraction of each view over a run's done frames: part of the summaries of `lr`
/// and `flip` (flattened into them). For `lr` a pixel counts when occluded or out of view; for
/// `flip` when the pseudo masks say so.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ViewFractions {
    /// The left views'.
    pub occluded_left: Option<FractionStats>,
    /// The right views'.
    pub occluded_right: Option<FractionStats>,
}

impl ViewFractions {
    /// The statistics of per-frame `[left, right]` fractions.
    pub(crate) fn of(frames: &[[f64; 2]]) -> Self {
        let view = |i: usize| FractionStats::of(&frames.iter().map(|f| f[i]).collect::<Vec<_>>());
        Self {
            occluded_left: view(0),
            occluded_right: view(1),
        }
    }
}

/// The journal format's version; part of every parameter hash, so journals of another format
/// are ignored (their frames are recomputed).
const JOURNAL_VERSION: u32 = 2;

/// A stable hash of the parameters that change the outputs.
pub fn params_hash(check: &LrCheck, outputs: &OutputFormats) -> String {
    let text = serde_json::to_string(&(env!("CARGO_PKG_VERSION"), JOURNAL_VERSION, check, outputs))
        .expect("serialisable");
    crate::io::content_hash(&text)
}

/// Writes one view's files under `out`, adding their names to `files`; returns its occluded
/// fraction (occluded or out of view).
pub(crate) fn write_view(
    out: &OutDir,
    stem: &Path,
    labels: &LabelMap,
    formats_: &OutputFormats,
    files: &mut Vec<PathBuf>,
) -> Result<f64> {
    let (npy_bytes, png, occluded) = formats::encode_occlusion(labels, formats_.png)?;
    let mut put = |suffix: &str, bytes: &[u8]| {
        let p = with_suffix(stem, suffix);
        out.write(&p, bytes)?;
        files.push(p);
        Ok::<(), Error>(())
    };
    if formats_.npy {
        put(".npy", &npy_bytes)?;
    }
    if let Some(png) = png {
        put(".png", &png)?;
    }
    if formats_.middlebury {
        put(".nocc.png", &middlebury::encode_mask(labels)?)?;
    }
    recycle(npy_bytes);
    Ok(occluded as f64 / labels.data().len() as f64)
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

/// The check a run's masks came from: part of every goat-occgen summary (flattened into it).
#[derive(Debug, Clone, Serialize)]
pub struct CheckRecord {
    /// The convention's name.
    pub convention: String,
    /// Every knob actually used (after overrides).
    pub check: LrCheck,
}

impl CheckRecord {
    pub(crate) fn of(convention: &str, check: LrCheck) -> Self {
        Self {
            convention: convention.to_string(),
            check,
        }
    }
}

/// How the frames of a run ended: part of every goat-occgen summary (flattened into it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct FrameCounts {
    /// Frames found (all workers).
    pub frames: usize,
    /// Frames of this worker's share.
    pub assigned: usize,
    /// Frames of this share that are done (now or by an earlier run).
    pub done: usize,
    /// Frames that failed.
    pub failed: usize,
}

impl FrameCounts {
    /// The counts of `frames` found, `assigned` to this share, ending as `t` says.
    pub(crate) fn of(frames: usize, assigned: usize, t: &Tally) -> Self {
        Self {
            frames,
            assigned,
            done: t.written + t.skipped,
            failed: t.failed,
        }
    }

    /// `N frames (M of this share): W written, S already done, F failed`, with this
    /// invocation's `written` and `skipped`.
    pub fn render(&self, written: usize, skipped: usize) -> String {
        format!(
            "{} frames ({} of this share): {written} written, {skipped} already done, {} failed",
            self.frames, self.assigned, self.failed
        )
    }
}

/// What the outcomes of a share add up to.
pub(crate) struct Tally {
    /// Frames computed now.
    pub written: usize,
    /// Frames an earlier run finished.
    pub skipped: usize,
    /// Frames that failed (and discovery errors).
    pub failed: usize,
    /// Their messages, discovery errors first.
    pub errors: Vec<String>,
}

impl Tally {
    /// Counts `outcomes`, after `errors` found before any frame ran.
    pub(crate) fn of<S>(outcomes: &[Outcome<S>], errors: Vec<String>) -> Self {
        let mut t = Tally {
            written: 0,
            skipped: 0,
            failed: errors.len(),
            errors,
        };
        for o in outcomes {
            match o {
                Outcome::Done(_) => t.skipped += 1,
                Outcome::Written(_) => t.written += 1,
                Outcome::Failed(e) => {
                    t.failed += 1;
                    t.errors.push(e.clone());
                }
            }
        }
        t
    }
}

/// A GOAT file list being built: one line per frame, columns separated by single spaces.
#[derive(Default)]
pub(crate) struct GoatList {
    text: String,
    lines: usize,
    /// Frames left out because a name has white space, a control character or is not UTF-8.
    pub refused: usize,
}

impl GoatList {
    /// Adds a frame's line. Names with white space (which GOAT's loaders split lines on), control
    /// characters (a NUL from a manifest) or that are not UTF-8 are refused with a message naming
    /// the file (quoted, escaped), added to `errors`.
    pub(crate) fn push(&mut self, cols: &[PathBuf], errors: &mut Vec<String>) {
        let mut line = Vec::with_capacity(cols.len());
        for n in cols {
            // A name that is not UTF-8 would be listed as another name; a control character
            // (NUL, a newline) would break the line for every reader.
            let why = match n.to_str() {
                None => Some("is not UTF-8"),
                Some(s) if s.chars().any(char::is_control) => Some("has a control character"),
                Some(s) if s.chars().any(char::is_whitespace) => Some("has white space"),
                Some(_) => None,
            };
            if let Some(why) = why {
                self.refused += 1;
                errors.push(format!(
                    "{:?}: the name {why}, which GOAT's file lists cannot hold (their loaders \
                     split lines on white space): left out of the list (its masks are written)",
                    n.as_os_str()
                ));
                return;
            }
            line.push(n.to_string_lossy().into_owned());
        }
        self.text += &line.join(" ");
        self.text.push('\n');
        self.lines += 1;
    }

    /// Lines so far.
    pub(crate) fn lines(&self) -> usize {
        self.lines
    }

    /// Writes the list as `name` under the output directory; returns the name.
    pub(crate) fn write(&self, out: &OutDir, name: &Path) -> Result<PathBuf> {
        out.write(name, self.text.as_bytes())?;
        Ok(name.to_path_buf())
    }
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

/// What a goat-occgen job returns and `--json` prints: its summary (also written to the output
/// directory) and this invocation's counts and timings.
#[derive(Debug, Clone, Serialize)]
#[serde(bound(serialize = "S: Serialize, T: Seconds"))]
pub struct Report<S, T> {
    /// The summary, as written to the output directory.
    #[serde(flatten)]
    pub summary: S,
    /// Frames computed in this run.
    pub written: usize,
    /// Frames skipped because the journal lists them as done with these parameters.
    pub skipped: usize,
    /// Time split of this run (`goat` keeps none).
    #[serde(skip_serializing_if = "Seconds::absent")]
    pub seconds: T,
}

impl<S, T> std::ops::Deref for Report<S, T> {
    type Target = S;
    fn deref(&self) -> &S {
        &self.summary
    }
}

impl<S: JobSummary + Serialize, T: Seconds> crate::batch::BatchReport for Report<S, T> {
    fn errors(&self) -> Vec<String> {
        self.summary.errors().to_vec()
    }
}

/// A job's summary: what [`Report`] needs of it.
pub trait JobSummary {
    /// Errors: one per bad frame and per name a list refused (the first 1000).
    fn errors(&self) -> &[String];
}

/// [`JobSummary`] for the summaries that keep their errors in an `errors` field.
macro_rules! job_summary {
    ($($summary:ty),*) => {$(
        impl JobSummary for $summary {
            fn errors(&self) -> &[String] {
                &self.errors
            }
        }
    )*};
}

job_summary!(
    LrSummary,
    flip::FlipSummary,
    goat::GoatSummary,
    left_only::LeftOnlySummary
);

/// A job's time split, as its [`Report`] carries it.
pub trait Seconds: Serialize {
    /// Whether the report leaves it out.
    fn absent(&self) -> bool {
        false
    }
}

/// No time split.
impl Seconds for () {
    fn absent(&self) -> bool {
        true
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

/// The claims of a job that writes mirrored outputs into `--out` (lr, flip, left-only), which
/// may hold a user's files: every goat-occgen claim and journal of the directory counts, and the
/// run's own files are checked and claimed before any frame runs.
pub(crate) fn claim_out(
    dirs: &Dirs,
    job: &str,
    share: WorkerShare,
    run_files: &[PathBuf],
) -> Result<Claims> {
    let family = Family {
        claims: "",
        journals: "",
    };
    let claims = Claims::open(&dirs.out, JOURNAL_DIR, (family, job), share)?;
    claim_run_files(dirs, &claims, run_files)?;
    Ok(claims)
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

/// Writes a run's summary as pretty JSON to `name` under the output directory.
pub(crate) fn write_summary(dirs: &Dirs, name: &Path, summary: &impl Serialize) -> Result<()> {
    let json = serde_json::to_vec_pretty(summary).expect("serialisable");
    dirs.out.write(name, &json)
}
