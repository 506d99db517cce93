//! The in-memory disparity map and binary mask: the one place that knows how "no ground truth"
//! is represented.
//!
//! Every codec converts its own convention (KITTI's raw 0, Middlebury's and ETH3D's `inf`, an 8-bit
//! map's 0) into [`DisparityMap::INVALID`] on decode and back on encode, so no other module ever
//! sees a format's sentinel.

use crate::error::{Error, Result};

/// The constructor and accessors of a dense, row-major grid struct (fields `width`, `height`,
/// `data: Vec<$t>`): one definition for [`Mask`] and [`crate::LabelMap`]. `new` refuses zero
/// dimensions or a `data` whose length is not `width * height`, as a config error in context
/// `$what`; `$new_doc` and `$data_doc` document `new` and `data`.
macro_rules! grid {
    ($what:literal, $t:ty, $new_doc:literal, $data_doc:literal) => {
        #[doc = $new_doc]
        pub fn new(width: usize, height: usize, data: Vec<$t>) -> $crate::error::Result<Self> {
            $crate::disparity::check_len($what, width, height, data.len())?;
            Ok(Self {
                width,
                height,
                data,
            })
        }

        /// Width in pixels.
        pub fn width(&self) -> usize {
            self.width
        }

        /// Height in pixels.
        pub fn height(&self) -> usize {
            self.height
        }

        #[doc = $data_doc]
        pub fn data(&self) -> &[$t] {
            &self.data
        }

        /// The value at column `x`, row `y`.
        #[inline]
        pub fn get(&self, x: usize, y: usize) -> $t {
            self.data[y * self.width + x]
        }
    };
}
pub(crate) use grid;

/// A dense, row-major `f32` disparity map in pixels; a pixel without ground truth holds
/// [`DisparityMap::INVALID`].
///
/// Construction canonicalises every non-finite value (NaN, -inf) to `INVALID`, so "valid" is
/// exactly `is_finite()`. `+inf` was chosen because it is what Middlebury and ETH3D ground truth
/// already use, so a map written back as PFM is read correctly by the official SDKs.
#[derive(Debug, Clone, PartialEq)]
pub struct DisparityMap {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl DisparityMap {
    /// The value of a pixel without ground truth.
    pub const INVALID: f32 = f32::INFINITY;

    /// Builds a map from row-major values, canonicalising non-finite values to
    /// [`Self::INVALID`]. Fails unless `data.len() == width * height` and both are positive.
    pub fn new(width: usize, height: usize, mut data: Vec<f32>) -> Result<Self> {
        check_len("disparity", width, height, data.len())?;
        for v in &mut data {
            *v = Self::canonical(*v);
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// `v`, or [`Self::INVALID`] where it is not finite: the one representation of "no ground
    /// truth", for codecs that canonicalise as they decode.
    #[inline]
    pub(crate) fn canonical(v: f32) -> f32 {
        if v.is_finite() {
            v
        } else {
            Self::INVALID
        }
    }

    /// Builds a map from values a codec has already canonicalised (no second pass over memory).
    pub(crate) fn from_canonical(width: usize, height: usize, data: Vec<f32>) -> Result<Self> {
        check_len("disparity", width, height, data.len())?;
        debug_assert!(data.iter().all(|v| v.is_finite() || *v == Self::INVALID));
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// The map with every value replaced by `f(value)` (results canonicalised: a non-finite one
    /// is invalid), in place.
    pub fn map_values(mut self, f: impl Fn(f32) -> f32) -> Self {
        for v in &mut self.data {
            *v = Self::canonical(f(*v));
        }
        self
    }

    /// A map of `width x height` pixels all set to `value`.
    pub fn filled(width: usize, height: usize, value: f32) -> Self {
        let v = Self::canonical(value);
        Self {
            width,
            height,
            data: vec![v; width * height],
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row-major values.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// Consumes the map and returns its row-major values.
    pub fn into_data(self) -> Vec<f32> {
        self.data
    }

    /// The value at column `x`, row `y` (may be [`Self::INVALID`]).
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// The value at column `x`, row `y` when it is valid.
    #[inline]
    pub fn valid(&self, x: usize, y: usize) -> Option<f32> {
        let v = self.get(x, y);
        v.is_finite().then_some(v)
    }

    /// Sets the value at column `x`, row `y`; a non-finite value marks the pixel invalid.
    #[inline]
    pub fn set(&mut self, x: usize, y: usize, v: f32) {
        self.data[y * self.width + x] = if v.is_finite() { v } else { Self::INVALID };
    }

    /// Row `y` as a slice.
    pub fn row(&self, y: usize) -> &[f32] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Number of pixels with ground truth.
    pub fn valid_count(&self) -> usize {
        self.data.iter().filter(|v| v.is_finite()).count()
    }

    /// The values an encoder stores, row-major: `invalid` for a pixel without ground truth,
    /// else `f(x, y, d)`; the first error (which names its pixel) stops it.
    pub(crate) fn encode_values<T: Copy>(
        &self,
        invalid: T,
        mut f: impl FnMut(usize, usize, f32) -> Result<T>,
    ) -> Result<Vec<T>> {
        self.try_map_pixels(|x, y, d| {
            if d.is_finite() {
                f(x, y, d)
            } else {
                Ok(invalid)
            }
        })
    }

    /// `f(x, y, value)` of every pixel, row-major; the first error stops it.
    pub(crate) fn try_map_pixels<T>(
        &self,
        mut f: impl FnMut(usize, usize, f32) -> Result<T>,
    ) -> Result<Vec<T>> {
        let mut out = Vec::with_capacity(self.data.len());
        // Counters, not `chunks_exact(width)`: a `filled` map may have a zero width.
        let (mut x, mut y) = (0, 0);
        for &d in &self.data {
            out.push(f(x, y, d)?);
            x += 1;
            if x == self.width {
                (x, y) = (0, y + 1);
            }
        }
        Ok(out)
    }

    /// The validity mask (true = ground truth present).
    pub fn validity(&self) -> Mask {
        Mask {
            width: self.width,
            height: self.height,
            data: self.data.iter().map(|v| v.is_finite()).collect(),
        }
    }
}

/// A dense, row-major binary mask (for occlusion: true = occluded; for validity: true = valid).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    width: usize,
    height: usize,
    data: Vec<bool>,
}

impl Mask {
    grid!(
        "mask",
        bool,
        "Builds a mask; fails unless `data.len() == width * height` and both are positive.",
        "Row-major values."
    );

    /// Number of true pixels.
    pub fn count(&self) -> usize {
        count_ones(bytemuck::cast_slice(&self.data)) // bool is one byte, 0 or 1
    }
}

/// The number of 1s among 0/1 bytes. Sums of narrow lanes vectorise (`filter().count()`
/// compiled to a byte-at-a-time loop); chunks keep each `u32` partial sum from overflowing.
pub(crate) fn count_ones(bits: &[u8]) -> usize {
    bits.chunks(1 << 24)
        .map(|c| c.iter().map(|&b| u32::from(b)).sum::<u32>() as usize)
        .sum()
}

/// Refuses a conversion factor (a divisor, a scale, a focal length) that is not a positive
/// finite number: a config error "`what`, got `value`".
pub(crate) fn check_factor<F: Copy + Into<f64> + std::fmt::Display>(
    context: &'static str,
    value: F,
    what: &str,
) -> Result<()> {
    let v: f64 = value.into();
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::config(context, format!("{what}, got {value}")))
    }
}

pub(crate) fn check_len(what: &'static str, width: usize, height: usize, len: usize) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(Error::config(
            what,
            format!("dimensions must be positive, got {width}x{height}"),
        ));
    }
    match width.checked_mul(height) {
        Some(n) if n == len => Ok(()),
        _ => Err(Error::config(
            what,
            format!(
                "{width}x{height} needs {} values, got {len}",
                width.saturating_mul(height)
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canonicalises_non_finite_values() {
        let m = DisparityMap::new(2, 2, vec![1.0, f32::NAN, f32::NEG_INFINITY, 2.5]).unwrap();
        assert_eq!(m.data()[1], DisparityMap::INVALID);
        assert_eq!(m.data()[2], DisparityMap::INVALID);
        assert_eq!(m.valid_count(), 2);
        assert_eq!(m.valid(1, 1), Some(2.5));
        assert_eq!(m.valid(1, 0), None);
    }

    #[test]
    fn refuses_inconsistent_lengths() {
        let e = DisparityMap::new(3, 2, vec![0.0; 5]).unwrap_err();
        assert!(e.to_string().contains("3x2 needs 6 values, got 5"), "{e}");
        assert!(Mask::new(0, 2, vec![]).is_err());
    }
}
