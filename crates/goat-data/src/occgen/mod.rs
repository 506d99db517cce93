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
//!
//! [`LrCheck`]: crate::occlusion::LrCheck
//! [`InputRoot`]: crate::paths::InputRoot
//! [`OutDir`]: crate::paths::OutDir

pub mod flip;
pub mod goat;
mod job;
pub mod left_only;
mod list;
mod lr;
mod output;
mod report;

use job::JOURNAL_VERSION;
pub(crate) use job::{
    check_outputs, claim_run_files, elapsed_ns, run_file_names, run_share, share_suffix, Dirs,
    MirroredRun, Planned,
};
pub use job::{params_hash, FrameSource, JOURNAL_DIR};
pub(crate) use list::GoatList;
pub use lr::{lr_frames, run_lr, LrOptions, LrReport, LrSummary, Timings};
pub use output::OutputFormats;
pub(crate) use output::{with_suffix, write_view};
pub use report::{
    CheckRecord, FractionStats, FrameCounts, JobSummary, Report, Seconds, ViewFractions,
};
