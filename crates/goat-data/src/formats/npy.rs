//! NumPy `.npy` files: `float32` (or `float64`) disparity maps and `bool` (or `uint8`) masks, the
//! interchange with Python (GOAT's loaders read occlusion masks as `.npy`).
//!
//! The header is parsed here: dtype, memory order and shape are checked against [`Limits`] at the
//! real size of the decoded values (4 bytes per value for a map, whatever the file's dtype; 1 for
//! a mask) before anything is allocated, and the payload's length must be exactly what the
//! header declares. Files are read the same way ([`crate::read_disparity`],
//! [`crate::formats::read_binary_mask`]): the header, the file's size from its metadata against it,
//! then only the payload, converted straight into the output a chunk at a time (C or Fortran
//! order, either byte order).

use crate::disparity::{DisparityMap, Mask};
use crate::error::{Error, Result};
use crate::io::InputFile;
use crate::limits::{try_vec, Limits};

const CTX: &str = "npy";
/// Longest header accepted (numpy writes 128 bytes for a 2-D array and refuses headers above
/// 10000 bytes when loading).
pub(crate) const MAX_HEADER: usize = 65_536;
/// Bytes of payload converted per read when decoding from a file.
const CHUNK: usize = 1 << 20;

/// The element types this module reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dtype {
    /// `<f4` / `>f4`.
    F4 { little: bool },
    /// `<f8` / `>f8`.
    F8 { little: bool },
    /// `|b1`.
    Bool,
    /// `|u1` (also `<u1`, `>u1`).
    U8,
}

impl Dtype {
    fn parse(descr: &str) -> Option<Self> {
        Some(match descr {
            "<f4" => Self::F4 { little: true },
            ">f4" => Self::F4 { little: false },
            "<f8" => Self::F8 { little: true },
            ">f8" => Self::F8 { little: false },
            "|b1" => Self::Bool,
            "|u1" | "<u1" | ">u1" => Self::U8,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::F4 { .. } => 4,
            Self::F8 { .. } => 8,
            Self::Bool | Self::U8 => 1,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::F4 { .. } => "float32",
            Self::F8 { .. } => "float64",
            Self::Bool => "bool",
            Self::U8 => "uint8",
        }
    }
}

/// The element type, order and shape from a `.npy` header, and where the payload starts.
struct NpyHeader {
    descr: String,
    fortran: bool,
    shape: Vec<u64>,
    payload_offset: usize,
}

/// The offset and length of the header dict, from the preamble in `bytes` (a file's first
/// bytes; `file_len` is the file's length, for the messages).
fn preamble_len(bytes: &[u8], file_len: u64) -> Result<(usize, usize)> {
    if bytes.get(..6) != Some(&b"\x93NUMPY"[..]) {
        if file_len == 0 {
            return Err(Error::decode(
                CTX,
                "not a .npy file: the file is empty (0 bytes)",
            ));
        }
        let head: String = bytes.iter().take(8).map(|b| format!("{b:02x}")).collect();
        return Err(Error::decode(
            CTX,
            format!("not a .npy file (bad magic; first bytes {head}, file has {file_len} bytes)"),
        ));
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
                .and_then(|b| usize::try_from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])).ok()),
            12,
        ),
        v => {
            return Err(Error::decode(
                CTX,
                format!("unsupported .npy version {v:?}"),
            ))
        }
    };
    let len = len.ok_or_else(|| {
        Error::decode(CTX, format!("header cut short (file has {file_len} bytes)"))
    })?;
    if len > MAX_HEADER {
        return Err(Error::decode(
            CTX,
            format!("header length {len} bytes is above the {MAX_HEADER} accepted"),
        ));
    }
    Ok((start, len))
}

/// The error a file that is not a `.npy` (`bytes` is all of it) gets from this module's
/// decoders, naming what it holds instead.
pub(crate) fn check_magic(bytes: &[u8]) -> Result<()> {
    preamble_len(bytes, bytes.len() as u64).map(|_| ())
}

/// Parses the header from `bytes`, the first bytes (the whole header at least, when the file
/// holds it) of a file of `file_len` bytes.
fn peek_header(bytes: &[u8], file_len: u64) -> Result<NpyHeader> {
    let (start, len) = preamble_len(bytes, file_len)?;
    let text = bytes.get(start..start + len).ok_or_else(|| {
        Error::decode(
            CTX,
            format!("header of {len} bytes cut short (file has {file_len} bytes)"),
        )
    })?;
    let text = String::from_utf8_lossy(text);
    let field = |key: &str| -> Option<String> {
        let i = text.find(key)? + key.len();
        let rest = text[i..].trim_start().strip_prefix(':')?.trim_start();
        Some(rest.to_string())
    };
    let descr = field("'descr'")
        .and_then(|r| r.split('\'').nth(1).map(str::to_string))
        .ok_or_else(|| Error::decode(CTX, format!("header has no descr: {text}")))?;
    let fortran = match field("'fortran_order'") {
        Some(r) if r.starts_with("False") => false,
        Some(r) if r.starts_with("True") => true,
        _ => {
            return Err(Error::decode(
                CTX,
                format!("header has no fortran_order True or False: {text}"),
            ))
        }
    };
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
            s.strip_suffix('L')
                .unwrap_or(s)
                .parse::<u64>()
                .map_err(|_| Error::decode(CTX, format!("bad shape entry {s:?}")))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(NpyHeader {
        descr,
        fortran,
        shape,
        payload_offset: start + len,
    })
}

/// A checked header: what the payload holds and how it maps onto a `width x height` output.
struct Layout {
    dtype: Dtype,
    fortran: bool,
    width: usize,
    height: usize,
    payload_offset: usize,
}

/// What a decoder makes of an array: the dtypes it accepts (else `wrong_dtype`'s message) and
/// its output of `out_bytes`-byte values, named `what` in a refusal.
struct Output {
    accepted: &'static [&'static str],
    wrong_dtype: &'static str,
    out_bytes: u64,
    what: &'static str,
}

/// A disparity map from float32 or float64.
const DISPARITY: Output = Output {
    accepted: &["float32", "float64"],
    wrong_dtype: "disparity must be float32 or float64",
    out_bytes: 4,
    what: "f32",
};

/// A mask from bool or uint8.
const MASK: Output = Output {
    accepted: &["bool", "uint8"],
    wrong_dtype: "mask must be bool or uint8",
    out_bytes: 1,
    what: "a mask",
};

impl Layout {
    /// Checks `h` for the output `out`: dtype, a 2-D shape, the output against `limits`, and
    /// the payload length against `total_len`, the length of the whole file.
    fn check(h: &NpyHeader, limits: &Limits, out: &Output, total_len: u64) -> Result<Self> {
        let Output {
            accepted,
            wrong_dtype,
            out_bytes,
            what,
        } = *out;
        let dtype = Dtype::parse(&h.descr)
            .filter(|d| accepted.contains(&d.name()))
            .ok_or_else(|| Error::decode(CTX, format!("{wrong_dtype}, got dtype {:?}", h.descr)))?;
        let (rows, cols) = match h.shape[..] {
            [rows, cols] | [rows, cols, 1] | [1, rows, cols] => (rows, cols),
            _ => {
                return Err(Error::decode(
                    CTX,
                    format!("expected a 2-D array (H, W), got shape {:?}", h.shape),
                ))
            }
        };
        let what = format!("{} array decoded to {what}", dtype.name());
        let n = limits.check_buffer(CTX, &what, cols, rows, 1, out_bytes)? / out_bytes as usize;
        let expected = n as u64 * dtype.size() as u64;
        let actual = total_len.saturating_sub(h.payload_offset as u64);
        if actual != expected {
            let which = if actual < expected {
                "truncated"
            } else {
                "trailing bytes"
            };
            return Err(Error::decode(
                CTX,
                format!(
                    "{which}: header says shape {:?} of {:?} so the payload must be {expected} bytes, got {actual}",
                    h.shape, h.descr
                ),
            )
            .with_problem(crate::Problem::PayloadLength { expected, actual }));
        }
        Ok(Self {
            dtype,
            fortran: h.fortran,
            width: cols as usize,
            height: rows as usize,
            payload_offset: h.payload_offset,
        })
    }

    /// The output index of the `i`-th stored value.
    #[inline]
    fn index(&self, i: usize) -> usize {
        if self.fortran {
            (i % self.height) * self.width + i / self.height
        } else {
            i
        }
    }

    /// Writes the values stored in `chunk` (whole values, the first being stored value
    /// `first`) into `out`, through `f`.
    fn put<T>(&self, out: &mut [T], first: usize, chunk: &[u8], f: impl Fn(&[u8]) -> T) {
        let size = self.dtype.size();
        if self.fortran {
            for (k, v) in chunk.chunks_exact(size).enumerate() {
                out[self.index(first + k)] = f(v);
            }
        } else {
            for (o, v) in out[first..].iter_mut().zip(chunk.chunks_exact(size)) {
                *o = f(v);
            }
        }
    }

    /// Converts the whole payload into `out` (`width * height` values): from `payload` when it
    /// is in memory, else from `input` a chunk at a time.
    fn convert<T>(
        &self,
        out: &mut [T],
        payload: Source<'_>,
        f: impl Fn(&[u8]) -> T + Copy,
    ) -> Result<()> {
        match payload {
            Source::Bytes(bytes) => self.put(out, 0, bytes, f),
            Source::File(input) => {
                let size = self.dtype.size();
                let total = out.len() * size;
                let mut chunk = try_vec(CTX, total.min(CHUNK / size * size), 0u8)?;
                let mut done = 0;
                while done < total {
                    let n = chunk.len().min(total - done);
                    input.read_exact_at((self.payload_offset + done) as u64, &mut chunk[..n])?;
                    self.put(out, done / size, &chunk[..n], f);
                    done += n;
                }
            }
        }
        Ok(())
    }
}

/// Where a payload comes from.
enum Source<'a> {
    Bytes(&'a [u8]),
    File(&'a mut InputFile),
}

fn disparity_from(l: &Layout, payload: Source<'_>) -> Result<DisparityMap> {
    let mut data = try_vec(CTX, l.width * l.height, 0f32)?;
    match l.dtype {
        Dtype::F4 { little } => {
            let native = little == cfg!(target_endian = "little");
            match payload {
                // The common case, read straight into the map's storage and fixed in place.
                Source::File(input) if !l.fortran => {
                    input.read_exact_at(
                        l.payload_offset as u64,
                        bytemuck::cast_slice_mut(&mut data),
                    )?;
                    if !native {
                        data.iter_mut()
                            .for_each(|v| *v = f32::from_bits(v.to_bits().swap_bytes()));
                    }
                }
                payload => l.convert(&mut data, payload, move |b| {
                    let b = [b[0], b[1], b[2], b[3]];
                    if little {
                        f32::from_le_bytes(b)
                    } else {
                        f32::from_be_bytes(b)
                    }
                })?,
            }
        }
        Dtype::F8 { little } => l.convert(&mut data, payload, move |b| {
            let b: [u8; 8] = b.try_into().expect("8-byte values");
            (if little {
                f64::from_le_bytes(b)
            } else {
                f64::from_be_bytes(b)
            }) as f32
        })?,
        Dtype::Bool | Dtype::U8 => unreachable!("refused by Layout::check"),
    }
    DisparityMap::new(l.width, l.height, data)
}

fn mask_from(l: &Layout, payload: Source<'_>) -> Result<Mask> {
    // Bytes as stored (0 or 1 for bool), then the check and the conversion in one pass.
    let mut bytes = try_vec(CTX, l.width * l.height, 0u8)?;
    l.convert(&mut bytes, payload, |b| b[0])?;
    if l.dtype == Dtype::Bool {
        if let Some(i) = bytes.iter().position(|&b| b > 1) {
            return Err(Error::decode(
                CTX,
                format!(
                    "bool value {} at ({}, {}); a numpy bool is 0 or 1",
                    bytes[i],
                    i % l.width,
                    i / l.width
                ),
            ));
        }
    }
    let data: Vec<bool> = bytes.into_iter().map(|b| b != 0).collect();
    Mask::new(l.width, l.height, data)
}

/// Decodes a `float32`/`float64` array of shape `(H, W)` (or `(1, H, W)`, `(H, W, 1)`) as
/// disparity; non-finite values become invalid.
pub fn decode_disparity(bytes: &[u8], limits: &Limits) -> Result<DisparityMap> {
    decode_bytes(bytes, limits, &DISPARITY, disparity_from)
}

/// Reads a `.npy` file as [`decode_disparity`] would decode its bytes: `head` holds the file's
/// first bytes (more are read here while the header needs them); the header and the file's
/// length are checked before the payload is read.
pub(crate) fn read_disparity_input(
    input: &mut InputFile,
    head: &mut Vec<u8>,
    limits: &Limits,
) -> Result<DisparityMap> {
    read_input(input, head, limits, &DISPARITY, disparity_from)
}

/// Decodes the `.npy` file `bytes` as `out`, the payload converted by `from`.
fn decode_bytes<T>(
    bytes: &[u8],
    limits: &Limits,
    out: &Output,
    from: impl FnOnce(&Layout, Source<'_>) -> Result<T>,
) -> Result<T> {
    let h = peek_header(bytes, bytes.len() as u64)?;
    let l = Layout::check(&h, limits, out, bytes.len() as u64)?;
    from(&l, Source::Bytes(&bytes[l.payload_offset..]))
}

/// Reads the `.npy` file `input`, whose first bytes `head` holds (more are read while the
/// header needs them), as `out`: the header and the file's length are checked before `from`
/// reads the payload.
fn read_input<T>(
    input: &mut InputFile,
    head: &mut Vec<u8>,
    limits: &Limits,
    out: &Output,
    from: impl FnOnce(&Layout, Source<'_>) -> Result<T>,
) -> Result<T> {
    input.fill_to(head, 12)?;
    let (start, len) = preamble_len(head, input.len())?;
    input.fill_to(head, start + len)?;
    let h = peek_header(head, input.len())?;
    let l = Layout::check(&h, limits, out, input.len())?;
    from(&l, Source::File(input))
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
    decode_bytes(bytes, limits, &MASK, mask_from)
}

/// Reads a `.npy` file as [`decode_mask`] would decode its bytes (see
/// [`read_disparity_input`]).
pub(crate) fn read_mask_input(
    input: &mut InputFile,
    head: &mut Vec<u8>,
    limits: &Limits,
) -> Result<Mask> {
    read_input(input, head, limits, &MASK, mask_from)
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
    use ndarray::Array2;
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

    /// `dict` as a `.npy` v1 file followed by `payload`.
    fn npy(dict: &str, payload: &[u8]) -> Vec<u8> {
        let pad = (64 - (10 + dict.len() + 1) % 64) % 64;
        let hdr = format!("{dict}{}\n", " ".repeat(pad));
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend((hdr.len() as u16).to_le_bytes());
        out.extend(hdr.as_bytes());
        out.extend(payload);
        out
    }

    /// Decodes `bytes` from memory and from a file (the chunked reader), which must agree.
    fn both<T: PartialEq + std::fmt::Debug>(
        bytes: &[u8],
        mem: impl Fn(&[u8]) -> Result<T>,
        file: impl Fn(&std::path::Path) -> Result<T>,
    ) -> Result<T> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        std::fs::write(&p, bytes).unwrap();
        let (a, b) = (mem(bytes), file(&p));
        match (&a, &b) {
            (Ok(x), Ok(y)) => assert_eq!(x, y),
            (Err(x), Err(y)) => assert_eq!(x.message(), y.message()),
            _ => panic!("memory {a:?}, file {b:?}"),
        }
        a
    }

    fn disparity_both(bytes: &[u8]) -> Result<DisparityMap> {
        both(
            bytes,
            |b| decode_disparity(b, &Limits::default()),
            |p| crate::formats::read_disparity(p, &Default::default()).map(|(m, _)| m),
        )
    }

    fn mask_both(bytes: &[u8]) -> Result<Mask> {
        both(
            bytes,
            |b| decode_mask(b, &Limits::default()),
            |p| crate::formats::read_binary_mask(p, &Limits::default()),
        )
    }

    #[test]
    fn orders_byte_orders_and_dtypes_decode_like_numpy() {
        // The 2x3 array [[0, 1, 2], [3, 4, 5]] in every layout numpy writes.
        let want = DisparityMap::new(3, 2, (0..6).map(|v| v as f32).collect()).unwrap();
        let c: Vec<f64> = (0..6).map(f64::from).collect();
        let f: Vec<f64> = [0, 3, 1, 4, 2, 5].iter().map(|&v| f64::from(v)).collect();
        for (descr, fortran, vals) in [
            ("<f4", false, &c),
            (">f4", false, &c),
            ("<f8", false, &c),
            (">f8", false, &c),
            ("<f4", true, &f),
            (">f8", true, &f),
        ] {
            let payload: Vec<u8> = vals
                .iter()
                .flat_map(|&v| match descr {
                    "<f4" => (v as f32).to_le_bytes().to_vec(),
                    ">f4" => (v as f32).to_be_bytes().to_vec(),
                    "<f8" => v.to_le_bytes().to_vec(),
                    _ => v.to_be_bytes().to_vec(),
                })
                .collect();
            let order = if fortran { "True" } else { "False" };
            for shape in ["(2, 3)", "(1, 2, 3)", "(2, 3, 1)"] {
                let dict =
                    format!("{{'descr': '{descr}', 'fortran_order': {order}, 'shape': {shape}, }}");
                let got = disparity_both(&npy(&dict, &payload)).unwrap();
                assert_eq!(got, want, "{dict}");
            }
        }
        // ndarray-npy's Fortran-order writer agrees.
        use ndarray::ShapeBuilder;
        use ndarray_npy::WriteNpyExt;
        let a = Array2::from_shape_vec((2, 3).f(), vec![0f32, 3.0, 1.0, 4.0, 2.0, 5.0]).unwrap();
        let mut theirs = Vec::new();
        a.write_npy(&mut theirs).unwrap();
        assert_eq!(disparity_both(&theirs).unwrap(), want);
    }

    #[test]
    fn masks_accept_bool_and_uint8_and_refuse_other_bools() {
        let want = Mask::new(2, 2, vec![false, true, true, true]).unwrap();
        let m = mask_both(&npy(
            "{'descr': '|u1', 'fortran_order': False, 'shape': (2, 2), }",
            &[0, 1, 7, 255],
        ))
        .unwrap();
        assert_eq!(m, want);
        let m = mask_both(&npy(
            "{'descr': '|b1', 'fortran_order': True, 'shape': (2, 2), }",
            &[0, 1, 1, 1],
        ))
        .unwrap();
        assert_eq!(m, want);
        let e = mask_both(&npy(
            "{'descr': '|b1', 'fortran_order': False, 'shape': (2, 2), }",
            &[0, 1, 2, 1],
        ))
        .unwrap_err();
        assert!(e.message().contains("bool value 2 at (0, 1)"), "{e}");
    }

    #[test]
    fn payload_length_and_header_errors_state_the_numbers() {
        let dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 2), }";
        let e = disparity_both(&npy(dict, &[0; 12])).unwrap_err();
        assert_eq!(
            e.message(),
            "truncated: header says shape [2, 2] of \"<f4\" so the payload must be 16 bytes, got 12"
        );
        let e = disparity_both(&npy(dict, &[0; 17])).unwrap_err();
        assert!(e.message().starts_with("trailing bytes:"), "{e}");
        assert!(e.message().ends_with("must be 16 bytes, got 17"), "{e}");
        let e = disparity_both(b"").unwrap_err();
        assert_eq!(e.message(), "not a .npy file: the file is empty (0 bytes)");
        // A version 2 header may declare 4 GiB: refused from its length field alone.
        let mut v2 = b"\x93NUMPY\x02\x00".to_vec();
        v2.extend(u32::MAX.to_le_bytes());
        let e = disparity_both(&v2).unwrap_err();
        assert!(
            e.message()
                .contains("header length 4294967295 bytes is above the 65536 accepted"),
            "{e}"
        );
        let e = disparity_both(&npy("{'descr': '<f4', 'shape': (2, 2), }", &[0; 16])).unwrap_err();
        assert!(e.message().contains("fortran_order"), "{e}");
        let e = disparity_both(&npy(
            "{'descr': '<f4', 'fortran_order': False, 'shape': (0, 2), }",
            &[],
        ))
        .unwrap_err();
        assert!(e.message().contains("positive, got 2x0"), "{e}");
    }

    #[test]
    fn large_files_convert_in_chunks() {
        // More than one CHUNK of float64, Fortran order: the file reader's chunk boundaries.
        let (h, w) = (300usize, 500usize);
        let vals: Vec<f64> = (0..h * w).map(|i| i as f64 * 0.5).collect();
        let mut payload = Vec::new();
        for c in 0..w {
            for r in 0..h {
                payload.extend(vals[r * w + c].to_le_bytes());
            }
        }
        assert!(payload.len() > CHUNK);
        let dict = format!("{{'descr': '<f8', 'fortran_order': True, 'shape': ({h}, {w}), }}");
        let m = disparity_both(&npy(&dict, &payload)).unwrap();
        assert_eq!(m.get(499, 299), (299 * 500 + 499) as f32 * 0.5);
        assert_eq!(m.get(7, 3), (3 * 500 + 7) as f32 * 0.5);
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
