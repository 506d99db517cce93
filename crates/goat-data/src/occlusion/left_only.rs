//! Occlusion of the left view from its own disparity alone ([`LeftOnly`]): a z-buffer over each
//! row's forward warp, for data with dense ground truth for one view (MiddEval3's trainingQ,
//! ETH3D-like scenes with a dense map, any frame whose right disparity is missing).
//!
//! A left pixel at column `x` with disparity `d` lands at `t = x − d` in the right view. Each
//! row is warped into a z-buffer over the right view's columns: a pixel covers the stretch of
//! the right view between its own target and those of the neighbours it forms one surface with
//! (`|Δd| ≤ continuity`; the disparity linear in between, so a slanted surface leaves no gaps),
//! and half a pixel (`end_extent`) past its target where the surface ends. A pixel is
//! [`Label::Occluded`] when the z-buffer holds a disparity more than `threshold` larger at its
//! target column `round(t)` (halves away from zero, as [`super::Rounding::Round`]), and
//! [`Label::OutOfView`] when that column is outside the image.
//!
//! **One sweep per row.** At a column `c` covered by a surface whose left-view position is
//! `x_c`, the disparity is `x_c − c`, so the z-buffer's margin over a pixel is `(x_c − x) +
//! (t − c)`: only pixels to the right of `x` can exceed it (by more than half a pixel each side,
//! `end_extent ≤ ½`). The row is therefore swept right to left, each pixel asked before its own
//! coverage is added; the z-buffer is one row of the right view, allocated once per map.
//!
//! Rules, parameters and measurements against published masks: `docs/left-only.md`.

use serde::{Deserialize, Serialize};

use super::{floor, round_half_away};
use crate::disparity::DisparityMap;
use crate::error::{Error, Problem, Result};
use crate::labels::{Label, LabelMap};

/// The left-only occlusion rule and its parameters; [`LeftOnly::default`] holds the values
/// tuned on Middlebury 2014, MiddEval3, SceneFlow and goat-synth (`docs/left-only.md`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LeftOnly {
    /// A pixel is occluded when the nearest surface at its target column has a disparity more
    /// than this many pixels larger than its own (default 1: Middlebury's threshold).
    pub threshold: f32,
    /// Neighbouring pixels of a row whose disparities differ by at most this many pixels are one
    /// surface, whose coverage of the right view is continuous between their targets (default 1);
    /// a larger step is a depth edge, which leaves the gap between the targets uncovered.
    pub continuity: f32,
    /// How far past its own target, in right-view pixels, a pixel covers where its surface ends
    /// (default ½: the pixel's own footprint). At most ½.
    pub end_extent: f32,
    /// A surface cut by the image's right border continues beyond it at the disparity of the
    /// last column (default true): the right view sees part of an object the left view cuts off,
    /// and that part hides what lies behind it.
    pub right_border: bool,
    /// The smallest fraction of pixels with ground truth a map needs (default 0.9): on sparse
    /// maps (KITTI's and DrivingStereo's LiDAR, ETH3D's half-empty maps) the occluders are
    /// mostly missing, and such maps are refused ([`Problem::SparseGroundTruth`]).
    pub min_density: f64,
}

impl Default for LeftOnly {
    fn default() -> Self {
        Self {
            threshold: 1.0,
            continuity: 1.0,
            end_extent: 0.5,
            right_border: true,
            min_density: 0.9,
        }
    }
}

impl LeftOnly {
    /// The rule's name, as `goat-occgen left-only` and the summaries write it.
    pub const NAME: &'static str = "left-only";

    /// Refuses parameters outside their ranges: `threshold` and `continuity` finite and `≥ 0`,
    /// `end_extent` in `0..=½`, `min_density` in `0..=1`.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::config("left-only", m));
        for (name, v) in [
            ("threshold", self.threshold),
            ("continuity", self.continuity),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} must be a finite number >= 0, got {v}"));
            }
        }
        if !(0.0..=0.5).contains(&self.end_extent) {
            return bad(format!(
                "end_extent must be between 0 and 0.5 pixels, got {}",
                self.end_extent
            ));
        }
        if !(0.0..=1.0).contains(&self.min_density) {
            return bad(format!(
                "min_density must be between 0 and 1, got {}",
                self.min_density
            ));
        }
        Ok(())
    }

    /// Refuses a map with fewer pixels with ground truth than `min_density` asks for, with the
    /// counts as [`Problem::SparseGroundTruth`].
    pub fn check_density(&self, left: &DisparityMap) -> Result<()> {
        let pixels = left.data().len() as u64;
        let valid = left.data().iter().filter(|v| v.is_finite()).count() as u64;
        let required = (self.min_density * pixels as f64).ceil() as u64;
        if valid >= required {
            return Ok(());
        }
        let pct = |n: u64| 100.0 * n as f64 / pixels as f64;
        Err(Error::config(
            "left-only",
            format!(
                "only {valid} of {pixels} pixels ({:.2}%) have ground truth, below the {:.2}% \
                 ({required} pixels) the left-only rule needs: on sparse (LiDAR-like) ground \
                 truth the occluders are missing",
                pct(valid),
                100.0 * self.min_density
            ),
        )
        .with_problem(Problem::SparseGroundTruth {
            valid,
            pixels,
            required,
        }))
    }

    /// Labels of the left view from its disparity alone; refuses bad parameters and sparse maps
    /// ([`Self::validate`], [`Self::check_density`]).
    pub fn run(&self, left: &DisparityMap) -> Result<LabelMap> {
        self.validate()?;
        self.check_density(left)?;
        let (w, h) = (left.width(), left.height());
        let mut out = vec![Label::Unknown; w * h];
        let mut zbuf = vec![f64::NEG_INFINITY; w];
        for (row, labels) in left.data().chunks_exact(w).zip(out.chunks_exact_mut(w)) {
            self.label_row(row, &mut zbuf, labels);
        }
        LabelMap::new(w, h, out)
    }

    /// Labels one row (`row`, `labels` and the z-buffer `zbuf` all as long as the image is
    /// wide), right to left (see the module's notes).
    fn label_row(&self, row: &[f32], zbuf: &mut [f64], labels: &mut [Label]) {
        let w = row.len();
        zbuf.fill(f64::NEG_INFINITY);
        let threshold = f64::from(self.threshold);
        let extent = f64::from(self.end_extent);
        let continuity = f64::from(self.continuity);
        let joined = |a: f32, b: f32| {
            a.is_finite() && b.is_finite() && (f64::from(a) - f64::from(b)).abs() <= continuity
        };
        if self.right_border {
            let d = row[w - 1];
            if d.is_finite() {
                let d = f64::from(d);
                let t = (w - 1) as f64 - d;
                cover(zbuf, (t, d), (f64::MAX, d));
            }
        }
        for x in (0..w).rev() {
            let raw = row[x];
            if !raw.is_finite() {
                labels[x] = Label::Unknown;
                continue;
            }
            let (xf, d) = (x as f64, f64::from(raw));
            let t = xf - d;
            let c = round_half_away(t);
            labels[x] = if c < 0 || c >= w as i64 {
                Label::OutOfView
            } else if zbuf[c as usize] > d + threshold {
                Label::Occluded
            } else {
                Label::Visible
            };
            // The pixel's own coverage, for the pixels left of it: to the midpoint with a
            // neighbour of its surface (the two halves make the straight segment between the
            // targets), else `end_extent` at its own disparity.
            let end = |n: usize, side: f64| {
                if joined(row[n], raw) {
                    let m = 0.5 * (f64::from(row[n]) + d);
                    (xf + 0.5 * side - m, m)
                } else {
                    (t + extent * side, d)
                }
            };
            let left_end = if x > 0 {
                end(x - 1, -1.0)
            } else {
                (t - extent, d)
            };
            let right_end = if x + 1 < w {
                end(x + 1, 1.0)
            } else {
                (t + extent, d)
            };
            cover(zbuf, left_end, (t, d));
            cover(zbuf, (t, d), right_end);
        }
    }
}

/// Raises the z-buffer to the segment from `(u0, z0)` to `(u1, z1)` (right-view column,
/// disparity; linear in between) at every integer column it spans inside the row.
#[inline]
fn cover(zbuf: &mut [f64], (u0, z0): (f64, f64), (u1, z1): (f64, f64)) {
    let (lo, hi) = if u0 <= u1 { (u0, u1) } else { (u1, u0) };
    // `floor` and `ceil` saturate, so a target beyond i64 (a huge disparity) gives an empty
    // range rather than an overflow.
    let first = ceil(lo).max(0);
    let last = floor(hi).min(zbuf.len() as i64 - 1);
    if first > last {
        return;
    }
    let (first, last) = (first as usize, last as usize);
    let span = u1 - u0;
    for (c, z) in zbuf[first..=last].iter_mut().enumerate() {
        let c = (first + c) as f64;
        let v = if span == 0.0 {
            z0.max(z1)
        } else {
            z0 + (z1 - z0) * ((c - u0) / span)
        };
        if v > *z {
            *z = v;
        }
    }
}

/// `t.ceil()` without a libm call, saturating like [`floor`].
#[inline]
fn ceil(t: f64) -> i64 {
    let i = t as i64;
    if (i as f64) < t {
        i.saturating_add(1)
    } else {
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Label::*;

    fn row_map(row: &[f32]) -> DisparityMap {
        DisparityMap::new(row.len(), 1, row.to_vec()).unwrap()
    }

    fn labels(rule: &LeftOnly, row: &[f32]) -> Vec<Label> {
        rule.run(&row_map(row)).unwrap().into_data()
    }

    #[test]
    fn shifted_square_occludes_the_background_it_covers() {
        // Background at 1 px, a square of 3 px at columns 4..6: in the right view the square
        // sits at columns 1..3, hiding the background of left columns 2 and 3 (the labels the
        // Middlebury check gives with the right view's ground truth, in the parent module).
        let row = [1.0, 1.0, 1.0, 1.0, 3.0, 3.0, 3.0, 1.0];
        assert_eq!(
            labels(&LeftOnly::default(), &row),
            [OutOfView, Visible, Occluded, Occluded, Visible, Visible, Visible, Visible]
        );
    }

    #[test]
    fn a_slanted_foreground_leaves_no_gaps() {
        // A foreground receding to the right by 0.9 px per pixel: its targets lie 1.9 columns
        // apart, so a z-buffer of pixel centres alone misses every other background pixel
        // behind it. With coverage, every background pixel whose target lies inside the
        // foreground's stretch of the right view is occluded, and no other.
        let w = 60;
        let mut row = vec![2.0f32; w];
        for (i, d) in row[30..40].iter_mut().enumerate() {
            *d = 25.0 - 0.9 * i as f32;
        }
        let got = labels(&LeftOnly::default(), &row);
        let (start, end) = (30.0 - 25.0 - 0.5, 39.0 - (25.0 - 0.9 * 9.0) + 0.5);
        let mut hidden = 0;
        for (x, &label) in got[..30].iter().enumerate() {
            let c = (x as f64 - 2.0).round();
            let want = if c < 0.0 {
                OutOfView
            } else if (start..=end).contains(&c) {
                hidden += 1;
                Occluded
            } else {
                Visible
            };
            assert_eq!(label, want, "background pixel {x}");
        }
        assert_eq!(hidden, 18);
        assert!(got[30..].iter().all(|&l| l == Visible), "{got:?}");
        // Without joining (continuity 0) the gaps between the slanted surface's targets show.
        let apart = LeftOnly {
            continuity: 0.0,
            ..LeftOnly::default()
        };
        let gaps = labels(&apart, &row)[..30]
            .iter()
            .filter(|&&l| l == Occluded)
            .count();
        assert!(gaps < hidden, "{gaps}");
    }

    #[test]
    fn a_thin_pole_hides_only_what_it_covers() {
        // A 1 px pole at 10 px in front of a 2 px background hides one background pixel (the
        // one landing on column 10), not every pixel up to it, which a rule from the order of
        // the targets alone (the smallest target to the right) would mark.
        let mut row = vec![2.0f32; 40];
        row[20] = 10.0;
        let got = labels(&LeftOnly::default(), &row);
        let occluded: Vec<usize> = (0..40).filter(|&x| got[x] == Occluded).collect();
        assert_eq!(occluded, [12]);
    }

    #[test]
    fn objects_cut_by_the_right_border_continue_beyond_it() {
        // A 10 px foreground on the last 4 columns of a 40 px row, on a 2 px background: in
        // view it covers right columns 26..29 (background pixels 28..31); its part beyond the
        // border hides the background pixels up to it as well.
        let mut row = vec![2.0f32; 40];
        row[36..].fill(10.0);
        let occluded = |rule: &LeftOnly| -> Vec<usize> {
            let got = labels(rule, &row);
            (0..40).filter(|&x| got[x] == Occluded).collect()
        };
        assert_eq!(occluded(&LeftOnly::default()), (28..36).collect::<Vec<_>>());
        let cut = LeftOnly {
            right_border: false,
            ..LeftOnly::default()
        };
        assert_eq!(occluded(&cut), (28..32).collect::<Vec<_>>());
    }

    #[test]
    fn unknown_and_out_of_view() {
        let inf = f32::INFINITY;
        // (Rows this short with a pixel without ground truth are below the default density.)
        let rule = LeftOnly {
            min_density: 0.0,
            ..LeftOnly::default()
        };
        // Column 1 with d = 1.5 lands at -0.5, which rounds away from zero: out of view; a
        // negative disparity near the right edge lands past it.
        let row = [inf, 1.5, 0.4, 1.0, 1.0, -1.0];
        assert_eq!(
            labels(&rule, &row),
            [Unknown, OutOfView, Visible, Visible, Visible, OutOfView]
        );
        // A pixel without ground truth is unknown and ends the surfaces beside it: the square
        // of 3 px after it covers right columns 2 and 3 only (from its own targets, half a
        // pixel each way), hiding background pixel 3.
        let row = [1.0, 1.0, 1.0, 1.0, inf, 3.0, 3.0, 1.0];
        assert_eq!(
            labels(&rule, &row),
            [OutOfView, Visible, Visible, Occluded, Unknown, Visible, Visible, Visible]
        );
    }

    #[test]
    fn sparse_maps_are_refused_with_the_counts() {
        let data: Vec<f32> = (0..100)
            .map(|i| if i % 2 == 0 { 5.0 } else { f32::INFINITY })
            .collect();
        let map = DisparityMap::new(10, 10, data).unwrap();
        let e = LeftOnly::default().run(&map).unwrap_err();
        assert_eq!(
            e.problem(),
            Some(Problem::SparseGroundTruth {
                valid: 50,
                pixels: 100,
                required: 90
            })
        );
        assert!(
            e.message().contains("only 50 of 100 pixels (50.00%)"),
            "{e}"
        );
        assert!(e.message().contains("90.00% (90 pixels)"), "{e}");
        let lenient = LeftOnly {
            min_density: 0.5,
            ..LeftOnly::default()
        };
        assert_eq!(lenient.run(&map).unwrap().count(Unknown), 50);
    }

    #[test]
    fn parameters_out_of_range_are_refused() {
        let d = LeftOnly::default();
        for (rule, what) in [
            (
                LeftOnly {
                    threshold: -1.0,
                    ..d
                },
                "threshold must be a finite number >= 0, got -1",
            ),
            (
                LeftOnly {
                    continuity: f32::NAN,
                    ..d
                },
                "continuity must be",
            ),
            (
                LeftOnly {
                    end_extent: 0.75,
                    ..d
                },
                "end_extent must be between 0 and 0.5 pixels, got 0.75",
            ),
            (
                LeftOnly {
                    min_density: 1.5,
                    ..d
                },
                "min_density must be between 0 and 1, got 1.5",
            ),
        ] {
            let e = rule.run(&row_map(&[1.0])).unwrap_err();
            assert!(e.message().contains(what), "{e}");
        }
    }

    /// The rule by its definition, with no sweep: a pixel is occluded when some pixel to its
    /// right covers its target column (the two halves of its footprint, the border's
    /// continuation) with a disparity more than `threshold` above its own.
    fn reference(rule: &LeftOnly, row: &[f32]) -> Vec<Label> {
        let w = row.len();
        let joined = |a: f32, b: f32| {
            a.is_finite()
                && b.is_finite()
                && (f64::from(a) - f64::from(b)).abs() <= f64::from(rule.continuity)
        };
        let halves = |x: usize| -> [((f64, f64), (f64, f64)); 2] {
            let d = f64::from(row[x]);
            let t = x as f64 - d;
            let e = f64::from(rule.end_extent);
            let end = |n: Option<usize>, side: f64| match n {
                Some(n) if joined(row[n], row[x]) => {
                    let m = 0.5 * (f64::from(row[n]) + d);
                    (x as f64 + 0.5 * side - m, m)
                }
                _ => (t + e * side, d),
            };
            [
                (end(x.checked_sub(1), -1.0), (t, d)),
                ((t, d), end((x + 1 < w).then_some(x + 1), 1.0)),
            ]
        };
        let at = |((u0, z0), (u1, z1)): ((f64, f64), (f64, f64)), c: f64| -> Option<f64> {
            let (lo, hi) = (u0.min(u1), u0.max(u1));
            (lo <= c && c <= hi).then(|| {
                if u1 == u0 {
                    z0.max(z1)
                } else {
                    z0 + (z1 - z0) * ((c - u0) / (u1 - u0))
                }
            })
        };
        (0..w)
            .map(|x| {
                if !row[x].is_finite() {
                    return Unknown;
                }
                let d = f64::from(row[x]);
                let c = (x as f64 - d).round();
                if c < 0.0 || c >= w as f64 {
                    return OutOfView;
                }
                let mut z = f64::NEG_INFINITY;
                for n in (x + 1..w).filter(|&n| row[n].is_finite()) {
                    for half in halves(n) {
                        z = z.max(at(half, c).unwrap_or(f64::NEG_INFINITY));
                    }
                }
                let last = f64::from(row[w - 1]);
                if rule.right_border && last.is_finite() && c >= (w - 1) as f64 - last {
                    z = z.max(last);
                }
                if z > d + f64::from(rule.threshold) {
                    Occluded
                } else {
                    Visible
                }
            })
            .collect()
    }

    #[test]
    fn the_sweep_equals_the_definition() {
        // Random rows of surfaces: steps, slants (folds and stretches), gaps without ground
        // truth, exact halves, negative and huge disparities; every parameter varied.
        let mut rng = crate::rng::Rng::new(0x1ef7);
        let mut next = || rng.next_u64();
        let mut compared = 0;
        for case in 0..600 {
            let w = 1 + (next() % 48) as usize;
            let mut row = Vec::with_capacity(w);
            let (mut d, mut slope) = (10.0f32, 0.0f32);
            while row.len() < w {
                match next() % 12 {
                    0 => d = (next() % 40) as f32 / 2.0,
                    1 => slope = ((next() % 41) as f32 - 20.0) / 10.0,
                    2 => row.push(f32::INFINITY),
                    3 => row.push([1e30, -3.0, 0.5, 2.5][(next() % 4) as usize]),
                    _ => {}
                }
                d += slope;
                row.push(d);
            }
            row.truncate(w);
            let rule = LeftOnly {
                threshold: [1.0, 0.0, 0.5, 2.0][case % 4],
                continuity: [1.0, 0.0, 3.0][(case / 4) % 3],
                end_extent: [0.5, 0.0, 0.25][(case / 12) % 3],
                right_border: case % 2 == 0,
                min_density: 0.0,
            };
            let got = labels(&rule, &row);
            assert_eq!(got, reference(&rule, &row), "{rule:?} on {row:?}");
            compared += w;
        }
        assert!(compared > 10_000, "{compared}");
    }

    #[test]
    fn rows_are_independent_and_the_result_deterministic() {
        // The z-buffer is reset per row: a map's labels are those of its rows run alone.
        let rows: [&[f32]; 3] = [
            &[1.0, 1.0, 1.0, 1.0, 3.0, 3.0, 3.0, 1.0],
            &[9.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0],
            &[2.0, 2.0, 6.0, 6.0, 2.0, 2.0, 2.0, 2.0],
        ];
        let map = DisparityMap::new(8, 3, rows.concat()).unwrap();
        let rule = LeftOnly::default();
        let whole = rule.run(&map).unwrap();
        let alone: Vec<Label> = rows.iter().flat_map(|r| labels(&rule, r)).collect();
        assert_eq!(whole.data(), &alone[..]);
        assert_eq!(rule.run(&map).unwrap(), whole);
    }
}
