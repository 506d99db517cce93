//! Structure-aware fuzzing of every decoder, on stable Rust (cargo-fuzz needs nightly).
//!
//! Each target starts from valid files made by the project's own encoders and applies a few
//! mutations drawn by a seeded PRNG: header token edits (zero, negative, huge, NaN, overlong
//! numbers), length fields, PNG chunk tables and IHDR fields with their CRCs recomputed (so the
//! mutation reaches the decoder, not the checksum test), fresh zlib streams sized for a mutated
//! header, NPY header dict edits, EXR attribute, offset-table and chunk-header edits, truncation,
//! byte flips and splices between files. Every case must end in `Ok` or a clean `Err` under
//! tight [`Limits`] (64 MiB per buffer): a panic fails the target and the input is written to
//! `target/fuzz-failures/` with the seed and case that made it; the process's peak memory
//! (`VmHWM`) must stay within a few times the limit.
//!
//! Runs in CI with a fixed seed and a fixed number of cases per target (`GOAT_FUZZ_CASES`,
//! default 200000; the file-reader target, which writes a file per case, runs an eighth of
//! that): about 40 seconds for the whole file in the test profile on two cores. For a
//! longer run on demand, raise the count and vary the seed, in release mode:
//!
//! ```text
//! GOAT_FUZZ_CASES=200000 GOAT_FUZZ_SEED=$RANDOM cargo test --release --test fuzz -- --nocapture
//! ```
//!
//! A crash found this way is fixed, and its input kept as `tests/bad/fuzz-crash-*.bin` with an
//! expectation in `tests/bad_files.rs`.

#[path = "common/mod.rs"]
mod common;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use common::{peak_rss, png_chunk};
use goat_data::formats::{self, falling_things, kitti, middlebury, npy, pfm, scaled};
use goat_data::{DisparityMap, Label, LabelMap, Limits, Mask, ReadOptions};

/// The limits every case is decoded under.
fn limits() -> Limits {
    Limits::with_max_alloc(64 << 20)
}

/// Cases per target.
fn cases() -> u64 {
    std::env::var("GOAT_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200_000)
}

/// The run's seed (each target mixes in its name).
fn seed() -> u64 {
    std::env::var("GOAT_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x5eed_2024)
}

/// xorshift64*: small, fast and good enough to pick mutations.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1)
    }

    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    fn chance(&mut self, one_in: usize) -> bool {
        self.below(one_in) == 0
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }

    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

/// Numbers that break parsers: zero, signs, powers of two around integer widths, overlong.
const NUMBER_TOKENS: &[&str] = &[
    "0",
    "1",
    "-1",
    "2",
    "7",
    "255",
    "256",
    "65535",
    "65536",
    "32768",
    "32769",
    "2147483647",
    "2147483648",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "99999999999999999999999999999",
    "-0",
    "+5",
    "0x10",
    "1e3",
    "1e309",
    "-1e-320",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "",
    "1.5",
    "00000000000000000000000000000000000000000000000000000000000000000001",
];

const U32S: &[u32] = &[
    0,
    1,
    2,
    3,
    7,
    8,
    255,
    256,
    4095,
    32767,
    32768,
    32769,
    65535,
    65536,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_fffe,
    0xffff_ffff,
];

fn interesting_u32(rng: &mut Rng) -> u32 {
    if rng.chance(4) {
        rng.next() as u32
    } else {
        *rng.pick(U32S)
    }
}

// ---------------------------------------------------------------------------------------------
// Generic byte mutations.

fn mutate_bytes(rng: &mut Rng, data: &mut Vec<u8>, others: &[Vec<u8>]) {
    let len = data.len();
    match rng.below(10) {
        0 if len > 0 => {
            let i = rng.below(len);
            data[i] ^= 1 << rng.below(8);
        }
        1 if len > 0 => {
            let i = rng.below(len);
            data[i] = *rng.pick(&[0u8, 1, 0x7f, 0x80, 0xff, b' ', b'\n', b'0', b'9', b'-']);
        }
        2 => {
            let at = rng.below(len + 1);
            let n = 1 + rng.below(16);
            let ins = rng.bytes(n);
            data.splice(at..at, ins);
        }
        3 if len > 0 => {
            let at = rng.below(len);
            let n = 1 + rng.below((len - at).min(64));
            data.drain(at..at + n);
        }
        4 => data.truncate(rng.below(len + 1)),
        5 if len > 0 => {
            // Duplicate a range in place (repeated chunks, rows, attributes).
            let a = rng.below(len);
            let n = 1 + rng.below((len - a).min(256));
            let piece = data[a..a + n].to_vec();
            let at = rng.below(len + 1);
            data.splice(at..at, piece);
        }
        6 if !others.is_empty() => {
            // Splice: the head of this file, the tail of another.
            let other = rng.pick(others);
            let cut = rng.below(len + 1);
            let from = rng.below(other.len() + 1);
            data.truncate(cut);
            data.extend_from_slice(&other[from..]);
        }
        7 if len >= 4 => {
            let at = rng.below(len - 3);
            let v = interesting_u32(rng);
            let b = if rng.chance(2) {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            };
            data[at..at + 4].copy_from_slice(&b);
        }
        8 if len > 0 => {
            let i = rng.below(len);
            data[i] = rng.next() as u8;
        }
        _ => {
            if len > 0 {
                let i = rng.below(len);
                data[i] = data[i].wrapping_add(1);
            }
        }
    }
}

/// Replaces, inserts or deletes a whitespace-separated token within the first `span` bytes (a
/// text header: PFM, PGM, calib.txt).
fn mutate_text_tokens(rng: &mut Rng, data: &mut Vec<u8>, span: usize) {
    let end = data.len().min(span);
    let mut tokens = Vec::new();
    let mut i = 0;
    while i < end {
        while i < end && data[i].is_ascii_whitespace() {
            i += 1;
        }
        let s = i;
        while i < end && !data[i].is_ascii_whitespace() {
            i += 1;
        }
        if s < i {
            tokens.push((s, i));
        }
    }
    if tokens.is_empty() {
        mutate_bytes(rng, data, &[]);
        return;
    }
    let (s, e) = *rng.pick(&tokens);
    match rng.below(6) {
        0..=2 => {
            let t = rng.pick(NUMBER_TOKENS).as_bytes().to_vec();
            data.splice(s..e, t);
        }
        3 => {
            let ws = vec![*rng.pick(b" \n\t\r"); 1 + rng.below(300)];
            data.splice(e..e, ws);
        }
        4 => {
            // Join two tokens (drop the whitespace after this one).
            let mut j = e;
            while j < data.len() && data[j].is_ascii_whitespace() {
                j += 1;
            }
            data.drain(e..j);
        }
        _ => {
            let n = 1 + rng.below(200);
            let digits: Vec<u8> = (0..n).map(|_| b'0' + rng.below(10) as u8).collect();
            data.splice(s..e, digits);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// PNG: chunk tables with CRCs recomputed.

const PNG_SIG: &[u8] = b"\x89PNG\r\n\x1a\n";

fn parse_png(bytes: &[u8]) -> Option<Vec<([u8; 4], Vec<u8>)>> {
    let mut out = Vec::new();
    let mut p = bytes.strip_prefix(PNG_SIG)?;
    while p.len() >= 12 {
        let len = u32::from_be_bytes(p[..4].try_into().ok()?) as usize;
        let kind: [u8; 4] = p[4..8].try_into().ok()?;
        let data = p.get(8..8 + len)?.to_vec();
        out.push((kind, data));
        p = p.get(12 + len..)?;
    }
    Some(out)
}

fn build_png(chunks: &[([u8; 4], Vec<u8>)]) -> Vec<u8> {
    let mut out = PNG_SIG.to_vec();
    for (kind, data) in chunks {
        png_chunk(&mut out, kind, data);
    }
    out
}

fn zlib(raw: &[u8]) -> Vec<u8> {
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut z, raw).unwrap();
    z.finish().unwrap()
}

fn mutate_png(rng: &mut Rng, data: &mut Vec<u8>, others: &[Vec<u8>]) {
    let Some(mut chunks) = parse_png(data) else {
        mutate_bytes(rng, data, others);
        return;
    };
    let ihdr = chunks
        .iter()
        .position(|(k, d)| k == b"IHDR" && d.len() == 13);
    match rng.below(9) {
        0 | 1 if ihdr.is_some() => {
            let d = &mut chunks[ihdr.unwrap()].1;
            match rng.below(5) {
                0 => d[0..4].copy_from_slice(&interesting_u32(rng).to_be_bytes()),
                1 => d[4..8].copy_from_slice(&interesting_u32(rng).to_be_bytes()),
                2 => d[8] = *rng.pick(&[1u8, 2, 4, 8, 16, 0, 3, 32]),
                3 => d[9] = *rng.pick(&[0u8, 2, 3, 4, 6, 1, 5, 7]),
                _ => d[12] = *rng.pick(&[0u8, 1, 2]),
            }
        }
        2 if ihdr.is_some() => {
            // A fresh image stream the (possibly mutated) header asks for, random filters and
            // samples, so that decoding runs through every row.
            let d = &chunks[ihdr.unwrap()].1;
            let w = u32::from_be_bytes(d[0..4].try_into().unwrap()) as usize;
            let h = u32::from_be_bytes(d[4..8].try_into().unwrap()) as usize;
            let bits = match d[9] {
                2 => 3,
                4 => 2,
                6 => 4,
                _ => 1,
            } * d[8] as usize;
            let row = (w.saturating_mul(bits)).div_ceil(8) + 1;
            let rows = if d[12] == 1 { h.saturating_mul(2) } else { h };
            let total = row.saturating_mul(rows).min(1 << 20);
            let mut raw = if rng.chance(2) {
                vec![0u8; total]
            } else {
                rng.bytes(total)
            };
            for r in raw.chunks_mut(row.max(1)) {
                r[0] = rng.below(6) as u8;
            }
            if rng.chance(3) {
                raw.truncate(rng.below(raw.len() + 1));
            }
            chunks.retain(|(k, _)| k != b"IDAT");
            let at = chunks.len().saturating_sub(1).max(1).min(chunks.len());
            chunks.insert(at, (*b"IDAT", zlib(&raw)));
        }
        3 if !chunks.is_empty() => {
            let i = rng.below(chunks.len());
            match rng.below(3) {
                0 => {
                    chunks.remove(i);
                }
                1 => {
                    let c = chunks[i].clone();
                    chunks.insert(i, c);
                }
                _ => {
                    let j = rng.below(chunks.len());
                    chunks.swap(i, j);
                }
            }
        }
        4 => {
            // Extra chunks the decoders must cope with (palette, transparency, APNG, text,
            // an unknown critical chunk).
            let kind = *rng.pick(&[
                *b"PLTE", *b"tRNS", *b"acTL", *b"fcTL", *b"fdAT", *b"zTXt", *b"iCCP", *b"sBIT",
                *b"gAMA", *b"XyZw", *b"IDAT",
            ]);
            let n = *rng.pick(&[0usize, 1, 3, 6, 13, 26, 768, 1000]);
            let mut body = rng.bytes(n);
            if kind == *b"zTXt" || kind == *b"iCCP" {
                body = b"k\0\0".to_vec();
                body.extend(zlib(&vec![b'a'; 1 << 20]));
            }
            let at = 1 + rng.below(chunks.len());
            chunks.insert(at.min(chunks.len()), (kind, body));
        }
        5 => {
            // Corrupt the compressed data but keep the CRC right.
            if let Some((_, d)) = chunks
                .iter_mut()
                .find(|(k, d)| k == b"IDAT" && !d.is_empty())
            {
                let i = rng.below(d.len());
                d[i] ^= 1 << rng.below(8);
            }
        }
        6 => {
            // Split the image data over several chunks.
            if let Some(i) = chunks.iter().position(|(k, d)| k == b"IDAT" && d.len() > 1) {
                let d = chunks[i].1.clone();
                let cut = 1 + rng.below(d.len() - 1);
                chunks[i].1 = d[..cut].to_vec();
                chunks.insert(i + 1, (*b"IDAT", d[cut..].to_vec()));
            }
        }
        _ => {
            *data = build_png(&chunks);
            // A length field or the raw bytes, with no CRC fix.
            if data.len() >= 37 && rng.chance(2) {
                let at = 33;
                data[at..at + 4].copy_from_slice(&interesting_u32(rng).to_be_bytes());
            } else {
                mutate_bytes(rng, data, others);
            }
            return;
        }
    }
    *data = build_png(&chunks);
}

// ---------------------------------------------------------------------------------------------
// NPY: version, header length and dict.

fn npy_file(major: u8, dict: &str, payload: &[u8]) -> Vec<u8> {
    let pre = if major == 1 { 10 } else { 12 };
    let pad = (64 - (pre + dict.len() + 1) % 64) % 64;
    let hdr = format!("{dict}{}\n", " ".repeat(pad));
    let mut out = b"\x93NUMPY".to_vec();
    out.extend([major, 0]);
    if major == 1 {
        out.extend((hdr.len() as u16).to_le_bytes());
    } else {
        out.extend((hdr.len() as u32).to_le_bytes());
    }
    out.extend(hdr.as_bytes());
    out.extend(payload);
    out
}

fn split_npy(bytes: &[u8]) -> Option<(u8, String, Vec<u8>)> {
    let major = *bytes.get(6)?;
    let (len, start) = match major {
        1 => (
            u16::from_le_bytes(bytes.get(8..10)?.try_into().ok()?) as usize,
            10,
        ),
        _ => (
            u32::from_le_bytes(bytes.get(8..12)?.try_into().ok()?) as usize,
            12,
        ),
    };
    let dict = String::from_utf8_lossy(bytes.get(start..start + len)?).into_owned();
    Some((
        major,
        dict.trim_end().to_string(),
        bytes[start + len..].to_vec(),
    ))
}

fn mutate_npy(rng: &mut Rng, data: &mut Vec<u8>, others: &[Vec<u8>]) {
    let Some((mut major, dict, mut payload)) = split_npy(data) else {
        mutate_bytes(rng, data, others);
        return;
    };
    let descr = dict
        .split("'descr': '")
        .nth(1)
        .and_then(|r| r.split('\'').next())
        .unwrap_or("<f4")
        .to_string();
    let mut fortran = if dict.contains("True") {
        "True"
    } else {
        "False"
    }
    .to_string();
    let mut shape = dict
        .split("'shape': (")
        .nth(1)
        .and_then(|r| r.split(')').next())
        .unwrap_or("1, 1")
        .to_string();
    let mut descr = descr;
    match rng.below(8) {
        0 => {
            descr = rng
                .pick(&[
                    "<f4", ">f4", "<f8", ">f8", "|b1", "|u1", "<f2", "<i4", "|O", "<c8", "",
                    "<f4'", "S10",
                ])
                .to_string()
        }
        1 => fortran = rng.pick(&["True", "False", "1", "None", ""]).to_string(),
        2 => {
            let n = rng.below(4);
            let dims: Vec<String> = (0..n)
                .map(|_| {
                    if rng.chance(2) {
                        rng.below(9).to_string()
                    } else {
                        rng.pick(NUMBER_TOKENS).to_string()
                    }
                })
                .collect();
            shape = dims.join(", ");
            if n == 1 {
                shape.push(',');
            }
        }
        3 => {
            // Swap the two dimensions or make the payload fit another dtype.
            let dims: Vec<&str> = shape.split(',').map(str::trim).collect();
            if dims.len() >= 2 {
                shape = format!("{}, {}", dims[1], dims[0]);
            }
        }
        4 => {
            let n = payload.len();
            match rng.below(3) {
                0 => payload.truncate(rng.below(n + 1)),
                1 => {
                    let n = 1 + rng.below(16);
                    payload.extend(rng.bytes(n));
                }
                _ => payload = rng.bytes(n),
            }
        }
        5 => major = *rng.pick(&[1u8, 2, 3, 0, 4]),
        6 => {
            *data = npy_file(major, &dict, &payload);
            // The header length field, raw.
            let v = interesting_u32(rng);
            if data.len() >= 12 {
                if rng.chance(2) {
                    data[8..10].copy_from_slice(&(v as u16).to_le_bytes());
                } else {
                    data[8..12].copy_from_slice(&v.to_le_bytes());
                }
            }
            return;
        }
        _ => {
            *data = npy_file(major, &dict, &payload);
            mutate_bytes(rng, data, others);
            return;
        }
    }
    let dict = format!("{{'descr': '{descr}', 'fortran_order': {fortran}, 'shape': ({shape}), }}");
    *data = npy_file(major, &dict, &payload);
}

// ---------------------------------------------------------------------------------------------
// OpenEXR (single-part scanline files, as the encoder writes): attributes, offset table and
// chunk headers.

struct Exr {
    version: Vec<u8>,
    attrs: Vec<(Vec<u8>, Vec<u8>, Vec<u8>)>,
    offsets: Vec<u64>,
    chunks: Vec<(i32, Vec<u8>)>,
}

fn cstr(p: &[u8]) -> Option<(Vec<u8>, &[u8])> {
    let n = p.iter().position(|&b| b == 0)?;
    Some((p[..n].to_vec(), &p[n + 1..]))
}

fn parse_exr(bytes: &[u8]) -> Option<Exr> {
    let version = bytes.get(4..8)?.to_vec();
    let mut p = bytes.get(8..)?;
    let mut attrs = Vec::new();
    loop {
        if *p.first()? == 0 {
            p = &p[1..];
            break;
        }
        let (name, rest) = cstr(p)?;
        let (kind, rest) = cstr(rest)?;
        let size = usize::try_from(i32::from_le_bytes(rest.get(..4)?.try_into().ok()?)).ok()?;
        let value = rest.get(4..4 + size)?.to_vec();
        p = &rest[4 + size..];
        attrs.push((name, kind, value));
    }
    let window = attrs.iter().find(|(n, _, _)| n == b"dataWindow")?;
    let y0 = i32::from_le_bytes(window.2.get(4..8)?.try_into().ok()?);
    let y1 = i32::from_le_bytes(window.2.get(12..16)?.try_into().ok()?);
    let compression = *attrs
        .iter()
        .find(|(n, _, _)| n == b"compression")?
        .2
        .first()?;
    let lines = match compression {
        0..=2 => 1,
        3 | 5 => 16,
        _ => 32,
    };
    let count = usize::try_from(i64::from(y1) - i64::from(y0) + 1)
        .ok()?
        .div_ceil(lines);
    if count > 1 << 16 {
        return None;
    }
    let mut offsets = Vec::new();
    for _ in 0..count {
        offsets.push(u64::from_le_bytes(p.get(..8)?.try_into().ok()?));
        p = &p[8..];
    }
    let mut chunks = Vec::new();
    while p.len() >= 8 {
        let y = i32::from_le_bytes(p[..4].try_into().ok()?);
        let size = usize::try_from(i32::from_le_bytes(p[4..8].try_into().ok()?)).ok()?;
        chunks.push((y, p.get(8..8 + size)?.to_vec()));
        p = &p[8 + size..];
    }
    Some(Exr {
        version,
        attrs,
        offsets,
        chunks,
    })
}

fn build_exr(e: &Exr, fix_offsets: bool) -> Vec<u8> {
    let mut out = vec![0x76, 0x2f, 0x31, 0x01];
    out.extend(&e.version);
    for (name, kind, value) in &e.attrs {
        out.extend(name);
        out.push(0);
        out.extend(kind);
        out.push(0);
        out.extend((value.len() as i32).to_le_bytes());
        out.extend(value);
    }
    out.push(0);
    let mut offset = (out.len() + e.offsets.len() * 8) as u64;
    for (i, &o) in e.offsets.iter().enumerate() {
        let o = if fix_offsets {
            let here = offset;
            offset += 8 + e.chunks.get(i).map_or(0, |c| c.1.len()) as u64;
            here
        } else {
            o
        };
        out.extend(o.to_le_bytes());
    }
    for (y, data) in &e.chunks {
        out.extend(y.to_le_bytes());
        out.extend((data.len() as i32).to_le_bytes());
        out.extend(data);
    }
    out
}

const I32S: &[i32] = &[
    0,
    1,
    -1,
    2,
    15,
    16,
    255,
    32767,
    32768,
    65535,
    i32::MAX,
    i32::MIN,
    i32::MAX - 1,
    -32768,
];

fn mutate_exr(rng: &mut Rng, data: &mut Vec<u8>, others: &[Vec<u8>]) {
    let Some(mut e) = parse_exr(data) else {
        mutate_bytes(rng, data, others);
        return;
    };
    let mut fix = true;
    match rng.below(7) {
        0 | 1 => {
            // A window or channel attribute value.
            let i = rng.below(e.attrs.len());
            let (name, _, value) = &mut e.attrs[i];
            let name = name.clone();
            if value.len() >= 4
                && (name == b"dataWindow" || name == b"displayWindow" || rng.chance(3))
            {
                let at = rng.below(value.len() / 4) * 4;
                let v = if rng.chance(4) {
                    rng.next() as i32
                } else {
                    *rng.pick(I32S)
                };
                value[at..at + 4].copy_from_slice(&v.to_le_bytes());
            } else if name == b"channels" && value.len() > 18 {
                // name\0, pixel type u32, pLinear u8, 3 reserved, xSampling i32, ySampling i32
                let nul = value.iter().position(|&b| b == 0).unwrap_or(0);
                let at = (nul + 1 + 4 * rng.below(4)).min(value.len() - 4);
                value[at..at + 4].copy_from_slice(&rng.pick(I32S).to_le_bytes());
            } else if !value.is_empty() {
                let at = rng.below(value.len());
                value[at] = rng.next() as u8;
            }
        }
        2 => {
            let i = rng.below(e.attrs.len());
            match rng.below(3) {
                0 => {
                    e.attrs.remove(i);
                }
                1 => {
                    let a = e.attrs[i].clone();
                    e.attrs.insert(i, a);
                }
                _ => {
                    let n = rng.below(e.attrs[i].2.len() + 1);
                    e.attrs[i].2.truncate(n);
                }
            }
        }
        3 if !e.offsets.is_empty() => {
            fix = false;
            let i = rng.below(e.offsets.len());
            e.offsets[i] = *rng.pick(&[0u64, 1, 8, u64::MAX, i64::MAX as u64, data.len() as u64]);
        }
        4 if !e.chunks.is_empty() => {
            let i = rng.below(e.chunks.len());
            match rng.below(3) {
                0 => e.chunks[i].0 = *rng.pick(I32S),
                1 => {
                    let n = e.chunks[i].1.len();
                    e.chunks[i].1.truncate(rng.below(n + 1));
                }
                _ => {
                    let n = e.chunks[i].1.len();
                    if n > 0 {
                        let at = rng.below(n);
                        e.chunks[i].1[at] ^= 1 << rng.below(8);
                    }
                }
            }
        }
        5 => {
            // The compression method or version flags.
            if let Some(a) = e.attrs.iter_mut().find(|a| a.0 == b"compression") {
                a.2 = vec![rng.below(12) as u8];
            } else {
                e.version[0] = rng.next() as u8;
            }
        }
        _ => {
            *data = build_exr(&e, true);
            mutate_bytes(rng, data, others);
            return;
        }
    }
    *data = build_exr(&e, fix);
}

// ---------------------------------------------------------------------------------------------
// Seeds: valid files from the project's encoders.

fn map(w: usize, h: usize, seed: u64) -> DisparityMap {
    let mut r = Rng::new(seed);
    let data = (0..w * h)
        .map(|_| {
            if r.chance(7) {
                f32::INFINITY
            } else {
                (r.below(60_000) as f32) / 256.0 + 0.01
            }
        })
        .collect();
    DisparityMap::new(w, h, data).unwrap()
}

const SIZES: &[(usize, usize)] = &[(1, 1), (3, 2), (8, 5), (17, 9), (40, 30)];

fn png_with(w: u32, h: u32, color: png::ColorType, depth: png::BitDepth, seed: u64) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(color);
        enc.set_depth(depth);
        if color == png::ColorType::Indexed {
            enc.set_palette((0..=255u8).flat_map(|v| [v, v, v]).collect::<Vec<_>>());
        }
        let mut wr = enc.write_header().unwrap();
        let bits = color.samples() * depth as usize;
        let row = (w as usize * bits).div_ceil(8);
        let mut r = Rng::new(seed);
        let mut img = vec![0u8; row * h as usize];
        if color == png::ColorType::Rgb || color == png::ColorType::Rgba {
            // Grey pixels in colour files: what the grey decoders accept.
            let step = color.samples() * (depth as usize / 8).max(1);
            for px in img.chunks_mut(step) {
                let v = r.next() as u8;
                px.fill(v);
            }
        } else {
            img = r.bytes(img.len());
        }
        wr.write_image_data(&img).unwrap();
    }
    out
}

/// KITTI maps (16-bit grey: valid for the 16-bit decoders), and PNGs of every other colour
/// type and depth (grey levels: valid for the 8-bit ones).
fn png_seeds() -> (Vec<Vec<u8>>, Vec<Vec<u8>>) {
    use png::{BitDepth as D, ColorType as C};
    let mut valid = Vec::new();
    for (i, &(w, h)) in SIZES.iter().enumerate() {
        valid.push(kitti::encode(&map(w, h, i as u64), kitti::Overflow::Clamp).unwrap());
    }
    let mut other = Vec::new();
    for (i, (c, d)) in [
        (C::Grayscale, D::Eight),
        (C::Grayscale, D::One),
        (C::Grayscale, D::Four),
        (C::GrayscaleAlpha, D::Eight),
        (C::Rgb, D::Eight),
        (C::Rgba, D::Eight),
        (C::Rgb, D::Sixteen),
        (C::Indexed, D::Eight),
    ]
    .into_iter()
    .enumerate()
    {
        other.push(png_with(9, 4, c, d, i as u64));
    }
    (valid, other)
}

fn pfm_seeds() -> Vec<Vec<u8>> {
    let mut s: Vec<Vec<u8>> = SIZES
        .iter()
        .enumerate()
        .map(|(i, &(w, h))| pfm::encode_disparity(&map(w, h, i as u64)).unwrap())
        .collect();
    let colour = pfm::PfmImage {
        width: 4,
        height: 3,
        channels: 3,
        data: (0..36).map(|v| v as f32).collect(),
    };
    s.push(pfm::encode(&colour).unwrap());
    let mut be = b"Pf \n3 2 \n1.0\n".to_vec();
    for v in 0..6 {
        be.extend((v as f32).to_be_bytes());
    }
    s.push(be);
    s
}

fn grey8_seeds() -> Vec<Vec<u8>> {
    let mut s = Vec::new();
    for (i, &(w, h)) in SIZES.iter().enumerate() {
        let m = map(w, h, 10 + i as u64);
        let levels =
            DisparityMap::new(w, h, m.data().iter().map(|v| (v / 4.0).min(63.0)).collect())
                .unwrap();
        s.push(scaled::encode_png(&levels, 4.0).unwrap());
        s.push(scaled::encode_pgm(&levels, 4.0).unwrap());
    }
    s.push(b"P5\n# comment\n3 2\n255\n\x01\x02\x03\x04\x05\x06".to_vec());
    s
}

fn mask_seeds() -> Vec<Vec<u8>> {
    let mut s = Vec::new();
    for (i, &(w, h)) in SIZES.iter().enumerate() {
        let mut r = Rng::new(20 + i as u64);
        let labels = (0..w * h)
            .map(|_| *r.pick(&[Label::Visible, Label::Occluded, Label::Unknown]))
            .collect();
        let l = LabelMap::new(w, h, labels).unwrap();
        s.push(middlebury::encode_mask(&l).unwrap());
    }
    s
}

fn npy_seeds() -> Vec<Vec<u8>> {
    let mut s = Vec::new();
    for (i, &(w, h)) in SIZES.iter().enumerate() {
        let m = map(w, h, 30 + i as u64);
        s.push(npy::encode_disparity(&m).unwrap());
        s.push(npy::encode_mask(&m.validity()).unwrap());
    }
    let f8: Vec<u8> = (0..6).flat_map(|v| f64::from(v).to_be_bytes()).collect();
    s.push(npy_file(
        1,
        "{'descr': '>f8', 'fortran_order': True, 'shape': (2, 3), }",
        &f8,
    ));
    s.push(npy_file(
        2,
        "{'descr': '|u1', 'fortran_order': False, 'shape': (1, 2, 3), }",
        &[0, 1, 2, 3, 4, 5],
    ));
    s
}

fn exr_seeds() -> Vec<Vec<u8>> {
    use exr::prelude::*;
    let mut s: Vec<Vec<u8>> = SIZES
        .iter()
        .enumerate()
        .map(|(i, &(w, h))| formats::exr::encode(&map(w, h, 40 + i as u64)).unwrap())
        .collect();
    // A half-float channel and an uncompressed file (other code paths of the decoder).
    for (samples, encoding) in [
        (
            FlatSamples::F16((0..35).map(|v| f16::from_f32(v as f32)).collect()),
            Encoding::UNCOMPRESSED,
        ),
        (
            FlatSamples::F32((0..35).map(|v| v as f32).collect()),
            Encoding::SMALL_LOSSLESS,
        ),
    ] {
        let layer = Layer::new(
            (7, 5),
            LayerAttributes::named("d"),
            encoding,
            AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new("Y", samples)])),
        );
        let mut out = std::io::Cursor::new(Vec::new());
        Image::from_layer(layer)
            .write()
            .to_buffered(&mut out)
            .unwrap();
        s.push(out.into_inner());
    }
    s
}

fn image_seeds() -> Vec<Vec<u8>> {
    use formats::image::{encode, DynamicImage, ImageEncoding};
    let rgb = image::ImageBuffer::from_fn(13, 7, |x, y| {
        image::Rgb([x as u8 * 19, y as u8 * 33, (x * y) as u8])
    });
    let rgb = DynamicImage::ImageRgb8(rgb);
    let luma16 = DynamicImage::ImageLuma16(image::ImageBuffer::from_fn(6, 5, |x, y| {
        image::Luma([(x * 9000 + y) as u16])
    }));
    let luma8 = DynamicImage::ImageLuma8(image::ImageBuffer::from_fn(6, 5, |x, y| {
        image::Luma([(x * 40 + y) as u8])
    }));
    vec![
        encode(&rgb, ImageEncoding::Png).unwrap(),
        encode(&rgb, ImageEncoding::Jpeg).unwrap(),
        encode(&rgb, ImageEncoding::Pnm).unwrap(),
        encode(&luma16, ImageEncoding::Png).unwrap(),
        encode(&luma8, ImageEncoding::Pnm).unwrap(),
        encode(&luma8, ImageEncoding::Jpeg).unwrap(),
    ]
}

fn calib_seed() -> Vec<u8> {
    b"cam0=[995.819 0 294.182; 0 995.819 254.006; 0 0 1]\ncam1=[995.819 0 326.96; 0 995.819 254.006; 0 0 1]\ndoffs=32.778\nbaseline=193.001\nwidth=741\nheight=497\nndisp=70\nisint=0\nvmin=8\nvmax=63\ndyavg=0\ndymax=0\n".to_vec()
}

fn camera_seed() -> Vec<u8> {
    br#"{"camera_settings": [{"name": "Left", "horizontal_fov": 64,
        "intrinsic_settings": {"resX": 960, "resY": 540, "fx": 768.1605834960938,
        "fy": 768.1605834960938, "cx": 480, "cy": 270, "s": 0},
        "captured_image_size": {"width": 960, "height": 540}}]}"#
        .to_vec()
}

fn mutate_json(rng: &mut Rng, data: &mut Vec<u8>, others: &[Vec<u8>]) {
    let text = String::from_utf8_lossy(data).into_owned();
    const VALUES: &[&str] = &["0", "-1", "1e999", "NaN", "\"x\"", "null", "[]", "1e-400"];
    const KEYS: &[&str] = &[
        "\"fx\"",
        "\"camera_settings\"",
        "\"intrinsic_settings\"",
        "[",
    ];
    const NEW_KEYS: &[&str] = &["\"gx\"", "", "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[", "{"];
    let replaced = match rng.below(4) {
        0 => text.replacen("768.1605834960938", VALUES[rng.below(VALUES.len())], 1),
        1 => text.replacen(
            KEYS[rng.below(KEYS.len())],
            NEW_KEYS[rng.below(NEW_KEYS.len())],
            1,
        ),
        _ => {
            mutate_bytes(rng, data, others);
            return;
        }
    };
    *data = replaced.into_bytes();
}

// ---------------------------------------------------------------------------------------------
// The harness.

type Mutator = fn(&mut Rng, &mut Vec<u8>, &[Vec<u8>]);

/// Panics inside dependencies that the library caught (and reported as errors) so far.
static CAUGHT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Makes panics raised inside dependencies (which the library catches and turns into errors)
/// count instead of printing a backtrace each; every other panic prints as usual.
fn count_dependency_panics() {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let in_dependency = info
                .location()
                .is_some_and(|l| l.file().contains(".cargo/registry"));
            if in_dependency {
                let n = CAUGHT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if n == 0 {
                    eprintln!("panic inside a dependency (counted from now on): {info}");
                }
            } else {
                default(info);
            }
        }));
    });
}

/// Resets this process's `VmHWM` to its current resident size (Linux `clear_refs`); false where
/// that is not possible.
fn reset_peak() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// The bound on peak memory: two targets run at once, each within a few buffers of the limit.
fn memory_bound() -> u64 {
    8 * limits().max_alloc + (64 << 20)
}

fn failures_dir() -> PathBuf {
    common::repo().join("target/fuzz-failures")
}

/// Runs `cases()` mutated inputs through `decode` (which says whether the input decoded),
/// starting from `valid` (files the decoder must accept) and `extra` (other formats' files, for
/// variety and splices); panics (after trying them all) when any input panicked, listing where
/// each was saved.
fn fuzz(
    name: &str,
    valid: Vec<Vec<u8>>,
    extra: Vec<Vec<u8>>,
    mutators: &[Mutator],
    decode: impl Fn(&[u8]) -> bool,
) {
    fuzz_n(name, cases(), valid, extra, mutators, decode);
}

/// [`fuzz`] for `cases` cases.
fn fuzz_n(
    name: &str,
    cases: u64,
    valid: Vec<Vec<u8>>,
    extra: Vec<Vec<u8>>,
    mutators: &[Mutator],
    decode: impl Fn(&[u8]) -> bool,
) {
    count_dependency_panics();
    for (i, s) in valid.iter().enumerate() {
        assert!(decode(s), "{name}: valid seed {i} does not decode");
    }
    let mut seeds = valid;
    seeds.extend(extra);
    let mut name_hash = 0xcbf2_9ce4_8422_2325u64;
    for b in name.bytes() {
        name_hash = (name_hash ^ u64::from(b)).wrapping_mul(0x100_0000_01b3);
    }
    let seed = seed();
    let mut rng = Rng::new(seed ^ name_hash);
    let (mut ok, mut err) = (0u64, 0u64);
    let mut crashes = Vec::new();
    let start = std::time::Instant::now();
    let mut slowest = (std::time::Duration::ZERO, 0u64);
    let can_reset = reset_peak();
    let mut memory = Vec::new();
    let save = |case: u64, what: &str, data: &[u8]| {
        std::fs::create_dir_all(failures_dir()).unwrap();
        let p = failures_dir().join(format!("{name}-{seed}-{case}{what}.bin"));
        std::fs::write(&p, data).unwrap();
        p
    };
    for case in 0..cases {
        let mut data = rng.pick(&seeds).clone();
        for _ in 0..1 + rng.below(3) {
            let m = if rng.chance(5) {
                mutate_bytes as Mutator
            } else {
                *rng.pick(mutators)
            };
            m(&mut rng, &mut data, &seeds);
        }
        let t = std::time::Instant::now();
        match catch_unwind(AssertUnwindSafe(|| decode(&data))) {
            Ok(true) => ok += 1,
            Ok(false) => err += 1,
            Err(_) => crashes.push(save(case, "", &data)),
        }
        let took = t.elapsed();
        if took > slowest.0 {
            slowest = (took, case);
        }
        // A case that touched hundreds of MiB took milliseconds: only those are measured (with
        // two targets at once, the other's case may share the blame; both inputs are kept).
        if can_reset && took.as_micros() > 2000 && peak_rss() > memory_bound() {
            memory.push((save(case, "-memory", &data), peak_rss() >> 20));
            reset_peak();
        }
    }
    let peak = peak_rss();
    println!(
        "{name}: {cases} cases (seed {seed}): {ok} Ok, {err} Err, {} panics in {:.1?}; slowest case {} took {:.1?}; peak memory {} MiB (since the target started{}); {} panics inside dependencies caught by the library so far",
        crashes.len(),
        start.elapsed(),
        slowest.1,
        slowest.0,
        peak >> 20,
        if can_reset { "" } else { ": not resettable here, since the process started" },
        CAUGHT.load(std::sync::atomic::Ordering::Relaxed)
    );
    assert!(
        crashes.is_empty(),
        "{name}: {} inputs panicked, saved as {crashes:?}",
        crashes.len()
    );
    let bound = memory_bound();
    assert!(
        memory.is_empty() && peak < bound,
        "{name}: peak memory {} MiB, above {} MiB; inputs (and the peak after each, MiB): {memory:?}",
        peak >> 20,
        bound >> 20
    );
}

fn ok<T>(r: goat_data::Result<T>) -> bool {
    r.is_ok()
}

#[test]
fn fuzz_pfm() {
    let l = limits();
    fuzz(
        "pfm",
        pfm_seeds(),
        vec![],
        &[mutate_text_tokens_pfm, mutate_bytes],
        |b| {
            let a = ok(pfm::decode(b, &l));
            let first = pfm::decode_disparity(b, &l, pfm::ColorPolicy::FirstChannel);
            let strict = pfm::decode_disparity(b, &l, pfm::ColorPolicy::Error);
            a | first.is_ok() | strict.is_ok()
        },
    );
}

fn mutate_text_tokens_pfm(rng: &mut Rng, data: &mut Vec<u8>, _: &[Vec<u8>]) {
    mutate_text_tokens(rng, data, 24);
}

fn mutate_text_tokens_header(rng: &mut Rng, data: &mut Vec<u8>, _: &[Vec<u8>]) {
    mutate_text_tokens(rng, data, 32);
}

fn mutate_text_tokens_all(rng: &mut Rng, data: &mut Vec<u8>, _: &[Vec<u8>]) {
    mutate_text_tokens(rng, data, usize::MAX);
}

#[test]
fn fuzz_kitti() {
    let l = limits();
    let (valid, extra) = png_seeds();
    fuzz("kitti", valid, extra, &[mutate_png], |b| {
        ok(kitti::decode(b, &l))
    });
}

#[test]
fn fuzz_falling_things() {
    let l = limits();
    let (valid, extra) = png_seeds();
    fuzz("falling-things", valid, extra, &[mutate_png], |b| {
        ok(falling_things::decode(b, 768.16, &l))
    });
}

#[test]
fn fuzz_scaled() {
    let l = limits();
    let (valid, extra) = png_seeds();
    let mut grey = grey8_seeds();
    grey.extend(
        extra
            .iter()
            .filter(|b| scaled::decode(b, 4.0, &l).is_ok())
            .cloned(),
    );
    fuzz(
        "scaled",
        grey,
        valid,
        &[mutate_png, mutate_text_tokens_header],
        |b| ok(scaled::decode(b, 4.0, &l)),
    );
}

#[test]
fn fuzz_middlebury_mask() {
    let l = limits();
    let mut seeds = mask_seeds();
    seeds.push(b"P5\n2 2\n255\n\x00\x80\xff\x80".to_vec());
    fuzz(
        "middlebury-mask",
        seeds,
        grey8_seeds(),
        &[mutate_png, mutate_text_tokens_header],
        |b| ok(middlebury::decode_mask(b, &l)),
    );
}

#[test]
fn fuzz_npy() {
    let l = limits();
    fuzz("npy", npy_seeds(), vec![], &[mutate_npy], |b| {
        let d = npy::decode_disparity(b, &l).map(|m: DisparityMap| m.width());
        let m = npy::decode_mask(b, &l).map(|m: Mask| m.width());
        d.is_ok() | m.is_ok()
    });
}

#[test]
fn fuzz_exr() {
    let l = limits();
    fuzz("exr", exr_seeds(), vec![], &[mutate_exr], |b| {
        ok(formats::exr::decode(b, &l))
    });
}

#[test]
fn fuzz_image() {
    let l = limits();
    let (valid, extra) = png_seeds();
    let mut seeds = image_seeds();
    seeds.extend(valid);
    seeds.extend(extra);
    fuzz(
        "image",
        seeds,
        vec![],
        &[mutate_png, mutate_text_tokens_header, mutate_bytes],
        |b| ok(formats::image::decode(b, &l)) | ok(formats::image::decode_rgb8(b, &l)),
    );
}

/// [`limits`], and scale 4 for the 8-bit maps that need one.
fn scaled_options() -> ReadOptions {
    ReadOptions {
        limits: limits(),
        scale: Some(4.0),
        ..Default::default()
    }
}

#[test]
fn fuzz_detected_disparity() {
    let opts = scaled_options();
    let (valid, extra) = png_seeds();
    let mut seeds = pfm_seeds();
    seeds.truncate(SIZES.len()); // not the colour file
    seeds.extend(valid);
    seeds.extend(npy_seeds().into_iter().step_by(2)); // float maps
    seeds.extend(exr_seeds().into_iter().take(2));
    seeds.push(scaled::encode_pgm(&DisparityMap::filled(3, 2, 1.0), 4.0).unwrap());
    fuzz(
        "detected",
        seeds,
        extra,
        &[mutate_png, mutate_npy, mutate_text_tokens_pfm, mutate_bytes],
        |b| {
            let r = formats::resolve_format(b, Path::new("x.bin"), &opts)
                .and_then(|f| formats::decode_disparity(b, f, &opts));
            ok(r)
        },
    );
}

/// The file readers against the byte decoders: every mutated file, written with a random
/// extension, must read exactly as its bytes decode (same map, or the same error), through the
/// header-first paths (PFM and `.npy` payloads read straight into the map, in chunks).
#[test]
fn fuzz_file_readers() {
    let opts = scaled_options();
    let dir = tempfile::tempdir().unwrap();
    let (valid, extra) = png_seeds();
    let mut seeds = pfm_seeds();
    seeds.truncate(SIZES.len());
    seeds.extend(valid);
    seeds.extend(npy_seeds().into_iter().step_by(2));
    seeds.push(scaled::encode_pgm(&DisparityMap::filled(3, 2, 1.0), 4.0).unwrap());
    let mut masks = npy_seeds()
        .into_iter()
        .skip(1)
        .step_by(2)
        .collect::<Vec<_>>();
    masks.extend(mask_seeds());
    let mut extra = extra;
    extra.extend(masks.clone());
    let n = std::cell::Cell::new(0u64);
    // A file write per case: an eighth of the cases.
    fuzz_n(
        "files",
        cases() / 8,
        seeds,
        extra,
        &[mutate_png, mutate_npy, mutate_text_tokens_pfm],
        |b| {
            let i = n.get();
            n.set(i + 1);
            let ext = ["pfm", "npy", "png", "pgm", "bin"][(i % 5) as usize];
            let p = dir.path().join(format!("case.{ext}"));
            std::fs::write(&p, b).unwrap();
            let from_bytes = formats::resolve_format(b, &p, &opts)
                .and_then(|f| formats::decode_disparity(b, f, &opts).map(|m| (m, f)));
            let from_file = formats::read_disparity(&p, &opts);
            match (&from_bytes, &from_file) {
                (Ok(a), Ok(b)) => assert_eq!(a, b, "{}", p.display()),
                (Err(a), Err(b)) => assert_eq!(a.message(), b.message(), "{}", p.display()),
                _ => panic!("bytes {from_bytes:?} but file {from_file:?}"),
            }
            let mask_bytes = npy::decode_mask(b, &opts.limits);
            if b.starts_with(b"\x93NUMPY") {
                let mask_file = formats::read_binary_mask(&p, &opts.limits);
                match (&mask_bytes, &mask_file) {
                    (Ok(a), Ok(b)) => assert_eq!(a, b),
                    (Err(a), Err(b)) => assert_eq!(a.message(), b.message()),
                    _ => panic!("mask bytes {mask_bytes:?} but file {mask_file:?}"),
                }
            }
            from_file.is_ok()
        },
    );
}

#[test]
fn fuzz_text_parsers() {
    fuzz(
        "calib",
        vec![calib_seed()],
        vec![],
        &[mutate_text_tokens_all, mutate_bytes],
        |b| ok(middlebury::parse_calib(&String::from_utf8_lossy(b))),
    );
    fuzz(
        "camera-settings",
        vec![camera_seed()],
        vec![],
        &[mutate_json],
        |b| ok(falling_things::parse_camera_fx(&String::from_utf8_lossy(b))),
    );
}

/// The files a fuzz run saved (or kept in `tests/bad/`) decode without panicking and within the
/// memory bound: replays a failure found by a long run.
#[test]
fn saved_failures_replay() {
    let opts = scaled_options();
    let mut n = 0;
    for dir in [
        failures_dir(),
        common::repo().join("crates/goat-data/tests/bad"),
    ] {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let bytes = std::fs::read(e.path()).unwrap();
            let l = limits();
            let measured = reset_peak();
            let r = catch_unwind(AssertUnwindSafe(|| {
                let _ = formats::resolve_format(&bytes, &e.path(), &opts)
                    .and_then(|f| formats::decode_disparity(&bytes, f, &opts));
                let _ = formats::image::decode(&bytes, &l);
                let _ = middlebury::decode_mask(&bytes, &l);
                let _ = npy::decode_mask(&bytes, &l);
                let _ = formats::exr::decode(&bytes, &l);
            }));
            assert!(r.is_ok(), "{} panics", e.path().display());
            let peak = peak_rss();
            assert!(
                !measured || peak < memory_bound(),
                "{}: peak memory {} MiB",
                e.path().display(),
                peak >> 20
            );
            n += 1;
        }
    }
    println!("replayed {n} saved inputs");
}
