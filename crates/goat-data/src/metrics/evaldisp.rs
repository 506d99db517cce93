//! MiddEval3's `evaldisp`: the Middlebury benchmark's metrics.

use serde::Serialize;

use crate::disparity::DisparityMap;
use crate::error::{Error, Result};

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

sums_fields!(MiddleburyErrors {
    n,
    bad,
    invalid,
    sum_abs,
    sum_sq,
    total
});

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::test_maps::{m, INF};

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
}
