//! Portable Float Map (`Pf` grey, `PF` colour), as written by SceneFlow, Middlebury and ETH3D.
//!
//! Layout: `P[fF]`, whitespace, width, whitespace, height, whitespace, scale, exactly one
//! whitespace byte, then `4·W·H·C` bytes of `f32` with rows stored **bottom to top**. The scale's
//! sign gives the byte order (negative = little-endian); its magnitude carries no meaning for
//! disparity (Middlebury writes `-0.003922`) and is ignored. Tokens may be separated by any
//! whitespace run: SceneFlow writes `Pf \n960 540 \n-1.0\n`.
//!
//! Checks run cheapest first and all before allocating: magic, the numeric tokens, dimensions
//! and the decoded size against [`Limits`], then an exact payload length (a truncated SceneFlow
//! download is reported with the expected and actual byte counts). Files are read the same way:
//! the first 256 bytes, the payload length against the file's size from its
//! metadata, then only the payload, straight into the map's storage.

use crate::disparity::DisparityMap;
use crate::error::{Error, Problem, Result};
use crate::io::InputFile;
use crate::limits::{try_vec, Limits};

const CTX: &str = "pfm";
/// Longest header we accept: generous for any real writer, small enough to bound the scan.
pub(crate) const MAX_HEADER: usize = 256;
/// Longest header token (a number) we accept.
const MAX_TOKEN: usize = 64;

/// A decoded PFM with its raw samples (non-finite values preserved), rows top to bottom.
#[derive(Debug, Clone, PartialEq)]
pub struct PfmImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// 1 for `Pf`, 3 for `PF`.
    pub channels: usize,
    /// Row-major, channel-interleaved samples, top row first.
    pub data: Vec<f32>,
}

/// What to do with a 3-channel `PF` file when a disparity map is wanted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColorPolicy {
    /// Refuse it (the default: a colour PFM is rarely a disparity map).
    #[default]
    Error,
    /// Take channel 0 as the disparity.
    FirstChannel,
}

/// The parsed header.
#[derive(Debug, Clone, Copy)]
struct Header {
    width: usize,
    height: usize,
    channels: usize,
    little_endian: bool,
    payload_offset: usize,
}

impl Header {
    /// Checks the buffer a decode keeping `channels` of the file's channels allocates.
    fn check(&self, limits: &Limits, channels: usize, what: &str) -> Result<()> {
        limits.check_buffer(
            CTX,
            what,
            self.width as u64,
            self.height as u64,
            channels as u64,
            4,
        )?;
        Ok(())
    }

    /// Checks that a file of `file_len` bytes holds exactly the payload the header declares
    /// (call after [`Header::check`], which bounds the sizes).
    fn check_payload(&self, file_len: u64) -> Result<()> {
        let expected = (self.width * self.height * self.channels) as u64 * 4;
        let actual = file_len - self.payload_offset as u64;
        if actual == expected {
            return Ok(());
        }
        let what = if actual < expected {
            "truncated"
        } else {
            "trailing bytes"
        };
        Err(Error::decode(
            CTX,
            format!(
                "{what}: header says {}x{}x{} so the payload must be {expected} bytes, got {actual}",
                self.width, self.height, self.channels
            ),
        )
        .with_problem(Problem::PayloadLength { expected, actual }))
    }

    fn native(&self) -> bool {
        self.little_endian == cfg!(target_endian = "little")
    }

    /// One sample from its four stored bytes.
    #[inline]
    fn sample(&self, b: &[u8]) -> f32 {
        let b = [b[0], b[1], b[2], b[3]];
        if self.little_endian {
            f32::from_le_bytes(b)
        } else {
            f32::from_be_bytes(b)
        }
    }
}

fn is_ws(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\n' | b'\r' | 0x0b | 0x0c)
}

/// Reads one whitespace-delimited token starting at `*pos` (skipping leading whitespace) from
/// `head`, the first bytes of a file of `file_len` bytes.
fn token<'a>(head: &'a [u8], file_len: u64, pos: &mut usize, what: &str) -> Result<&'a [u8]> {
    // Whether `head` stops where the file does, or at MAX_HEADER with more of the file beyond.
    let whole = head.len() as u64 >= file_len;
    while *pos < head.len() && is_ws(head[*pos]) {
        *pos += 1;
    }
    let start = *pos;
    while *pos < head.len() && !is_ws(head[*pos]) {
        *pos += 1;
    }
    // What is missing, in words that depend on whether the file ends within `head`.
    let cut_short =
        |at_end: String, within: String| Error::decode(CTX, if whole { at_end } else { within });
    if start == *pos {
        return Err(cut_short(
            format!("header ends before the {what} (file has {file_len} bytes)"),
            format!(
                "no {what} in the first {} bytes (file has {file_len} bytes); a PFM header is a few dozen bytes",
                head.len()
            ),
        ));
    }
    if *pos - start > MAX_TOKEN {
        return Err(Error::decode(
            CTX,
            format!(
                "the {what} is {}{} bytes long, more than the {MAX_TOKEN} a number may take",
                *pos - start,
                if *pos >= head.len() && !whole {
                    " or more"
                } else {
                    ""
                }
            ),
        ));
    }
    if *pos >= head.len() {
        return Err(cut_short(
            format!("header ends inside the {what} (file has {file_len} bytes)"),
            format!(
                "the header does not end within its first {} bytes (file has {file_len} bytes)",
                head.len()
            ),
        ));
    }
    Ok(&head[start..*pos])
}

fn parse_dim(tok: &[u8], what: &str) -> Result<u64> {
    let s = String::from_utf8_lossy(tok);
    if !tok.iter().all(u8::is_ascii_digit) {
        return Err(Error::decode(
            CTX,
            format!("{what} must be a positive integer, got {s:?}"),
        ));
    }
    s.parse::<u64>()
        .map_err(|_| Error::decode(CTX, format!("{what} is too large: {s}")))
}

/// Parses the header from `bytes`, the first bytes (at least [`MAX_HEADER`] of them when the
/// file is longer) of a file of `file_len` bytes; the dimensions are checked against `limits`,
/// the decoded size is not (see [`Header::check`]).
fn parse_header(bytes: &[u8], file_len: u64, limits: &Limits) -> Result<Header> {
    let channels = match bytes.get(..2) {
        Some(b"Pf") => 1,
        Some(b"PF") => 3,
        Some(m) => {
            return Err(Error::decode(
                CTX,
                format!(
                    "bad magic {:?}, expected \"Pf\" or \"PF\"",
                    String::from_utf8_lossy(m)
                ),
            ))
        }
        None => {
            return Err(Error::decode(
                CTX,
                format!("file too short for a header ({file_len} bytes)"),
            ))
        }
    };
    let head = &bytes[..bytes.len().min(MAX_HEADER)];
    if head.len() < 3 || !is_ws(head[2]) {
        return Err(Error::decode(CTX, "magic must be followed by whitespace"));
    }
    let mut pos = 2;
    let w = parse_dim(token(head, file_len, &mut pos, "width")?, "width")?;
    let h = parse_dim(token(head, file_len, &mut pos, "height")?, "height")?;
    let scale_tok = token(head, file_len, &mut pos, "scale")?;
    let scale_str = String::from_utf8_lossy(scale_tok);
    let scale: f64 = scale_str
        .parse()
        .map_err(|_| Error::decode(CTX, format!("scale must be a number, got {scale_str:?}")))?;
    if !scale.is_finite() || scale == 0.0 {
        return Err(Error::decode(
            CTX,
            format!("scale must be finite and non-zero, got {scale_str}"),
        ));
    }
    // The decoded size is checked by the caller, which knows how many channels it keeps.
    limits.check_dims(CTX, w, h)?;
    // `token` guarantees head[pos] is the single whitespace byte that ends the header.
    let payload_offset = pos + 1;
    Ok(Header {
        width: usize::try_from(w).map_err(|_| Error::limit(CTX, format!("width {w} too large")))?,
        height: usize::try_from(h)
            .map_err(|_| Error::limit(CTX, format!("height {h} too large")))?,
        channels,
        little_endian: scale < 0.0,
        payload_offset,
    })
}

/// Decodes a PFM file's bytes, keeping every sample (NaN and inf included) exactly.
pub fn decode(bytes: &[u8], limits: &Limits) -> Result<PfmImage> {
    let h = parse_header(bytes, bytes.len() as u64, limits)?;
    h.check(limits, h.channels, "f32 image")?;
    h.check_payload(bytes.len() as u64)?;
    let data = decode_rows(&h, &bytes[h.payload_offset..], h.channels, |v| v)?;
    Ok(PfmImage {
        width: h.width,
        height: h.height,
        channels: h.channels,
        data,
    })
}

/// The first `keep` channels of every pixel of `payload` (exactly the header's payload), rows
/// flipped to top first, with `map` applied to every sample in the same pass (one pass over
/// memory matters: decoding is a byte-order copy, so a second pass would double its cost).
fn decode_rows(
    h: &Header,
    payload: &[u8],
    keep: usize,
    map: impl Fn(f32) -> f32 + Copy,
) -> Result<Vec<f32>> {
    let row_len = h.width * h.channels;
    let out_row = h.width * keep;
    let mut data = crate::limits::try_with_capacity::<f32>(CTX, out_row * h.height)?;
    // Rows are stored bottom to top: the file's last row is the image's first. Each row is
    // converted into a scratch row (zipped slices vectorise; extending from a mapped chunk
    // iterator stayed scalar, 4x slower) and appended, so the image is written once and never
    // zero-filled first.
    let mut row = vec![0f32; out_row];
    for src in payload.chunks_exact(row_len * 4).rev() {
        if keep == h.channels {
            let words = row.iter_mut().zip(src.chunks_exact(4));
            if h.little_endian {
                words.for_each(|(d, b)| *d = map(f32::from_le_bytes([b[0], b[1], b[2], b[3]])));
            } else {
                words.for_each(|(d, b)| *d = map(f32::from_be_bytes([b[0], b[1], b[2], b[3]])));
            }
        } else {
            for (d, px) in row
                .chunks_exact_mut(keep)
                .zip(src.chunks_exact(4 * h.channels))
            {
                for (c, v) in d.iter_mut().enumerate() {
                    *v = map(h.sample(&px[4 * c..]));
                }
            }
        }
        data.extend_from_slice(&row);
    }
    Ok(data)
}

/// The error for a colour file read as disparity without [`ColorPolicy::FirstChannel`].
fn colour_error(channels: usize) -> Error {
    let msg = format!("colour PFM (PF, {channels} channels) is not a disparity map");
    Error::decode(CTX, msg + "; allow it to take channel 0")
}

/// Encodes samples as a little-endian PFM (scale `-1`), rows bottom to top.
pub fn encode(img: &PfmImage) -> Result<Vec<u8>> {
    encode_samples(img.width, img.height, img.channels, &img.data)
}

fn encode_samples(width: usize, height: usize, channels: usize, data: &[f32]) -> Result<Vec<u8>> {
    let magic = match channels {
        1 => "Pf",
        3 => "PF",
        c => {
            return Err(Error::encode(
                CTX,
                format!("PFM holds 1 or 3 channels, got {c}"),
            ))
        }
    };
    let row_len = width * channels;
    if row_len * height != data.len() || data.is_empty() {
        return Err(Error::encode(
            CTX,
            format!(
                "{width}x{height}x{channels} needs {} samples, got {}",
                row_len * height,
                data.len()
            ),
        ));
    }
    let header = format!("{magic}\n{width} {height}\n-1\n");
    let mut out = vec![0u8; header.len() + data.len() * 4];
    out[..header.len()].copy_from_slice(header.as_bytes());
    let dst_rows = out[header.len()..].chunks_exact_mut(row_len * 4);
    for (dst, src) in dst_rows.zip(data.chunks_exact(row_len).rev()) {
        for (d, v) in dst.chunks_exact_mut(4).zip(src) {
            d.copy_from_slice(&v.to_le_bytes());
        }
    }
    Ok(out)
}

/// Decodes a PFM as a disparity map (non-finite samples become [`DisparityMap::INVALID`]). A
/// colour file is refused before anything is allocated, or, with
/// [`ColorPolicy::FirstChannel`], decodes channel 0 only (the other two are never stored).
pub fn decode_disparity(bytes: &[u8], limits: &Limits, color: ColorPolicy) -> Result<DisparityMap> {
    let h = parse_header(bytes, bytes.len() as u64, limits)?;
    if h.channels != 1 && color == ColorPolicy::Error {
        return Err(colour_error(h.channels));
    }
    h.check(limits, 1, "f32 disparity map")?;
    h.check_payload(bytes.len() as u64)?;
    let data = decode_rows(&h, &bytes[h.payload_offset..], 1, DisparityMap::canonical)?;
    DisparityMap::from_canonical(h.width, h.height, data)
}

/// Reads a PFM file as a disparity map: `head` holds the file's first bytes (read more here if
/// fewer than [`MAX_HEADER`]); the header and the file's length are checked before the payload
/// is read, straight into the map's storage. The same result and errors as
/// [`decode_disparity`] on the file's bytes.
pub(crate) fn read_disparity_input(
    mut input: InputFile,
    head: &mut Vec<u8>,
    limits: &Limits,
    color: ColorPolicy,
) -> Result<DisparityMap> {
    input.fill_to(head, MAX_HEADER)?;
    let h = parse_header(head, input.len(), limits)?;
    if h.channels != 1 && color == ColorPolicy::Error {
        return Err(colour_error(h.channels));
    }
    h.check(limits, 1, "f32 disparity map")?;
    h.check_payload(input.len())?;
    if h.channels == 1 {
        return StoredRows::at_payload(input, h)?
            .read_all()?
            .into_disparity();
    }
    // Colour, channel 0 kept: a file row at a time into its flipped place.
    let (w, rows) = (h.width, h.height);
    let mut data = try_vec(CTX, w * rows, 0f32)?;
    let mut raw = try_vec(CTX, w * h.channels * 4, 0u8)?;
    let mut offset = h.payload_offset as u64;
    for y in (0..rows).rev() {
        input.read_exact_at(offset, &mut raw)?;
        offset += raw.len() as u64;
        for (d, px) in data[y * w..(y + 1) * w]
            .iter_mut()
            .zip(raw.chunks_exact(4 * h.channels))
        {
            *d = DisparityMap::canonical(h.sample(px));
        }
    }
    DisparityMap::from_canonical(w, rows, data)
}

/// A single-channel PFM's samples as the file stores them: rows bottom to top, in the file's
/// byte order, non-finite values untouched.
pub(crate) struct StoredPfm {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Whether the file's byte order is this machine's, so `data` holds the true values.
    pub native: bool,
    /// `width * height` samples, the file's first row (the image's last) first.
    pub data: Vec<f32>,
}

/// A single-channel PFM file opened for reading its rows in the file's order (bottom row of the
/// image first), a band at a time: a batch job that consumes rows as they come keeps them in
/// cache instead of landing a whole map in memory first and reading it back.
pub(crate) struct StoredRows {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Whether the file's byte order is this machine's, so the samples read are the true values.
    pub native: bool,
    input: InputFile,
    /// Rows not read yet.
    rows_left: usize,
}

impl StoredRows {
    /// Opens `path` (a regular file: anything else is an error) and parses its header. `None`
    /// for anything else a `.pfm` path may hold (colour `PF`, a header this cannot parse or
    /// whose size is above `limits`, a length that does not match), which callers decode the
    /// general way so that its errors are the general ones. Only the header is read.
    pub(crate) fn open(path: &std::path::Path, limits: &Limits) -> Result<Option<Self>> {
        let mut input = InputFile::open(path)?;
        let mut head = Vec::with_capacity(MAX_HEADER);
        input.fill_to(&mut head, MAX_HEADER)?;
        let h = match parse_header(&head, input.len(), limits) {
            Ok(h) if h.channels == 1 => h,
            _ => return Ok(None),
        };
        if h.check(limits, 1, "f32 disparity map").is_err() || h.check_payload(input.len()).is_err()
        {
            return Ok(None); // too large, truncated or trailing bytes: the general path words it
        }
        Self::at_payload(input, h).map(Some)
    }

    /// The rows of `input`, whose header `h` has passed every check, positioned at the payload.
    fn at_payload(mut input: InputFile, h: Header) -> Result<Self> {
        use std::io::{Seek, SeekFrom};
        let offset = h.payload_offset as u64;
        if let Err(e) = input.file_mut().seek(SeekFrom::Start(offset)) {
            return Err(Error::io(input.path(), e));
        }
        Ok(Self {
            width: h.width,
            height: h.height,
            native: h.native(),
            input,
            rows_left: h.height,
        })
    }

    /// Fills `rows` (a whole number of rows) with the next rows of the file, in its order.
    pub(crate) fn read_into(&mut self, rows: &mut [f32]) -> Result<()> {
        use std::io::Read;
        let n = rows.len() / self.width.max(1);
        if !rows.len().is_multiple_of(self.width.max(1)) || n > self.rows_left {
            return Err(
                Error::decode(CTX, format!("{n} rows asked for, {} left", self.rows_left))
                    .at(self.input.path()),
            );
        }
        let read = self
            .input
            .file_mut()
            .read_exact(bytemuck::cast_slice_mut(rows));
        read.map_err(|e| {
            Error::decode(CTX, format!("file shrank while being read: {e}")).at(self.input.path())
        })?;
        self.rows_left -= n;
        Ok(())
    }

    /// All the rows, in sample storage from [`crate::io::reused_buffer`].
    pub(crate) fn read_all(mut self) -> Result<StoredPfm> {
        let expected = self.width * self.height * 4;
        let mut data = crate::io::reused_buffer(self.width * self.height, 0.0)
            .ok_or_else(|| Error::limit(CTX, format!("cannot allocate {expected} bytes")))?;
        self.read_into(&mut data)?;
        Ok(StoredPfm {
            width: self.width,
            height: self.height,
            native: self.native,
            data,
        })
    }
}

/// Reads a single-channel PFM file's payload straight into sample storage (one kernel copy, no
/// byte buffer). `None` as for [`StoredRows::open`].
#[cfg(test)]
pub(crate) fn read_stored(path: &std::path::Path, limits: &Limits) -> Result<Option<StoredPfm>> {
    StoredRows::open(path, limits)?
        .map(StoredRows::read_all)
        .transpose()
}

impl StoredPfm {
    /// The disparity map: one in-place pass flips the rows, fixes the byte order and
    /// canonicalises non-finite values.
    pub(crate) fn into_disparity(self) -> Result<DisparityMap> {
        let native = self.native;
        let fix = |v: f32| {
            let v = if native {
                v
            } else {
                f32::from_bits(v.to_bits().swap_bytes())
            };
            DisparityMap::canonical(v)
        };
        let (w, h, mut data) = (self.width, self.height, self.data);
        // Rows are stored bottom to top: swap row y with row h-1-y, fixing both on the way.
        let (top, bottom) = data.split_at_mut(w * (h / 2));
        let (middle, bottom) = bottom.split_at_mut(w * (h % 2));
        for (a, b) in top
            .chunks_exact_mut(w)
            .zip(bottom.chunks_exact_mut(w).rev())
        {
            for (x, y) in a.iter_mut().zip(b.iter_mut()) {
                let (fx, fy) = (fix(*y), fix(*x));
                *x = fx;
                *y = fy;
            }
        }
        middle.iter_mut().for_each(|v| *v = fix(*v));
        DisparityMap::from_canonical(w, h, data)
    }
}

/// Reads a single-channel PFM file as a disparity map through [`StoredRows`] (about 0.1 ms of
/// 0.4 saved per 960x540 map against reading bytes and converting), as
/// [`read_disparity_input`] does. `None` as for [`StoredRows::open`]; otherwise the same result
/// as [`decode_disparity`] on the file's bytes.
#[cfg(test)]
pub(crate) fn read_disparity_file(
    path: &std::path::Path,
    limits: &Limits,
) -> Result<Option<DisparityMap>> {
    read_stored(path, limits)?
        .map(StoredPfm::into_disparity)
        .transpose()
}

/// Encodes a disparity map as a single-channel PFM; invalid pixels are written as `+inf`, as in
/// Middlebury and ETH3D ground truth.
pub fn encode_disparity(map: &DisparityMap) -> Result<Vec<u8>> {
    encode_samples(map.width(), map.height(), 1, map.data())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ErrorKind;
    use proptest::prelude::*;

    fn le(vals: &[f32]) -> Vec<u8> {
        vals.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    #[test]
    fn reads_sceneflow_header_with_trailing_spaces_and_flips_rows() {
        let mut b = b"Pf \n2 2 \n-1.0\n".to_vec();
        b.extend(le(&[1.0, 2.0, 3.0, 4.0])); // bottom row first
        let img = decode(&b, &Limits::default()).unwrap();
        assert_eq!((img.width, img.height, img.channels), (2, 2, 1));
        assert_eq!(img.data, vec![3.0, 4.0, 1.0, 2.0]);
    }

    #[test]
    fn reading_a_file_equals_decoding_its_bytes() {
        // The direct file path against the byte decoder: both byte orders, odd and even
        // heights, non-finite samples, headers longer than the first read; and the files it
        // hands back to the general path (colour, truncated, trailing bytes, not a PFM).
        let dir = tempfile::tempdir().unwrap();
        let limits = Limits::default();
        let mut direct = 0;
        for (case, (w, h)) in [(1, 1), (3, 2), (5, 3), (64, 7), (2, 90)]
            .into_iter()
            .enumerate()
        {
            for big in [false, true] {
                let vals: Vec<f32> = (0..w * h)
                    .map(|i| match i % 7 {
                        0 => f32::NAN,
                        1 => f32::NEG_INFINITY,
                        2 => f32::INFINITY,
                        _ => i as f32 * 0.37 - 3.0,
                    })
                    .collect();
                let pad = " ".repeat(case * 40); // up to 160 spaces: payload starts late
                let scale = if big { "1.0" } else { "-1.0" };
                let mut b = format!("Pf{pad}\n{w} {h}\n{scale}\n").into_bytes();
                for v in &vals {
                    b.extend(if big {
                        v.to_be_bytes()
                    } else {
                        v.to_le_bytes()
                    });
                }
                let p = dir.path().join(format!("{case}-{big}.pfm"));
                std::fs::write(&p, &b).unwrap();
                let want = decode_disparity(&b, &limits, ColorPolicy::Error).unwrap();
                let got = read_disparity_file(&p, &limits).unwrap().unwrap();
                assert_eq!(got, want, "{w}x{h} big-endian {big}");
                direct += 1;
            }
        }
        assert_eq!(direct, 10);
        let mut colour = b"PF\n1 1\n-1\n".to_vec();
        colour.extend([0u8; 12]);
        let mut trailing = b"Pf\n1 1\n-1\n".to_vec();
        trailing.extend([0u8; 5]);
        for (name, bytes) in [
            ("colour", colour),
            ("truncated", b"Pf\n2 2\n-1\n\0\0\0\0".to_vec()),
            ("trailing", trailing),
            ("png", b"\x89PNG\r\n\x1a\n".to_vec()),
        ] {
            let p = dir.path().join(format!("{name}.pfm"));
            std::fs::write(&p, bytes).unwrap();
            assert!(
                read_disparity_file(&p, &limits).unwrap().is_none(),
                "{name}"
            );
        }
    }

    #[test]
    fn colour_files_read_channel_zero_like_the_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let opts = crate::ReadOptions {
            pfm_color: ColorPolicy::FirstChannel,
            ..Default::default()
        };
        for big in [false, true] {
            let (w, h) = (5, 3);
            let vals: Vec<f32> = (0..w * h * 3)
                .map(|i| if i % 11 == 0 { f32::NAN } else { i as f32 })
                .collect();
            let mut b = format!("PF\n{w} {h}\n{}\n", if big { "1" } else { "-1" }).into_bytes();
            for v in &vals {
                b.extend(if big {
                    v.to_be_bytes()
                } else {
                    v.to_le_bytes()
                });
            }
            let want = decode_disparity(&b, &Limits::default(), ColorPolicy::FirstChannel).unwrap();
            let p = dir.path().join(format!("c-{big}.pfm"));
            std::fs::write(&p, &b).unwrap();
            let (got, _) = crate::formats::read_disparity(&p, &opts).unwrap();
            assert_eq!(got, want);
            // Row 0 of the image is the file's last row; channel 0 of each pixel.
            assert_eq!(got.get(2, 0), vals[(2 * w + 2) * 3]);
            // Only the kept channel counts against the limit.
            let tight = Limits::with_max_alloc((w * h * 4) as u64);
            assert!(decode_disparity(&b, &tight, ColorPolicy::FirstChannel).is_ok());
            assert_eq!(decode(&b, &tight).unwrap_err().kind(), ErrorKind::Limit);
        }
    }

    #[test]
    fn stored_rows_refuse_what_is_not_a_regular_file() {
        let dir = tempfile::tempdir().unwrap();
        let e = StoredRows::open(dir.path(), &Limits::default())
            .map(|_| ())
            .unwrap_err();
        assert!(
            e.to_string().contains("is a directory, not a regular file"),
            "{e}"
        );
        // A header that would not fit the window: handed back, and the general path says so.
        let p = dir.path().join("long.pfm");
        let mut b = format!("Pf{}1 1 -1\n", " ".repeat(300)).into_bytes();
        b.extend([0u8; 4]);
        std::fs::write(&p, &b).unwrap();
        assert!(StoredRows::open(&p, &Limits::default()).unwrap().is_none());
        let e = crate::formats::read_disparity(&p, &Default::default()).unwrap_err();
        assert!(
            e.message()
                .contains("no width in the first 256 bytes (file has 313 bytes)"),
            "{e}"
        );
    }

    #[test]
    fn ignores_scale_magnitude_and_honours_big_endian() {
        let mut b = b"Pf\n1 1\n0.003922\n".to_vec();
        b.extend(7.5f32.to_be_bytes());
        assert_eq!(decode(&b, &Limits::default()).unwrap().data, vec![7.5]);
        let mut b = b"Pf\n1 1\n-0.003922\n".to_vec();
        b.extend(7.5f32.to_le_bytes());
        assert_eq!(decode(&b, &Limits::default()).unwrap().data, vec![7.5]);
    }

    #[test]
    fn truncated_payload_names_expected_and_actual_bytes() {
        let mut b = b"Pf\n3 2\n-1\n".to_vec();
        b.extend(le(&[0.0; 5]));
        let e = decode(&b, &Limits::default()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Decode);
        assert!(e.message().contains("truncated"), "{e}");
        assert!(e.message().contains("24 bytes, got 20"), "{e}");
        // The numbers as data, not only in the words.
        assert_eq!(
            e.problem(),
            Some(crate::Problem::PayloadLength {
                expected: 24,
                actual: 20
            })
        );
    }

    #[test]
    fn trailing_bytes_are_refused() {
        let mut b = b"Pf\n1 1\n-1\n".to_vec();
        b.extend(le(&[0.0, 0.0]));
        let e = decode(&b, &Limits::default()).unwrap_err();
        assert!(e.message().contains("trailing bytes"), "{e}");
    }

    #[test]
    fn malformed_headers_are_refused_naming_the_field() {
        for (bytes, says) in [
            (&b"P6\n1 1\n255\n..."[..], "bad magic \"P6\""),
            (b"Pf\n1 1\n0\n\0\0\0\0", "non-zero, got 0"),
            (b"Pf\n1 1\nabc\n\0\0\0\0", "got \"abc\""),
            (b"Pf\n1 1\nnan\n\0\0\0\0", "finite"),
            (
                b"Pf\n-1 1\n-1\n\0\0\0\0",
                "width must be a positive integer, got \"-1\"",
            ),
            (b"Pf\n1 x\n-1\n\0\0\0\0", "height"),
            (b"Pf\n0 1\n-1\n", "positive"),
        ] {
            let e = decode(bytes, &Limits::default()).unwrap_err();
            assert!(e.message().contains(says), "{e}");
        }
        assert!(decode(b"P", &Limits::default()).is_err());
        assert!(decode(b"Pfx1 1 -1\n0000", &Limits::default()).is_err());
    }

    #[test]
    fn huge_dimensions_fail_before_allocating() {
        let e = decode(b"Pf\n4000000000 4000000000\n-1\n", &Limits::default()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Limit);
        let e = decode(b"Pf\n99999999999999999999999 1\n-1\n", &Limits::default()).unwrap_err();
        assert!(e.message().contains("too large"), "{e}");
        let e = decode(b"Pf\n20000 20000\n-1\n", &Limits::default()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Limit, "{e}");
    }

    #[test]
    fn header_cut_short() {
        for b in [&b"Pf\n"[..], b"Pf\n12", b"Pf\n12 12\n-1"] {
            let e = decode(b, &Limits::default()).unwrap_err();
            assert!(e.message().contains("header ends"), "{e}");
        }
    }

    #[test]
    fn colour_pfm_policy() {
        let mut b = b"PF\n1 1\n-1\n".to_vec();
        b.extend(le(&[5.0, 6.0, 7.0]));
        let e = decode_disparity(&b, &Limits::default(), ColorPolicy::Error).unwrap_err();
        assert!(e.message().contains("colour PFM"), "{e}");
        let d = decode_disparity(&b, &Limits::default(), ColorPolicy::FirstChannel).unwrap();
        assert_eq!(d.data(), &[5.0]);
    }

    #[test]
    fn inf_and_nan_survive_a_round_trip() {
        let img = PfmImage {
            width: 3,
            height: 1,
            channels: 1,
            data: vec![f32::INFINITY, f32::NAN, -f32::INFINITY],
        };
        let back = decode(&encode(&img).unwrap(), &Limits::default()).unwrap();
        assert_eq!(back.data[0], f32::INFINITY);
        assert!(back.data[1].is_nan());
        assert_eq!(back.data[2], f32::NEG_INFINITY);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn round_trip(w in 1usize..20, h in 1usize..20, c in prop::sample::select(vec![1usize, 3]),
                      seed in any::<u64>()) {
            let mut s = seed;
            let data: Vec<f32> = (0..w * h * c).map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                f32::from_bits((s >> 32) as u32)
            }).collect();
            let img = PfmImage { width: w, height: h, channels: c, data };
            let back = decode(&encode(&img).unwrap(), &Limits::default()).unwrap();
            prop_assert_eq!(back.width, w);
            prop_assert_eq!(back.height, h);
            let a: Vec<u32> = img.data.iter().map(|v| v.to_bits()).collect();
            let b: Vec<u32> = back.data.iter().map(|v| v.to_bits()).collect();
            prop_assert_eq!(a, b);
        }
    }
}
