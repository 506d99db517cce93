//! `goat-occgen lr`: dense occlusion masks from left-right checks, for datasets with disparity
//! for both views (the job itself is [`super`]'s).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use serde::Serialize;

use super::{
    elapsed_ns, params_hash, run_file_names, with_suffix, write_view, CheckRecord, Dirs,
    FrameCounts, FrameSource, GoatList, MirroredRun, OutputFormats, Planned, Report, Seconds,
    ViewFractions,
};
use crate::batch::{Progress, WorkerShare};
use crate::disparity::DisparityMap;
use crate::error::{Error, Result};
use crate::formats::pfm::StoredRows;
use crate::formats::{self, ReadOptions};
use crate::io::recycle;
use crate::labels::LabelMap;
use crate::occlusion::LrCheck;
use crate::pairs::DisparityPair;
use crate::paths::{InputRoot, OutDir};

/// The frames of a run under `root`: those of `source`, or for a scan those found in `layout`
/// (`pass`: the SceneFlow image directory to prefer; `scale`: of 8-bit Middlebury maps), with
/// the scan's errors beside them. Finding nothing at all is an error.
pub fn lr_frames(
    root: &Path,
    source: FrameSource,
    layout: crate::dataset::PairLayout,
    pass: Option<&str>,
    scale: Option<f32>,
) -> Result<(Vec<DisparityPair>, Vec<Error>)> {
    let (pairs, errors) = match source {
        FrameSource::Manifest(m) => (
            crate::dataset::pairs_from_manifest(&crate::manifest::read(m)?),
            Vec::new(),
        ),
        FrameSource::List(list) => {
            let text = crate::io::read_text(list)?;
            (crate::pairs::from_list(root, list, &text)?, Vec::new())
        }
        FrameSource::Scan => crate::dataset::both_view_frames(root, layout, pass, scale)?,
    };
    if pairs.is_empty() && errors.is_empty() {
        return Err(Error::config(
            "occgen",
            "no frame with disparity for both views found (try --layout or --pairs)",
        )
        .at(root));
    }
    Ok((pairs, errors))
}

/// Options of a run.
#[derive(Debug, Clone)]
pub struct LrOptions {
    /// The check's knobs.
    pub check: LrCheck,
    /// The convention the knobs came from (recorded in the summary).
    pub convention: String,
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
    /// Take Middlebury's vertical disparity into the check (`vertical_path` of each
    /// disparity; a frame without them fails): `LrCheck::run_vertical`.
    pub vertical: bool,
}

/// The vertical-disparity file of a Middlebury disparity: `disp0GT.pfm` -> `disp0GTy.pfm`,
/// `disp1.pfm` -> `disp1y.pfm` (the names the imperfectly rectified scenes ship).
pub fn vertical_path(disp: &Path) -> PathBuf {
    let stem = disp
        .file_stem()
        .map(|s| s.to_string_lossy())
        .unwrap_or_default();
    disp.with_file_name(format!("{stem}y.pfm"))
}

/// Running totals, shared by the worker threads.
#[derive(Debug, Default)]
struct Timers {
    decode_ns: AtomicU64,
    check_ns: AtomicU64,
    encode_ns: AtomicU64,
}

/// The summary of a run, written to `goat-occgen.json`: a function of the inputs and the
/// parameters only (no timings, no counts of what this invocation did), so a resumed run
/// writes the same bytes as an uninterrupted one.
#[derive(Debug, Clone, Serialize)]
pub struct LrSummary {
    /// How the frames ended.
    #[serde(flatten)]
    pub counts: FrameCounts,
    /// The check that made the masks.
    #[serde(flatten)]
    pub check: CheckRecord,
    /// Whether the check took vertical disparity (absent when not).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub vertical: bool,
    /// Output formats.
    pub outputs: OutputFormats,
    /// Hash of the parameters (names the journal).
    pub params_hash: String,
    /// Occluded fraction (occluded or out of view) of each view over every done frame.
    #[serde(flatten)]
    pub occluded: ViewFractions,
    /// Errors, one per bad frame and per name refused in the list (the first 1000).
    pub errors: Vec<String>,
    /// The GOAT-style file list written (its name under the output directory), if any.
    pub goat_list: Option<PathBuf>,
    /// Frames left out of the GOAT list because their images were not found.
    pub list_missing_images: usize,
    /// Frames left out of the GOAT list because a file name has white space in it (which
    /// GOAT's loaders split lines on); their masks are written.
    pub list_refused: usize,
}

/// What [`run_lr`] returns and `--json` prints: the summary and this invocation's counts and
/// timings.
pub type LrReport = Report<LrSummary, Timings>;

impl LrReport {
    /// The summary `goat-occgen lr` prints: counts and knobs, the left views' occluded
    /// fractions, the GOAT list.
    pub fn render_text(&self) -> String {
        let mut out = format!(
            "goat-occgen lr: {}; convention {} (threshold {}, {:?})\n",
            self.counts.render(self.written, self.skipped),
            self.check.convention,
            self.check.check.threshold,
            self.check.check.rounding
        );
        if let Some(s) = self.occluded.occluded_left {
            out += &s.render_line("goat-occgen lr: occluded fraction, left view");
        }
        if let Some(p) = &self.goat_list {
            out += &format!("goat-occgen lr: GOAT file list {}\n", p.display());
        }
        out
    }
}

impl Seconds for Timings {}

/// Time split of a run.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Timings {
    /// Reading and decoding both disparity maps.
    pub decode: f64,
    /// The left-right check.
    pub check: f64,
    /// Encoding and writing the outputs.
    pub encode: f64,
}

/// A frame's two disparities, opened or read. Single-channel PFM pairs in this machine's byte
/// order stream through the check in bands of rows as the files store them (bottom row first,
/// non-finite values as they are): no whole map lands in memory, and no flipping or
/// canonicalising pass runs over them. Anything else is read into canonical maps.
enum FramePair {
    Stored(StoredRows, StoredRows),
    Maps(DisparityMap, DisparityMap),
}

impl FramePair {
    fn open(lp: &Path, rp: &Path, read: &ReadOptions) -> Result<Self> {
        if let Some((l, r)) = Self::stored(lp, rp, read)? {
            return Ok(Self::Stored(l, r));
        }
        let (l, _) = formats::read_disparity(lp, read)?;
        let (r, _) = formats::read_disparity(rp, read)?;
        Ok(Self::Maps(l, r))
    }

    /// Both files opened as stored, when both are single-channel PFMs in this machine's byte
    /// order and nothing forces another format.
    fn stored(
        lp: &Path,
        rp: &Path,
        read: &ReadOptions,
    ) -> Result<Option<(StoredRows, StoredRows)>> {
        if !formats::reads_as_pfm(lp, read) || !formats::reads_as_pfm(rp, read) {
            return Ok(None);
        }
        let open = |p: &Path| {
            formats::pfm::StoredRows::open(p, &read.limits)
                .map_err(|e| e.at(p))
                .map(|s| s.filter(|s| s.native))
        };
        let Some(l) = open(lp)? else {
            return Ok(None);
        };
        let Some(r) = open(rp)? else {
            return Ok(None);
        };
        Ok(Some((l, r)))
    }

    fn sizes(&self) -> ((usize, usize), (usize, usize)) {
        match self {
            Self::Stored(l, r) => ((l.width, l.height), (r.width, r.height)),
            Self::Maps(l, r) => ((l.width(), l.height()), (r.width(), r.height())),
        }
    }

    /// Both maps, read whole.
    fn into_maps(self) -> Result<(DisparityMap, DisparityMap)> {
        Ok(match self {
            Self::Stored(l, r) => (
                l.read_all()?.into_disparity()?,
                r.read_all()?.into_disparity()?,
            ),
            Self::Maps(l, r) => (l, r),
        })
    }

    /// Labels of both views. Streamed pairs are read on the way; the time that takes is added
    /// to `read_ns`.
    fn check(self, check: &LrCheck, read_ns: &mut u64) -> Result<(LabelMap, LabelMap)> {
        let (l, r) = match self {
            Self::Stored(mut l, mut r) if check.kernel_covers(l.width) => {
                let (w, h) = (l.width, l.height);
                return check.run_bands_bottom_up(w, h, |bl, br| {
                    let t = Instant::now();
                    l.read_into(bl)?;
                    r.read_into(br)?;
                    *read_ns += elapsed_ns(t);
                    Ok(())
                });
            }
            // Knobs the kernel does not cover (bilinear sampling) need canonical maps.
            Self::Stored(l, r) => (
                l.read_all()?.into_disparity()?,
                r.read_all()?.into_disparity()?,
            ),
            Self::Maps(l, r) => (l, r),
        };
        let labels = check.run(&l, &r)?;
        recycle(l.into_data());
        recycle(r.into_data());
        Ok(labels)
    }
}

/// One frame: read, check, write. Returns the occluded fractions of both views and the files
/// written.
fn process(
    root: &InputRoot,
    out: &OutDir,
    pair: &DisparityPair,
    opts: &LrOptions,
    timers: &Timers,
) -> Result<([f64; 2], Vec<PathBuf>)> {
    let t = Instant::now();
    let read = ReadOptions {
        scale: opts.read.scale.or(pair.scale),
        format: opts.read.format.or(pair.format),
        ..opts.read
    };
    let lp = root.resolve(&pair.left)?;
    let rp = root.resolve(&pair.right)?;
    let vertical = if opts.vertical {
        let yl = root.resolve(&vertical_path(&pair.left))?;
        let yr = root.resolve(&vertical_path(&pair.right))?;
        let pfm = ReadOptions {
            format: Some(formats::DisparityFormat::Pfm),
            ..read
        };
        Some((
            formats::read_disparity(&yl, &pfm)?.0,
            formats::read_disparity(&yr, &pfm)?.0,
        ))
    } else {
        None
    };
    let frame = FramePair::open(&lp, &rp, &read)?;
    let open_ns = elapsed_ns(t);
    let ((lw, lh), (rw, rh)) = frame.sizes();
    let right = format!(
        "the right one ({})",
        root.path().join(&pair.right).display()
    );
    Error::check_sizes("occgen", ("left disparity", (lw, lh)), (&right, (rw, rh)))
        .map_err(|e| e.at(&root.path().join(&pair.left)))?;
    let t = Instant::now();
    let mut read_ns = 0;
    let (ll, lr) = match (vertical, frame) {
        (Some((yl, yr)), frame) => {
            let (l, r) = frame.into_maps()?;
            opts.check.run_vertical(&l, &r, &yl, &yr)?
        }
        (None, frame) => frame.check(&opts.check, &mut read_ns)?,
    };
    // A streamed pair is read inside the check; the split counts that time as decoding.
    let check_ns = elapsed_ns(t).saturating_sub(read_ns);
    timers
        .decode_ns
        .fetch_add(open_ns + read_ns, Ordering::Relaxed);
    timers.check_ns.fetch_add(check_ns, Ordering::Relaxed);
    let t = Instant::now();
    let mut files = Vec::new();
    let fl = write_view(out, &pair.out_left, &ll, &opts.outputs, &mut files)?;
    let fr = write_view(out, &pair.out_right, &lr, &opts.outputs, &mut files)?;
    recycle(ll.into_data());
    recycle(lr.into_data());
    timers.encode_ns.fetch_add(elapsed_ns(t), Ordering::Relaxed);
    Ok(([fl, fr], files))
}

/// Runs the check over `pairs` (found under `root`), writing under `out`. Bad frames are reported
/// in the summary and the others go on; the summary is written to `out/goat-occgen.json` (or
/// `goat-occgen.I-of-N.json`) and returned with this invocation's counts.
pub fn run_lr(
    root: &Path,
    out: &Path,
    pairs: &[DisparityPair],
    discovery_errors: Vec<Error>,
    opts: &LrOptions,
    progress: &dyn Progress,
) -> Result<LrReport> {
    let share = opts.share;
    let dirs = Dirs::open(root, out, "goat-occgen-lr", share, opts.allow_outside_root)?;
    let pairs: Vec<DisparityPair> = pairs
        .iter()
        .map(|p| DisparityPair {
            out_left: dirs.stem(&p.out_left),
            out_right: dirs.stem(&p.out_right),
            ..p.clone()
        })
        .collect();
    let planned: Vec<Planned> = pairs
        .iter()
        .map(|p| {
            let mut outputs = opts.outputs.files(&p.out_left);
            outputs.extend(opts.outputs.files(&p.out_right));
            Planned {
                key: &p.key,
                required: vec![p.left.clone(), p.right.clone()],
                other: [p.left_image.as_ref(), p.right_image.as_ref()]
                    .into_iter()
                    .flatten()
                    .cloned()
                    .collect(),
                outputs,
            }
        })
        .collect();
    let run_files = run_file_names("goat-occgen", share);
    let [list_name, summary_name] = &run_files;
    let hash = match params_hash(&opts.check, &opts.outputs) {
        h if opts.vertical => crate::io::content_hash(&format!("{h}+vertical")),
        h => h,
    };
    let timers = Timers::default();
    let job = MirroredRun::new("lr", &hash, share, opts.overwrite, &run_files);
    let mut run = job.run(
        &dirs,
        (&pairs, &planned),
        &discovery_errors,
        progress,
        |p| process(&dirs.root, &dirs.out, p, opts, &timers),
    )?;
    let fractions: Vec<[f64; 2]> = run.done().map(|(_, f)| *f).collect();

    // GOAT's list: `left.png right.png dispL.pfm dispR.pfm occL.npy occR.npy`, relative to the
    // dataset root, for every frame of this share that is done (now or before).
    let mut list_missing_images = 0;
    let mut list = GoatList::default();
    let mut list_errors = Vec::new();
    let goat_list = if opts.outputs.npy {
        for (pair, _) in run.done() {
            let (Some(li), Some(ri)) = (&pair.left_image, &pair.right_image) else {
                list_missing_images += 1;
                continue;
            };
            let occ = |stem: &Path| dirs.list_output(&with_suffix(stem, ".npy"));
            let cols = [
                dirs.list_path(li),
                dirs.list_path(ri),
                dirs.list_path(&pair.left),
                dirs.list_path(&pair.right),
                occ(&pair.out_left),
                occ(&pair.out_right),
            ];
            list.push(&cols, &mut list_errors);
        }
        Some(list.write(&dirs.out, list_name)?)
    } else {
        None
    };
    let secs = |a: &AtomicU64| a.load(Ordering::Relaxed) as f64 / 1e9;
    let summary = LrSummary {
        counts: FrameCounts::of(pairs.len(), run.mine.len(), &run.tally),
        check: CheckRecord::of(&opts.convention, opts.check),
        vertical: opts.vertical,
        outputs: opts.outputs,
        params_hash: hash,
        occluded: ViewFractions::of(&fractions),
        errors: run.errors(list_errors),
        goat_list,
        list_missing_images,
        list_refused: list.refused,
    };
    let seconds = Timings {
        decode: secs(&timers.decode_ns),
        check: secs(&timers.check_ns),
        encode: secs(&timers.encode_ns),
    };
    run.report(&dirs, summary_name, summary, seconds)
}
