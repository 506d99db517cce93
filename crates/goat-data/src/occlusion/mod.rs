//! Left-right consistency checks: per-pixel occlusion [`Label`]s from disparity in both views.
//!
//! For a left pixel with disparity `d_L`, its match in the right view is at `x − d_L`; the right
//! view is the mirror (`x + d_R`), computed directly rather than by flipping, because the two are
//! not symmetric under truncation and boundary rules (flipping gives IoU 0.93 against STTR's
//! right masks). Each step is an explicit knob of [`LrCheck`]; the named [`Convention`]s are
//! presets that reproduce published masks bit for bit:
//!
//! - [`Convention::Middlebury`]: target column rounded half away from zero; occluded when the
//!   target is outside the image, has no ground truth, or `|d_L − d_R(target)| ≥ 1`. Reproduces
//!   Middlebury 2014's `mask0nocc.png` and `mask1nocc.png`.
//! - [`Convention::Sttr`]: STTR's `find_occ_mask`, which GOAT copied and trained with: truncation,
//!   `|Δ| > 1`, out of view when `x − d ≤ 0` (left) or `x + d ≥ W` (right), and pixels whose own
//!   or target disparity is `≤ 0` (or missing) not occluded. Reproduces the SceneFlow masks STTR
//!   ships.
//!
//! Where only the left view has ground truth, [`LeftOnly`] labels the left view from its own
//! disparity (a z-buffer over each row's forward warp; `left_only.rs`, `docs/left-only.md`).

use serde::{Deserialize, Serialize};

use crate::disparity::DisparityMap;
use crate::error::{Error, Result};
use crate::labels::{Label, LabelMap};

mod left_only;
mod rows;
mod vertical;

pub use left_only::LeftOnly;

/// Samples per view in one band of [`LrCheck::run_bands_bottom_up`]: two views' bands, their
/// labels and the kernel's scratch rows stay well inside a 2 MB L2 cache.
const BAND_SAMPLES: usize = 32 * 1024;

/// How the target column is turned into a sample of the other view's disparity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Rounding {
    /// Nearest column, halves away from zero.
    Round,
    /// Truncation toward zero (numpy's `astype(int)`; floor for the positive columns in view).
    Floor,
    /// Linear interpolation between the two neighbouring columns (both must have ground truth).
    Bilinear,
}

/// When a target counts as outside the other image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Boundary {
    /// The sampled column(s) must lie in `0..W` after rounding.
    Columns,
    /// STTR's rule on the unrounded target: left `x − d ≤ 0`, right `x + d ≥ W`.
    Sttr,
}

/// What a target without ground truth means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum UnknownTarget {
    /// The pixel is occluded (Middlebury).
    Occluded,
    /// Nothing can be said: the pixel is [`Label::Unknown`] (STTR: not occluded).
    Unknown,
}

impl UnknownTarget {
    /// The label of a pixel whose target has no ground truth.
    fn label(self) -> Label {
        match self {
            UnknownTarget::Occluded => Label::Occluded,
            UnknownTarget::Unknown => Label::Unknown,
        }
    }
}

/// Every knob of a left-right check.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LrCheck {
    /// Largest consistent disparity difference, in pixels.
    pub threshold: f32,
    /// Whether a difference equal to the threshold is already inconsistent (`≥`) or not (`>`).
    pub inclusive: bool,
    /// How the target column is sampled.
    pub rounding: Rounding,
    /// When a target is outside the other view.
    pub boundary: Boundary,
    /// What a target without ground truth means.
    pub unknown_target: UnknownTarget,
    /// Treat disparities `≤ 0` as "no ground truth" (STTR's and KITTI's convention).
    pub nonpositive_is_unknown: bool,
}

/// Named presets of [`LrCheck`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Convention {
    /// Reproduces Middlebury 2014's official `mask0nocc.png` / `mask1nocc.png`.
    Middlebury,
    /// Reproduces STTR's (and GOAT's) `find_occ_mask`.
    Sttr,
}

impl Convention {
    /// The knobs of this preset.
    pub fn check(self) -> LrCheck {
        match self {
            Convention::Middlebury => LrCheck {
                threshold: 1.0,
                inclusive: true,
                rounding: Rounding::Round,
                boundary: Boundary::Columns,
                unknown_target: UnknownTarget::Occluded,
                nonpositive_is_unknown: false,
            },
            Convention::Sttr => LrCheck {
                threshold: 1.0,
                inclusive: false,
                rounding: Rounding::Floor,
                boundary: Boundary::Sttr,
                unknown_target: UnknownTarget::Unknown,
                nonpositive_is_unknown: true,
            },
        }
    }

    /// The preset's name.
    pub fn name(self) -> &'static str {
        match self {
            Convention::Middlebury => "middlebury",
            Convention::Sttr => "sttr",
        }
    }
}

impl std::str::FromStr for Convention {
    type Err = crate::Error;

    /// Parses a preset's name (`middlebury`, `sttr`), as the summaries and manifests write it.
    fn from_str(s: &str) -> crate::Result<Self> {
        match s {
            "middlebury" => Ok(Convention::Middlebury),
            "sttr" => Ok(Convention::Sttr),
            other => Err(crate::Error::config(
                "convention",
                format!("unknown convention {other:?}: expected middlebury or sttr"),
            )),
        }
    }
}

/// Which view is being labelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Left,
    Right,
}

impl LrCheck {
    /// Labels of the left view and of the right view.
    pub fn run(&self, left: &DisparityMap, right: &DisparityMap) -> Result<(LabelMap, LabelMap)> {
        Error::check_sizes(
            "lr-check",
            ("left disparity", (left.width(), left.height())),
            ("right", (right.width(), right.height())),
        )?;
        Ok(self.label(left, right))
    }

    /// [`Self::run`] on two views of `w`x`h` pixels given as row-major values, top row first,
    /// any non-finite value meaning "no ground truth" (as in a [`DisparityMap`]), read where
    /// they are: a caller holding the values elsewhere (a NumPy array) spares the copies into
    /// maps. Knobs or widths the vectorised kernel does not cover, and values that are not
    /// `w`x`h`, go through [`Self::run`] on copies (its errors).
    pub fn run_rows(
        &self,
        left: &[f32],
        right: &[f32],
        (w, h): (usize, usize),
    ) -> Result<(LabelMap, LabelMap)> {
        let (l, r) = self.run_rows_coded(left, right, (w, h), Label::ALL)?;
        Ok((
            LabelMap::new(w, h, l).expect("same dimensions"),
            LabelMap::new(w, h, r).expect("same dimensions"),
        ))
    }

    /// [`Self::run_rows`] with each label written as `codes[label as usize]`
    /// (`Label::ALL.map(Label::is_occluded)` gives the occlusion masks, `[0, 1, 2, 3]` the
    /// labels as bytes), straight
    /// from the kernel's loop: no label maps and no second pass over them. Returns both views'
    /// codes, top row first.
    pub fn run_rows_coded<T: Copy>(
        &self,
        left: &[f32],
        right: &[f32],
        (w, h): (usize, usize),
        codes: [T; 4],
    ) -> Result<(Vec<T>, Vec<T>)> {
        let n = w.checked_mul(h);
        if !self.kernel_covers(w) || h == 0 || n != Some(left.len()) || n != Some(right.len()) {
            let l = DisparityMap::new(w, h, left.to_vec())?;
            let r = DisparityMap::new(w, h, right.to_vec())?;
            let (l, r) = self.run(&l, &r)?;
            let coded = |m: LabelMap| m.into_data().into_iter().map(|x| codes[x as usize]);
            return Ok((coded(l).collect(), coded(r).collect()));
        }
        let unknown = codes[Label::Unknown as usize];
        let mut out = (vec![unknown; left.len()], vec![unknown; left.len()]);
        self.label_kernels(left, right, w, false, codes, &mut out.0, &mut out.1);
        Ok(out)
    }

    /// Labels of the left view only.
    pub fn run_left(&self, left: &DisparityMap, right: &DisparityMap) -> Result<LabelMap> {
        self.run(left, right).map(|(l, _)| l)
    }

    #[inline]
    fn consistency(&self, a: f32, b: f32) -> Label {
        let delta = (a - b).abs();
        if (self.inclusive && delta >= self.threshold) || delta > self.threshold {
            Label::Occluded
        } else {
            Label::Visible
        }
    }

    #[inline]
    fn known(&self, v: f32) -> Option<f32> {
        (v.is_finite() && !(self.nonpositive_is_unknown && v <= 0.0)).then_some(v)
    }

    /// Labels both views (of one size). The integer roundings go to the vectorised kernel of
    /// [`rows`], with the knobs that shape its control flow as const parameters (one loop per
    /// combination, no per-pixel tests of the knobs); bilinear sampling and views wider than
    /// [`rows::MAX_WIDTH`] take the scalar `f64` path.
    fn label(&self, left: &DisparityMap, right: &DisparityMap) -> (LabelMap, LabelMap) {
        let (w, h) = (left.width(), left.height());
        if !self.kernel_covers(w) {
            return (
                self.label_scalar_view(left, right, Side::Left),
                self.label_scalar_view(right, left, Side::Right),
            );
        }
        let mut out = (vec![Label::Unknown; w * h], vec![Label::Unknown; w * h]);
        self.label_kernels(
            left.data(),
            right.data(),
            w,
            false,
            Label::ALL,
            &mut out.0,
            &mut out.1,
        );
        (
            LabelMap::new(w, h, out.0).expect("same dimensions"),
            LabelMap::new(w, h, out.1).expect("same dimensions"),
        )
    }

    /// The scalar path on one view, its boundary and side made const parameters.
    fn label_scalar_view(&self, src: &DisparityMap, dst: &DisparityMap, side: Side) -> LabelMap {
        let (w, h) = (src.width(), src.height());
        let unknown_target = self.unknown_target.label();
        let mut out = vec![Label::Unknown; w * h];
        let o = &mut out;
        match (self.boundary == Boundary::Sttr, side == Side::Left) {
            (true, true) => self.label_scalar::<true, true>(src, dst, o, unknown_target),
            (true, false) => self.label_scalar::<true, false>(src, dst, o, unknown_target),
            (false, true) => self.label_scalar::<false, true>(src, dst, o, unknown_target),
            (false, false) => self.label_scalar::<false, false>(src, dst, o, unknown_target),
        }
        LabelMap::new(w, h, out).expect("same dimensions")
    }

    /// The vectorised kernel on both views or a band of their rows, into `out_left` and
    /// `out_right` (each as long as `l`); `bottom_up` for maps stored bottom row first.
    #[allow(clippy::too_many_arguments)]
    fn label_kernels<T: Copy>(
        &self,
        l: &[f32],
        r: &[f32],
        w: usize,
        bottom_up: bool,
        codes: [T; 4],
        out_left: &mut [T],
        out_right: &mut [T],
    ) {
        let unknown_target = self.unknown_target.label();
        let knobs = rows::Knobs {
            threshold: self.threshold,
            inclusive: self.inclusive,
            nonpositive_is_unknown: self.nonpositive_is_unknown,
            unknown_target,
        };
        let round = self.rounding == Rounding::Round;
        let sttr = self.boundary == Boundary::Sttr;
        macro_rules! go {
            ($($r:literal, $st:literal;)*) => {
                match (round, sttr) {
                    $(($r, $st) => rows::label_views::<T, $r, $st>(
                        l, r, w, bottom_up, knobs, codes, out_left, out_right,
                    ),)*
                }
            };
        }
        go! { true, true; true, false; false, true; false, false; }
    }

    /// Whether the vectorised kernel covers these knobs for `w`-wide views (bilinear sampling
    /// and very wide views need the scalar path on canonical maps).
    pub(crate) fn kernel_covers(&self, w: usize) -> bool {
        self.rounding != Rounding::Bilinear && w > 0 && w <= rows::MAX_WIDTH
    }

    /// Labels of both `w`x`h` views from disparities that arrive in bands of rows, bottom row
    /// first (a PFM file's own order, any non-finite value meaning "no ground truth"); top row
    /// first like [`Self::run`]. `fill(left, right)` puts the next rows of each view into its
    /// buffer (a whole number of rows, the same for both).
    ///
    /// The check of a row needs only that row of both views, so a frame streams through bands
    /// that stay in cache from being read to being checked: landing two whole 2 MB maps in
    /// memory and reading them back cost more than the check itself. It also spares goat-occgen
    /// a flipping and canonicalising pass over both maps. Call only where
    /// [`Self::kernel_covers`] `w`.
    pub(crate) fn run_bands_bottom_up(
        &self,
        w: usize,
        h: usize,
        fill: impl FnMut(&mut [f32], &mut [f32]) -> Result<()>,
    ) -> Result<(LabelMap, LabelMap)> {
        self.run_bands(w, h, BAND_SAMPLES / w.max(1), fill)
    }

    /// [`Self::run_bands_bottom_up`] in bands of `band` rows.
    fn run_bands(
        &self,
        w: usize,
        h: usize,
        band: usize,
        mut fill: impl FnMut(&mut [f32], &mut [f32]) -> Result<()>,
    ) -> Result<(LabelMap, LabelMap)> {
        assert!(
            self.kernel_covers(w),
            "the kernel does not cover these knobs"
        );
        let band = band.clamp(1, h.max(1));
        // Band storage comes from (and goes back to) this thread's pool, and so can the labels
        // (see `LabelMap::into_data`): a batch job reuses the same buffers for every frame.
        let buffer = || {
            crate::io::reused_buffer(band * w, 0.0).ok_or_else(|| {
                Error::limit("lr-check", format!("cannot allocate a band of {band}x{w}"))
            })
        };
        let mut bufs = (buffer()?, buffer()?);
        let labels = || {
            crate::io::reused_buffer(w * h, Label::Unknown).ok_or_else(|| {
                Error::limit("lr-check", format!("cannot allocate labels for {w}x{h}"))
            })
        };
        let mut out = (labels()?, labels()?);
        let mut done = 0;
        while done < h {
            let k = band.min(h - done);
            let (l, r) = (&mut bufs.0[..k * w], &mut bufs.1[..k * w]);
            fill(l, r)?;
            // File rows done..done+k are image rows h-done-k..h-done.
            let rows = (h - done - k) * w..(h - done) * w;
            let (ol, or) = (&mut out.0[rows.clone()], &mut out.1[rows]);
            self.label_kernels(l, r, w, true, Label::ALL, ol, or);
            done += k;
        }
        crate::io::recycle(bufs.0);
        crate::io::recycle(bufs.1);
        Ok((
            LabelMap::new(w, h, out.0).expect("same dimensions"),
            LabelMap::new(w, h, out.1).expect("same dimensions"),
        ))
    }

    /// The scalar path, in `f64` like the numpy originals: bilinear sampling (two gathers and a
    /// blend per pixel), very wide views, and the reference the kernel of [`rows`] is tested
    /// against.
    fn label_scalar<const STTR: bool, const LEFT: bool>(
        &self,
        src: &DisparityMap,
        dst: &DisparityMap,
        out: &mut [Label],
        unknown_target: Label,
    ) {
        let w = src.width();
        let wf = w as f64;
        for y in 0..src.height() {
            let (srow, drow) = (src.row(y), dst.row(y));
            for (x, (&raw, o)) in srow
                .iter()
                .zip(out[y * w..(y + 1) * w].iter_mut())
                .enumerate()
            {
                let xf = x as f64;
                let d = if raw.is_finite() { raw } else { 0.0 };
                let target = if LEFT {
                    xf - f64::from(d)
                } else {
                    xf + f64::from(d)
                };
                let sttr_out = STTR && (if LEFT { target <= 0.0 } else { target >= wf });
                *o = if sttr_out {
                    Label::OutOfView
                } else if self.known(raw).is_none() {
                    Label::Unknown
                } else {
                    match self.sample(drow, target, w) {
                        Sample::OutOfView => Label::OutOfView,
                        Sample::Unknown => unknown_target,
                        Sample::Value(v) => self.consistency(raw, v),
                    }
                };
            }
        }
    }

    /// The left-right disagreement of each pixel of both views, in pixels: `|d(x) − d'(t)|`
    /// with `t` the target column sampled as this check samples it (its rounding, boundary and
    /// "no ground truth" rules), NaN where it is undefined (no disparity, a target out of view
    /// or without ground truth). The confidence of a pseudo label (`lr_error`,
    /// `docs/conventions.md`): a pixel is consistent exactly where its disagreement is below the
    /// check's threshold.
    pub fn disagreement(&self, left: &DisparityMap, right: &DisparityMap) -> Result<[Vec<f32>; 2]> {
        Error::check_sizes(
            "lr-check",
            ("left disparity", (left.width(), left.height())),
            ("right", (right.width(), right.height())),
        )?;
        Ok([
            self.disagreement_of(left, right, true),
            self.disagreement_of(right, left, false),
        ])
    }

    fn disagreement_of(&self, src: &DisparityMap, dst: &DisparityMap, left: bool) -> Vec<f32> {
        let w = src.width();
        let wf = w as f64;
        let mut out = Vec::with_capacity(w * src.height());
        for y in 0..src.height() {
            let drow = dst.row(y);
            for (x, &raw) in src.row(y).iter().enumerate() {
                let Some(d) = self.known(raw) else {
                    out.push(f32::NAN);
                    continue;
                };
                let t = if left {
                    x as f64 - f64::from(d)
                } else {
                    x as f64 + f64::from(d)
                };
                let sttr_out =
                    self.boundary == Boundary::Sttr && (if left { t <= 0.0 } else { t >= wf });
                out.push(match self.sample(drow, t, w) {
                    Sample::Value(v) if !sttr_out => (d - v).abs(),
                    _ => f32::NAN,
                });
            }
        }
        out
    }

    #[inline]
    fn sample(&self, row: &[f32], t: f64, w: usize) -> Sample {
        let col = |c: i64| -> Option<usize> { (c >= 0 && c < w as i64).then_some(c as usize) };
        let c = match self.rounding {
            Rounding::Round => round_half_away(t),
            Rounding::Floor => t as i64, // `as` truncates toward zero, like numpy's astype(int)
            Rounding::Bilinear => {
                let c0 = floor(t);
                // Saturating: a target beyond i64 (a huge disparity) is out of view, not an
                // overflow.
                let c1 = if c0 as f64 == t {
                    c0
                } else {
                    c0.saturating_add(1)
                };
                return match (col(c0), col(c1)) {
                    (Some(i0), Some(i1)) => match (self.known(row[i0]), self.known(row[i1])) {
                        (Some(a), Some(b)) => {
                            let f = (t - c0 as f64) as f32;
                            Sample::Value(a * (1.0 - f) + b * f)
                        }
                        _ => Sample::Unknown,
                    },
                    _ => Sample::OutOfView,
                };
            }
        };
        match col(c) {
            None => Sample::OutOfView,
            Some(i) => self.known(row[i]).map_or(Sample::Unknown, Sample::Value),
        }
    }
}

/// `t.round()` (halves away from zero) without a libm call: baseline x86-64 has no rounding
/// instruction, and `f64::round` in the per-pixel loop cost more than everything else together.
/// Exact for targets `x ± d` (an integer and an `f32`), whose `t ± 0.5` is representable.
#[inline]
fn round_half_away(t: f64) -> i64 {
    if t >= 0.0 {
        (t + 0.5) as i64
    } else {
        -((-t + 0.5) as i64)
    }
}

/// `t.floor()` without a libm call.
#[inline]
fn floor(t: f64) -> i64 {
    let i = t as i64;
    if i as f64 > t {
        i.saturating_sub(1)
    } else {
        i
    }
}

enum Sample {
    OutOfView,
    Unknown,
    Value(f32),
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The disagreement is below the threshold exactly where the check says visible, and NaN
    /// exactly where it says out of view or unknown.
    #[test]
    fn disagreement_agrees_with_the_labels() {
        let l = DisparityMap::new(6, 1, vec![1.0, 1.0, 2.0, 2.4, f32::INFINITY, 0.6]).unwrap();
        let r = DisparityMap::new(6, 1, vec![1.0, 2.0, 2.0, 1.0, 3.0, f32::INFINITY]).unwrap();
        for conv in [Convention::Middlebury, Convention::Sttr] {
            let check = conv.check();
            let (ll, lr) = check.run(&l, &r).unwrap();
            let [el, er] = check.disagreement(&l, &r).unwrap();
            for (labels, err) in [(&ll, &el), (&lr, &er)] {
                for (lab, e) in labels.data().iter().zip(err) {
                    match lab {
                        Label::Visible => assert!(*e <= check.threshold, "{conv:?} {e}"),
                        Label::Occluded => {
                            assert!(e.is_nan() || *e >= check.threshold, "{conv:?} {e}")
                        }
                        Label::OutOfView | Label::Unknown => {
                            assert!(e.is_nan(), "{conv:?} {lab:?} {e}")
                        }
                    }
                }
            }
        }
        // Left pixel 2 (d 2) lands on right column 0 (d 1): 1 px apart.
        let [el, _] = Convention::Middlebury.check().disagreement(&l, &r).unwrap();
        assert_eq!(el[2], 1.0);
    }

    /// Values read in place (NaN, -inf and +inf all "no ground truth") give the labels of the
    /// maps, for every preset and rounding; values that are not `w`x`h` are refused as a map of
    /// them is.
    #[test]
    fn run_rows_reads_values_in_place_as_maps_read_them() {
        let (w, h) = (23, 5);
        let mut s = 11u64;
        let mut next = || {
            s = crate::rng::mix(s);
            s
        };
        let mut value = || match next() % 9 {
            0 => f32::NAN,
            1 => f32::NEG_INFINITY,
            2 => f32::INFINITY,
            3 => -1.5,
            4 => 0.0,
            _ => (next() % 4000) as f32 / 100.0,
        };
        let left: Vec<f32> = (0..w * h).map(|_| value()).collect();
        let right: Vec<f32> = (0..w * h).map(|_| value()).collect();
        let (l, r) = (
            DisparityMap::new(w, h, left.clone()).unwrap(),
            DisparityMap::new(w, h, right.clone()).unwrap(),
        );
        for rounding in [Rounding::Round, Rounding::Floor, Rounding::Bilinear] {
            for conv in [Convention::Middlebury, Convention::Sttr] {
                let check = LrCheck {
                    rounding,
                    ..conv.check()
                };
                let want = check.run(&l, &r).unwrap();
                assert_eq!(check.run_rows(&left, &right, (w, h)).unwrap(), want);
                // Codes written by the kernel's loop: the masks and the label bytes.
                let masks = Label::ALL.map(Label::is_occluded);
                let (ml, mr) = check.run_rows_coded(&left, &right, (w, h), masks).unwrap();
                assert_eq!(ml, want.0.occlusion_mask().data());
                assert_eq!(mr, want.1.occlusion_mask().data());
                let bytes = Label::ALL.map(|x| x as u8 + 10);
                let (bl, _) = check.run_rows_coded(&left, &right, (w, h), bytes).unwrap();
                let want_bytes: Vec<u8> = want.0.data().iter().map(|&x| x as u8 + 10).collect();
                assert_eq!(bl, want_bytes);
            }
        }
        let check = Convention::Sttr.check();
        assert!(check.run_rows(&left, &right[1..], (w, h)).is_err());
        assert!(check.run_rows(&left, &right, (w + 1, h)).is_err());
        assert!(check.run_rows(&[], &[], (0, 0)).is_err());
    }

    /// Disparities at every edge of the kernel's arithmetic: missing, signed zeros, integers
    /// (ceil = floor), exact halves and their neighbours one ulp away (rounding ties), values
    /// near the width (boundary rules), tiny ones around what `f64` absorbs next to a column,
    /// huge (clamped) and ordinary fractions.
    fn edge_disparity(next: &mut impl FnMut() -> u64, w: usize) -> f32 {
        let k = (next() % (w as u64 + 4)) as f32 - 2.0;
        let half = k + 0.5;
        // Shifts around the largest one f64 absorbs next to some column (`x − δ` rounding to x).
        let absorbed = rows::f64_absorbs(1 + (next() % w as u64) as usize);
        let near = [
            absorbed,
            2.0 * absorbed,
            0.5 * absorbed,
            f32::from_bits(absorbed.to_bits() + 1),
        ][(next() % 4) as usize];
        match next() % 18 {
            16 => near,
            17 => -near,
            0 => f32::INFINITY,
            1 => 0.0,
            2 => -0.0,
            3 => k,
            4 => -k,
            5 => half,
            6 => -half,
            7 => f32::from_bits(half.to_bits() + 1),
            8 => f32::from_bits(half.to_bits() - 1),
            9 => f32::from_bits(k.abs().to_bits() + 1),
            10 => [1e-8, -1e-8, 1e-30, 0.499_999_97, 0.500_000_06][(next() % 5) as usize],
            // Past 2^22, 2^23 and 2^24 the kernel's f32 arithmetic stops being exact (its
            // columns stay out of view); NaN and -inf are "no ground truth" like +inf.
            11 => [
                1e30,
                -1e30,
                5e6,
                -5e6,
                4_194_305.0,
                f32::MAX,
                8_388_607.5,
                -8_388_607.5,
                8_388_609.0,
                16_777_218.0,
                f32::NAN,
                f32::NEG_INFINITY,
            ][(next() % 12) as usize],
            12 => -((next() % 4000) as f32 / 97.0),
            _ => (next() % 4000) as f32 / 97.0,
        }
    }

    #[test]
    fn convention_names_parse_back() {
        for c in [Convention::Middlebury, Convention::Sttr] {
            assert_eq!(c.name().parse::<Convention>().unwrap(), c);
            let json = serde_json::to_string(&c).unwrap();
            assert_eq!(json, format!("\"{}\"", c.name()));
        }
        let e = "numpy".parse::<Convention>().unwrap_err();
        assert!(
            e.to_string().contains("unknown convention \"numpy\""),
            "{e}"
        );
    }

    #[test]
    fn bottom_up_raw_rows_give_the_labels_of_the_canonical_maps() {
        // As goat-occgen feeds PFM payloads: rows reversed, NaN and -inf left in place.
        let mut rng = crate::rng::Rng::new(0xb0770u64);
        let mut next = || rng.next_u64();
        for case in 0..40 {
            let (w, h) = (1 + (next() % 50) as usize, 1 + (next() % 5) as usize);
            let mut gen = || {
                (0..w * h)
                    .map(|_| match next() % 9 {
                        0 => f32::NAN,
                        1 => f32::NEG_INFINITY,
                        _ => edge_disparity(&mut next, w),
                    })
                    .collect::<Vec<f32>>()
            };
            let (l, r) = (gen(), gen());
            let stored = |v: &[f32]| {
                v.chunks_exact(w)
                    .rev()
                    .flatten()
                    .copied()
                    .collect::<Vec<_>>()
            };
            for check in [
                Convention::Sttr.check(),
                Convention::Middlebury.check(),
                LrCheck {
                    rounding: Rounding::Floor,
                    boundary: Boundary::Columns,
                    ..Convention::Middlebury.check()
                },
            ] {
                let maps = (
                    DisparityMap::new(w, h, l.clone()).unwrap(),
                    DisparityMap::new(w, h, r.clone()).unwrap(),
                );
                let want = check.run(&maps.0, &maps.1).unwrap();
                let (sl, sr) = (stored(&l), stored(&r));
                // Bands of every height, the last one short.
                for band in [1, 2, h] {
                    let mut at = 0;
                    let got = check
                        .run_bands(w, h, band, |bl, br| {
                            bl.copy_from_slice(&sl[at..at + bl.len()]);
                            br.copy_from_slice(&sr[at..at + br.len()]);
                            at += bl.len();
                            Ok(())
                        })
                        .unwrap();
                    assert_eq!(got, want, "case {case} {check:?} band {band}");
                }
            }
        }
        let bilinear = LrCheck {
            rounding: Rounding::Bilinear,
            ..Convention::Middlebury.check()
        };
        assert!(!bilinear.kernel_covers(1));
    }

    #[test]
    fn vector_kernel_equals_the_scalar_f64_path() {
        // Every knob combination the kernel compiles, against the scalar path on the same maps.
        let mut rng = crate::rng::Rng::new(0x5eedu64);
        let mut next = || rng.next_u64();
        let mut compared = 0usize;
        for case in 0..400 {
            let w = 1 + (next() % 70) as usize;
            let h = 1 + (next() % 3) as usize;
            let mut gen = || {
                (0..w * h)
                    .map(|_| edge_disparity(&mut next, w))
                    .collect::<Vec<_>>()
            };
            let l = DisparityMap::new(w, h, gen()).unwrap();
            let r = DisparityMap::new(w, h, gen()).unwrap();
            let check = LrCheck {
                threshold: [1.0, 0.5, 3.0][case % 3],
                inclusive: case % 2 == 0,
                rounding: [Rounding::Round, Rounding::Floor][(case / 2) % 2],
                boundary: [Boundary::Columns, Boundary::Sttr][(case / 4) % 2],
                unknown_target: [UnknownTarget::Occluded, UnknownTarget::Unknown][(case / 8) % 2],
                nonpositive_is_unknown: (case / 16) % 2 == 0,
            };
            let both = check.label(&l, &r);
            for (src, dst, side, fast) in
                [(&l, &r, Side::Left, both.0), (&r, &l, Side::Right, both.1)]
            {
                let slow = check.label_scalar_view(src, dst, side);
                for (i, (a, b)) in fast.data().iter().zip(slow.data()).enumerate() {
                    assert_eq!(
                        a,
                        b,
                        "{check:?} {side:?} pixel {i} of {w}x{h}: d = {}, other row {:?}",
                        src.data()[i],
                        &dst.data()[(i / w) * w..(i / w + 1) * w]
                    );
                }
                compared += w * h;
            }
        }
        assert!(compared > 20_000, "{compared}");
    }

    #[test]
    fn sttr_preset_equals_a_transcription_of_the_numpy_rule() {
        // The STTR preset against a direct f64 transcription of STTR's numpy rule, on random
        // maps with missing, zero, negative and integer disparities.
        let mut rng = crate::rng::Rng::new(0x1234u64);
        let mut next = || rng.next_u64();
        for _ in 0..50 {
            let w = 1 + (next() % 40) as usize;
            let h = 1 + (next() % 4) as usize;
            let mut gen = || {
                (0..w * h)
                    .map(|_| match next() % 10 {
                        0 => f32::INFINITY,
                        1 => 0.0,
                        2 => -((next() % 5) as f32),
                        3 => (next() % 8) as f32, // integers: the ceil/floor edge
                        _ => (next() % 4000) as f32 / 97.0,
                    })
                    .collect::<Vec<f32>>()
            };
            let l = DisparityMap::new(w, h, gen()).unwrap();
            let r = DisparityMap::new(w, h, gen()).unwrap();
            let (fl, fr) = Convention::Sttr.check().run(&l, &r).unwrap();
            let (rl, rr) = sttr_reference(&l, &r);
            assert_eq!(fl.occlusion_mask().data(), &rl[..]);
            assert_eq!(fr.occlusion_mask().data(), &rr[..]);
        }
    }

    /// STTR's `find_occ_mask` written out in `f64` like its numpy original.
    fn sttr_reference(l: &DisparityMap, r: &DisparityMap) -> (Vec<bool>, Vec<bool>) {
        let w = l.width();
        let z = |v: f32| if v.is_finite() { v } else { 0.0 };
        let mut ol = Vec::new();
        let mut or = Vec::new();
        for y in 0..l.height() {
            for x in 0..w {
                // (numpy would index past the row for a negative disparity near the right edge;
                // its result is masked out by `d <= 0` anyway, so it is not looked up here.)
                let dl = z(l.get(x, y));
                let t = x as f64 - f64::from(dl);
                let oob = t <= 0.0;
                let wrong = !oob && dl > 0.0 && {
                    let sel = z(r.get(t as usize, y));
                    (sel - dl).abs() > 1.0 && sel > 0.0
                };
                ol.push(wrong || oob);
                let dr = z(r.get(x, y));
                let t = x as f64 + f64::from(dr);
                let oob = t >= w as f64;
                let wrong = !oob && dr > 0.0 && {
                    let sel = z(l.get(t as usize, y));
                    (sel - dr).abs() > 1.0 && sel > 0.0
                };
                or.push(wrong || oob);
            }
        }
        (ol, or)
    }

    #[test]
    fn integer_rounding_matches_std() {
        for k in -3000..3000 {
            for d in [
                0.0f32,
                0.5,
                0.25,
                0.499_999_97,
                0.500_000_06,
                0.75,
                1.0 / 3.0,
                37.123_45,
            ] {
                let t = f64::from(k) * 0.37 - f64::from(d);
                let t2 = f64::from(k) - f64::from(d); // the shape of real targets
                for v in [t, t2] {
                    assert_eq!(round_half_away(v), v.round() as i64, "{v}");
                    assert_eq!(floor(v), v.floor() as i64, "{v}");
                }
            }
        }
    }

    fn map(w: usize, rows: &[&[f32]]) -> DisparityMap {
        DisparityMap::new(
            w,
            rows.len(),
            rows.iter().flat_map(|r| r.iter().copied()).collect(),
        )
        .unwrap()
    }

    #[test]
    fn shifted_square_occludes_the_background_it_covers() {
        // Background at 1 px, a square of 3 px at columns 4..6 of the left view. In the right view
        // the square sits at columns 1..3; the background left of it (left columns 2..3) is hidden.
        let inf = f32::INFINITY;
        let l = map(8, &[&[1.0, 1.0, 1.0, 1.0, 3.0, 3.0, 3.0, 1.0]]);
        let r = map(8, &[&[1.0, 3.0, 3.0, 3.0, 1.0, 1.0, 1.0, 1.0]]);
        let (ll, lr) = Convention::Middlebury.check().run(&l, &r).unwrap();
        use Label::*;
        assert_eq!(
            ll.data(),
            &[OutOfView, Visible, Occluded, Occluded, Visible, Visible, Visible, Visible]
        );
        assert_eq!(
            lr.data(),
            &[Visible, Visible, Visible, Visible, Occluded, Occluded, Visible, OutOfView]
        );
        // A target with no ground truth is occluded for Middlebury, unknown for STTR.
        let r2 = map(8, &[&[1.0, 3.0, 3.0, 3.0, 1.0, 1.0, inf, 1.0]]);
        for (convention, label) in [
            (Convention::Middlebury, Occluded),
            (Convention::Sttr, Unknown),
        ] {
            let got = convention.check().run_left(&l, &r2).unwrap().get(7, 0);
            assert_eq!(got, label, "{convention:?}");
        }
    }

    #[test]
    fn threshold_inclusiveness_and_rounding() {
        let l = map(4, &[&[0.0, 0.0, 1.5, 0.0]]);
        let r = map(4, &[&[2.5, 0.5, 0.0, 0.0]]);
        // x=2, d=1.5 -> target 0.5: rounds to 1 (d_R 0.5, |Δ| = 1) or truncates to 0 (2.5, |Δ| = 1).
        let mut c = Convention::Middlebury.check();
        assert_eq!(c.run_left(&l, &r).unwrap().get(2, 0), Label::Occluded);
        c.inclusive = false;
        assert_eq!(c.run_left(&l, &r).unwrap().get(2, 0), Label::Visible);
        c.rounding = Rounding::Bilinear; // 2.5·0.5 + 0.5·0.5 = 1.5: consistent
        assert_eq!(c.run_left(&l, &r).unwrap().get(2, 0), Label::Visible);
    }

    #[test]
    fn sttr_boundaries_and_nonpositive_disparities() {
        let l = map(4, &[&[0.0, 1.0, 0.0, -1.0]]);
        let r = map(4, &[&[1.0, 0.0, 3.5, 0.0]]);
        let (ll, lr) = Convention::Sttr.check().run(&l, &r).unwrap();
        // Left column 0 with d = 0: x − d = 0 ≤ 0 is out of view in STTR; x=1, d=1 too.
        assert_eq!(
            ll.data(),
            &[
                Label::OutOfView,
                Label::OutOfView,
                Label::Unknown,
                Label::Unknown
            ]
        );
        // Right x=2, d=3.5: 5.5 ≥ 4 is out of view; d ≤ 0 pixels are unknown.
        assert_eq!(
            lr.data(),
            &[
                Label::Visible,
                Label::Unknown,
                Label::OutOfView,
                Label::Unknown
            ]
        );
        assert!(Convention::Sttr
            .check()
            .run(&l, &map(3, &[&[0.0, 0.0, 0.0]]))
            .is_err());
    }
}
