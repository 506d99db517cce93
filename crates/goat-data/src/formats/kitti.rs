//! KITTI 2012/2015 disparity PNG: 16-bit grey, `d = v / 256`, `v = 0` means no ground truth.
//!
//! The [`super::png16`] codec at divisor 256, which follows the devkit's `io_disp.h`: the writer
//! stores `round(d·256)` and clamps a valid value to at least 1 so a valid zero disparity is not
//! read back as "no ground truth". A disparity of 256 or more (raw above 65535) cannot be stored:
//! that is an error unless the caller asks for a clamp, never a silent wrap.

use super::{png16, png_io};
use crate::disparity::DisparityMap;
use crate::error::Result;
use crate::limits::Limits;

const CTX: &str = "kitti-png";

/// Largest disparity a KITTI PNG can hold (raw 65535).
pub const MAX_DISPARITY: f32 = 65535.0 / 256.0;

pub use super::png16::Overflow;

/// The divisor of KITTI's encoding.
const DIVISOR: f32 = 256.0;

/// Decodes a KITTI disparity PNG. An 8-bit or colour PNG is an error.
pub fn decode(bytes: &[u8], limits: &Limits) -> Result<DisparityMap> {
    png16::decode_in(bytes, DIVISOR, limits, CTX)
}

/// The raw 16-bit values the encoder would store (0 = no ground truth).
pub fn to_raw(map: &DisparityMap, overflow: Overflow) -> Result<Vec<u16>> {
    png16::to_raw_in(map, DIVISOR, overflow, CTX)
}

/// Encodes a disparity map as a KITTI 16-bit PNG.
pub fn encode(map: &DisparityMap, overflow: Overflow) -> Result<Vec<u8>> {
    let raw = to_raw(map, overflow)?;
    png_io::encode_grey16(map.width(), map.height(), &raw, CTX)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ErrorKind;
    use proptest::prelude::*;

    #[test]
    fn zero_is_invalid_and_valid_zero_is_stored_as_one() {
        let m = DisparityMap::new(3, 1, vec![DisparityMap::INVALID, 0.0, 10.5]).unwrap();
        assert_eq!(to_raw(&m, Overflow::Error).unwrap(), vec![0, 1, 2688]);
        let back = decode(&encode(&m, Overflow::Error).unwrap(), &Limits::default()).unwrap();
        assert_eq!(back.valid(0, 0), None);
        assert_eq!(back.valid(1, 0), Some(1.0 / 256.0));
        assert_eq!(back.valid(2, 0), Some(10.5));
    }

    #[test]
    fn too_large_disparity_is_an_error_or_clamped() {
        let m = DisparityMap::new(2, 1, vec![1.0, 256.0]).unwrap();
        let e = encode(&m, Overflow::Error).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Encode);
        assert!(e.message().contains("disparity 256 at (1, 0)"), "{e}");
        assert_eq!(to_raw(&m, Overflow::Clamp).unwrap(), vec![256, 65535]);
        let m = DisparityMap::new(1, 1, vec![-2.0]).unwrap();
        assert!(encode(&m, Overflow::Clamp)
            .unwrap_err()
            .message()
            .contains("negative"));
    }

    #[test]
    fn eight_bit_png_is_refused() {
        let png8 = png_io::encode8(2, 2, &[0, 1, 2, 3], "t").unwrap();
        let e = decode(&png8, &Limits::default()).unwrap_err();
        assert!(
            e.message()
                .contains("expected a 16-bit grey PNG, got 8-bit Grayscale"),
            "{e}"
        );
        assert_eq!(
            e.problem(),
            Some(crate::Problem::PngType {
                bit_depth: 8,
                color_type: 0
            })
        );
    }

    #[test]
    fn truncated_png_is_an_error() {
        let m = DisparityMap::filled(64, 64, 3.0);
        let bytes = encode(&m, Overflow::Error).unwrap();
        for cut in [4, 20, 40, bytes.len() - 13] {
            assert!(
                decode(&bytes[..cut], &Limits::default()).is_err(),
                "cut at {cut}"
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn round_trip_raw_values(w in 1usize..16, h in 1usize..16, seed in any::<u64>()) {
            let raw = crate::rng::test_values(seed, w * h, |s| (s >> 48) as u16);
            let bytes = png_io::encode_grey16(w, h, &raw, "t").unwrap();
            let map = decode(&bytes, &Limits::default()).unwrap();
            prop_assert_eq!(to_raw(&map, Overflow::Error).unwrap(), raw);
        }
    }
}
