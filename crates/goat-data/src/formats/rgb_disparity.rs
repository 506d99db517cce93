//! Disparity packed into the three channels of an 8-bit RGB PNG: MPI Sintel's and
//! FoundationStereo FSD's encodings (`docs/dataset-families.md`, with their sources).
//!
//! - Sintel (`sintel_io.py`, `disparity_read`): `d = 4·R + G / 2^6 + B / 2^14`, computed in
//!   float64. Every pixel has a value (the maps are dense renders); the writer clips to
//!   `[0, 1024)`.
//! - FSD (`FoundationStereo/Utils.py`, `depth_uint8_decoding`): `d = (R·255² +
//!   G·255 + B) / 1000`; note the base is 255, not 256, exactly as their code reads it.
//!
//! Both readers compute in float64 and a training loop casts to float32; the value stored is
//! that nearest f32. It is computed in f32 directly and is the same number for every one of the
//! 2^24 codes (a test goes through all of them): Sintel's value is an integer below 2^24 over
//! 2^14, exact in f32; FSD's is an integer below 2^24 over 1000, and a quotient rounded to
//! float64 and then to float32 is the quotient rounded to float32 (53 ≥ 2·24 + 2 bits, so the
//! double rounding is innocuous).

use super::png_io;
use crate::disparity::DisparityMap;
use crate::error::{Error, Result};
use crate::limits::Limits;

/// Which RGB packing a file uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Packing {
    /// MPI Sintel: `d = 4R + G/64 + B/16384`.
    Sintel,
    /// FoundationStereo FSD: `d = (R·65025 + G·255 + B) / 1000`.
    Fsd,
}

impl Packing {
    fn ctx(self) -> &'static str {
        match self {
            Packing::Sintel => "sintel-disparity",
            Packing::Fsd => "fsd-disparity",
        }
    }

    /// The disparity of one pixel's channels.
    pub fn value(self, [r, g, b]: [u8; 3]) -> f64 {
        let (r, g, b) = (f64::from(r), f64::from(g), f64::from(b));
        match self {
            Packing::Sintel => r * 4.0 + g / 64.0 + b / 16384.0,
            Packing::Fsd => (r * 65025.0 + g * 255.0 + b) / 1000.0,
        }
    }

    /// Largest disparity the packing can hold: Sintel's writer clips below 1024; FSD's digits
    /// are base 255, so G and B hold 0..=254 and the largest code is `[255, 254, 254]`
    /// (16646.399; one more would need R = 256).
    pub fn max(self) -> f64 {
        match self {
            Packing::Sintel => 1024.0 - 1.0 / 16384.0,
            Packing::Fsd => self.value([255, 254, 254]),
        }
    }

    /// The channels that store `d` (the reference writers' rounding: Sintel truncates each
    /// channel, FSD rounds `d · 1000` to the nearest integer).
    fn channels(self, d: f64) -> [u8; 3] {
        match self {
            Packing::Sintel => {
                let d = d.clamp(0.0, 1024.0 - 1.0 / 16384.0);
                let r = (d / 4.0).floor();
                let g = (d * 64.0).floor().rem_euclid(256.0);
                let b = (d * 16384.0).floor().rem_euclid(256.0);
                [r as u8, g as u8, b as u8]
            }
            Packing::Fsd => {
                let v = (d * 1000.0).round() as u64;
                [
                    (v / 65025) as u8,
                    ((v % 65025) / 255) as u8,
                    (v % 255) as u8,
                ]
            }
        }
    }
}

/// The packed integer of one pixel's channels, digits in `base`: [`Packing::value`] is this
/// integer over 2^14 for Sintel (base 256) and over 1000 for FSD (base 255).
fn code_f32([r, g, b]: [u8; 3], base: u32) -> f32 {
    // Below 2^24 for both bases, so exact in f32.
    ((u32::from(r) * base + u32::from(g)) * base + u32::from(b)) as f32
}

/// [`Packing::value`] as the nearest `f32`, computed in `f32` ([module docs](self)).
fn sintel_f32(p: [u8; 3]) -> f32 {
    code_f32(p, 256) * (1.0 / 16384.0)
}

/// [`Packing::value`] as the nearest `f32`, computed in `f32` ([module docs](self)).
fn fsd_f32(p: [u8; 3]) -> f32 {
    code_f32(p, 255) / 1000.0
}

/// Decodes an RGB-packed disparity PNG. A grey, 16-bit or alpha PNG is an error.
pub fn decode(bytes: &[u8], packing: Packing, limits: &Limits) -> Result<DisparityMap> {
    // The packing chosen once, outside the row loop, so that each arm's loop is vectorised
    // (a `match` per pixel kept it scalar: 16 % of a Sintel file's decoding).
    let ctx = packing.ctx();
    match packing {
        Packing::Sintel => png_io::decode_map(bytes, limits, ctx, sintel_f32),
        Packing::Fsd => png_io::decode_map(bytes, limits, ctx, fsd_f32),
    }
}

/// Encodes a disparity map in `packing`. The formats have no "no ground truth" value: an invalid
/// pixel, a negative disparity or one above the packing's maximum is an error naming the pixel.
pub fn encode(map: &DisparityMap, packing: Packing) -> Result<Vec<u8>> {
    let ctx = packing.ctx();
    let max = packing.max();
    let px = map.try_map_pixels(|x, y, d| {
        let d = f64::from(d);
        if !(0.0..=max).contains(&d) {
            return Err(Error::encode(
                ctx,
                format!(
                    "disparity {d} at ({x}, {y}) cannot be stored (the format holds 0..={max} at every pixel)"
                ),
            ));
        }
        Ok(packing.channels(d))
    })?;
    png_io::encode8(map.width(), map.height(), &px, ctx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_decoding_equals_the_f64_formula_for_every_code() {
        // The readers' float64 value cast to float32, against the f32 computation the decoder
        // uses, for all 2^24 channel triples of both packings.
        for r in 0..=255u8 {
            for g in 0..=255u8 {
                for b in 0..=255u8 {
                    let p = [r, g, b];
                    assert_eq!(sintel_f32(p), Packing::Sintel.value(p) as f32, "{p:?}");
                    assert_eq!(fsd_f32(p), Packing::Fsd.value(p) as f32, "{p:?}");
                }
            }
        }
    }

    #[test]
    fn sintel_formula_on_bytes_written_by_hand() {
        // Sintel: [10, 32, 128] = 40 + 0.5 + 128/16384.
        let bytes = png_io::encode8(2, 1, &[[10, 32, 128], [0, 0, 0]], "t").unwrap();
        let m = decode(&bytes, Packing::Sintel, &Limits::default()).unwrap();
        assert_eq!(m.get(0, 0), (40.5 + 128.0 / 16384.0) as f32);
        assert_eq!(m.valid(1, 0), Some(0.0), "zero is a valid Sintel disparity");
        let back = encode(&m, Packing::Sintel).unwrap();
        assert_eq!(
            decode(&back, Packing::Sintel, &Limits::default()).unwrap(),
            m
        );
    }

    #[test]
    fn fsd_formula_uses_base_255() {
        // (1·65025 + 2·255 + 3) / 1000 = 65.538
        let bytes = png_io::encode8(1, 1, &[[1, 2, 3]], "t").unwrap();
        let m = decode(&bytes, Packing::Fsd, &Limits::default()).unwrap();
        assert_eq!(m.get(0, 0), 65.538_f64 as f32);
        let again = encode(&m, Packing::Fsd).unwrap();
        assert_eq!(decode(&again, Packing::Fsd, &Limits::default()).unwrap(), m);
        // Every stored FSD value comes back exactly (to its f32), up to the largest code.
        assert_eq!(Packing::Fsd.max(), 16_646.399);
        for v in [
            0u64, 1, 254, 255, 65024, 65025, 1_000_000, 16_581_374, 16_646_399,
        ] {
            let d = v as f64 / 1000.0;
            assert_eq!(Packing::Fsd.value(Packing::Fsd.channels(d)), d, "{v}");
        }
    }

    #[test]
    fn grey_files_and_unstorable_values_are_errors() {
        let grey = png_io::encode_grey16(1, 1, &[7], "t").unwrap();
        let e = decode(&grey, Packing::Sintel, &Limits::default()).unwrap_err();
        assert!(e.message().contains("expected an 8-bit RGB PNG"), "{e}");
        let m = DisparityMap::new(2, 1, vec![1.0, DisparityMap::INVALID]).unwrap();
        let e = encode(&m, Packing::Fsd).unwrap_err();
        assert!(e.message().contains("at (1, 0)"), "{e}");
        let m = DisparityMap::new(1, 1, vec![-1.0]).unwrap();
        assert!(encode(&m, Packing::Sintel).is_err());
        // Above FSD's largest code: an error, never a wrap to a small value.
        let m = DisparityMap::new(1, 1, vec![16_646.5]).unwrap();
        assert!(encode(&m, Packing::Fsd).is_err());
    }
}
