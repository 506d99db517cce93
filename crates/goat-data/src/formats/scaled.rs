//! Scaled 8-bit disparity maps (Middlebury 2001-2006: `groundtruth.png`, `disp2.pgm`,
//! `disp1.png`): `d = v / scale`, `v = 0` means unknown.
//!
//! The scale is not stored in the file: Middlebury v2 gives it on the first line of `info.txt`
//! (tsukuba 16, venus 8), the 2003 sets use 4 for quarter size, the 2005/2006 sets 3 for third
//! size. PNG (including palette PNGs, decoded to their grey levels) and binary PGM (`P5`) are read.

use super::png_io::{self, Grey};
use crate::disparity::{check_factor, DisparityMap};
use crate::error::{Error, Result};
use crate::limits::Limits;

const CTX: &str = "scaled-8bit";

fn check_scale(scale: f32) -> Result<()> {
    check_factor(CTX, scale, "scale factor must be positive")
}

/// Decodes 8-bit grey samples from a PNG or a binary PGM.
pub(crate) fn decode_grey(bytes: &[u8], limits: &Limits, ctx: &'static str) -> Result<Grey<u8>> {
    decode_grey_with(bytes, limits, ctx, "8-bit grey image", |v| v)
}

/// Decodes 8-bit grey samples from a PNG or a binary PGM, each level mapped through `f` into the
/// output (the one whole-image allocation, named `what` in a refusal).
pub(crate) fn decode_grey_with<T>(
    bytes: &[u8],
    limits: &Limits,
    ctx: &'static str,
    what: &str,
    f: impl Fn(u8) -> T,
) -> Result<Grey<T>> {
    if bytes.starts_with(b"P5") {
        let size = std::mem::size_of::<T>() as u64;
        let h = pgm_header(bytes, bytes.len() as u64, limits, ctx, what, size)?;
        Ok(Grey {
            width: h.width,
            height: h.height,
            data: bytes[h.offset..].iter().map(|&v| f(v)).collect(),
        })
    } else {
        png_io::decode_with(bytes, limits, ctx, what, f)
    }
}

/// Decodes an 8-bit disparity PNG or PGM with the given scale factor.
pub fn decode(bytes: &[u8], scale: f32, limits: &Limits) -> Result<DisparityMap> {
    check_scale(scale)?;
    let g = decode_grey_with(bytes, limits, CTX, "f32 disparity map", move |v| {
        // The quotient for every value and a select (no branch per pixel; see `png16`).
        let d = DisparityMap::canonical(f32::from(v) / scale);
        if v == 0 {
            DisparityMap::INVALID
        } else {
            d
        }
    })?;
    DisparityMap::from_canonical(g.width, g.height, g.data)
}

/// The 8-bit values the encoder stores: `round(d·scale)`, at least 1 for a valid pixel (as KITTI's
/// writer does, so a valid zero is not read back as unknown), 0 for invalid. A value above 255 or
/// a negative disparity is an error naming the pixel.
pub fn to_levels(map: &DisparityMap, scale: f32) -> Result<Vec<u8>> {
    check_scale(scale)?;
    map.encode_values(0, |x, y, d| {
        let v = (d * scale).round();
        if !(0.0..=255.0).contains(&v) {
            return Err(Error::encode(
                CTX,
                format!(
                    "disparity {d} at ({x}, {y}) does not fit 8 bits at scale {scale} (range 0 to {})",
                    255.0 / scale
                ),
            ));
        }
        Ok((v as u8).max(1))
    })
}

/// Encodes a disparity map as an 8-bit grey PNG with the given scale.
pub fn encode_png(map: &DisparityMap, scale: f32) -> Result<Vec<u8>> {
    let levels = to_levels(map, scale)?;
    png_io::encode8(map.width(), map.height(), &levels, CTX)
}

/// Encodes a disparity map as a binary PGM (`P5`, maxval 255) with the given scale.
pub fn encode_pgm(map: &DisparityMap, scale: f32) -> Result<Vec<u8>> {
    let levels = to_levels(map, scale)?;
    let mut out = format!("P5\n{} {}\n255\n", map.width(), map.height()).into_bytes();
    out.extend_from_slice(&levels);
    Ok(out)
}

/// A binary PGM's header, checked.
pub(crate) struct PgmHeader {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Where the payload starts.
    pub offset: usize,
}

/// Parses a binary PGM (`P5`, `#` comments, maxval up to 255) header from `bytes`, the first
/// bytes of a file of `file_len` bytes, and checks the output of `value_size`-byte values
/// (named `what`) against `limits` and the payload length against the file's.
pub(crate) fn pgm_header(
    bytes: &[u8],
    file_len: u64,
    limits: &Limits,
    ctx: &'static str,
    what: &str,
    value_size: u64,
) -> Result<PgmHeader> {
    let (w, h, pos) = parse_pgm_header(bytes, ctx)?;
    let n = limits.check_buffer(ctx, what, w, h, 1, value_size)? as u64 / value_size.max(1);
    let payload = file_len.saturating_sub(pos as u64);
    if payload != n {
        return Err(Error::decode(
            ctx,
            format!("PGM payload for {w}x{h} must be {n} bytes, got {payload}"),
        ));
    }
    Ok(PgmHeader {
        width: w as usize,
        height: h as usize,
        offset: pos,
    })
}

/// Width, height and payload offset of the binary PGM header at the start of `bytes`.
pub(crate) fn parse_pgm_header(bytes: &[u8], ctx: &'static str) -> Result<(u64, u64, usize)> {
    let mut pos = 2;
    let mut fields = [0u64; 3];
    for (i, name) in ["width", "height", "maxval"].iter().enumerate() {
        loop {
            while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
                pos += 1;
            }
            if pos < bytes.len() && bytes[pos] == b'#' {
                while pos < bytes.len() && bytes[pos] != b'\n' {
                    pos += 1;
                }
            } else {
                break;
            }
        }
        let start = pos;
        while pos < bytes.len() && bytes[pos].is_ascii_digit() && pos - start < 20 {
            pos += 1;
        }
        let tok = String::from_utf8_lossy(&bytes[start..pos]);
        fields[i] = tok.parse().map_err(|_| {
            Error::decode(
                ctx,
                format!(
                    "PGM {name} must be a positive integer, got {:?}",
                    String::from_utf8_lossy(&bytes[start..bytes.len().min(start + 8)])
                ),
            )
        })?;
    }
    if pos >= bytes.len() || !bytes[pos].is_ascii_whitespace() {
        return Err(Error::decode(
            ctx,
            "PGM header must end with one whitespace byte",
        ));
    }
    pos += 1;
    let [w, h, maxval] = fields;
    if maxval == 0 || maxval > 255 {
        return Err(Error::decode(
            ctx,
            format!("expected an 8-bit PGM (maxval 1 to 255), got maxval {maxval}"),
        ));
    }
    Ok((w, h, pos))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn pgm_with_comment_reads() {
        let b = b"P5\n# made by hand\n2 1\n255\n\x00\x40";
        let m = decode(b, 4.0, &Limits::default()).unwrap();
        assert_eq!(m.valid(0, 0), None);
        assert_eq!(m.valid(1, 0), Some(16.0));
    }

    #[test]
    fn pgm_errors() {
        let e = decode(b"P5\n2 1\n65535\n\0\0\0\0", 4.0, &Limits::default()).unwrap_err();
        assert!(e.message().contains("maxval 65535"), "{e}");
        let e = decode(b"P5\n2 2\n255\n\0", 4.0, &Limits::default()).unwrap_err();
        assert!(e.message().contains("must be 4 bytes, got 1"), "{e}");
        let e = decode(b"P5\nxx 2\n255\n\0", 4.0, &Limits::default()).unwrap_err();
        assert!(e.message().contains("width"), "{e}");
    }

    #[test]
    fn scale_must_be_positive() {
        let e = decode(b"P5\n1 1\n255\n\x01", 0.0, &Limits::default()).unwrap_err();
        assert!(e.message().contains("got 0"), "{e}");
    }

    #[test]
    fn encode_refuses_values_beyond_8_bits() {
        let m = DisparityMap::new(1, 1, vec![70.0]).unwrap();
        let e = encode_png(&m, 4.0).unwrap_err();
        assert!(e.message().contains("disparity 70 at (0, 0)"), "{e}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn round_trip(levels in prop::collection::vec(any::<u8>(), 12), scale in 1u8..17) {
            let scale = f32::from(scale);
            let data: Vec<f32> = levels.iter()
                .map(|&v| if v == 0 { f32::INFINITY } else { f32::from(v) / scale }).collect();
            let m = DisparityMap::new(4, 3, data).unwrap();
            for bytes in [encode_png(&m, scale).unwrap(), encode_pgm(&m, scale).unwrap()] {
                let back = decode(&bytes, scale, &Limits::default()).unwrap();
                prop_assert_eq!(&back, &m);
            }
        }
    }
}
