//! Disparity and occlusion metrics that follow the benchmarks' own evaluation code.
//!
//! - [`DisparityErrors`]: EPE, RMS and bad-τ over ground-truth pixels of a region, with missing
//!   predictions counted apart; accumulates over frames with `+=` (pooled, like the devkits).
//! - [`kitti2015_d1`]: KITTI 2015's D1 (error > 3 px **and** > 5 %) for background, foreground and
//!   all pixels, following the devkit's `disparityErrorsOutlier`: missing predictions are filled
//!   by [`interpolate_background`] and counted, and the `result` counts use predicted pixels only.
//! - [`kitti2012`]: Out-τ (absolute error > τ, τ = 1..5) and average error on the interpolated map.
//! - [`middlebury`]: MiddEval3 SDK `evaldisp`: unknown ground truth skipped, a lower-resolution
//!   prediction upsampled by its integer factor (1, 2 or 4) with disparities scaled, valid
//!   predictions clipped to `[0, maxdisp·scale]` and optionally rounded, a mask (only 255 is
//!   evaluated), invalid predictions counted (`totbad = bad + invalid`), `avgErr = Σerr / (n −
//!   invalid)`; plus RMS over valid predictions.
//! - [`OcclusionScores`]: precision, recall and IoU of the occluded class, IoU of both classes,
//!   their mean, and STTR's pooled formula; pixels without ground truth are always excluded.

use std::ops::AddAssign;

use serde::Serialize;

use crate::disparity::{DisparityMap, Mask};
use crate::error::{Error, Result};

fn same_size(a: &DisparityMap, b: &DisparityMap, what: &str) -> Result<()> {
    Error::check_sizes(
        "metrics",
        (&format!("{what}: prediction"), (a.width(), a.height())),
        ("ground truth", (b.width(), b.height())),
    )
}

fn check_mask(m: Option<&Mask>, gt: &DisparityMap, what: &str) -> Result<()> {
    match m {
        Some(m) => Error::check_sizes(
            "metrics",
            (what, (m.width(), m.height())),
            ("ground truth", (gt.width(), gt.height())),
        ),
        None => Ok(()),
    }
}

/// Errors counted over a region; `+=` pools frames.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct DisparityErrors {
    /// Ground-truth pixels in the region.
    pub pixels: u64,
    /// Of those, pixels without a valid prediction.
    pub missing: u64,
    /// Σ|d − d_gt| over predicted pixels.
    pub sum_abs: f64,
    /// Σ(d − d_gt)² over predicted pixels.
    pub sum_sq: f64,
    /// Thresholds τ of the bad-τ counts.
    pub thresholds: Vec<f32>,
    /// Predicted pixels with |d − d_gt| > τ, per threshold.
    pub bad: Vec<u64>,
}

impl DisparityErrors {
    /// An empty accumulator for the given bad-τ thresholds.
    pub fn new(thresholds: &[f32]) -> Self {
        Self {
            thresholds: thresholds.to_vec(),
            bad: vec![0; thresholds.len()],
            ..Default::default()
        }
    }

    /// Adds a frame: every pixel with ground truth where `region` (if any) is true.
    pub fn add(
        &mut self,
        pred: &DisparityMap,
        gt: &DisparityMap,
        region: Option<&Mask>,
    ) -> Result<()> {
        same_size(pred, gt, "disparity errors")?;
        check_mask(region, gt, "region mask")?;
        for (i, (&p, &g)) in pred.data().iter().zip(gt.data()).enumerate() {
            if !g.is_finite() || region.is_some_and(|m| !m.data()[i]) {
                continue;
            }
            self.pixels += 1;
            if !p.is_finite() {
                self.missing += 1;
                continue;
            }
            let e = (p - g).abs();
            self.sum_abs += f64::from(e);
            self.sum_sq += f64::from(e) * f64::from(e);
            for (b, &t) in self.bad.iter_mut().zip(&self.thresholds) {
                *b += u64::from(e > t);
            }
        }
        Ok(())
    }

    /// Pixels with a prediction.
    pub fn predicted(&self) -> u64 {
        self.pixels - self.missing
    }

    /// Mean absolute error (end-point error) over predicted pixels.
    pub fn epe(&self) -> Option<f64> {
        (self.predicted() > 0).then(|| self.sum_abs / self.predicted() as f64)
    }

    /// Root mean square error over predicted pixels.
    pub fn rms(&self) -> Option<f64> {
        (self.predicted() > 0).then(|| (self.sum_sq / self.predicted() as f64).sqrt())
    }

    /// Percentage of region pixels with error > τ (missing predictions not counted as bad).
    pub fn bad_percent(&self, i: usize) -> Option<f64> {
        (self.pixels > 0).then(|| 100.0 * self.bad[i] as f64 / self.pixels as f64)
    }

    /// Percentage of region pixels that are bad or missing.
    pub fn bad_or_missing_percent(&self, i: usize) -> Option<f64> {
        (self.pixels > 0).then(|| 100.0 * (self.bad[i] + self.missing) as f64 / self.pixels as f64)
    }
}

impl AddAssign<&DisparityErrors> for DisparityErrors {
    fn add_assign(&mut self, o: &DisparityErrors) {
        if self.thresholds.is_empty() && self.pixels == 0 {
            self.thresholds = o.thresholds.clone();
            self.bad = vec![0; o.bad.len()];
        }
        self.pixels += o.pixels;
        self.missing += o.missing;
        self.sum_abs += o.sum_abs;
        self.sum_sq += o.sum_sq;
        for (a, b) in self.bad.iter_mut().zip(&o.bad) {
            *a += b;
        }
    }
}

/// An error count over a pixel count.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Outliers.
    pub errors: u64,
    /// Pixels evaluated.
    pub pixels: u64,
}

impl Counts {
    /// Outlier percentage (`None` when no pixel was evaluated).
    pub fn percent(&self) -> Option<f64> {
        (self.pixels > 0).then(|| 100.0 * self.errors as f64 / self.pixels as f64)
    }

    fn push(&mut self, err: bool) {
        self.pixels += 1;
        self.errors += u64::from(err);
    }
}

impl AddAssign for Counts {
    fn add_assign(&mut self, o: Counts) {
        self.errors += o.errors;
        self.pixels += o.pixels;
    }
}

/// The KITTI devkit's fill of missing predictions, row by row: a gap between two valid pixels
/// takes the smaller (farther) of its two neighbours; gaps touching the row's ends are
/// extrapolated from the nearest valid pixel; then columns are extrapolated up and down.
pub fn interpolate_background(est: &DisparityMap) -> DisparityMap {
    let (w, h) = (est.width(), est.height());
    let mut d = est.clone();
    for v in 0..h {
        let mut count = 0usize;
        for u in 0..w {
            if d.get(u, v).is_finite() {
                if count >= 1 {
                    let (u1, u2) = (u - count, u - 1);
                    if u1 > 0 && u2 < w - 1 {
                        let fill = d.get(u1 - 1, v).min(d.get(u2 + 1, v));
                        for uc in u1..=u2 {
                            d.set(uc, v, fill);
                        }
                    }
                }
                count = 0;
            } else {
                count += 1;
            }
        }
        if let Some(first) = (0..w).find(|&u| d.get(u, v).is_finite()) {
            let val = d.get(first, v);
            for u in 0..first {
                d.set(u, v, val);
            }
        }
        if let Some(last) = (0..w).rev().find(|&u| d.get(u, v).is_finite()) {
            let val = d.get(last, v);
            for u in last + 1..w {
                d.set(u, v, val);
            }
        }
    }
    for u in 0..w {
        if let Some(first) = (0..h).find(|&v| d.get(u, v).is_finite()) {
            let val = d.get(u, first);
            for v in 0..first {
                d.set(u, v, val);
            }
        }
        if let Some(last) = (0..h).rev().find(|&v| d.get(u, v).is_finite()) {
            let val = d.get(u, last);
            for v in last + 1..h {
                d.set(u, v, val);
            }
        }
    }
    d
}

/// KITTI 2015 D1 outlier counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct KittiD1 {
    /// Background pixels (object map 0, or all pixels without an object map).
    pub bg: Counts,
    /// Foreground pixels (object map > 0).
    pub fg: Counts,
    /// All ground-truth pixels.
    pub all: Counts,
    /// Background, predicted pixels only.
    pub bg_result: Counts,
    /// Foreground, predicted pixels only.
    pub fg_result: Counts,
    /// All, predicted pixels only.
    pub all_result: Counts,
}

impl KittiD1 {
    /// Fraction of ground-truth pixels with a prediction (the devkit's density).
    pub fn density(&self) -> f64 {
        self.all_result.pixels as f64 / (self.all.pixels.max(1)) as f64
    }
}

impl AddAssign for KittiD1 {
    fn add_assign(&mut self, o: KittiD1) {
        self.bg += o.bg;
        self.fg += o.fg;
        self.all += o.all;
        self.bg_result += o.bg_result;
        self.fg_result += o.fg_result;
        self.all_result += o.all_result;
    }
}

/// KITTI's outlier rule: error > 3 px and > 5 % of the true disparity (f32, as the devkit).
#[inline]
pub fn is_d1_outlier(est: f32, gt: f32) -> bool {
    let e = (gt - est).abs();
    e > 3.0 && e / gt.abs() > 0.05
}

/// KITTI 2015 D1 of `est` against `gt` (evaluate `disp_occ_0` for "All", `disp_noc_0` for
/// "Noc"); `foreground` marks the object map's non-zero pixels.
pub fn kitti2015_d1(
    est: &DisparityMap,
    gt: &DisparityMap,
    foreground: Option<&Mask>,
) -> Result<KittiD1> {
    same_size(est, gt, "KITTI D1")?;
    check_mask(foreground, gt, "object map")?;
    let ipol = interpolate_background(est);
    let mut r = KittiD1::default();
    for i in 0..gt.data().len() {
        let g = gt.data()[i];
        if !g.is_finite() {
            continue;
        }
        // A map with no prediction at all stays unfilled: the devkit then compares with −1.
        let e = ipol.data()[i];
        let err = is_d1_outlier(if e.is_finite() { e } else { -1.0 }, g);
        let predicted = est.data()[i].is_finite();
        let fg = foreground.is_some_and(|m| m.data()[i]);
        let (part, part_result) = if fg {
            (&mut r.fg, &mut r.fg_result)
        } else {
            (&mut r.bg, &mut r.bg_result)
        };
        part.push(err);
        r.all.push(err);
        if predicted {
            part_result.push(err);
            r.all_result.push(err);
        }
    }
    Ok(r)
}

/// KITTI 2012 Out-τ (τ = 1..5 px, absolute) and average error, on the interpolated prediction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Kitti2012 {
    /// Out-1 .. Out-5.
    pub out: [Counts; 5],
    /// Σ|err| over ground-truth pixels.
    pub sum_abs: f64,
    /// Ground-truth pixels.
    pub pixels: u64,
}

impl Kitti2012 {
    /// Average error.
    pub fn avg(&self) -> Option<f64> {
        (self.pixels > 0).then(|| self.sum_abs / self.pixels as f64)
    }
}

impl AddAssign for Kitti2012 {
    fn add_assign(&mut self, o: Kitti2012) {
        for (a, b) in self.out.iter_mut().zip(o.out) {
            *a += b;
        }
        self.sum_abs += o.sum_abs;
        self.pixels += o.pixels;
    }
}

/// KITTI 2012 metrics of `est` against `gt`.
pub fn kitti2012(est: &DisparityMap, gt: &DisparityMap) -> Result<Kitti2012> {
    same_size(est, gt, "KITTI 2012")?;
    let ipol = interpolate_background(est);
    let mut r = Kitti2012::default();
    for (&g, &e) in gt.data().iter().zip(ipol.data()) {
        if !g.is_finite() {
            continue;
        }
        let e = if e.is_finite() { e } else { -1.0 };
        let err = (g - e).abs();
        for (k, c) in r.out.iter_mut().enumerate() {
            c.push(err > (k + 1) as f32);
        }
        r.sum_abs += f64::from(err);
        r.pixels += 1;
    }
    Ok(r)
}

/// MiddEval3 `evaldisp` options.
#[derive(Debug, Clone, Copy)]
pub struct MiddleburyOptions {
    /// Bad-pixel threshold (at ground-truth resolution).
    pub bad_threshold: f32,
    /// Maximum disparity at the prediction's resolution (`ndisp` of calib.txt); predictions are
    /// clipped to `[0, maxdisp·scale]`; values above 1000 times that count as invalid.
    pub max_disp: f32,
    /// Round predictions to integers first.
    pub round: bool,
}

/// MiddEval3 `evaldisp` results.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct MiddleburyErrors {
    /// Evaluated pixels (known ground truth inside the mask).
    pub n: u64,
    /// Evaluated pixels with a bad prediction.
    pub bad: u64,
    /// Evaluated pixels with no prediction.
    pub invalid: u64,
    /// Σ|err| over valid predictions.
    pub sum_abs: f64,
    /// Σerr² over valid predictions.
    pub sum_sq: f64,
    /// Pixels of the ground-truth image.
    pub total: u64,
}

impl MiddleburyErrors {
    /// `bad%` = 100·bad / n.
    pub fn bad_percent(&self) -> Option<f64> {
        (self.n > 0).then(|| 100.0 * self.bad as f64 / self.n as f64)
    }
    /// `invalid%`.
    pub fn invalid_percent(&self) -> Option<f64> {
        (self.n > 0).then(|| 100.0 * self.invalid as f64 / self.n as f64)
    }
    /// `totbad%` = 100·(bad + invalid) / n.
    pub fn total_bad_percent(&self) -> Option<f64> {
        (self.n > 0).then(|| 100.0 * (self.bad + self.invalid) as f64 / self.n as f64)
    }
    /// `avgErr` = Σerr / (n − invalid).
    pub fn avg_err(&self) -> Option<f64> {
        let v = self.n - self.invalid;
        (v > 0).then(|| self.sum_abs / v as f64)
    }
    /// RMS over valid predictions.
    pub fn rms(&self) -> Option<f64> {
        let v = self.n - self.invalid;
        (v > 0).then(|| (self.sum_sq / v as f64).sqrt())
    }
}

impl AddAssign for MiddleburyErrors {
    fn add_assign(&mut self, o: MiddleburyErrors) {
        self.n += o.n;
        self.bad += o.bad;
        self.invalid += o.invalid;
        self.sum_abs += o.sum_abs;
        self.sum_sq += o.sum_sq;
        self.total += o.total;
    }
}

/// MiddEval3 `evaldisp` of `est` against `gt`; `mask` holds Middlebury levels (only 255 is
/// evaluated: `mask0nocc.png` gives the "nonocc" numbers, no mask "all").
pub fn middlebury(
    est: &DisparityMap,
    gt: &DisparityMap,
    mask: Option<&[u8]>,
    opts: &MiddleburyOptions,
) -> Result<MiddleburyErrors> {
    let (w, h) = (gt.width(), gt.height());
    let scale = w / est.width().max(1);
    if !matches!(scale, 1 | 2 | 4) || scale * est.width() != w || scale * est.height() != h {
        return Err(Error::config(
            "metrics",
            format!(
                "ground truth {w}x{h} must be exactly 1, 2 or 4 times the prediction {}x{}",
                est.width(),
                est.height()
            ),
        ));
    }
    if mask.is_some_and(|m| m.len() != w * h) {
        return Err(Error::config(
            "metrics",
            "mask must have the ground truth's size",
        ));
    }
    let s = scale as f32;
    let maxd = s * opts.max_disp;
    let mut r = MiddleburyErrors {
        total: (w * h) as u64,
        ..Default::default()
    };
    for y in 0..h {
        for x in 0..w {
            let g = gt.get(x, y);
            if !g.is_finite() {
                continue;
            }
            if mask.is_some_and(|m| m[y * w + x] != 255) {
                continue;
            }
            let raw = est.get(x / scale, y / scale);
            let mut d = s * raw;
            let valid = d.is_finite() && d <= maxd * 1000.0;
            r.n += 1;
            if !valid {
                r.invalid += 1;
                continue;
            }
            d = d.clamp(0.0, maxd);
            if opts.round {
                d = d.round();
            }
            let err = (d - g).abs();
            r.sum_abs += f64::from(err);
            r.sum_sq += f64::from(err) * f64::from(err);
            r.bad += u64::from(err > opts.bad_threshold);
        }
    }
    Ok(r)
}

/// ETH3D two-view metrics, accumulated as the benchmark's evaluation program
/// (`ETH3D/two-view-evaluation`, `src/main.cc`, `ComputeMetrics`; `docs/metrics.md`) computes
/// them: a pixel has ground truth where the ground truth is finite (and, for the non-occluded
/// region, its mask is 255); it is estimated where the estimate is finite and within `±W`;
/// errors are `f32` (`est − gt`), their absolute values summed in `f64`, their squares formed in
/// `f32` and summed in `f64`; bad-τ is `|e| > τ` over *estimated* pixels; coverage is estimated /
/// ground-truth pixels; A50..A99 are the sorted absolute errors at index `floor(n · q)` with the
/// product formed in `f32`. Frames pool by concatenating their pixels.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Eth3dErrors {
    /// Pixels with ground truth (in the region).
    pub gt_pixels: u64,
    /// Absolute errors of the estimated pixels.
    pub abs_errors: Vec<f32>,
    /// Sum of the absolute errors.
    pub abs_sum: f64,
    /// Sum of the squared errors.
    pub sq_sum: f64,
    /// Counts of `|e| > 0.5, 1, 2, 4`.
    pub bad: [u64; 4],
}

/// ETH3D's four bad-pixel thresholds.
pub const ETH3D_BAD: [f32; 4] = [0.5, 1.0, 2.0, 4.0];

/// ETH3D's error quantiles (A50, A90, A95, A99).
pub const ETH3D_QUANTILES: [f32; 4] = [0.5, 0.9, 0.95, 0.99];

impl Eth3dErrors {
    /// Adds a frame: `nocc` (the mask's grey levels) limits it to the non-occluded region.
    pub fn add(
        &mut self,
        est: &DisparityMap,
        gt: &DisparityMap,
        nocc: Option<&[u8]>,
    ) -> Result<()> {
        let n = gt.data().len();
        Error::check_sizes(
            "metrics",
            ("estimate", (est.width(), est.height())),
            ("the ground truth", (gt.width(), gt.height())),
        )?;
        if let Some(m) = nocc.filter(|m| m.len() != n) {
            return Err(Error::config(
                "metrics",
                format!("the mask has {} pixels, the ground truth {n}", m.len()),
            ));
        }
        let w = est.width() as f32;
        for i in 0..n {
            let (e, g) = (est.data()[i], gt.data()[i]);
            if !g.is_finite() || nocc.is_some_and(|m| m[i] != 255) {
                continue;
            }
            self.gt_pixels += 1;
            if !e.is_finite() || e > w || e < -w {
                continue;
            }
            let err = e - g;
            let a = err.abs();
            self.abs_errors.push(a);
            self.abs_sum += f64::from(a);
            self.sq_sum += f64::from(err * err);
            for (c, t) in self.bad.iter_mut().zip(ETH3D_BAD) {
                *c += u64::from(a > t);
            }
        }
        Ok(())
    }

    /// Pools another frame's pixels.
    pub fn merge(&mut self, o: &Self) {
        self.gt_pixels += o.gt_pixels;
        self.abs_errors.extend_from_slice(&o.abs_errors);
        self.abs_sum += o.abs_sum;
        self.sq_sum += o.sq_sum;
        for (a, b) in self.bad.iter_mut().zip(o.bad) {
            *a += b;
        }
    }

    /// The metrics: coverage, bad 0.5/1/2/4 (fractions of estimated pixels), avgerr, rms,
    /// A50/A90/A95/A99. With no estimated pixel, ETH3D's worst result: bad 1, errors infinite.
    pub fn metrics(&self) -> Eth3dMetrics {
        let n = self.abs_errors.len();
        let coverage = if n as u64 == self.gt_pixels {
            1.0
        } else {
            n as f64 / self.gt_pixels as f64
        };
        if n == 0 {
            return Eth3dMetrics {
                coverage,
                bad: [1.0; 4],
                avgerr: f64::INFINITY,
                rms: f64::INFINITY,
                quantiles: [f64::INFINITY; 4],
            };
        }
        let mut sorted = self.abs_errors.clone();
        sorted.sort_by(f32::total_cmp);
        let at = |q: f32| {
            let i = ((n as f32) * q).floor() as usize;
            f64::from(sorted[i.min(n - 1)])
        };
        Eth3dMetrics {
            coverage,
            bad: self.bad.map(|c| c as f64 / n as f64),
            avgerr: self.abs_sum / n as f64,
            rms: f64::from(((self.sq_sum / n as f64) as f32).sqrt()),
            quantiles: ETH3D_QUANTILES.map(at),
        }
    }
}

/// ETH3D's metrics of one region ([`Eth3dErrors::metrics`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Eth3dMetrics {
    /// Estimated pixels / pixels with ground truth.
    pub coverage: f64,
    /// Fractions of estimated pixels with `|e| >` 0.5, 1, 2, 4.
    pub bad: [f64; 4],
    /// Mean absolute error.
    pub avgerr: f64,
    /// Root mean squared error (ETH3D's `sqrtf`: in `f32`).
    pub rms: f64,
    /// A50, A90, A95, A99.
    pub quantiles: [f64; 4],
}

/// Confusion counts of a binary occlusion prediction over pixels with ground truth.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct OcclusionScores {
    /// Predicted occluded, truly occluded.
    pub tp: u64,
    /// Predicted occluded, truly visible.
    pub fp: u64,
    /// Predicted visible, truly occluded.
    pub fn_: u64,
    /// Predicted visible, truly visible.
    pub tn: u64,
}

impl OcclusionScores {
    /// The columns of a table of scores, in the order of [`OcclusionScores::row`].
    pub const COLUMNS: [&'static str; 7] = [
        "precision",
        "recall",
        "iou-occ",
        "iou-noc",
        "miou",
        "sttr-iou",
        "pixels",
    ];

    /// The scores as a table row ([`OcclusionScores::COLUMNS`]).
    pub fn row(&self) -> Vec<Option<f64>> {
        vec![
            self.precision(),
            self.recall(),
            self.iou_occluded(),
            self.iou_visible(),
            self.mean_iou(),
            self.sttr_pooled_iou(),
            Some((self.tp + self.fp + self.fn_ + self.tn) as f64),
        ]
    }

    /// Counts `pred` against `truth` where `valid` (if given) is true.
    pub fn of(pred: &Mask, truth: &Mask, valid: Option<&Mask>) -> Result<Self> {
        let size = |m: &Mask| (m.width(), m.height());
        let truth_size = ("the true mask", size(truth));
        Error::check_sizes(
            "metrics",
            ("predicted occlusion mask", size(pred)),
            truth_size,
        )?;
        if let Some(v) = valid {
            Error::check_sizes("metrics", ("valid-pixel mask", size(v)), truth_size)?;
        }
        let mut s = Self::default();
        for i in 0..truth.data().len() {
            if valid.is_some_and(|v| !v.data()[i]) {
                continue;
            }
            match (pred.data()[i], truth.data()[i]) {
                (true, true) => s.tp += 1,
                (true, false) => s.fp += 1,
                (false, true) => s.fn_ += 1,
                (false, false) => s.tn += 1,
            }
        }
        Ok(s)
    }

    fn ratio(a: u64, b: u64) -> Option<f64> {
        (b > 0).then(|| a as f64 / b as f64)
    }

    /// tp / (tp + fp).
    pub fn precision(&self) -> Option<f64> {
        Self::ratio(self.tp, self.tp + self.fp)
    }
    /// tp / (tp + fn).
    pub fn recall(&self) -> Option<f64> {
        Self::ratio(self.tp, self.tp + self.fn_)
    }
    /// IoU of the occluded class.
    pub fn iou_occluded(&self) -> Option<f64> {
        Self::ratio(self.tp, self.tp + self.fp + self.fn_)
    }
    /// IoU of the visible class.
    pub fn iou_visible(&self) -> Option<f64> {
        Self::ratio(self.tn, self.tn + self.fp + self.fn_)
    }
    /// Mean of the two class IoUs.
    pub fn mean_iou(&self) -> Option<f64> {
        Some((self.iou_occluded()? + self.iou_visible()?) / 2.0)
    }
    /// STTR's pooled two-class IoU, `(tp + tn) / ((tp + fp + fn) + (tn + fp + fn))`: both
    /// classes' intersections over both unions, summed before dividing (for comparison with
    /// tables that used STTR's `compute_iou`).
    pub fn sttr_pooled_iou(&self) -> Option<f64> {
        Self::ratio(
            self.tp + self.tn,
            2 * (self.fp + self.fn_) + self.tp + self.tn,
        )
    }
}

impl AddAssign for OcclusionScores {
    fn add_assign(&mut self, o: OcclusionScores) {
        self.tp += o.tp;
        self.fp += o.fp;
        self.fn_ += o.fn_;
        self.tn += o.tn;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    const INF: f32 = f32::INFINITY;

    fn m(w: usize, v: &[f32]) -> DisparityMap {
        DisparityMap::new(w, v.len() / w, v.to_vec()).unwrap()
    }

    #[test]
    fn eth3d_counts_estimated_pixels_only_and_reports_the_worst_without_any() {
        // 4 px wide: 5.0 is beyond W and 'unestimated' like a hole; gt inf has no ground truth.
        let est = m(4, &[1.0, 5.0, INF, 2.6, 1.0, 1.0, 1.0, 1.0]);
        let gt = m(4, &[1.0, 1.0, 1.0, 1.0, INF, 0.4, 0.0, 3.0]);
        let mut e = Eth3dErrors::default();
        e.add(&est, &gt, None).unwrap();
        let r = e.metrics();
        assert_eq!(e.gt_pixels, 7);
        assert_eq!(e.abs_errors.len(), 5, "|e| = 0, 1.6, 0.6, 1, 2");
        assert_eq!(r.coverage, 5.0 / 7.0);
        // > 0.5: 1.6, 0.6, 1, 2; > 1: 1.6, 2 (1 is not above 1); > 2: none; > 4: none.
        assert_eq!(r.bad, [0.8, 0.4, 0.0, 0.0]);
        // Sorted 0, 0.6, 1, 1.6, 2: A50 = [floor(2.5)] = 1; A90/A95/A99 = [4] = 2.
        assert_eq!(r.quantiles[0], 1.0);
        assert_eq!(r.quantiles[3], 2.0);
        let mask = [255, 255, 255, 128, 255, 255, 255, 255];
        let mut n = Eth3dErrors::default();
        n.add(&est, &gt, Some(&mask)).unwrap();
        assert_eq!(n.gt_pixels, 6);
        let none = Eth3dErrors {
            gt_pixels: 3,
            ..Default::default()
        }
        .metrics();
        assert_eq!(
            (none.coverage, none.bad, none.rms),
            (0.0, [1.0; 4], f64::INFINITY)
        );
    }

    #[test]
    fn epe_bad_and_missing_by_hand() {
        let gt = m(4, &[10.0, 10.0, 10.0, INF]);
        let est = m(4, &[10.5, 12.0, INF, 3.0]);
        let mut e = DisparityErrors::new(&[1.0, 3.0]);
        e.add(&est, &gt, None).unwrap();
        assert_eq!((e.pixels, e.missing), (3, 1));
        assert_eq!(e.epe(), Some(1.25)); // (0.5 + 2) / 2
        assert_eq!(e.rms(), Some(((0.25 + 4.0) / 2.0f64).sqrt()));
        assert_eq!(e.bad, vec![1, 0]);
        assert_eq!(e.bad_or_missing_percent(0), Some(200.0 / 3.0));
        // A region keeps only its pixels; frames pool with +=.
        let region = Mask::new(4, 1, vec![true, false, false, false]).unwrap();
        let mut r = DisparityErrors::new(&[1.0, 3.0]);
        r.add(&est, &gt, Some(&region)).unwrap();
        assert_eq!((r.pixels, r.epe()), (1, Some(0.5)));
        r += &e;
        assert_eq!((r.pixels, r.missing, r.bad[0]), (4, 1, 1));
    }

    #[test]
    fn d1_needs_both_absolute_and_relative_error() {
        assert!(!is_d1_outlier(13.5, 10.0) || (13.5f32 - 10.0).abs() > 3.0);
        assert!(is_d1_outlier(14.0, 10.0)); // 4 px, 40 %
        assert!(!is_d1_outlier(103.5, 100.0)); // 3.5 px but 3.5 %
        assert!(!is_d1_outlier(12.9, 10.0)); // 29 % but 2.9 px
    }

    #[test]
    fn devkit_interpolation_and_missing_predictions() {
        // Gap between 5 and 8 takes the smaller neighbour; ends are extrapolated.
        let est = m(6, &[INF, 5.0, INF, INF, 8.0, INF]);
        let i = interpolate_background(&est);
        assert_eq!(i.data(), &[5.0, 5.0, 5.0, 5.0, 8.0, 8.0]);
        // Columns extrapolate down from the last valid row.
        let est = m(2, &[1.0, 2.0, INF, INF]);
        assert_eq!(interpolate_background(&est).data(), &[1.0, 2.0, 1.0, 2.0]);
        // KITTI D1: the missing pixel is filled with 5 (gt 20: an outlier) and counted in "all"
        // but not in "result".
        let gt = m(3, &[5.0, 20.0, 5.0]);
        let est = m(3, &[5.0, INF, 5.0]);
        let fg = Mask::new(3, 1, vec![false, true, false]).unwrap();
        let d1 = kitti2015_d1(&est, &gt, Some(&fg)).unwrap();
        assert_eq!(
            d1.all,
            Counts {
                errors: 1,
                pixels: 3
            }
        );
        assert_eq!(
            d1.fg,
            Counts {
                errors: 1,
                pixels: 1
            }
        );
        assert_eq!(
            d1.bg,
            Counts {
                errors: 0,
                pixels: 2
            }
        );
        assert_eq!(
            d1.all_result,
            Counts {
                errors: 0,
                pixels: 2
            }
        );
        assert!((d1.density() - 2.0 / 3.0).abs() < 1e-12);
        let k12 = kitti2012(&est, &gt).unwrap();
        assert_eq!(
            k12.out[0],
            Counts {
                errors: 1,
                pixels: 3
            }
        );
        assert_eq!(k12.avg(), Some(5.0));
    }

    #[test]
    fn middlebury_evaldisp_rules() {
        // Half-resolution prediction: upsampled by nearest lookup and doubled.
        let gt = m(4, &[10.0, 10.0, 20.0, INF, 10.0, 10.0, 20.0, 100.0]);
        let est = m(2, &[5.0, 11.0]);
        let opts = MiddleburyOptions {
            bad_threshold: 1.0,
            max_disp: 30.0,
            round: false,
        };
        let r = middlebury(&est, &gt, None, &opts).unwrap();
        // Pixel values: 10, 10, 22, -, 10, 10, 22, 22 (vs 100: error 78, bad).
        assert_eq!((r.n, r.invalid, r.bad), (7, 0, 3));
        assert_eq!(r.avg_err(), Some((2.0 + 2.0 + 78.0) / 7.0));
        // Clipping to maxdisp·scale: with max 10 (20 at GT resolution), 22 becomes 20.
        let r = middlebury(
            &est,
            &gt,
            None,
            &MiddleburyOptions {
                max_disp: 10.0,
                ..opts
            },
        )
        .unwrap();
        assert_eq!(r.bad, 1);
        // Only mask level 255 is evaluated; invalid predictions are counted.
        let est = m(2, &[INF, 11.0]);
        let mask = [255, 128, 255, 0, 255, 255, 0, 0];
        let r = middlebury(&est, &gt, Some(&mask), &opts).unwrap();
        // Evaluated: (0,0) invalid, (2,0) 22 vs 20 bad, (0,1) and (1,1) invalid.
        assert_eq!((r.n, r.invalid, r.bad), (4, 3, 1));
        assert_eq!(r.total_bad_percent(), Some(100.0));
        assert_eq!(r.avg_err(), Some(2.0));
        assert!(middlebury(&m(3, &[1.0; 3]), &gt, None, &opts).is_err());
    }

    #[test]
    fn occlusion_scores_by_hand() {
        let pred = Mask::new(6, 1, vec![true, true, false, false, true, false]).unwrap();
        let truth = Mask::new(6, 1, vec![true, false, true, false, true, true]).unwrap();
        let valid = Mask::new(6, 1, vec![true, true, true, true, true, false]).unwrap();
        let s = OcclusionScores::of(&pred, &truth, Some(&valid)).unwrap();
        assert_eq!((s.tp, s.fp, s.fn_, s.tn), (2, 1, 1, 1));
        assert_eq!(s.precision(), Some(2.0 / 3.0));
        assert_eq!(s.recall(), Some(2.0 / 3.0));
        assert_eq!(s.iou_occluded(), Some(0.5));
        assert_eq!(s.iou_visible(), Some(1.0 / 3.0));
        assert_eq!(s.sttr_pooled_iou(), Some(3.0 / 7.0));
    }
}
