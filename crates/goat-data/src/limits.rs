//! Size limits consulted by every decoder before it allocates.
//!
//! Headers are attacker-controlled: a 20-byte PFM can claim to be 4,000,000,000 pixels wide. Every
//! decoder asks [`Limits::check`] (or [`Limits::check_buffer`], which names the buffer) with the
//! declared dimensions and the real size of each value before reserving memory, for every buffer
//! it allocates (the decoded output, and any whole-image intermediate such as a deinterlaced PNG
//! frame); sizes are computed with checked arithmetic in one place. File readers refuse a file
//! whose length is above [`Limits::max_alloc`] from its metadata ([`Limits::check_file_len`])
//! before reading it into memory, and formats whose header states the payload size (PFM, NPY,
//! PGM) compare it with the file's length before reading the payload.

use crate::error::{Error, Result};

/// Maximum dimensions and allocation a decoder may accept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct Limits {
    /// Largest accepted width in pixels.
    pub max_width: u32,
    /// Largest accepted height in pixels.
    pub max_height: u32,
    /// Largest accepted allocation for one buffer a decode makes (the decoded output or a
    /// whole-image intermediate), and largest file read into memory whole, in bytes. Decoders
    /// keep at most the file's bytes, one or two such buffers and row-sized scratch alive at once.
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

    /// These limits with the dimensions capped at `width x height`: for a file whose size
    /// another one already fixes (a disparity map and its image), so a header that declares
    /// more is refused before anything is allocated.
    pub fn within(self, width: u32, height: u32) -> Self {
        Self {
            max_width: self.max_width.min(width),
            max_height: self.max_height.min(height),
            ..self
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
        self.check_buffer(context, "buffer", width, height, channels, bytes_per_sample)
    }

    /// [`Limits::check`] for one named buffer (`what`, e.g. `"f32 disparity map"`), so that the
    /// message says which allocation was refused, at how many bytes per value, and the real byte
    /// count: `"32768x32768x1 f32 disparity map at 4 bytes per value needs 4294967296 bytes,
    /// above the limit of 1073741824 bytes"`.
    pub fn check_buffer(
        &self,
        context: &'static str,
        what: &str,
        width: u64,
        height: u64,
        channels: u64,
        bytes_per_sample: u64,
    ) -> Result<usize> {
        self.check_dims(context, width, height)?;
        let bytes = width
            .checked_mul(height)
            .and_then(|n| n.checked_mul(channels))
            .and_then(|n| n.checked_mul(bytes_per_sample))
            .ok_or_else(|| {
                Error::limit(
                    context,
                    format!("size of {width}x{height}x{channels} {what} overflows"),
                )
            })?;
        self.allow(context, bytes, || {
            format!("{width}x{height}x{channels} {what} at {bytes_per_sample} bytes per value needs {bytes} bytes")
        })
    }

    /// Refuses a flag whose value makes a tool hold more in memory at once than
    /// [`Limits::max_alloc`]: `fixed` bytes whatever the value, plus `per_unit` bytes for each
    /// unit of the flag's `value` (a scene of `--count`, a thread of `--threads`). A limit error
    /// naming the flag, its value, what it would hold and the largest value allowed
    /// ([`crate::error::Problem::FlagBeyondLimit`]), before any work starts.
    pub fn check_flag(
        &self,
        context: &'static str,
        flag: &str,
        value: u64,
        (what, fixed, per_unit): (&str, u64, u64),
    ) -> Result<()> {
        let per_unit = per_unit.max(1);
        let total = value
            .checked_mul(per_unit)
            .and_then(|b| b.checked_add(fixed));
        if total.is_some_and(|t| t <= self.max_alloc) {
            return Ok(());
        }
        let max = self
            .max_alloc
            .checked_sub(fixed)
            .map_or(0, |room| room / per_unit);
        let needs = total.map_or_else(|| "more than 2^64".to_string(), |t| t.to_string());
        Err(Error::limit(
            context,
            format!(
                "{flag} {value} would hold {what} ({per_unit} bytes each{}): {needs} bytes in \
                 memory, above the limit of {} bytes; at most {flag} {max}",
                if fixed > 0 {
                    format!(", {fixed} bytes besides")
                } else {
                    String::new()
                },
                self.max_alloc
            ),
        )
        .with_problem(crate::error::Problem::FlagBeyondLimit {
            requested: value,
            max,
        }))
    }

    /// `bytes` as a size if within [`Limits::max_alloc`] (and this platform's address space),
    /// else a limit error: `described()`, then ", above the limit of N bytes".
    fn allow(
        &self,
        context: &'static str,
        bytes: u64,
        described: impl FnOnce() -> String,
    ) -> Result<usize> {
        if bytes > self.max_alloc {
            return Err(Error::limit(
                context,
                format!(
                    "{}, above the limit of {} bytes",
                    described(),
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

    /// Checks declared dimensions only: both positive (else a decode error) and within
    /// [`Limits::max_width`] x [`Limits::max_height`].
    pub fn check_dims(&self, context: &'static str, width: u64, height: u64) -> Result<()> {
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
        Ok(())
    }

    /// Checks one allocation of `bytes` bytes described by `what` (for buffers that are not a
    /// whole number of pixels, such as a PNG frame with padded rows).
    pub fn check_bytes(&self, context: &'static str, what: &str, bytes: u64) -> Result<usize> {
        self.allow(context, bytes, || format!("{what} needs {bytes} bytes"))
    }

    /// Checks, from its metadata and before reading it, that a file of `len` bytes may be read
    /// into memory whole.
    pub fn check_file_len(&self, context: &'static str, len: u64) -> Result<usize> {
        if len > self.max_alloc {
            return Err(Error::limit(
                context,
                format!(
                    "file has {len} bytes, above the limit of {} bytes for a file read into memory",
                    self.max_alloc
                ),
            ));
        }
        self.allow(context, len, String::new)
    }
}

/// A zero-filled buffer of `len` values after [`Limits`] allowed it: the allocation itself may
/// still fail (address space, overcommit), which is a limit error naming the size, not an abort.
pub(crate) fn try_vec<T: Clone>(context: &'static str, len: usize, fill: T) -> Result<Vec<T>> {
    let mut v = try_with_capacity(context, len)?;
    v.resize(len, fill);
    Ok(v)
}

/// An empty buffer with room for `len` values, as [`try_vec`] without the fill.
pub(crate) fn try_with_capacity<T>(context: &'static str, len: usize) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| {
        Error::limit(
            context,
            format!(
                "cannot allocate {} bytes",
                len.saturating_mul(std::mem::size_of::<T>())
            ),
        )
    })?;
    Ok(v)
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
        assert!(e.to_string().contains("at 4 bytes per value"), "{e}");
        let e = Limits::with_max_alloc(1000)
            .check_buffer("t", "f32 disparity map", 100, 100, 1, 4)
            .unwrap_err();
        assert_eq!(
            e.message(),
            "100x100x1 f32 disparity map at 4 bytes per value needs 40000 bytes, above the limit of 1000 bytes"
        );
        let e = Limits::with_max_alloc(1000)
            .check_file_len("t", 1001)
            .unwrap_err();
        assert!(e.message().contains("file has 1001 bytes"), "{e}");
        assert_eq!(e.kind(), ErrorKind::Limit);
        assert_eq!(
            Limits::with_max_alloc(1000)
                .check_file_len("t", 1000)
                .unwrap(),
            1000
        );
    }
}
