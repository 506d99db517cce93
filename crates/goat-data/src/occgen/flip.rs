//! `goat-occgen flip`: pseudo occlusion ground truth by flipped inference through a stereo model.
//!
//! Where only the left view has ground truth (KITTI, much of Middlebury), there is nothing for
//! the left-right check to compare with. GOAT's recipe (`docs/goat.md`, "Flipped inference"):
//! d_L = M(L, R); flip both images horizontally and swap them, so flip(R) is the new left and
//! flip(L) the new right; d_R = flip(M(flip(R), flip(L))); then the [`LrCheck`] of
//! `goat-occgen lr` (any convention) gives the pseudo occlusion of both views.
//!
//! Per frame: decode the pair, run both passes concurrently
//! ([`flipped_inference`]), check, fill the occluded pixels of the pseudo disparities with the
//! background ([`fill_background`], the usual post-processing of a left-right check), write
//! everything under a temporary name and rename, and journal the frame. Frames run in
//! parallel, so decoding and writing overlap inference. Where the frame has (sparse) left ground
//! truth, the pseudo left disparity is scored against it (bad-3, EPE): the user's signal of
//! pseudo-label quality.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use image::RgbImage;
use serde::{Deserialize, Serialize};

use super::{
    elapsed_ns, params_hash, run_file_names, with_suffix, write_view, CheckRecord, Dirs,
    FrameCounts, FrameSource, GoatList, MirroredRun, OutputFormats, Planned, Report, Seconds,
    ViewFractions,
};
use crate::batch::{Progress, WorkerShare};
use crate::disparity::DisparityMap;
use crate::error::{Error, Result};
use crate::formats::{self, kitti, npy, DisparityFormat, ReadOptions};
use crate::labels::{Label, LabelMap};
use crate::limits::Limits;
use crate::model::{Prediction, StereoModel};
use crate::occlusion::LrCheck;

/// A frame for flipped inference, paths relative to the dataset root.
#[derive(Debug, Clone, Serialize)]
pub struct ImagePair {
    /// Stable key (journal, summary).
    pub key: String,
    /// Left image.
    pub left: PathBuf,
    /// Right image.
    pub right: PathBuf,
    /// Left-view ground truth, when the dataset has it (scored, never required).
    pub gt: Option<PathBuf>,
    /// How to read `gt` (scale of 8-bit maps).
    #[serde(skip)]
    pub gt_read: ReadOptions,
}

impl ImagePair {
    /// The frames of a run under `root`: those of `source` (a list of `LEFT RIGHT [LEFT_GT]`
    /// lines), or every scanned entry's. Finding none is an error.
    pub fn find(root: &Path, source: FrameSource) -> Result<Vec<Self>> {
        let pairs = match source {
            FrameSource::Manifest(m) => Self::from_manifest(&crate::manifest::read(m)?),
            FrameSource::List(list) => Self::from_list(list, &crate::io::read_text(list)?)?,
            FrameSource::Scan => Self::from_manifest(&crate::dataset::scan(root)?),
        };
        if pairs.is_empty() {
            return Err(Error::config(
                "occgen",
                "no stereo pair found (try --pairs or --manifest)",
            )
            .at(root));
        }
        Ok(pairs)
    }

    /// Frames from manifest entries (every entry has both images).
    pub fn from_manifest(entries: &[crate::manifest::Entry]) -> Vec<Self> {
        entries
            .iter()
            .map(|e| ImagePair {
                key: e.key.clone(),
                left: e.left.clone(),
                right: e.right.clone(),
                gt: e.disp_left.clone(),
                gt_read: e.read_options(Limits::default()),
            })
            .collect()
    }

    /// Frames from a list file: `LEFT RIGHT [LEFT_GT]` per line, relative to the root; `#`
    /// starts a comment.
    pub fn from_list(list: &Path, text: &str) -> Result<Vec<Self>> {
        let mut out = Vec::new();
        for f in crate::pairs::list_rows(list, text, &[2, 3], "`LEFT RIGHT [LEFT_GT]`")? {
            let left = PathBuf::from(f[0]);
            out.push(ImagePair {
                key: left.with_extension("").to_string_lossy().into_owned(),
                right: PathBuf::from(f[1]),
                gt: f.get(2).map(PathBuf::from),
                left,
                gt_read: ReadOptions::default(),
            });
        }
        Ok(out)
    }

    /// Output stems (relative to `--out`) of the left and right view: the image paths without
    /// their extension, so outputs mirror the dataset.
    pub fn out_stems(&self) -> (PathBuf, PathBuf) {
        let l = self.left.with_extension("");
        let mut r = self.right.with_extension("");
        if r == l {
            r = PathBuf::from(format!("{}.right", r.display()));
        }
        (l, r)
    }
}

/// Mirrors an image left to right.
pub fn flip_image(img: &RgbImage) -> RgbImage {
    image::imageops::flip_horizontal(img)
}

/// Mirrors a map left to right (disparity values unchanged: the flipped pair's "left" disparity
/// is the right view's, measured the same way).
pub fn flip_map(map: &DisparityMap) -> DisparityMap {
    let w = map.width();
    let mut data = Vec::with_capacity(map.data().len());
    for y in 0..map.height() {
        data.extend(map.row(y).iter().rev());
    }
    DisparityMap::new(w, map.height(), data).expect("same size")
}

fn flip_plane(v: &[f32], w: usize) -> Vec<f32> {
    v.chunks(w).flat_map(|r| r.iter().rev().copied()).collect()
}

/// Both views of a pair from one model.
#[derive(Debug, Clone, PartialEq)]
pub struct FlipPrediction {
    /// M(L, R).
    pub left: Prediction,
    /// flip(M(flip(R), flip(L))): the right view's disparity and occlusion.
    pub right: Prediction,
}

/// Runs the direct and the flipped pass concurrently.
pub fn flipped_inference(
    model: &dyn StereoModel,
    left: &RgbImage,
    right: &RgbImage,
) -> Result<FlipPrediction> {
    let (l, r) = rayon::join(
        || model.predict(left, right),
        || {
            let (fr, fl) = (flip_image(right), flip_image(left));
            model.predict(&fr, &fl).map(|p| Prediction {
                occlusion: p
                    .occlusion
                    .as_ref()
                    .map(|o| flip_plane(o, p.disparity.width())),
                disparity: flip_map(&p.disparity),
            })
        },
    );
    Ok(FlipPrediction {
        left: l?,
        right: r?,
    })
}

/// How occluded pixels of the pseudo disparities are written.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Fill {
    /// As the model predicted them.
    None,
    /// Replaced by the background: the smaller of the nearest consistent disparities to the left
    /// and right on the same row (an occluded pixel belongs to the farther surface).
    #[default]
    Background,
}

/// Replaces occluded and out-of-view pixels of `d` by the background disparity along the row;
/// a row with no consistent pixel is left as predicted.
pub fn fill_background(d: &DisparityMap, labels: &LabelMap) -> DisparityMap {
    let (w, h) = (d.width(), d.height());
    let mut out = d.data().to_vec();
    let mut left_val = vec![f32::INFINITY; w];
    for y in 0..h {
        let row = d.row(y);
        let lab = &labels.data()[y * w..(y + 1) * w];
        let good = |x: usize| lab[x] == Label::Visible && row[x].is_finite();
        let mut last = f32::INFINITY;
        for x in 0..w {
            if good(x) {
                last = row[x];
            }
            left_val[x] = last;
        }
        let mut next = f32::INFINITY;
        for x in (0..w).rev() {
            if good(x) {
                next = row[x];
                continue;
            }
            if lab[x].is_occluded() {
                let v = left_val[x].min(next);
                if v.is_finite() {
                    out[y * w + x] = v;
                }
            }
        }
    }
    DisparityMap::new(w, h, out).expect("same size")
}

/// `d` with "no ground truth" wherever its `lr_error` is above `max` or undefined (NaN, or
/// anything that is not a finite number of pixels, 0 or more): the
/// rule `--max-lr-error` applies to pseudo disparities (`docs/conventions.md`, Confidence of
/// pseudo labels). `lr_error` is row-major and as large as `d`.
pub fn keep_confident(d: &DisparityMap, lr_error: &[f32], max: f32) -> DisparityMap {
    let v = d
        .data()
        .iter()
        .zip(lr_error)
        // NaN compares false: an undefined confidence is not kept.
        .map(|(&v, &e)| {
            if (0.0..=max).contains(&e) {
                v
            } else {
                DisparityMap::INVALID
            }
        })
        .collect();
    DisparityMap::new(d.width(), d.height(), v).expect("same size")
}

/// Agreement of a pseudo left disparity with sparse ground truth.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Agreement {
    /// The frame.
    pub key: String,
    /// Ground-truth pixels compared.
    pub pixels: u64,
    /// Percentage with |error| > 3 px.
    pub bad3: f64,
    /// Mean absolute error in pixels.
    pub epe: f64,
}

impl Agreement {
    /// `f` over frames `all`, pixel-weighted (`None` when no pixel was scored).
    pub fn weighted(all: &[Agreement], f: fn(&Agreement) -> f64) -> Option<f64> {
        let pixels: u64 = all.iter().map(|a| a.pixels).sum();
        (pixels > 0)
            .then(|| all.iter().map(|a| f(a) * a.pixels as f64).sum::<f64>() / pixels as f64)
    }
}

/// Scores `est` against `gt` over pixels where both are valid.
pub fn agreement(key: &str, est: &DisparityMap, gt: &DisparityMap) -> Agreement {
    let mut e = crate::metrics::DisparityErrors::new(&[3.0]);
    // Same sizes: the frame checked the ground truth against the images before inference.
    if e.add(est, gt, None).is_err() {
        e = crate::metrics::DisparityErrors::new(&[3.0]);
    }
    let n = e.predicted();
    let per = |v: f64| if n == 0 { 0.0 } else { v / n as f64 };
    Agreement {
        key: key.to_string(),
        pixels: n,
        bad3: per(100.0 * e.bad[0] as f64),
        epe: per(e.sum_abs),
    }
}

/// The pseudo-disparity file of a view with stem `stem`: `STEM.disp.pfm` (float32) or
/// `STEM.disp.png` (KITTI 16-bit, disparities of 256 px or more clamped); other formats are
/// refused before a run starts.
fn disp_suffix(f: DisparityFormat) -> Result<&'static str> {
    match f {
        DisparityFormat::Pfm => Ok(".disp.pfm"),
        DisparityFormat::KittiPng => Ok(".disp.png"),
        other => Err(Error::config(
            "flip",
            format!(
                "pseudo disparities are written as pfm or kitti-png, not {}",
                other.name()
            ),
        )),
    }
}

/// A pseudo disparity file's bytes. KITTI's format cannot hold a negative disparity, which a
/// model can predict where it matches nothing: those pixels are stored as "no ground truth"
/// (0), and disparities of 256 px or more are clamped.
pub(crate) fn encode_disp(f: DisparityFormat, d: &DisparityMap) -> Result<Vec<u8>> {
    let storable;
    let d = if f == DisparityFormat::KittiPng && d.data().iter().any(|&v| v < 0.0) {
        let v = d
            .data()
            .iter()
            .map(|&v| if v < 0.0 { DisparityMap::INVALID } else { v })
            .collect();
        storable = DisparityMap::new(d.width(), d.height(), v)?;
        &storable
    } else {
        d
    };
    formats::encode_disparity(
        d,
        f,
        &formats::WriteOptions {
            kitti_overflow: kitti::Overflow::Clamp,
            ..Default::default()
        },
    )
}

/// Options of a flip run.
#[derive(Debug, Clone)]
pub struct FlipOptions {
    /// The check's knobs.
    pub check: LrCheck,
    /// The convention the knobs came from.
    pub convention: String,
    /// Mask files to write.
    pub outputs: OutputFormats,
    /// Pseudo-disparity file format: [`DisparityFormat::Pfm`] or [`DisparityFormat::KittiPng`].
    pub disparity: DisparityFormat,
    /// What occluded pseudo-disparity pixels hold.
    pub fill: Fill,
    /// Pseudo-disparity pixels whose `lr_error` is above this (or undefined) are written as "no
    /// ground truth" ([`keep_confident`]); `None` keeps every pixel.
    pub max_lr_error: Option<f32>,
    /// This process's share of the frames.
    pub share: WorkerShare,
    /// Recompute frames the journal lists as done.
    pub overwrite: bool,
    /// Limits for decoding images.
    pub limits: Limits,
    /// Let inputs named by a list or manifest resolve outside the dataset root.
    pub allow_outside_root: bool,
}

/// Running totals of a flip job, shared by the worker threads.
#[derive(Debug, Default)]
pub(crate) struct Timers {
    decode_ns: AtomicU64,
    model_ns: AtomicU64,
    check_ns: AtomicU64,
    encode_ns: AtomicU64,
    frame_ns: AtomicU64,
}

impl Timers {
    /// The totals in seconds.
    fn seconds(&self) -> FlipTimings {
        let secs = |a: &AtomicU64| a.load(Ordering::Relaxed) as f64 / 1e9;
        let (model, frames) = (secs(&self.model_ns), secs(&self.frame_ns));
        FlipTimings {
            decode: secs(&self.decode_ns),
            model,
            check: secs(&self.check_ns),
            encode: secs(&self.encode_ns),
            frames,
            overhead_percent: if frames > 0.0 {
                100.0 * (1.0 - model / frames)
            } else {
                0.0
            },
        }
    }
}

/// Seconds per stage, summed over frames.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FlipTimings {
    /// Reading and decoding images and ground truth.
    pub decode: f64,
    /// Both model passes (wall time of the pair of passes).
    pub model: f64,
    /// Left-right check and fill.
    pub check: f64,
    /// Encoding and writing outputs.
    pub encode: f64,
    /// Whole frames.
    pub frames: f64,
    /// Share of frame time spent outside the model, in percent.
    pub overhead_percent: f64,
}

/// The summary of a flip run, written to `goat-occgen-flip.json`: a function of the inputs,
/// the model and the parameters only, so a resumed run writes the same bytes as an
/// uninterrupted one.
#[derive(Debug, Clone, Serialize)]
pub struct FlipSummary {
    /// How the frames ended.
    #[serde(flatten)]
    pub counts: FrameCounts,
    /// The model: file, spec, provider, runtime.
    pub model: serde_json::Value,
    /// The check that made the masks.
    #[serde(flatten)]
    pub check: CheckRecord,
    /// Mask formats.
    pub outputs: OutputFormats,
    /// Pseudo-disparity format.
    pub disparity: DisparityFormat,
    /// Fill of occluded pseudo-disparity pixels.
    pub fill: Fill,
    /// The `lr_error` above which pseudo-disparity pixels were written as "no ground truth".
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_lr_error: Option<f32>,
    /// Hash of the parameters (names the journal).
    pub params_hash: String,
    /// Pseudo-occluded fraction of each view over every done frame.
    #[serde(flatten)]
    pub occluded: ViewFractions,
    /// Per-frame agreement of the pseudo left disparity with ground truth, where it exists.
    pub agreement: Vec<Agreement>,
    /// Pixel-weighted bad-3 over all scored frames.
    pub agreement_bad3: Option<f64>,
    /// Pixel-weighted EPE over all scored frames.
    pub agreement_epe: Option<f64>,
    /// Errors, one per bad frame and per name refused in the list (the first 1000).
    pub errors: Vec<String>,
    /// The GOAT-style file list written (its name under the output directory), if any.
    pub goat_list: Option<PathBuf>,
    /// Frames left out of the list because a file name has white space in it.
    pub list_refused: usize,
}

/// What [`run_flip`] returns and `--json` prints: the summary and this invocation's counts
/// and timings.
pub type FlipReport = Report<FlipSummary, FlipTimings>;

impl FlipReport {
    /// The summary `goat-occgen flip` prints for a run of the model at `model`: counts, the
    /// left views' pseudo-occluded fractions, agreement with ground truth, time per frame, the
    /// GOAT list.
    pub fn render_text(&self, model: &Path) -> String {
        let mut out = format!(
            "goat-occgen flip: {}; model {}; convention {}\n",
            self.counts.render(self.written, self.skipped),
            model.display(),
            self.check.convention
        );
        if let Some(s) = self.occluded.occluded_left {
            out += &s.render_line("goat-occgen flip: pseudo-occluded fraction, left view");
        }
        for g in &self.agreement {
            out += &format!(
                "goat-occgen flip: {}: pseudo left disparity vs ground truth: bad-3 {:.2}%, EPE {:.3} px over {} pixels\n",
                g.key, g.bad3, g.epe, g.pixels
            );
        }
        let t = self.seconds;
        if self.written > 0 {
            out += &format!(
                "goat-occgen flip: {:.2} s per frame ({:.2} s in the model, overhead {:.1}%)\n",
                t.frames / self.written as f64,
                t.model / self.written as f64,
                t.overhead_percent
            );
        }
        if let Some(p) = &self.goat_list {
            out += &format!("goat-occgen flip: GOAT file list {}\n", p.display());
        }
        out
    }
}

impl Seconds for FlipTimings {}

/// What one frame produced (journaled, so a resumed run's summary is a clean run's).
#[derive(Serialize, Deserialize)]
struct FrameResult {
    occluded: (f64, f64),
    agreement: Option<Agreement>,
}

fn rgb(path: &Path, limits: &Limits) -> Result<RgbImage> {
    // The RGB conversion is counted against the limits too.
    formats::read_rgb8(path, limits)
}

/// [`formats::image::check_pair_size`] with the pair's paths as the list names them.
fn size_mismatch(root: &Path, pair: &ImagePair, l: (u32, u32), r: (u32, u32)) -> Result<()> {
    let size = |(w, h): (u32, u32)| (w as usize, h as usize);
    formats::image::check_pair_size(
        "flip",
        (&root.join(&pair.left), size(l)),
        (&root.join(&pair.right), size(r)),
    )
}

/// What flipped inference gives for one frame: pseudo disparities of both views (filled as
/// asked), their left-right check, the model's own occlusion if it has one, and the agreement
/// of the left disparity with the frame's ground truth.
pub(crate) struct Inferred {
    /// Left and right pseudo disparities.
    pub disparity: [DisparityMap; 2],
    /// Left and right labels of the check.
    pub labels: [LabelMap; 2],
    /// The model's occlusion output per view, if it has one.
    pub occlusion: [Option<Vec<f32>>; 2],
    /// The left-right disagreement of the pseudo disparities per view, in pixels (NaN where
    /// undefined): each pseudo label's confidence ([`LrCheck::disagreement`]).
    pub lr_error: [Vec<f32>; 2],
    /// The left pseudo disparity scored against the ground truth, when the frame has it.
    pub agreement: Option<Agreement>,
}

/// Decodes a frame, runs both passes and the check (`goat-occgen flip` and `goat`'s KITTI).
pub(crate) fn infer_frame(
    model: &dyn StereoModel,
    root: &crate::paths::InputRoot,
    pair: &ImagePair,
    (check, fill, max_lr_error, limits): (&LrCheck, Fill, Option<f32>, &Limits),
    timers: &Timers,
) -> Result<Inferred> {
    let t = Instant::now();
    let (lp, rp) = (root.resolve(&pair.left)?, root.resolve(&pair.right)?);
    // Sizes from the headers first: a pair that disagrees is refused before any pixel is
    // decoded.
    let (ls, rs) = (
        formats::image_size(&lp, limits)?,
        formats::image_size(&rp, limits)?,
    );
    size_mismatch(root.path(), pair, ls, rs)?;
    // What the model path allocates for a frame at least: the f32 tensors (3 channels, 4 bytes)
    // of both views and of their flipped twins, all alive while the two passes run; checked
    // against the limits before any pixel is decoded (the 8-bit decode alone would pass them).
    limits
        .check_buffer(
            "flip",
            "f32 model inputs (both views and their flipped twins)",
            u64::from(ls.0),
            u64::from(ls.1),
            3 * 4,
            4,
        )
        .map_err(|e| e.at(&lp))?;
    let l = rgb(&lp, limits)?;
    let r = rgb(&rp, limits)?;
    size_mismatch(root.path(), pair, l.dimensions(), r.dimensions())?;
    let gt = match &pair.gt {
        Some(p) => {
            // Larger than the images: refused from its header, before decoding.
            let read = ReadOptions {
                limits: pair.gt_read.limits.within(ls.0, ls.1),
                ..pair.gt_read
            };
            let g = formats::read_disparity(&root.resolve(p)?, &read)?.0;
            // Checked before inference, which is where the time goes.
            Error::check_sizes(
                "flip",
                ("ground truth", (g.width(), g.height())),
                ("the left image", (l.width() as usize, l.height() as usize)),
            )
            .map_err(|e| e.at(&root.path().join(p)))?;
            Some(g)
        }
        None => None,
    };
    timers.decode_ns.fetch_add(elapsed_ns(t), Ordering::Relaxed);

    let t = Instant::now();
    let pred = flipped_inference(model, &l, &r).map_err(|e| e.at(&lp))?;
    drop((l, r));
    timers.model_ns.fetch_add(elapsed_ns(t), Ordering::Relaxed);

    let t = Instant::now();
    let FlipPrediction { left, right } = pred;
    let (ll, lr) = check.run(&left.disparity, &right.disparity)?;
    let lr_error = check.disagreement(&left.disparity, &right.disparity)?;
    let (dl, dr) = match fill {
        Fill::None => (left.disparity, right.disparity),
        Fill::Background => (
            fill_background(&left.disparity, &ll),
            fill_background(&right.disparity, &lr),
        ),
    };
    let (dl, dr) = match max_lr_error {
        Some(max) => (
            keep_confident(&dl, &lr_error[0], max),
            keep_confident(&dr, &lr_error[1], max),
        ),
        None => (dl, dr),
    };
    let agreement = gt.as_ref().map(|g| agreement(&pair.key, &dl, g));
    timers.check_ns.fetch_add(elapsed_ns(t), Ordering::Relaxed);
    Ok(Inferred {
        disparity: [dl, dr],
        labels: [ll, lr],
        occlusion: [left.occlusion, right.occlusion],
        lr_error,
        agreement,
    })
}

fn run_frame(
    model: &dyn StereoModel,
    dirs: &Dirs,
    pair: &ImagePair,
    opts: &FlipOptions,
    timers: &Timers,
) -> Result<(FrameResult, Vec<PathBuf>)> {
    let t_frame = Instant::now();
    let out = &dirs.out;
    let Inferred {
        disparity: [dl, dr],
        labels: [ll, lr],
        occlusion: [occ_l, occ_r],
        lr_error,
        agreement,
    } = infer_frame(
        model,
        &dirs.root,
        pair,
        (&opts.check, opts.fill, opts.max_lr_error, &opts.limits),
        timers,
    )?;
    let t = Instant::now();
    let (sl, sr) = dirs_stems(dirs, pair);
    let mut files = Vec::new();
    for (stem, d) in [(&sl, &dl), (&sr, &dr)] {
        let p = with_suffix(stem, disp_suffix(opts.disparity)?);
        out.write(&p, &encode_disp(opts.disparity, d)?)?;
        files.push(p);
    }
    let mut mask = |stem: &Path, labels: &LabelMap| {
        write_view(
            out,
            &with_suffix(stem, ".occ"),
            labels,
            &opts.outputs,
            &mut files,
        )
    };
    let (fl, fr) = (mask(&sl, &ll)?, mask(&sr, &lr)?);
    let (w, h) = (dl.width(), dl.height());
    for (occlusion, stem) in [(&occ_l, &sl), (&occ_r, &sr)] {
        if let Some(o) = occlusion {
            let p = with_suffix(stem, ".model_occ.npy");
            out.write(&p, &npy::encode_f32_with(w, h, o, |v| v))?;
            files.push(p);
        }
    }
    // Each pseudo label's confidence beside it: float32, NaN where undefined.
    for (err, stem) in lr_error.iter().zip([&sl, &sr]) {
        let p = with_suffix(stem, ".lr_error.npy");
        out.write(&p, &npy::encode_f32_with(w, h, err, |v| v))?;
        files.push(p);
    }
    timers.encode_ns.fetch_add(elapsed_ns(t), Ordering::Relaxed);
    timers
        .frame_ns
        .fetch_add(elapsed_ns(t_frame), Ordering::Relaxed);
    Ok((
        FrameResult {
            occluded: (fl, fr),
            agreement,
        },
        files,
    ))
}

/// A frame's output stems under the output directory ([`ImagePair::out_stems`], made safe).
fn dirs_stems(dirs: &Dirs, pair: &ImagePair) -> (PathBuf, PathBuf) {
    let (l, r) = pair.out_stems();
    (dirs.stem(&l), dirs.stem(&r))
}

/// Every file a frame may write, relative to the output directory.
fn planned_files(dirs: &Dirs, pair: &ImagePair, opts: &FlipOptions, ext: &str) -> Vec<PathBuf> {
    let (sl, sr) = dirs_stems(dirs, pair);
    let mut v = Vec::new();
    for s in [&sl, &sr] {
        v.push(with_suffix(s, ext));
        v.extend(opts.outputs.files(&with_suffix(s, ".occ")));
        v.push(with_suffix(s, ".model_occ.npy"));
        v.push(with_suffix(s, ".lr_error.npy"));
    }
    v
}

/// A stable hash of everything that changes a flip run's outputs.
pub fn flip_params_hash(
    model: &serde_json::Value,
    model_digest: &str,
    opts: &FlipOptions,
) -> String {
    let mut extra =
        serde_json::to_string(&(model.get("spec"), model_digest, opts.disparity, opts.fill))
            .expect("serialisable");
    // Only when set, so runs without it keep the hash (and journal) they had.
    if let Some(max) = opts.max_lr_error {
        extra.push_str(&format!("max_lr_error={max}"));
    }
    let base = params_hash(&opts.check, &opts.outputs);
    crate::io::content_hash(&format!("{base}{extra}"))
}

/// Runs flipped inference over `pairs` (under `root`), writing under `out`. `model_digest`
/// identifies the model's bytes (so a new model recomputes everything). Bad frames are reported
/// and the others go on; the summary is written to `out/goat-occgen-flip.json` and returned.
pub fn run_flip(
    model: &dyn StereoModel,
    model_digest: &str,
    root: &Path,
    out: &Path,
    pairs: &[ImagePair],
    opts: &FlipOptions,
    progress: &dyn Progress,
) -> Result<FlipReport> {
    let share = opts.share;
    let dirs = Dirs::open(
        root,
        out,
        "goat-occgen-flip",
        share,
        opts.allow_outside_root,
    )?;
    let ext = disp_suffix(opts.disparity)?;
    let planned: Vec<Planned> = pairs
        .iter()
        .map(|p| Planned {
            key: &p.key,
            required: vec![p.left.clone(), p.right.clone()],
            other: p.gt.iter().cloned().collect(),
            outputs: planned_files(&dirs, p, opts, ext),
        })
        .collect();
    let run_files = run_file_names("goat-occgen-flip", share);
    let [list_name, summary_name] = &run_files;
    let described = model.describe();
    let hash = flip_params_hash(&described, model_digest, opts);
    let timers = Timers::default();
    let job = MirroredRun::new("flip", &hash, share, opts.overwrite, &run_files);
    let mut run = job.run(&dirs, (pairs, &planned), &[], progress, |p| {
        run_frame(model, &dirs, p, opts, &timers)
    })?;
    let (mut fractions, mut agree) = (Vec::new(), Vec::new());
    for (_, f) in run.done() {
        fractions.push([f.occluded.0, f.occluded.1]);
        agree.extend(f.agreement.clone());
    }

    // GOAT's list: `left right dispL dispR occL.npy occR.npy`, relative to the dataset root.
    let mut list = GoatList::default();
    let mut list_errors = Vec::new();
    let goat_list = if opts.outputs.npy {
        for (pair, _) in run.done() {
            let (sl, sr) = dirs_stems(&dirs, pair);
            let rel = |stem: &Path, suffix: &str| dirs.list_output(&with_suffix(stem, suffix));
            let cols = [
                dirs.list_path(&pair.left),
                dirs.list_path(&pair.right),
                rel(&sl, ext),
                rel(&sr, ext),
                rel(&sl, ".occ.npy"),
                rel(&sr, ".occ.npy"),
            ];
            list.push(&cols, &mut list_errors);
        }
        Some(list.write(&dirs.out, list_name)?)
    } else {
        None
    };
    let summary = FlipSummary {
        counts: FrameCounts::of(pairs.len(), run.mine.len(), &run.tally),
        model: described,
        check: CheckRecord::of(&opts.convention, opts.check),
        outputs: opts.outputs,
        disparity: opts.disparity,
        fill: opts.fill,
        max_lr_error: opts.max_lr_error,
        params_hash: hash,
        occluded: ViewFractions::of(&fractions),
        agreement_bad3: Agreement::weighted(&agree, |a| a.bad3),
        agreement_epe: Agreement::weighted(&agree, |a| a.epe),
        agreement: agree,
        errors: run.errors(list_errors),
        goat_list,
        list_refused: list.refused,
    };
    run.report(&dirs, summary_name, summary, timers.seconds())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Convention;

    /// A stand-in model that knows the exact answer for the inputs it was built with: the left
    /// disparity for (L, R), and the mirrored right disparity for (flip R, flip L).
    struct Oracle {
        answers: Vec<(RgbImage, DisparityMap)>,
    }

    impl StereoModel for Oracle {
        fn predict(&self, left: &RgbImage, _right: &RgbImage) -> Result<Prediction> {
            let (_, d) = self
                .answers
                .iter()
                .find(|(img, _)| img == left)
                .ok_or_else(|| Error::config("oracle", "unknown input"))?;
            Ok(Prediction {
                disparity: d.clone(),
                occlusion: None,
            })
        }
        fn has_occlusion(&self) -> bool {
            false
        }
        fn describe(&self) -> serde_json::Value {
            serde_json::json!("oracle")
        }
    }

    #[test]
    fn flipped_inference_of_exact_disparities_gives_the_lr_masks() {
        let mut occluded = 0;
        for i in 0..4 {
            let r = crate::testutil::small_scene(11, i);
            let oracle = Oracle {
                answers: vec![
                    (r.left.clone(), r.disp_left.clone()),
                    (flip_image(&r.right), flip_map(&r.disp_right)),
                ],
            };
            let p = flipped_inference(&oracle, &r.left, &r.right).unwrap();
            assert_eq!(p.left.disparity, r.disp_left);
            assert_eq!(p.right.disparity, r.disp_right);
            for conv in [Convention::Middlebury, Convention::Sttr] {
                let check = conv.check();
                let got = check.run(&p.left.disparity, &p.right.disparity).unwrap();
                let want = check.run(&r.disp_left, &r.disp_right).unwrap();
                assert_eq!(got, want);
                occluded += want.0.occlusion_mask().count();
            }
        }
        assert!(
            occluded > 1000,
            "scenes have occlusions to check: {occluded}"
        );
    }

    #[test]
    fn flips_are_involutions() {
        let d = DisparityMap::new(3, 2, vec![1.0, 2.0, 3.0, 4.0, f32::INFINITY, 6.0]).unwrap();
        assert_eq!(
            flip_map(&d).data(),
            &[3.0, 2.0, 1.0, 6.0, f32::INFINITY, 4.0]
        );
        assert_eq!(flip_map(&flip_map(&d)), d);
        let img = RgbImage::from_fn(3, 1, |x, _| image::Rgb([x as u8, 0, 0]));
        assert_eq!(flip_image(&img).get_pixel(0, 0)[0], 2);
    }

    #[test]
    fn background_fill_takes_the_farther_neighbour() {
        use Label::*;
        let d = DisparityMap::new(6, 1, vec![5.0, 20.0, 19.0, 9.0, 8.0, 30.0]).unwrap();
        let labels = LabelMap::new(
            6,
            1,
            vec![Visible, Occluded, OutOfView, Visible, Unknown, Occluded],
        )
        .unwrap();
        let f = fill_background(&d, &labels);
        // 1 and 2 lie between 5 and 9: the background is 5. Unknown stays; 5 has only 9 left.
        assert_eq!(f.data(), &[5.0, 5.0, 5.0, 9.0, 8.0, 9.0]);
    }

    #[test]
    fn agreement_counts_valid_pixels_only() {
        let est = DisparityMap::new(4, 1, vec![1.0, 5.0, 3.0, 2.0]).unwrap();
        let gt = DisparityMap::new(4, 1, vec![1.5, 1.0, f32::INFINITY, 2.0]).unwrap();
        let a = agreement("k", &est, &gt);
        assert_eq!(a.pixels, 3);
        assert!((a.bad3 - 100.0 / 3.0).abs() < 1e-9);
        assert!((a.epe - 4.5 / 3.0).abs() < 1e-9);
    }

    #[test]
    fn list_files_parse_and_name_bad_lines() {
        let l = ImagePair::from_list(
            Path::new("l.txt"),
            "a/im0.png a/im1.png a/gt.pfm\n# c\nb/0.png b/1.png\n",
        )
        .unwrap();
        assert_eq!(l.len(), 2);
        assert_eq!(l[0].gt.as_deref(), Some(Path::new("a/gt.pfm")));
        assert_eq!(
            l[1].out_stems(),
            (PathBuf::from("b/0"), PathBuf::from("b/1"))
        );
        let e = ImagePair::from_list(Path::new("l.txt"), "only-one\n").unwrap_err();
        assert!(
            e.to_string()
                .contains("l.txt: pairs: line 1: expected `LEFT RIGHT [LEFT_GT]`, got 1 fields"),
            "{e}"
        );
    }
}
