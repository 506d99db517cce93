//! Scores of a binary occlusion prediction against the true mask ([`OcclusionScores`]).

use serde::Serialize;

use crate::disparity::Mask;
use crate::error::{Error, Result};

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

sums_fields!(OcclusionScores { tp, fp, fn_, tn });

#[cfg(test)]
mod tests {
    use super::*;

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
