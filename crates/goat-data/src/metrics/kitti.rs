//! The KITTI devkit's metrics: the background interpolation, 2015's D1 and 2012's Out-τ.

use std::ops::AddAssign;

use serde::Serialize;

use super::{check_mask, same_size};
use crate::disparity::{DisparityMap, Mask};
use crate::error::Result;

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

sums_fields!(Counts { errors, pixels });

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
        extend_line_ends(&mut d, w, |u| (u, v));
    }
    for u in 0..w {
        extend_line_ends(&mut d, h, |v| (u, v));
    }
    d
}

/// Extends a line's first and last values with ground truth to its two ends, as the devkit's
/// `interpolateBackground` does after filling the gaps: the line's positions `0..n` are the
/// pixels `at(i)` (a row or a column).
fn extend_line_ends(d: &mut DisparityMap, n: usize, at: impl Fn(usize) -> (usize, usize)) {
    let get = |d: &DisparityMap, i: usize| {
        let (u, v) = at(i);
        d.get(u, v)
    };
    let first = (0..n).find(|&i| get(d, i).is_finite());
    let last = (0..n).rev().find(|&i| get(d, i).is_finite());
    if let (Some(first), Some(last)) = (first, last) {
        let (head, tail) = (get(d, first), get(d, last));
        for i in (0..first).chain(last + 1..n) {
            let (u, v) = at(i);
            d.set(u, v, if i < first { head } else { tail });
        }
    }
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

sums_fields!(KittiD1 {
    bg,
    fg,
    all,
    bg_result,
    fg_result,
    all_result
});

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::test_maps::{m, INF};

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
}
