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

/// `impl AddAssign` for counts that pool over frames as the devkits pool them: every field adds
/// up (`sums_fields!(Counts { errors, pixels })`). The fields are destructured without `..`, so
/// a field added to the struct and not to the list fails to compile instead of being dropped
/// from the sums.
macro_rules! sums_fields {
    ($t:ident { $($f:ident),+ $(,)? }) => {
        impl std::ops::AddAssign for $t {
            fn add_assign(&mut self, o: $t) {
                let $t { $($f),+ } = o;
                $(self.$f += $f;)+
            }
        }
    };
}

mod epe;
mod eth3d;
mod evaldisp;
mod kitti;
mod occlusion;

pub use epe::DisparityErrors;
pub use eth3d::{Eth3dErrors, Eth3dMetrics, ETH3D_BAD, ETH3D_QUANTILES};
pub use evaldisp::{middlebury, MiddleburyErrors, MiddleburyOptions};
pub use kitti::{
    interpolate_background, is_d1_outlier, kitti2012, kitti2015_d1, Counts, Kitti2012, KittiD1,
};
pub use occlusion::OcclusionScores;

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

/// Maps for the tests of every metric.
#[cfg(test)]
mod test_maps {
    use crate::disparity::DisparityMap;

    pub(super) const INF: f32 = f32::INFINITY;

    pub(super) fn m(w: usize, v: &[f32]) -> DisparityMap {
        DisparityMap::new(w, v.len() / w, v.to_vec()).unwrap()
    }
}
