//! `goat-occgen left-only`: occlusion masks of the left view from its disparity alone
//! ([`LeftOnly`]), for frames with dense left ground truth and none for the right view
//! (MiddEval3's trainingQ, or any frame whose right disparity is missing). The job is
//! [`super`]'s: frames in parallel, journaled, resumable, a bad frame reported while the run
//! goes on; a frame whose ground truth is too sparse for the rule (KITTI-like LiDAR) is one
//! such bad frame, counted apart in the summary.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use serde::Serialize;

use super::{
    run_file_names, write_view, Dirs, FractionStats, FrameCounts, FrameSource, MirroredRun,
    OutputFormats, Planned, Report, JOURNAL_VERSION,
};
use crate::batch::{Progress, WorkerShare};
use crate::error::{Error, Problem, Result};
use crate::formats::{self, ReadOptions};
use crate::io::recycle;
use crate::occlusion::LeftOnly;
use crate::paths::{InputRoot, OutDir};

/// One frame: its left disparity and where its mask goes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LeftFrame {
    /// A stable key (the disparity's relative path without extension).
    pub key: String,
    /// Left disparity, relative to the root.
    pub disp: PathBuf,
    /// Output stem of the left mask (relative, no extension): where `goat-occgen lr` puts the
    /// left mask of the same frame.
    pub out: PathBuf,
    /// Scale of 8-bit maps, when the layout implies one.
    pub scale: Option<f32>,
    /// The disparity encoding, where the bytes do not say.
    #[serde(skip)]
    pub format: Option<crate::DisparityFormat>,
}

/// The frames of a run under `root`: every entry of a manifest or of a scan of `root` that has
/// a left disparity, or the lines of a list (`LEFT_DISP` per line, relative to `root`; outputs
/// mirror the paths). Finding nothing is an error.
pub fn left_frames(root: &Path, source: FrameSource) -> Result<Vec<LeftFrame>> {
    let frames = match source {
        FrameSource::List(list) => {
            let text = crate::io::read_text(list)?;
            crate::pairs::list_rows(list, &text, &[1], "1 path (LEFT_DISP)")?
                .into_iter()
                .map(|cols| {
                    let disp = PathBuf::from(cols[0]);
                    LeftFrame {
                        key: disp.with_extension("").to_string_lossy().replace('\\', "/"),
                        out: disp.with_extension(""),
                        disp,
                        scale: None,
                        format: None,
                    }
                })
                .collect()
        }
        FrameSource::Manifest(m) => of_entries(crate::manifest::read(m)?),
        FrameSource::Scan => of_entries(crate::dataset::scan(root)?),
    };
    if frames.is_empty() {
        return Err(Error::config("occgen", "no frame with a left disparity found").at(root));
    }
    Ok(frames)
}

/// The frames of manifest entries with a left disparity. The mask stem, scale and encoding are
/// those `goat-occgen lr` gives the left view of the same frame (one home: the dataset
/// module's pairing, [`crate::dataset::pairs_from_manifest`]); an entry without right
/// disparity is paired with its own left one for that, and nothing of the right is read.
fn of_entries(entries: Vec<crate::manifest::Entry>) -> Vec<LeftFrame> {
    let paired: Vec<crate::manifest::Entry> = entries
        .into_iter()
        .filter(|e| e.disp_left.is_some())
        .map(|mut e| {
            e.disp_right = e.disp_right.or_else(|| e.disp_left.clone());
            e
        })
        .collect();
    crate::dataset::pairs_from_manifest(&paired)
        .into_iter()
        .map(|p| LeftFrame {
            key: p.key,
            disp: p.left,
            out: p.out_left,
            scale: p.scale,
            format: p.format,
        })
        .collect()
}

/// Options of a run.
#[derive(Debug, Clone)]
pub struct LeftOnlyOptions {
    /// The rule's parameters.
    pub rule: LeftOnly,
    /// Files to write.
    pub outputs: OutputFormats,
    /// How to read disparity files.
    pub read: ReadOptions,
    /// This process's share of the frames.
    pub share: WorkerShare,
    /// Recompute frames the journal lists as done.
    pub overwrite: bool,
    /// Let inputs named by a list or manifest resolve outside the dataset root.
    pub allow_outside_root: bool,
}

/// The summary of a run, written to `goat-occgen-left-only.json`: a function of the inputs and
/// the parameters only, so a resumed run writes the same bytes as an uninterrupted one.
#[derive(Debug, Clone, Serialize)]
pub struct LeftOnlySummary {
    /// How the frames ended.
    #[serde(flatten)]
    pub counts: FrameCounts,
    /// The rule's name ([`LeftOnly::NAME`]).
    pub rule: &'static str,
    /// Its parameters.
    pub params: LeftOnly,
    /// Output formats.
    pub outputs: OutputFormats,
    /// Hash of the parameters (names the journal).
    pub params_hash: String,
    /// Occluded fraction (occluded or out of view) of the left view over every done frame.
    pub occluded_left: Option<FractionStats>,
    /// Frames of this share refused as too sparse for the rule (among `failed`).
    pub refused_sparse: usize,
    /// Errors, one per bad frame (the first 1000).
    pub errors: Vec<String>,
}

/// What [`run_left_only`] returns and `--json` prints.
pub type LeftOnlyReport = Report<LeftOnlySummary, ()>;

impl LeftOnlyReport {
    /// The summary `goat-occgen left-only` prints.
    pub fn render_text(&self) -> String {
        let p = &self.params;
        let mut out = format!(
            "goat-occgen left-only: {}; rule {} (threshold {}, continuity {}, min density {})\n",
            self.counts.render(self.written, self.skipped),
            self.rule,
            p.threshold,
            p.continuity,
            p.min_density
        );
        if let Some(s) = self.occluded_left {
            out += &s.render_line("goat-occgen left-only: occluded fraction, left view");
        }
        if self.refused_sparse > 0 {
            out += &format!(
                "goat-occgen left-only: {} frames refused as too sparse for the rule\n",
                self.refused_sparse
            );
        }
        out
    }
}

/// A stable hash of the parameters that change the outputs.
fn params_hash(rule: &LeftOnly, outputs: &OutputFormats) -> String {
    let text = serde_json::to_string(&(
        env!("CARGO_PKG_VERSION"),
        JOURNAL_VERSION,
        LeftOnly::NAME,
        rule,
        outputs,
    ))
    .expect("serialisable");
    crate::io::content_hash(&text)
}

/// One frame: read, label, write. Returns the occluded fraction and the files written.
fn process(
    root: &InputRoot,
    out: &OutDir,
    frame: &LeftFrame,
    opts: &LeftOnlyOptions,
) -> Result<(f64, Vec<PathBuf>)> {
    let read = ReadOptions {
        scale: opts.read.scale.or(frame.scale),
        format: opts.read.format.or(frame.format),
        ..opts.read
    };
    let path = root.resolve(&frame.disp)?;
    let (map, _) = formats::read_disparity(&path, &read)?;
    let labels = opts.rule.run(&map).map_err(|e| e.at(&path))?;
    recycle(map.into_data());
    let mut files = Vec::new();
    let fraction = write_view(out, &frame.out, &labels, &opts.outputs, &mut files)?;
    recycle(labels.into_data());
    Ok((fraction, files))
}

/// Runs the rule over `frames` (found under `root`), writing under `out`. Bad frames (sparse
/// ones included) are reported in the summary and the others go on; the summary is written to
/// `out/goat-occgen-left-only.json` (or `.I-of-N.json`) and returned with this invocation's
/// counts. Refuses bad parameters before anything runs.
pub fn run_left_only(
    root: &Path,
    out: &Path,
    frames: &[LeftFrame],
    opts: &LeftOnlyOptions,
    progress: &dyn Progress,
) -> Result<LeftOnlyReport> {
    opts.rule.validate()?;
    let share = opts.share;
    let dirs = Dirs::open(
        root,
        out,
        "goat-occgen-left-only",
        share,
        opts.allow_outside_root,
    )?;
    let frames: Vec<LeftFrame> = frames
        .iter()
        .map(|f| LeftFrame {
            out: dirs.stem(&f.out),
            ..f.clone()
        })
        .collect();
    let planned: Vec<Planned> = frames
        .iter()
        .map(|f| Planned {
            key: &f.key,
            required: vec![f.disp.clone()],
            other: Vec::new(),
            outputs: opts.outputs.files(&f.out),
        })
        .collect();
    let [_, summary_name] = run_file_names("goat-occgen-left-only", share);
    let hash = params_hash(&opts.rule, &opts.outputs);
    let sparse = AtomicUsize::new(0);
    let run_files = std::slice::from_ref(&summary_name);
    let job = MirroredRun::new("left-only", &hash, share, opts.overwrite, run_files);
    let mut run = job.run(&dirs, (&frames, &planned), &[], progress, |f| {
        process(&dirs.root, &dirs.out, f, opts).inspect_err(|e| {
            if matches!(e.problem(), Some(Problem::SparseGroundTruth { .. })) {
                sparse.fetch_add(1, Ordering::Relaxed);
            }
        })
    })?;
    let fractions: Vec<f64> = run.done().map(|(_, f)| *f).collect();
    let summary = LeftOnlySummary {
        counts: FrameCounts::of(frames.len(), run.mine.len(), &run.tally),
        rule: LeftOnly::NAME,
        params: opts.rule,
        outputs: opts.outputs,
        params_hash: hash,
        occluded_left: FractionStats::of(&fractions),
        refused_sparse: sparse.into_inner(),
        errors: run.errors(Vec::new()),
    };
    run.report(&dirs, &summary_name, summary, ())
}
