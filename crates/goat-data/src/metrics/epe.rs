//! EPE, RMS and bad-τ over a region, pooled over frames ([`DisparityErrors`]).

use std::ops::AddAssign;

use serde::Serialize;

use super::{check_mask, same_size};
use crate::disparity::{DisparityMap, Mask};
use crate::error::Result;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::test_maps::{m, INF};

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
}
