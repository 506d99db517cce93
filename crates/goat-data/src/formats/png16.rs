//! 16-bit grey PNG disparity with a divisor: `d = v / divisor`, `v = 0` means no ground truth.
//!
//! One encoding, several datasets with their own divisors (`docs/dataset-families.md`): KITTI,
//! DrivingStereo and Argoverse 256 ([`super::kitti`] is this codec at 256), CREStereo's
//! synthetic set 32, InStereo2K 100. The writer follows KITTI's devkit (`io_disp.h`): it stores
//! `round(d · divisor)` and clamps a valid value to at least 1 so a valid zero disparity is not
//! read back as "no ground truth"; a value above 65535 is an error unless the caller asks for a
//! clamp, never a silent wrap.

use super::png_io;
use crate::disparity::{check_factor, DisparityMap};
use crate::error::{Error, Result};
use crate::limits::Limits;

const CTX: &str = "png16";

/// How the encoder treats a disparity it cannot store.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Overflow {
    /// Fail, naming the pixel and the value (the default).
    #[default]
    Error,
    /// Store the largest representable value (`65535 / divisor`) instead.
    Clamp,
}

/// Refuses a divisor that is not a positive finite number.
pub(crate) fn check_divisor(divisor: f32, ctx: &'static str) -> Result<()> {
    check_factor(ctx, divisor, "the divisor must be a positive number")
}

/// Decodes a 16-bit disparity PNG with `d = v / divisor`. An 8-bit or colour PNG is an error.
pub fn decode(bytes: &[u8], divisor: f32, limits: &Limits) -> Result<DisparityMap> {
    decode_in(bytes, divisor, limits, CTX)
}

pub(crate) fn decode_in(
    bytes: &[u8],
    divisor: f32,
    limits: &Limits,
    ctx: &'static str,
) -> Result<DisparityMap> {
    check_divisor(divisor, ctx)?;
    png_io::decode_map(bytes, limits, ctx, move |v: u16| {
        // The quotient for every value and a select: no branch per pixel for KITTI's sparse
        // ground truth to mispredict, and the row loop vectorises.
        let d = f32::from(v) / divisor;
        if v == 0 {
            DisparityMap::INVALID
        } else {
            d
        }
    })
}

/// The raw 16-bit values the encoder would store (0 = no ground truth).
pub fn to_raw(map: &DisparityMap, divisor: f32, overflow: Overflow) -> Result<Vec<u16>> {
    to_raw_in(map, divisor, overflow, CTX)
}

pub(crate) fn to_raw_in(
    map: &DisparityMap,
    divisor: f32,
    overflow: Overflow,
    ctx: &'static str,
) -> Result<Vec<u16>> {
    check_divisor(divisor, ctx)?;
    let max = 65535.0 / divisor;
    map.encode_values(0, |x, y, d| {
        if d < 0.0 {
            return Err(Error::encode(
                ctx,
                format!("negative disparity {d} at ({x}, {y}) cannot be stored"),
            ));
        }
        let raw = (f64::from(d) * f64::from(divisor)).round();
        if raw > 65535.0 {
            return match overflow {
                Overflow::Clamp => Ok(65535),
                Overflow::Error => Err(Error::encode(
                    ctx,
                    format!(
                        "disparity {d} at ({x}, {y}) exceeds the format's maximum {max}; use the clamp option to store {max}"
                    ),
                )),
            };
        }
        Ok((raw as u16).max(1))
    })
}

/// Encodes a disparity map as a 16-bit PNG with `v = round(d · divisor)`.
pub fn encode(map: &DisparityMap, divisor: f32, overflow: Overflow) -> Result<Vec<u8>> {
    let raw = to_raw(map, divisor, overflow)?;
    png_io::encode_grey16(map.width(), map.height(), &raw, CTX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_divisor_reads_its_own_values() {
        // Raw 3200: CREStereo (32) 100 px, InStereo2K (100) 32 px, KITTI (256) 12.5 px.
        let bytes = png_io::encode_grey16(3, 1, &[0, 3200, 1], "t").unwrap();
        for (div, want) in [(32.0, 100.0), (100.0, 32.0), (256.0, 12.5)] {
            let m = decode(&bytes, div, &Limits::default()).unwrap();
            assert_eq!(m.valid(0, 0), None, "0 is no ground truth");
            assert_eq!(m.valid(1, 0), Some(want));
            assert_eq!(m.valid(2, 0), Some(1.0 / div));
            assert_eq!(
                to_raw(&m, div, Overflow::Error).unwrap(),
                vec![0, 3200, 1],
                "divisor {div}"
            );
        }
    }

    #[test]
    fn bad_divisors_and_overflow_are_errors() {
        let bytes = png_io::encode_grey16(1, 1, &[5], "t").unwrap();
        for div in [0.0, -1.0, f32::NAN] {
            assert!(decode(&bytes, div, &Limits::default())
                .unwrap_err()
                .message()
                .contains("divisor"));
        }
        let m = DisparityMap::new(2, 1, vec![1.0, 700.0]).unwrap();
        let e = encode(&m, 100.0, Overflow::Error).unwrap_err();
        assert!(e.message().contains("700 at (1, 0)"), "{e}");
        assert!(e.message().contains("655.35"), "{e}");
        assert_eq!(to_raw(&m, 100.0, Overflow::Clamp).unwrap(), [100, 65535]);
    }
}
