//! GOAT's training augmentations, applied to whole stereo samples, reproducibly.
//!
//! Every transform takes and returns a whole [`StereoSample`] (both images, both disparities,
//! both occlusion masks when present), so geometry can never desync between the pieces. A
//! [`Pipeline`] (JSON: an ordered list of ops, each with its probability and ranges) draws its
//! random numbers only from a generator seeded by the run seed and the sample's key
//! ([`crate::rng::derive_seed`]), so any sample's augmentation is reproducible alone, in any
//! order, on any thread count; every applied parameter is returned as JSON for the sample's
//! metadata.
//!
//! Disparity is never resampled: the only geometric ops are flips, crops and the right image's
//! vertical offset (which leaves disparity untouched), so sparse KITTI ground truth is never
//! interpolated with its invalid pixels.

mod chromatic;
mod color_transfer;
pub(crate) mod geometry;
mod masking;
/// The HTML preview of a pipeline.
pub mod preview;

use ::image::RgbImage;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

pub use chromatic::{apply_chromatic, ChromaticFactors};
pub use color_transfer::{lab_stats, lab_to_srgb, srgb_to_lab, transfer_lab, LabStats, LabSums};
pub use geometry::{crop, crop_truth, swap_flip, vertical_flip, vertical_offset};
pub use masking::{mask_right, MaskRect};

use crate::disparity::{DisparityMap, Mask};
use crate::error::{Error, Result};
use crate::rng::{derive_seed, Rng};

/// One stereo training sample: the two images and their ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoSample {
    /// Left image.
    pub left: RgbImage,
    /// Right image.
    pub right: RgbImage,
    /// The maps of the two views, each when known.
    pub truth: GroundTruth,
}

/// A sample's ground-truth maps, each when known: what a dataset's files give (or a check
/// computes) and augmentation moves with the images.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GroundTruth {
    /// Left-view disparity, when known.
    pub disp_left: Option<DisparityMap>,
    /// Right-view disparity, when known.
    pub disp_right: Option<DisparityMap>,
    /// Left occlusion mask (true = occluded), when known.
    pub occ_left: Option<Mask>,
    /// Right occlusion mask, when known.
    pub occ_right: Option<Mask>,
    /// Confidence of the left view's pseudo labels (their left-right disagreement in pixels,
    /// not finite where undefined), when known; moved with the disparity, never changed.
    pub lr_error_left: Option<DisparityMap>,
    /// Confidence of the right view's pseudo labels.
    pub lr_error_right: Option<DisparityMap>,
}

impl StereoSample {
    /// A sample of two images only.
    pub fn new(left: RgbImage, right: RgbImage) -> Result<Self> {
        let s = Self {
            left,
            right,
            truth: GroundTruth::default(),
        };
        s.check()?;
        Ok(s)
    }

    /// Width and height of the left image.
    pub fn size(&self) -> (usize, usize) {
        (self.left.width() as usize, self.left.height() as usize)
    }

    /// Checks that every piece has the same size.
    pub fn check(&self) -> Result<()> {
        let want = self.size();
        let mut sizes = vec![(
            "right image",
            (self.right.width() as usize, self.right.height() as usize),
        )];
        for (n, d) in [
            ("left disparity", &self.truth.disp_left),
            ("right disparity", &self.truth.disp_right),
            ("left lr_error", &self.truth.lr_error_left),
            ("right lr_error", &self.truth.lr_error_right),
        ] {
            if let Some(d) = d {
                sizes.push((n, (d.width(), d.height())));
            }
        }
        for (n, m) in [
            ("left occlusion", &self.truth.occ_left),
            ("right occlusion", &self.truth.occ_right),
        ] {
            if let Some(m) = m {
                sizes.push((n, (m.width(), m.height())));
            }
        }
        for (name, s) in sizes {
            if s != want {
                return Err(Error::config(
                    "augment",
                    format!(
                        "{name} is {}x{} but the left image is {}x{}",
                        s.0, s.1, want.0, want.1
                    ),
                ));
            }
        }
        Ok(())
    }
}

impl From<crate::synth::Rendered> for StereoSample {
    /// A goat-synth scene as a sample, with its exact disparities and occlusion masks.
    fn from(r: crate::synth::Rendered) -> Self {
        let truth = GroundTruth {
            occ_left: Some(r.labels_left.occlusion_mask()),
            occ_right: Some(r.labels_right.occlusion_mask()),
            disp_left: Some(r.disp_left),
            disp_right: Some(r.disp_right),
            ..GroundTruth::default()
        };
        Self {
            left: r.left,
            right: r.right,
            truth,
        }
    }
}

/// A closed range `[lo, hi]` to draw from uniformly.
pub type Range = [f64; 2];

fn draw(rng: &mut Rng, r: Range) -> f64 {
    if r[0] == r[1] {
        r[0]
    } else {
        rng.range(r[0], r[1])
    }
}

fn one() -> f64 {
    1.0
}
fn factor_range() -> Range {
    [0.8, 1.2]
}
fn half() -> f64 {
    0.5
}
fn offset_range() -> Range {
    [-2.0, 2.0]
}
fn mask_min() -> [u32; 2] {
    [40, 40]
}
fn mask_max() -> [u32; 2] {
    [120, 180]
}
fn yes() -> bool {
    true
}
fn one_u32() -> u32 {
    1
}

/// One op of a pipeline, as written in JSON (`{"op": "chromatic", "prob": 1.0, ...}`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case", deny_unknown_fields)]
pub enum Op {
    /// Brightness, contrast and gamma, the same for both views or (with probability
    /// `asymmetric_prob`) drawn independently per view.
    Chromatic {
        /// Probability of applying the op.
        #[serde(default = "one")]
        prob: f64,
        /// Brightness factor range.
        #[serde(default = "factor_range")]
        brightness: Range,
        /// Contrast factor range.
        #[serde(default = "factor_range")]
        contrast: Range,
        /// Gamma range.
        #[serde(default = "factor_range")]
        gamma: Range,
        /// Probability that the two views get independent factors.
        #[serde(default)]
        asymmetric_prob: f64,
    },
    /// LAB colour-domain adaptation of both views to target statistics.
    LabTransfer {
        /// Probability of applying the op.
        #[serde(default = "one")]
        prob: f64,
        /// Target LAB statistics (from `goat-augment stats`).
        target: LabStats,
    },
    /// Vertical offset of the right image only, sub-pixel (bilinear); disparity untouched.
    VerticalOffset {
        /// Probability of applying the op.
        #[serde(default = "half")]
        prob: f64,
        /// Offset range in pixels.
        #[serde(default = "offset_range")]
        range: Range,
    },
    /// Vertical flip of both views, disparities and masks together.
    VerticalFlip {
        /// Probability of applying the op.
        #[serde(default = "half")]
        prob: f64,
    },
    /// Rectangles of the right image replaced by its mean colour; left pixels whose match falls
    /// inside become occluded (unless `update_occlusion` is false).
    AsymmetricMask {
        /// Probability of applying the op.
        #[serde(default = "half")]
        prob: f64,
        /// Smallest rectangle, `[width, height]`.
        #[serde(default = "mask_min")]
        min_size: [u32; 2],
        /// Largest rectangle, `[width, height]`.
        #[serde(default = "mask_max")]
        max_size: [u32; 2],
        /// Most rectangles (1 to this many).
        #[serde(default = "one_u32")]
        max_count: u32,
        /// Mark the left pixels that match into a rectangle as occluded.
        #[serde(default = "yes")]
        update_occlusion: bool,
    },
    /// A random crop of `[height, width]`, the same window for every piece.
    RandomCrop {
        /// Crop size `[height, width]` (GOAT: 320x640).
        size: [u32; 2],
    },
    /// Swap the views and flip them horizontally (needs the right-view disparity).
    SwapFlip {
        /// Probability of applying the op.
        #[serde(default = "half")]
        prob: f64,
    },
}

/// An ordered list of ops.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    /// The ops, applied in order.
    pub ops: Vec<Op>,
}

/// GOAT's full chain with the paper's parameters (crop 320x640 at the end).
pub fn goat_pipeline() -> Pipeline {
    Pipeline {
        ops: vec![
            Op::Chromatic {
                prob: 1.0,
                brightness: factor_range(),
                contrast: factor_range(),
                gamma: factor_range(),
                asymmetric_prob: 0.2,
            },
            Op::VerticalOffset {
                prob: 0.5,
                range: offset_range(),
            },
            Op::VerticalFlip { prob: 0.09 },
            Op::AsymmetricMask {
                prob: 0.5,
                min_size: mask_min(),
                max_size: mask_max(),
                max_count: 1,
                update_occlusion: true,
            },
            Op::RandomCrop { size: [320, 640] },
        ],
    }
}

impl Pipeline {
    /// Parses a pipeline from JSON.
    pub fn from_json(text: &str) -> Result<Self> {
        let p: Pipeline = serde_json::from_str(text)
            .map_err(|e| Error::config("augment", format!("pipeline: {e}")))?;
        p.validate()?;
        Ok(p)
    }

    /// Checks probabilities and ranges.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::config("augment", m));
        for (i, op) in self.ops.iter().enumerate() {
            let prob = match op {
                Op::Chromatic {
                    prob,
                    brightness,
                    contrast,
                    gamma,
                    asymmetric_prob,
                } => {
                    for (n, r) in [
                        ("brightness", brightness),
                        ("contrast", contrast),
                        ("gamma", gamma),
                    ] {
                        if !(r[0] > 0.0 && r[0] <= r[1]) {
                            return bad(format!(
                                "op {i}: {n} range {r:?} must be positive and ordered"
                            ));
                        }
                    }
                    if !(0.0..=1.0).contains(asymmetric_prob) {
                        return bad(format!(
                            "op {i}: asymmetric_prob {asymmetric_prob} must be in [0, 1]"
                        ));
                    }
                    *prob
                }
                Op::LabTransfer { prob, .. }
                | Op::VerticalFlip { prob }
                | Op::SwapFlip { prob } => *prob,
                Op::VerticalOffset { prob, range } => {
                    if range[0] > range[1] {
                        return bad(format!("op {i}: range {range:?} is reversed"));
                    }
                    // An offset beyond any image is a typo; bounded, the row arithmetic
                    // cannot overflow.
                    if !range.iter().all(|v| v.is_finite() && v.abs() <= 1e6) {
                        return bad(format!(
                            "op {i}: range {range:?} must be finite and within +-1e6 pixels"
                        ));
                    }
                    *prob
                }
                Op::AsymmetricMask {
                    prob,
                    min_size,
                    max_size,
                    max_count,
                    ..
                } => {
                    if min_size[0] == 0
                        || min_size[1] == 0
                        || min_size[0] > max_size[0]
                        || min_size[1] > max_size[1]
                    {
                        return bad(format!(
                            "op {i}: mask sizes {min_size:?}..{max_size:?} are invalid"
                        ));
                    }
                    if *max_count == 0 {
                        return bad(format!("op {i}: max_count must be at least 1"));
                    }
                    *prob
                }
                Op::RandomCrop { size } => {
                    if size[0] == 0 || size[1] == 0 {
                        return bad(format!("op {i}: crop size {size:?} must be positive"));
                    }
                    1.0
                }
            };
            if !(0.0..=1.0).contains(&prob) {
                return bad(format!("op {i}: prob {prob} must be in [0, 1]"));
            }
        }
        Ok(())
    }

    /// Applies the pipeline to `sample` with the generator for (`run_seed`, `key`); returns the
    /// augmented sample and one JSON record per op (what was drawn, or that it was skipped).
    pub fn apply(
        &self,
        sample: &StereoSample,
        run_seed: u64,
        key: &str,
    ) -> Result<(StereoSample, Vec<Value>)> {
        self.apply_owned(sample.clone(), run_seed, key)
    }

    /// [`Pipeline::apply`] on a sample the caller no longer needs (no copy of the input).
    pub fn apply_owned(
        &self,
        sample: StereoSample,
        run_seed: u64,
        key: &str,
    ) -> Result<(StereoSample, Vec<Value>)> {
        sample.check()?;
        let mut rng = pipeline_rng(run_seed, key);
        let mut s = sample;
        let mut log = Vec::with_capacity(self.ops.len());
        for op in &self.ops {
            log.push(apply_op(op, &mut s, &mut rng)?);
        }
        Ok((s, log))
    }
}

/// The generator a pipeline draws from for (`run_seed`, `key`).
fn pipeline_rng(run_seed: u64, key: &str) -> Rng {
    Rng::new(derive_seed(run_seed, &format!("augment/{key}")))
}

/// The window of a [`Op::RandomCrop`]: `width` x `height` pixels from column `x0`, row `y0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CropWindow {
    /// The first column.
    pub x0: usize,
    /// The first row.
    pub y0: usize,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

impl CropWindow {
    /// The window a crop of `size` (`[height, width]`) draws from `rng` in a `(w, h)` sample;
    /// a crop larger than the sample is an error.
    fn draw(size: [u32; 2], (w, h): (usize, usize), rng: &mut Rng) -> Result<Self> {
        let (ch, cw) = (size[0] as usize, size[1] as usize);
        if ch > h || cw > w {
            return Err(Error::config(
                "augment",
                format!("crop {ch}x{cw} (height x width) is larger than the sample {h}x{w}"),
            ));
        }
        let y0 = rng.int(0, (h - ch) as i64) as usize;
        let x0 = rng.int(0, (w - cw) as i64) as usize;
        Ok(Self {
            x0,
            y0,
            width: cw,
            height: ch,
        })
    }

    /// The window `pipeline` would crop a `(w, h)` sample to with the generator for
    /// (`run_seed`, `key`), where its only op is a [`Op::RandomCrop`] (the draw depends on the
    /// size alone): a reader can then decode only that window ([`crate::loader::read_sample`]).
    /// `None` for any other pipeline; an error where the crop is larger than the sample.
    pub fn of_crop_only(
        pipeline: &Pipeline,
        (w, h): (usize, usize),
        run_seed: u64,
        key: &str,
    ) -> Option<Result<Self>> {
        let [Op::RandomCrop { size }] = pipeline.ops[..] else {
            return None;
        };
        Some(Self::draw(size, (w, h), &mut pipeline_rng(run_seed, key)))
    }

    /// The op's record in a sample's augmentation log.
    pub fn record(&self) -> Value {
        json!({"op": "random_crop", "x0": self.x0, "y0": self.y0, "width": self.width, "height": self.height})
    }
}

/// The LAB statistics of every image (PNG, JPEG, PPM) below `dirs`, searched recursively in
/// name order and read in parallel: the `target` of a `lab_transfer` op. An image that cannot
/// be read goes to `on_error` (in file order) and the others count. Returns the statistics and
/// the number of images measured; no pixel at all is an error.
pub fn lab_stats_of_dirs(
    dirs: &[std::path::PathBuf],
    mut on_error: impl FnMut(Error),
) -> Result<(LabStats, usize)> {
    use rayon::prelude::*;
    let mut files = Vec::new();
    for d in dirs {
        for e in walkdir::WalkDir::new(d).sort_by_file_name() {
            let e = e.map_err(|e| Error::config("augment", format!("cannot walk: {e}")).at(d))?;
            let ext = e.path().extension().and_then(|x| x.to_str());
            let ext = ext.map(str::to_ascii_lowercase);
            if e.file_type().is_file()
                && matches!(ext.as_deref(), Some("png" | "jpg" | "jpeg" | "ppm"))
            {
                files.push(e.into_path());
            }
        }
    }
    let limits = crate::Limits::default();
    let results: Vec<Result<LabSums>> = files
        .par_iter()
        .map(|f| {
            let mut s = LabSums::default();
            s.add(&crate::formats::read_rgb8(f, &limits)?);
            Ok(s)
        })
        .collect();
    let (mut total, mut measured) = (LabSums::default(), 0);
    for r in results {
        match r {
            Ok(s) => {
                total = total.merge(s);
                measured += 1;
            }
            Err(e) => on_error(e),
        }
    }
    let stats = total
        .stats()
        .ok_or_else(|| Error::config("augment", "no image pixels found"))?;
    Ok((stats, measured))
}

fn apply_op(op: &Op, s: &mut StereoSample, rng: &mut Rng) -> Result<Value> {
    // The coin is always tossed first, so an op's draws do not depend on earlier outcomes' counts.
    let applies = |rng: &mut Rng, p: f64| rng.unit() < p;
    Ok(match *op {
        Op::Chromatic {
            prob,
            brightness,
            contrast,
            gamma,
            asymmetric_prob,
        } => {
            if !applies(rng, prob) {
                return Ok(json!({"op": "chromatic", "applied": false}));
            }
            let asym = rng.unit() < asymmetric_prob;
            let f = |rng: &mut Rng| ChromaticFactors {
                brightness: draw(rng, brightness) as f32,
                contrast: draw(rng, contrast) as f32,
                gamma: draw(rng, gamma) as f32,
            };
            let fl = f(rng);
            let fr = if asym { f(rng) } else { fl };
            apply_chromatic(&mut s.left, fl);
            apply_chromatic(&mut s.right, fr);
            json!({"op": "chromatic", "applied": true, "asymmetric": asym, "left": fl, "right": fr})
        }
        Op::LabTransfer { prob, target } => {
            if !applies(rng, prob) {
                return Ok(json!({"op": "lab_transfer", "applied": false}));
            }
            let sl = transfer_lab(&mut s.left, &target);
            let sr = transfer_lab(&mut s.right, &target);
            json!({"op": "lab_transfer", "applied": true, "source_left": sl, "source_right": sr, "target": target})
        }
        Op::VerticalOffset { prob, range } => {
            if !applies(rng, prob) {
                return Ok(json!({"op": "vertical_offset", "applied": false}));
            }
            let dy = draw(rng, range) as f32;
            geometry::vertical_offset_in_place(&mut s.right, dy);
            json!({"op": "vertical_offset", "applied": true, "dy": dy})
        }
        Op::VerticalFlip { prob } => {
            if !applies(rng, prob) {
                return Ok(json!({"op": "vertical_flip", "applied": false}));
            }
            vertical_flip(s);
            json!({"op": "vertical_flip", "applied": true})
        }
        Op::AsymmetricMask {
            prob,
            min_size,
            max_size,
            max_count,
            update_occlusion,
        } => {
            if !applies(rng, prob) {
                return Ok(json!({"op": "asymmetric_mask", "applied": false}));
            }
            let (w, h) = s.size();
            let n = rng.int(1, i64::from(max_count)) as usize;
            let rects: Vec<MaskRect> = (0..n)
                .map(|_| {
                    let rw =
                        (rng.int(i64::from(min_size[0]), i64::from(max_size[0])) as usize).min(w);
                    let rh =
                        (rng.int(i64::from(min_size[1]), i64::from(max_size[1])) as usize).min(h);
                    let x0 = rng.int(0, (w - rw) as i64) as usize;
                    let y0 = rng.int(0, (h - rh) as i64) as usize;
                    MaskRect {
                        x0,
                        y0,
                        width: rw,
                        height: rh,
                    }
                })
                .collect();
            let newly = mask_right(s, &rects, update_occlusion);
            json!({"op": "asymmetric_mask", "applied": true, "rects": rects, "newly_occluded": newly})
        }
        Op::RandomCrop { size } => {
            let win = CropWindow::draw(size, s.size(), rng)?;
            crop(s, win.x0, win.y0, win.width, win.height);
            win.record()
        }
        Op::SwapFlip { prob } => {
            if !applies(rng, prob) {
                return Ok(json!({"op": "swap_flip", "applied": false}));
            }
            if s.truth.disp_left.is_some() && s.truth.disp_right.is_none() {
                return Ok(
                    json!({"op": "swap_flip", "applied": false, "reason": "no right-view disparity"}),
                );
            }
            swap_flip(s);
            json!({"op": "swap_flip", "applied": true})
        }
    })
}

#[cfg(test)]
mod tests;
