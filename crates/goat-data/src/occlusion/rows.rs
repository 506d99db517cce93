//! The per-view kernel of the integer-rounding checks (`round`, `floor`), vectorised.
//!
//! The reference target column is `x ∓ d` computed in `f64` and rounded, as numpy does it
//! (`linspace` is `float64`). The straightforward `f64 as i32` does not vectorise (Rust's
//! conversion saturates): that one step made the check about 3.3 ns per pixel, two thirds of
//! `goat-occgen lr`. This kernel gets the same columns from integer identities, every step an
//! exact `f32` operation or a select, so it runs on 16 lanes of AVX-512:
//!
//! - `floor(x − d) = x − ceil(d)` and `floor(x + d) = x + floor(d)` for an integer `x`;
//!   truncation and "halves away from zero" mirror at zero, so a target `< 0` takes the other
//!   rounding of `d`;
//! - `floor`/`ceil` of an `f32` are one instruction where the CPU rounds vectors (`roundps`
//!   on SSE4.1, `vroundps` on AVX2, `vrndscaleps` on AVX-512; the `(d + 1.5·2²³) − 1.5·2²³`
//!   trick with a compare and a correction took four, and the check 1.05-1.09x the time; an
//!   x86-64 CPU without SSE4.1 calls `floorf`/`ceilf` per lane, as exact). The `f32`
//!   arithmetic around them is exact for `|d| < 2²³`; beyond, `x ∓ d`'s rounding is off by up
//!   to half an `f32` ulp of `d` (24 columns at `d = 2³⁰`), which cannot bring a target back
//!   into view for widths up to [`MAX_WIDTH`] (so no clamp is needed);
//! - halves: `ceil(d − ½) = ceil(d) − [ceil(d) − ½ ≥ d]`, `floor(d + ½) = floor(d) +
//!   [floor(d) + ½ ≤ d]`, whose `± ½` are exact for such integers;
//! - where `f64` itself rounds: `x − d` is exact in `f64` except for tiny `d`, and the only
//!   case that changes a column is `x − d` rounding up to `x` (a positive `d` at most half an
//!   `f64` ulp below `x`, see [`f64_absorbs`]); such a `d` counts as 0, as it does in numpy;
//! - the column becomes an index through the bits of `c + 2²³` (no float-to-int conversion).
//!
//! [`multiversion`] compiles the kernel for AVX-512, AVX2 and SSE4.1 and picks one at run time
//! (the baseline x86-64 build is SSE2). The scalar `f64` path in the parent module stays the
//! reference: a property test compares the two on edge-case disparities for every knob.

use multiversion::multiversion;

use crate::labels::Label;

/// Widest view this kernel handles exactly; wider ones take the scalar `f64` path.
pub(super) const MAX_WIDTH: usize = 1 << 20;

/// `2²³`: for `0 ≤ c < 2²³` the low 23 bits of `c + 2²³` are `c`.
const INDEX_BIAS: f32 = 8_388_608.0;

/// The largest `δ > 0` for which `f64` rounds `x − δ` to `x` (0 for `x = 0`, where `−δ` is
/// exact). Below `x ∈ [2ᵏ, 2ᵏ⁺¹)` the `f64` spacing is `2ᵏ⁻⁵²` (`2ᵏ⁻⁵³` when `x = 2ᵏ`), and a
/// tie at half of it goes to `x`, whose mantissa is even.
pub(super) fn f64_absorbs(x: usize) -> f32 {
    if x == 0 {
        return 0.0;
    }
    let k = x.ilog2() as i32;
    let exp = if x.is_power_of_two() { k - 54 } else { k - 53 };
    f32::from_bits(((exp + 127) as u32) << 23) // 2^exp, a normal f32 for widths up to 2^20
}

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

/// The codes a row is labelled with, and the knobs the kernel reads.
#[derive(Clone, Copy)]
struct Row<T> {
    wf: f32,
    threshold: f32,
    inclusive: bool,
    nonpositive: bool,
    unknown: T,
    visible: T,
    occluded: T,
    out_of_view: T,
    unknown_target: T,
}

/// Scratch rows reused for every row of a frame: the columns `0..w` as `f32` and their
/// [`f64_absorbs`] bounds.
struct Scratch {
    xs: Vec<f32>,
    absorbed: Vec<f32>,
}

/// One view's row after [`targets`]: the column each pixel's match falls on (0 where it falls
/// outside) and the pixel's flags (`VALID`, `IN_COLS`, `STTR_OUT`).
struct Targets {
    cols: Vec<u32>,
    flags: Vec<u8>,
}

impl Targets {
    fn new(w: usize) -> Self {
        Self {
            cols: vec![0; w],
            flags: vec![0; w],
        }
    }
}

/// Labels both views (`left` matching into `right` and back, both `w` wide, row-major, stored
/// bottom row first when `bottom_up`; any non-finite value means "no ground truth") into
/// `out_left` and `out_right`, top row first, each label written as `codes[label as usize]`:
/// a caller that wants a mask or class ids gets them from this loop instead of a second pass
/// over the labels.
///
/// Row `y` of both views is checked before row `y + 1`: the check of a row reads only that row
/// of both maps, so each map is read from memory once (two views one after the other read both
/// maps twice, the second time from wherever the first pass left them). Within a row, the
/// targets of both views are computed before either view's labels: those passes read the two
/// rows in order, which the hardware prefetcher follows, so the labels' gathers find both rows
/// in cache (the left view's label pass, whose gathers were the first reads of the right row,
/// had taken 48 % of the check's time on a SceneFlow frame against 30 % for the right view's:
/// `docs/benchmarks.md`). That holds where the maps come from memory (arrays read in place);
/// the bands `goat-occgen` streams through are in cache from being filled either way.
///
/// `ROUND`: halves away from zero (else truncation toward zero); `STTR`: STTR's boundary rule
/// on the unrounded target.
#[multiversion(targets(
    "x86_64+avx512f+avx512bw+avx512vl+avx512dq",
    "x86_64+avx2+fma",
    "x86_64+sse4.1"
))]
#[allow(clippy::too_many_arguments)]
pub(super) fn label_views<T: Copy, const ROUND: bool, const STTR: bool>(
    left: &[f32],
    right: &[f32],
    w: usize,
    bottom_up: bool,
    knobs: Knobs,
    codes: [T; 4],
    out_left: &mut [T],
    out_right: &mut [T],
) {
    debug_assert!(w <= MAX_WIDTH && left.len() == right.len());
    debug_assert!(left.len() == out_left.len() && left.len() == out_right.len());
    let code = |l: Label| codes[l as usize];
    let row = Row {
        wf: w as f32,
        threshold: knobs.threshold,
        inclusive: knobs.inclusive,
        nonpositive: knobs.nonpositive_is_unknown,
        unknown: code(Label::Unknown),
        visible: code(Label::Visible),
        occluded: code(Label::Occluded),
        out_of_view: code(Label::OutOfView),
        unknown_target: code(knobs.unknown_target),
    };
    let scratch = Scratch {
        xs: (0..w).map(|x| x as f32).collect(),
        absorbed: (0..w).map(f64_absorbs).collect(),
    };
    let (mut tl, mut tr) = (Targets::new(w), Targets::new(w));
    // Maps stored bottom row first (a PFM's order) are read from the last row up, so the
    // outputs are top row first either way. Rows are sliced by index: the same loop over a
    // `dyn` row iterator (one body for both orders) took 1.4x the time of this one on a
    // SceneFlow frame (`docs/benchmarks.md`).
    let h = left.len() / w;
    let outs = out_left
        .chunks_exact_mut(w)
        .zip(out_right.chunks_exact_mut(w));
    for (y, (ol, or)) in outs.enumerate() {
        let r = if bottom_up { h - 1 - y } else { y };
        let (lrow, rrow) = (&left[r * w..(r + 1) * w], &right[r * w..(r + 1) * w]);
        targets::<ROUND, STTR, true>(lrow, row.wf, row.nonpositive, &scratch, &mut tl);
        targets::<ROUND, STTR, false>(rrow, row.wf, row.nonpositive, &scratch, &mut tr);
        labels(lrow, rrow, &row, &tl, ol);
        labels(rrow, lrow, &row, &tr, or);
    }
}

/// The first pass over one view's row `srow`: each pixel's target column and flags, into `out`
/// (`LEFT`: the target is `x − d`, else `x + d`). Inlined into [`label_views`], so it is
/// compiled for each of its targets.
///
/// The check takes two passes, each of which vectorises (one loop with the column arithmetic
/// and the gather does not): this one, then [`labels`] with the gather of the other view's
/// value.
#[inline(always)]
fn targets<const ROUND: bool, const STTR: bool, const LEFT: bool>(
    srow: &[f32],
    wf: f32,
    nonpositive: bool,
    scratch: &Scratch,
    out: &mut Targets,
) {
    let Scratch { xs, absorbed } = scratch;
    let w = xs.len();
    let (srow, cols, flags) = (&srow[..w], &mut out.cols[..w], &mut out.flags[..w]);
    for (((&raw, &x), &tiny), (c_out, f_out)) in srow
        .iter()
        .zip(xs.iter())
        .zip(absorbed.iter())
        .zip(cols.iter_mut().zip(flags.iter_mut()))
    {
        let finite = raw.is_finite();
        // STTR decides "out of view" from the raw value before looking at validity (a
        // missing disparity is 0 there, so column 0 of the left view is out of view; a
        // negative one moves the target right, into view).
        let d = if finite { raw } else { 0.0 };
        // A shift toward column 0 too small for f64 to represent next to x counts as 0
        // for truncation (see `f64_absorbs`): `d ∓ tiny` moves such a `d` to 0 or just past
        // it and, `tiny` being under half an f32 ulp of any `|d| ≥ 1`, changes no other
        // `floor`/`ceil`. Rounding to nearest is not affected by such shifts at all.
        let dc = if ROUND {
            d
        } else if LEFT {
            d - tiny
        } else {
            d + tiny
        };
        // `up` rounds d up, `down` rounds it down; x − up / x + down are the rounded
        // targets when the target is ≥ 0, x − down / x + up when it is < 0.
        let (up, down) = if ROUND {
            let k = dc.ceil();
            let f = dc.floor();
            (
                if k - 0.5 >= dc { k - 1.0 } else { k },
                if f + 0.5 <= dc { f + 1.0 } else { f },
            )
        } else {
            (dc.ceil(), dc.floor())
        };
        // A target left of column 0 is out of view under STTR's rule whatever its column.
        let c = if LEFT {
            if STTR || dc <= x {
                x - up
            } else {
                x - down
            }
        } else if dc >= -x {
            x + down
        } else {
            x + up
        };
        let in_cols = c >= 0.0 && c < wf;
        let index = if in_cols { c } else { 0.0 };
        *c_out = (index + INDEX_BIAS).to_bits() & 0x7f_ffff;
        // The unrounded target `x − d ≤ 0` / `x + d ≥ W`, compared exactly.
        let sttr_out = STTR && (if LEFT { d >= x } else { d >= wf - x });
        let valid = finite && !(nonpositive && raw <= 0.0);
        *f_out = (valid as u8) | ((in_cols as u8) << 1) | ((sttr_out as u8) << 2);
    }
}

/// The second pass over one view's row: `srow`'s labels from its [`Targets`] and the other
/// view's row `drow`, into `orow` as the caller's codes.
#[inline(always)]
fn labels<T: Copy>(srow: &[f32], drow: &[f32], knobs: &Row<T>, targets: &Targets, orow: &mut [T]) {
    let Row {
        threshold,
        inclusive,
        nonpositive,
        unknown,
        visible,
        occluded,
        out_of_view,
        unknown_target,
        ..
    } = *knobs;
    let w = targets.cols.len();
    // Re-slicing to `w` tells the compiler that all rows are `w` long, which the gather's
    // bounds reasoning below needs.
    let (srow, drow, orow) = (&srow[..w], &drow[..w], &mut orow[..w]);
    let (cols, flags) = (&targets.cols[..w], &targets.flags[..w]);
    // Columns are < w by construction; `min` tells the compiler so, which removes the
    // bounds check and lets it use vector gathers where the CPU has them.
    let last = w - 1;
    for (((o, &raw), &c), &f) in orow.iter_mut().zip(srow).zip(cols.iter()).zip(flags.iter()) {
        let v = drow[(c as usize).min(last)];
        let delta = (raw - v).abs();
        let bad = (inclusive && delta >= threshold) || delta > threshold;
        let consistent = if bad { occluded } else { visible };
        let known = v.is_finite() && !(nonpositive && v <= 0.0);
        let matched = if known { consistent } else { unknown_target };
        let inside = if f & IN_COLS != 0 {
            matched
        } else {
            out_of_view
        };
        let own = if f & VALID != 0 { inside } else { unknown };
        *o = if f & STTR_OUT != 0 { out_of_view } else { own };
    }
}
