//! NumPy `.npy` files: `float32` (or `float64`) disparity maps and `bool` (or `uint8`) masks, the
//! interchange with Python (GOAT's loaders read occlusion masks as `.npy`).
//!
//! The header's shape is read and checked against [`Limits`] before `ndarray-npy` decodes and
//! allocates the data.

use std::io::Cursor;

use ndarray::Array2;
use ndarray_npy::ReadNpyExt;

use crate::disparity::{DisparityMap, Mask};
use crate::error::{Error, Result};
use crate::limits::Limits;

const CTX: &str = "npy";

/// The element type and shape from a `.npy` header.
struct NpyHeader {
    descr: String,
    shape: Vec<u64>,
}

fn peek_header(bytes: &[u8]) -> Result<NpyHeader> {
    if bytes.get(..6) != Some(&b"\x93NUMPY"[..]) {
        return Err(Error::decode(CTX, "not a .npy file (bad magic)"));
    }
    let (len, start): (Option<usize>, usize) = match bytes.get(6) {
        Some(1) => (
            bytes
                .get(8..10)
                .map(|b| u16::from_le_bytes([b[0], b[1]]) as usize),
            10,
        ),
        Some(2) | Some(3) => (
            bytes
                .get(8..12)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize),
            12,
        ),
        v => {
            return Err(Error::decode(
                CTX,
                format!("unsupported .npy version {v:?}"),
            ))
        }
    };
    let len = len.ok_or_else(|| Error::decode(CTX, "header cut short"))?;
    let text = bytes
        .get(start..start.saturating_add(len))
        .ok_or_else(|| Error::decode(CTX, format!("header of {len} bytes cut short")))?;
    let text = String::from_utf8_lossy(text);
    let field = |key: &str| -> Option<String> {
        let i = text.find(key)? + key.len();
        let rest = text[i..].trim_start().strip_prefix(':')?.trim_start();
        Some(rest.to_string())
    };
    let descr = field("'descr'")
        .and_then(|r| r.split('\'').nth(1).map(str::to_string))
        .ok_or_else(|| Error::decode(CTX, format!("header has no descr: {text}")))?;
    let shape_txt = field("'shape'")
        .and_then(|r| {
            let r = r.strip_prefix('(')?;
            Some(r[..r.find(')')?].to_string())
        })
        .ok_or_else(|| Error::decode(CTX, format!("header has no shape: {text}")))?;
    let shape = shape_txt
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<u64>()
                .map_err(|_| Error::decode(CTX, format!("bad shape entry {s:?}")))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(NpyHeader { descr, shape })
}

fn dims(h: &NpyHeader, limits: &Limits, bytes_per: u64) -> Result<(usize, usize)> {
    match h.shape[..] {
        [rows, cols] | [rows, cols, 1] | [1, rows, cols] => {
            limits.check(CTX, cols, rows, 1, bytes_per)?;
            Ok((cols as usize, rows as usize))
        }
        _ => Err(Error::decode(
            CTX,
            format!("expected a 2-D array (H, W), got shape {:?}", h.shape),
        )),
    }
}

fn read<T: ndarray_npy::ReadableElement + Clone>(bytes: &[u8], ndim: usize) -> Result<Vec<T>> {
    let err = |e: ndarray_npy::ReadNpyError| Error::decode(CTX, format!("{e}"));
    if ndim == 2 {
        let a = Array2::<T>::read_npy(Cursor::new(bytes)).map_err(err)?;
        Ok(a.as_standard_layout().iter().cloned().collect())
    } else {
        let a = ndarray::Array3::<T>::read_npy(Cursor::new(bytes)).map_err(err)?;
        Ok(a.as_standard_layout().iter().cloned().collect())
    }
}

/// Decodes a `float32`/`float64` array of shape `(H, W)` (or `(1, H, W)`, `(H, W, 1)`) as
/// disparity; non-finite values become invalid.
pub fn decode_disparity(bytes: &[u8], limits: &Limits) -> Result<DisparityMap> {
    let h = peek_header(bytes)?;
    let (w, hh) = dims(&h, limits, 8)?;
    let data: Vec<f32> = match h.descr.as_str() {
        "<f4" | ">f4" => read::<f32>(bytes, h.shape.len())?,
        "<f8" | ">f8" => read::<f64>(bytes, h.shape.len())?
            .into_iter()
            .map(|v| v as f32)
            .collect(),
        d => {
            return Err(Error::decode(
                CTX,
                format!("disparity must be float32 or float64, got dtype {d:?}"),
            ))
        }
    };
    DisparityMap::new(w, hh, data)
}

/// Encodes a disparity map as a little-endian `float32` array `(H, W)`; invalid pixels are
/// `+inf` (the value [`DisparityMap::INVALID`]).
pub fn encode_disparity(map: &DisparityMap) -> Result<Vec<u8>> {
    Ok(encode_f32_with(
        map.width(),
        map.height(),
        map.data(),
        |v| v,
    ))
}

/// Encodes `(H, W)` float32 values, mapping each through `f` on the way (one pass, no copy).
pub fn encode_f32_with(
    width: usize,
    height: usize,
    data: &[f32],
    f: impl Fn(f32) -> f32,
) -> Vec<u8> {
    let mut out = preamble("<f4", height, width, 4);
    let start = out.len();
    out.resize(start + data.len() * 4, 0);
    for (dst, &v) in out[start..].chunks_exact_mut(4).zip(data) {
        dst.copy_from_slice(&f(v).to_le_bytes());
    }
    out
}

/// Decodes a `bool` (or `uint8`, non-zero = true) array of shape `(H, W)` as a mask.
pub fn decode_mask(bytes: &[u8], limits: &Limits) -> Result<Mask> {
    let h = peek_header(bytes)?;
    let (w, hh) = dims(&h, limits, 1)?;
    let data: Vec<bool> = match h.descr.as_str() {
        "|b1" => read::<bool>(bytes, h.shape.len())?,
        "|u1" => read::<u8>(bytes, h.shape.len())?
            .into_iter()
            .map(|v| v != 0)
            .collect(),
        d => {
            return Err(Error::decode(
                CTX,
                format!("mask must be bool or uint8, got dtype {d:?}"),
            ))
        }
    };
    Mask::new(w, hh, data)
}

/// The `.npy` v1.0 preamble for a C-order array: magic, version, header length and the header
/// dict padded with spaces to a multiple of 64 bytes, as numpy writes it, for an `h x w` array
/// of `descr`; the buffer has room for the payload of `item_size`-byte values.
fn preamble(descr: &str, h: usize, w: usize, item_size: usize) -> Vec<u8> {
    let dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': ({h}, {w}), }}");
    let unpadded = 10 + dict.len() + 1;
    let total = unpadded.div_ceil(64) * 64;
    let mut out = Vec::with_capacity(total + w * h * item_size);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&((total - 10) as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(total - 1, b' ');
    out.push(b'\n');
    out
}

/// Encodes a mask as a `bool` array `(H, W)`. Written directly (one byte per pixel after the
/// preamble) because it sits on `goat-occgen`'s per-frame hot path.
pub fn encode_mask(mask: &Mask) -> Result<Vec<u8>> {
    let mut out = mask_preamble(mask.height(), mask.width());
    out.extend_from_slice(bytemuck::cast_slice(mask.data())); // bool is one byte, 0 or 1
    Ok(out)
}

/// The header of an `h x w` `|b1` array; its payload is one 0/1 byte per value, row-major.
pub(crate) fn mask_preamble(h: usize, w: usize) -> Vec<u8> {
    preamble("|b1", h, w, 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn header_shape_is_checked_before_allocation() {
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        let hdr = "{'descr': '<f4', 'fortran_order': False, 'shape': (90000, 90000), }";
        b.extend((hdr.len() as u16).to_le_bytes());
        b.extend(hdr.as_bytes());
        let e = decode_disparity(&b, &Limits::default()).unwrap_err();
        assert_eq!(e.kind(), crate::ErrorKind::Limit, "{e}");
    }

    #[test]
    fn wrong_dtype_and_rank() {
        let m = Mask::new(2, 1, vec![true, false]).unwrap();
        let e = decode_disparity(&encode_mask(&m).unwrap(), &Limits::default()).unwrap_err();
        assert!(e.message().contains("got dtype \"|b1\""), "{e}");
        use ndarray_npy::WriteNpyExt;
        let a = ndarray::Array1::<f32>::zeros(4);
        let mut b = Vec::new();
        a.write_npy(&mut b).unwrap();
        let e = decode_disparity(&b, &Limits::default()).unwrap_err();
        assert!(e.message().contains("2-D"), "{e}");
    }

    #[test]
    fn our_encoder_writes_what_ndarray_npy_writes() {
        use ndarray_npy::WriteNpyExt;
        let m = Mask::new(3, 2, vec![true, false, true, true, false, false]).unwrap();
        let a = Array2::from_shape_vec((2, 3), m.data().to_vec()).unwrap();
        let mut theirs = Vec::new();
        a.write_npy(&mut theirs).unwrap();
        let ours = encode_mask(&m).unwrap();
        assert_eq!(ours.len() % 64, theirs.len() % 64);
        assert_eq!(&ours[ours.len() - 6..], &theirs[theirs.len() - 6..]);
        assert_eq!(decode_mask(&ours, &Limits::default()).unwrap(), m);
        let d = DisparityMap::new(2, 1, vec![1.5, f32::INFINITY]).unwrap();
        let b = Array2::from_shape_vec((1, 2), d.data().to_vec()).unwrap();
        let mut theirs = Vec::new();
        b.write_npy(&mut theirs).unwrap();
        let ours = encode_disparity(&d).unwrap();
        assert_eq!(&ours[ours.len() - 8..], &theirs[theirs.len() - 8..]);
        assert_eq!(ours[..10], theirs[..10]);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn round_trips(w in 1usize..9, h in 1usize..9, seed in any::<u32>()) {
            let data: Vec<f32> = (0..w * h).map(|i| {
                let v = (i as u32).wrapping_mul(seed) % 1000;
                if v % 7 == 0 { f32::INFINITY } else { v as f32 / 8.0 }
            }).collect();
            let m = DisparityMap::new(w, h, data).unwrap();
            prop_assert_eq!(decode_disparity(&encode_disparity(&m).unwrap(), &Limits::default()).unwrap(), m.clone());
            let mask = m.validity();
            prop_assert_eq!(decode_mask(&encode_mask(&mask).unwrap(), &Limits::default()).unwrap(), mask);
        }
    }
}
