//! ETH3D's two-view metrics, as its evaluation program computes them.

use serde::Serialize;

use crate::disparity::DisparityMap;
use crate::error::{Error, Result};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::test_maps::{m, INF};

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
}
