//! Size limits consulted by every decoder before it allocates.
//!
//! Headers are attacker-controlled: a 20-byte PFM can claim to be 4,000,000,000 pixels wide. Every
//! decoder asks [`Limits::check`] with the declared dimensions before reserving memory, and sizes
//! are computed with checked arithmetic in one place.

use crate::error::{Error, Result};

/// Maximum dimensions and allocation a decoder may accept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct Limits {
    /// Largest accepted width in pixels.
    pub max_width: u32,
    /// Largest accepted height in pixels.
    pub max_height: u32,
    /// Largest accepted allocation for one decoded buffer, in bytes.
    pub max_alloc: u64,
}

impl Default for Limits {
    /// 32768 x 32768 pixels and 1 GiB per buffer: far above any stereo dataset (Middlebury 2014
    /// full size is about 3000x2000) and small enough to refuse absurd headers.
    fn default() -> Self {
        Self {
            max_width: 32_768,
            max_height: 32_768,
            max_alloc: 1 << 30,
        }
    }
}

impl Limits {
    /// Limits that accept anything representable (for trusted input only).
    pub fn no_limits() -> Self {
        Self {
            max_width: u32::MAX,
            max_height: u32::MAX,
            max_alloc: u64::MAX,
        }
    }

    /// Limits with a custom allocation budget and the default dimensions.
    pub fn with_max_alloc(max_alloc: u64) -> Self {
        Self {
            max_alloc,
            ..Self::default()
        }
    }

    /// Checks declared dimensions and returns the byte size of a `width x height x channels`
    /// buffer of `bytes_per_sample`-byte samples, or a [`crate::ErrorKind::Limit`] error.
    pub fn check(
        &self,
        context: &'static str,
        width: u64,
        height: u64,
        channels: u64,
        bytes_per_sample: u64,
    ) -> Result<usize> {
        if width == 0 || height == 0 {
            return Err(Error::decode(
                context,
                format!("dimensions must be positive, got {width}x{height}"),
            ));
        }
        if width > u64::from(self.max_width) || height > u64::from(self.max_height) {
            return Err(Error::limit(
                context,
                format!(
                    "dimensions {width}x{height} exceed the limit {}x{}",
                    self.max_width, self.max_height
                ),
            ));
        }
        let bytes = width
            .checked_mul(height)
            .and_then(|n| n.checked_mul(channels))
            .and_then(|n| n.checked_mul(bytes_per_sample))
            .ok_or_else(|| {
                Error::limit(
                    context,
                    format!("size of {width}x{height}x{channels} overflows"),
                )
            })?;
        if bytes > self.max_alloc {
            return Err(Error::limit(
                context,
                format!(
                    "{width}x{height}x{channels} needs {bytes} bytes, above the limit of {}",
                    self.max_alloc
                ),
            ));
        }
        usize::try_from(bytes).map_err(|_| {
            Error::limit(
                context,
                format!("{bytes} bytes do not fit this platform's memory"),
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ErrorKind;

    #[test]
    fn accepts_normal_sizes() {
        assert_eq!(
            Limits::default().check("t", 960, 540, 1, 4).unwrap(),
            2_073_600
        );
    }

    #[test]
    fn refuses_zero_huge_and_overflowing_sizes() {
        let l = Limits::default();
        assert_eq!(
            l.check("t", 0, 5, 1, 4).unwrap_err().kind(),
            ErrorKind::Decode
        );
        assert_eq!(
            l.check("t", 40_000, 5, 1, 4).unwrap_err().kind(),
            ErrorKind::Limit
        );
        let e = Limits::no_limits()
            .check("t", u64::from(u32::MAX), u64::from(u32::MAX), 3, 4)
            .unwrap_err();
        assert!(e.to_string().contains("overflows"), "{e}");
        let e = Limits::with_max_alloc(1000)
            .check("t", 100, 100, 1, 4)
            .unwrap_err();
        assert!(e.to_string().contains("40000 bytes"), "{e}");
    }
}
