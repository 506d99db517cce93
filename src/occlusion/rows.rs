//! The per-view kernel of the integer-rounding checks (`round`, `floor`), vectorised.
//!
//! The target column is `x ∓ d` in `f64`, rounded, exactly as numpy computes it (`linspace` is
//! `float64`; for tiny `d`, `x − d` rounds to `x` in `f64`, so an exact-real formulation would
//! disagree with the published masks). The straightforward `f64 as i32` does not vectorise:
//! Rust's conversion saturates, and that one step made the check about 3.3 ns per pixel, two
//! thirds of `goat-occgen lr`. Here every step is a select or arithmetic on `f64` lanes:
//!
//! - `floor(a)` for `0 ≤ a < 2⁵¹` is `r = (a + M) − M` with `M = 1.5·2⁵²` (round to nearest),
//!   minus one where `r > a`; truncation and "halves away from zero" are `floor` of `|t|` and
//!   of `|t| + ½`, with the sign put back;
//! - targets are clamped to ±2⁴⁰ first (anything beyond is out of view either way);
//! - the column becomes an index through the low bits of `c + 2⁵²` (no float-to-int
//!   conversion).
//!
//! [`multiversion`] compiles the kernel for AVX-512, AVX2 and SSE4.1 and picks one at run time
//! (the baseline x86-64 build is SSE2). The scalar path in the parent module stays the
//! reference: a property test compares the two on edge-case disparities for every knob.

use multiversion::multiversion;

use crate::labels::Label;

/// Widest view this kernel handles; wider ones take the scalar path.
pub(super) const MAX_WIDTH: usize = 1 << 30;

/// `1.5·2⁵²`: adding it to an `f64` of magnitude ≤ 2⁵¹ rounds it to an integer.
const ROUNDER: f64 = 6_755_399_441_055_744.0;
/// Targets are clamped to ±2⁴⁰, well inside [`ROUNDER`]'s exact range.
const CLAMP: f64 = 1_099_511_627_776.0;
/// `2⁵²`: for `0 ≤ c < 2³²` the low 32 bits of `c + 2⁵²` are `c`.
const INDEX_BIAS: f64 = 4_503_599_627_370_496.0;

const VALID: u8 = 1;
const IN_COLS: u8 = 2;
const STTR_OUT: u8 = 4;

/// The knobs the kernel reads, besides those made const parameters.
#[derive(Clone, Copy)]
pub(super) struct Knobs {
    pub threshold: f32,
    pub inclusive: bool,
    pub nonpositive_is_unknown: bool,
    pub unknown_target: Label,
}

/// `floor(a)` for `0 ≤ a ≤ 2⁵¹` with selects only.
#[inline(always)]
fn floor_nonnegative(a: f64) -> f64 {
    let r = (a + ROUNDER) - ROUNDER;
    if r > a {
        r - 1.0
    } else {
        r
    }
}

/// Labels one view (`src`, matching into `dst`, both `w` wide, row-major) into `out`.
///
/// `ROUND`: halves away from zero (else truncation toward zero); `STTR`: STTR's boundary rule
/// on the unrounded target; `LEFT`: the target is `x − d` (else `x + d`).
#[multiversion(targets(
    "x86_64+avx512f+avx512bw+avx512vl+avx512dq",
    "x86_64+avx2+fma",
    "x86_64+sse4.1"
))]
pub(super) fn label_view<const ROUND: bool, const STTR: bool, const LEFT: bool>(
    src: &[f32],
    dst: &[f32],
    w: usize,
    knobs: Knobs,
    out: &mut [Label],
) {
    debug_assert!(w <= MAX_WIDTH && src.len() == dst.len() && src.len() == out.len());
    let wf = w as f64;
    let Knobs {
        threshold,
        inclusive,
        nonpositive_is_unknown: nonpositive,
        unknown_target,
    } = knobs;
    // Three passes per row, so that the two arithmetic passes have no indexed load and
    // vectorise: (1) target column and flags, (2) the gather of the other view's value, (3)
    // the label. The scratch rows are reused for every row of the view.
    let xs: Vec<f64> = (0..w).map(|x| x as f64).collect();
    let mut cols = vec![0u32; w];
    let mut flags = vec![0u8; w];
    let mut vals = vec![0f32; w];
    for ((srow, drow), orow) in src
        .chunks_exact(w)
        .zip(dst.chunks_exact(w))
        .zip(out.chunks_exact_mut(w))
    {
        for ((&raw, &x), (c_out, f_out)) in srow
            .iter()
            .zip(&xs)
            .zip(cols.iter_mut().zip(flags.iter_mut()))
        {
            let finite = raw.is_finite();
            // STTR decides "out of view" from the raw value before looking at validity (a
            // missing disparity is 0 there, so column 0 of the left view is out of view; a
            // negative one moves the target right, into view).
            let d = f64::from(if finite { raw } else { 0.0 });
            let target = if LEFT { x - d } else { x + d };
            let t = if target > CLAMP {
                CLAMP
            } else if target < -CLAMP {
                -CLAMP
            } else {
                target
            };
            // Truncation toward zero (numpy's astype(int)) or halves away from zero: both are
            // floor of the magnitude, mirrored at zero.
            let magnitude = if ROUND { t.abs() + 0.5 } else { t.abs() };
            let f = floor_nonnegative(magnitude);
            let c = if t < 0.0 { -f } else { f };
            let in_cols = c >= 0.0 && c < wf;
            let index = if in_cols { c } else { 0.0 };
            *c_out = (index + INDEX_BIAS).to_bits() as u32;
            let sttr_out = STTR && (if LEFT { target <= 0.0 } else { target >= wf });
            let valid = finite && !(nonpositive && raw <= 0.0);
            *f_out = (valid as u8) | ((in_cols as u8) << 1) | ((sttr_out as u8) << 2);
        }
        // Columns are < w by construction; `min` tells the compiler so, which removes the
        // bounds check and lets it use vector gathers where the CPU has them.
        let last = w - 1;
        for (v, &c) in vals.iter_mut().zip(&cols) {
            *v = drow[(c as usize).min(last)];
        }
        for (((o, &raw), &v), &f) in orow.iter_mut().zip(srow).zip(&vals).zip(&flags) {
            let delta = (raw - v).abs();
            let bad = (inclusive && delta >= threshold) || delta > threshold;
            let consistent = if bad { Label::Occluded } else { Label::Visible };
            let known = v.is_finite() && !(nonpositive && v <= 0.0);
            let matched = if known { consistent } else { unknown_target };
            let inside = if f & IN_COLS != 0 {
                matched
            } else {
                Label::OutOfView
            };
            let own = if f & VALID != 0 {
                inside
            } else {
                Label::Unknown
            };
            *o = if f & STTR_OUT != 0 {
                Label::OutOfView
            } else {
                own
            };
        }
    }
}
