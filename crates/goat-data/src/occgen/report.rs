//! What a job reports: its summary's parts (frame counts, occluded fractions, the check) and
//! the [`Report`] it returns.

use serde::Serialize;

use super::job::Outcome;
use super::{flip, goat, left_only, LrSummary};
use crate::occlusion::LrCheck;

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
