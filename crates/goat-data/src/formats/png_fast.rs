//! The fast path for the PNGs stereo datasets keep their pictures in: 8-bit grey, grey+alpha,
//! RGB or RGBA, not interlaced, without a palette or a transparency chunk (every RGB image of
//! the shared real samples and of goat-synth is one).
//!
//! Why a path of our own: decoding such a file with the `png` crate spends 60-85 % of its time
//! in `fdeflate`'s streaming inflate; libdeflate inflates the same zlib stream in one call into
//! a buffer of the exact size about 1.6x faster, and the `png` crate cannot be given another
//! inflater (measurements: docs/formats.md, "The fast PNG path"). Everything else is small:
//! the chunks are walked with their CRCs checked, the rows unfiltered (the five filters of the
//! PNG specification, section 9) and written back over the inflated buffer, which becomes the
//! image without a copy.
//!
//! This path never decides what a file means. It returns `None` for anything outside the
//! layout above and for anything irregular (a CRC that does not match, an unknown critical
//! chunk, IDAT chunks not in one run, a zlib stream that is corrupt, short or long, a filter
//! type above 4, a missing IEND, a buffer above the limits); the caller then decodes the file
//! with the `png` crate, the reference, so that what is accepted or refused, and with which
//! message, stays the `png` crate's. A file this path decodes is decoded by the `png` crate to
//! the same bytes (tested on every filter and layout, on the shared real images and on mutated
//! files).

use image::{DynamicImage, GrayAlphaImage, GrayImage, RgbImage, RgbaImage};

use crate::limits::Limits;

const SIGNATURE: &[u8; 8] = b"\x89PNG\r\n\x1a\n";

/// The header fields this path needs, from an IHDR it accepts.
struct Header {
    width: usize,
    height: usize,
    /// Bytes (= samples, at 8 bits) per pixel: 1 grey, 2 grey+alpha, 3 RGB, 4 RGBA.
    channels: usize,
}

/// Walks the chunks after the signature, checking each one's length and CRC, and returns the
/// header and the IDAT payloads (in order), or `None` where the file is not of this path's
/// layout or not regular.
fn chunks(bytes: &[u8]) -> Option<(Header, Vec<&[u8]>)> {
    let mut p = bytes.strip_prefix(SIGNATURE)?;
    let mut header = None;
    let mut idat = Vec::new();
    // 0: before the IDAT run, 1: in it, 2: after it.
    let mut run = 0u8;
    loop {
        if p.len() < 12 {
            return None;
        }
        let len = u32::from_be_bytes(p[..4].try_into().ok()?) as usize;
        if len > 0x7fff_ffff || len > p.len() - 12 {
            return None;
        }
        let (kind, data) = (&p[4..8], &p[8..8 + len]);
        let crc = u32::from_be_bytes(p[8 + len..12 + len].try_into().ok()?);
        let mut h = crc32fast::Hasher::new();
        h.update(kind);
        h.update(data);
        if h.finalize() != crc {
            return None;
        }
        p = &p[12 + len..];
        match (kind, header.is_some()) {
            (b"IHDR", false) => header = Some(ihdr(data)?),
            (_, false) => return None,
            (b"IDAT", true) => {
                if run == 2 {
                    return None;
                }
                run = 1;
                idat.push(data);
            }
            (b"IEND", true) => return header.filter(|_| run != 0).map(|hd| (hd, idat)),
            // A palette (allowed as a suggestion beside RGB) or transparency: the reference's.
            (b"PLTE" | b"tRNS", true) => return None,
            // Any other critical chunk (upper-case first letter) is the reference's to judge.
            (k, true) if k[0].is_ascii_uppercase() => return None,
            // Ancillary chunks (text, gamma, ICC profile, ...) do not change the samples.
            (_, true) => {
                if run == 1 {
                    run = 2;
                }
            }
        }
    }
}

fn ihdr(d: &[u8]) -> Option<Header> {
    if d.len() != 13 {
        return None;
    }
    let width = u32::from_be_bytes(d[..4].try_into().ok()?);
    let height = u32::from_be_bytes(d[4..8].try_into().ok()?);
    let channels = match d[9] {
        0 => 1,
        2 => 3,
        4 => 2,
        6 => 4,
        _ => return None,
    };
    // 8 bits, compression 0, filter method 0, not interlaced.
    if d[8] != 8 || d[10..13] != [0, 0, 0] {
        return None;
    }
    if width == 0 || height == 0 || width > 0x7fff_ffff || height > 0x7fff_ffff {
        return None;
    }
    Some(Header {
        width: width as usize,
        height: height as usize,
        channels,
    })
}

/// Decodes `bytes` if it is a PNG of this path's layout within `limits`: as 8-bit RGB when `rgb`
/// (grey replicated, alpha dropped: what `DynamicImage::to_rgb8` gives), else in the file's own
/// colour type. `None`: not such a file, or not a regular one (see the module's documentation).
pub(crate) fn decode(bytes: &[u8], limits: &Limits, rgb: bool) -> Option<DynamicImage> {
    let (hd, idat) = chunks(bytes)?;
    let (w, h, ch) = (hd.width, hd.height, hd.channels);
    // The buffers the reference would make (the decoded image, the RGB conversion) must fit,
    // and so must the inflated rows with their filter bytes, the one buffer this path makes.
    let (w64, h64) = (w as u64, h as u64);
    limits
        .check_buffer("image", "", w64, h64, ch as u64, 1)
        .ok()?;
    limits.check_buffer("image", "", w64, h64, 3, 1).ok()?;
    let stride = w.checked_mul(ch)?;
    let raw_len = stride.checked_add(1)?.checked_mul(h)?;
    limits.check_bytes("image", "", raw_len as u64).ok()?;
    let mut raw = Vec::new();
    raw.try_reserve_exact(raw_len).ok()?;
    raw.resize(raw_len, 0u8);
    let joined;
    let stream: &[u8] = match idat.as_slice() {
        [one] => one,
        many => {
            joined = many.concat();
            &joined
        }
    };
    let got = libdeflater::Decompressor::new()
        .zlib_decompress(stream, &mut raw)
        .ok()?;
    if got != raw_len {
        return None;
    }
    let (w32, h32) = (w as u32, h as u32);
    let rgb = rgb && ch != 3;
    Some(match (ch, rgb) {
        // Grey to RGB makes more bytes than it reads: into a buffer of its own.
        (1 | 2, true) => {
            let mut out = Vec::new();
            out.try_reserve_exact(w * h * 3).ok()?;
            out.resize(w * h * 3, 0u8);
            grey_to_rgb(&raw, stride, ch, &mut out)?;
            DynamicImage::ImageRgb8(RgbImage::from_raw(w32, h32, out)?)
        }
        _ => {
            let out_stride = if rgb { 3 * w } else { stride };
            in_place(&mut raw, stride, ch, rgb)?;
            raw.truncate(out_stride * h);
            match (ch, rgb) {
                (3, _) | (4, true) => DynamicImage::ImageRgb8(RgbImage::from_raw(w32, h32, raw)?),
                (4, false) => DynamicImage::ImageRgba8(RgbaImage::from_raw(w32, h32, raw)?),
                (1, _) => DynamicImage::ImageLuma8(GrayImage::from_raw(w32, h32, raw)?),
                _ => DynamicImage::ImageLumaA8(GrayAlphaImage::from_raw(w32, h32, raw)?),
            }
        }
    })
}

/// Unfilters the inflated rows of `raw` (each a filter byte and `stride` bytes of `ch`-byte
/// pixels) and writes the image's rows to the front of `raw` itself, as RGB where `rgb` (only
/// for `ch` 4, which writes less than it reads): row `y` is unfiltered into a row of its own
/// first, so the bytes it came from may then be overwritten, and it never reaches row
/// `y + 1`'s. `None` for a filter type above 4.
// Compiled for SSSE3 and AVX2 too: with byte shuffles, a pixel's bytes leave their 16-bit
// lanes in one instruction (baseline SSE2 takes about ten).
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+ssse3"))]
fn in_place(raw: &mut [u8], stride: usize, ch: usize, rgb: bool) -> Option<()> {
    let out = if rgb { stride / ch * 3 } else { stride };
    let (mut prev, mut cur) = (vec![0u8; stride], vec![0u8; stride]);
    for y in 0..raw.len() / (stride + 1) {
        let at = y * (stride + 1);
        unfilter_any(ch, raw[at], &raw[at + 1..at + 1 + stride], &prev, &mut cur)?;
        let dst = &mut raw[y * out..(y + 1) * out];
        if rgb {
            for (o, p) in dst.chunks_exact_mut(3).zip(cur.chunks_exact(4)) {
                o.copy_from_slice(&p[..3]);
            }
        } else {
            dst.copy_from_slice(&cur);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    Some(())
}

/// Unfilters the inflated rows of `raw` (grey, `ch` 1 or 2) into `out` as RGB (grey
/// replicated, alpha dropped). `None` for a filter type above 4.
// Compiled for SSSE3 and AVX2 too: with byte shuffles, a pixel's bytes leave their 16-bit
// lanes in one instruction (baseline SSE2 takes about ten).
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+ssse3"))]
fn grey_to_rgb(raw: &[u8], stride: usize, ch: usize, out: &mut [u8]) -> Option<()> {
    let w = stride / ch;
    let (mut prev, mut cur) = (vec![0u8; stride], vec![0u8; stride]);
    for (line, dst) in raw
        .chunks_exact(stride + 1)
        .zip(out.chunks_exact_mut(3 * w))
    {
        unfilter_any(ch, line[0], &line[1..], &prev, &mut cur)?;
        for (o, p) in dst.chunks_exact_mut(3).zip(cur.chunks_exact(ch)) {
            o.fill(p[0]);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    Some(())
}

#[inline(always)]
fn unfilter_any(ch: usize, filter: u8, src: &[u8], prev: &[u8], cur: &mut [u8]) -> Option<()> {
    match ch {
        1 => unfilter1(filter, src, prev, cur),
        2 => unfilter2(filter, src, prev, cur),
        3 => unfilter3(filter, src, prev, cur),
        _ => unfilter4(filter, src, prev, cur),
    }
}

/// Reverses one row's filter (PNG specification, section 9.2) for pixels of `$b` bytes: `src`
/// is the row as inflated, `prev` the row above unfiltered (zeros above the first row), `cur`
/// receives the row. `None` for a filter type above 4.
///
/// A macro, not a function generic over the pixel size, because the compiler vectorizes the
/// pixel's bytes (and keeps the left pixel in a register from one step to the next) only when
/// each pixel is written out as one array expression, as the image-rs `png` crate's unfilter
/// does (its `src/filter` notes); a loop over the bytes made Avg and Paeth 2-3x slower.
macro_rules! unfilter_row {
    ($name:ident, $b:literal, [$($k:literal),*]) => {
        #[inline(always)]
        fn $name(filter: u8, src: &[u8], prev: &[u8], cur: &mut [u8]) -> Option<()> {
            let (cur_px, src_px, prev_px) =
                (cur.chunks_exact_mut($b), src.chunks_exact($b), prev.chunks_exact($b));
            match filter {
                0 => cur.copy_from_slice(src),
                1 => {
                    let mut a = [0u8; $b];
                    for (c, s) in cur_px.zip(src_px) {
                        a = [$(s[$k].wrapping_add(a[$k])),*];
                        c.copy_from_slice(&a);
                    }
                }
                2 => {
                    for ((c, &s), &b) in cur.iter_mut().zip(src).zip(prev) {
                        *c = s.wrapping_add(b);
                    }
                }
                3 => {
                    let mut a = [0u8; $b];
                    for ((c, s), b) in cur_px.zip(src_px).zip(prev_px) {
                        a = [$(s[$k].wrapping_add(((u16::from(a[$k]) + u16::from(b[$k])) / 2) as u8)),*];
                        c.copy_from_slice(&a);
                    }
                }
                4 => {
                    let (mut a, mut c) = ([0i16; $b], [0i16; $b]);
                    for ((out, s), b) in cur_px.zip(src_px).zip(prev_px) {
                        let px = [$(s[$k].wrapping_add(paeth(a[$k], i16::from(b[$k]), c[$k]) as u8)),*];
                        out.copy_from_slice(&px);
                        a = [$(i16::from(px[$k])),*];
                        c = [$(i16::from(b[$k])),*];
                    }
                }
                _ => return None,
            }
            Some(())
        }
    };
}

unfilter_row!(unfilter1, 1, [0]);
unfilter_row!(unfilter2, 2, [0, 1]);
unfilter_row!(unfilter3, 3, [0, 1, 2]);
unfilter_row!(unfilter4, 4, [0, 1, 2, 3]);

/// The Paeth predictor of the PNG specification (section 9.4): of the left (`a`), above (`b`)
/// and upper-left (`c`) bytes, the one nearest `a + b - c`, ties in that order. In stb_image's
/// branch-free form (public domain; `stb_image.h`, `stbi__paeth`), which the compiler turns
/// into selects: with `t = 3c - (a + b)`, the nearest is the larger of `a`, `b` where
/// `t <= min(a, b)`, `c` where `min < t < max`, the smaller where `t >= max`; a test checks it
/// against the specification's form on every input.
#[inline(always)]
fn paeth(a: i16, b: i16, c: i16) -> i16 {
    let thresh = c * 3 - (a + b);
    let lo = a.min(b);
    let hi = a.max(b);
    let t0 = if hi <= thresh { lo } else { c };
    if thresh <= lo {
        hi
    } else {
        t0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference: the `png` crate through `image`, as `formats::image` decodes without this
    /// path.
    fn reference(bytes: &[u8]) -> Option<DynamicImage> {
        image::load_from_memory_with_format(bytes, image::ImageFormat::Png).ok()
    }

    fn encode(
        w: u32,
        h: u32,
        color: png::ColorType,
        filter: Option<png::Filter>,
        px: &[u8],
    ) -> Vec<u8> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(color);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().unwrap();
        if let Some(f) = filter {
            wr.set_filter(f);
        }
        wr.write_image_data(px).unwrap();
        wr.finish().unwrap();
        out
    }

    /// Where the first IDAT chunk's data lies: (offset, length).
    fn idat_span(png: &[u8]) -> (usize, usize) {
        let mut at = 8;
        loop {
            let len = u32::from_be_bytes(png[at..at + 4].try_into().unwrap()) as usize;
            if &png[at + 4..at + 8] == b"IDAT" {
                return (at + 8, len);
            }
            at += 12 + len;
        }
    }

    /// Recomputes the CRC of the chunk whose data is `png[at..at + len]`.
    fn fix_crc(png: &mut [u8], at: usize, len: usize) {
        let mut h = crc32fast::Hasher::new();
        h.update(&png[at - 4..at + len]);
        png[at + len..at + len + 4].copy_from_slice(&h.finalize().to_be_bytes());
    }

    /// A `w x h` 8-bit RGB PNG whose IDAT is `rows` (filter bytes included) stored uncompressed.
    fn stored_png(w: u32, h: u32, rows: &[u8]) -> Vec<u8> {
        stored_png_of(w, h, 2, rows)
    }

    /// [`stored_png`] of PNG colour type `color` (0 grey, 2 RGB, 4 grey+alpha, 6 RGBA).
    fn stored_png_of(w: u32, h: u32, color: u8, rows: &[u8]) -> Vec<u8> {
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::none());
        std::io::Write::write_all(&mut z, rows).unwrap();
        let idat = z.finish().unwrap();
        let mut out = SIGNATURE.to_vec();
        let mut chunk = |kind: &[u8; 4], data: &[u8]| {
            out.extend((data.len() as u32).to_be_bytes());
            out.extend(kind);
            out.extend(data);
            let mut c = crc32fast::Hasher::new();
            c.update(kind);
            c.update(data);
            out.extend(c.finalize().to_be_bytes());
        };
        let mut ihdr = w.to_be_bytes().to_vec();
        ihdr.extend(h.to_be_bytes());
        ihdr.extend([8, color, 0, 0, 0]);
        chunk(b"IHDR", &ihdr);
        chunk(b"IDAT", &idat);
        chunk(b"IEND", &[]);
        out
    }

    fn pixels(n: usize, seed: u64) -> Vec<u8> {
        let mut s = seed;
        // Smooth runs with noise, so every filter has work and Paeth's three cases all occur.
        (0..n)
            .map(|i| {
                s = crate::rng::mix(s);
                ((i / 7) as u64 * 3 + (s % 23)) as u8
            })
            .collect()
    }

    /// The Paeth predictor as the PNG specification writes it (section 9.4).
    fn paeth_spec(a: u8, b: u8, c: u8) -> u8 {
        let p = i16::from(a) + i16::from(b) - i16::from(c);
        let (pa, pb, pc) = (
            (p - i16::from(a)).abs(),
            (p - i16::from(b)).abs(),
            (p - i16::from(c)).abs(),
        );
        if pa <= pb && pa <= pc {
            a
        } else if pb <= pc {
            b
        } else {
            c
        }
    }

    #[test]
    fn the_paeth_predictor_is_the_specifications_on_every_input() {
        for a in 0..=255u8 {
            for b in 0..=255u8 {
                for c in 0..=255u8 {
                    let got = paeth(i16::from(a), i16::from(b), i16::from(c));
                    assert_eq!(got, i16::from(paeth_spec(a, b, c)), "a {a} b {b} c {c}");
                }
            }
        }
    }

    #[test]
    fn every_filter_and_layout_decodes_as_the_png_crate_does() {
        use png::{ColorType::*, Filter::*};
        let filters = [
            None,
            Some(NoFilter),
            Some(Sub),
            Some(Up),
            Some(Avg),
            Some(Paeth),
        ];
        for (color, ch) in [(Grayscale, 1), (GrayscaleAlpha, 2), (Rgb, 3), (Rgba, 4)] {
            for (w, h) in [(1, 1), (1, 5), (7, 1), (13, 9), (64, 3)] {
                for f in filters {
                    let px = pixels(w * h * ch, (w * 31 + h) as u64);
                    let png = encode(w as u32, h as u32, color, f, &px);
                    let want = reference(&png).unwrap();
                    let got = decode(&png, &Limits::default(), false).unwrap();
                    assert_eq!(got, want, "{color:?} {w}x{h} {f:?}");
                    let rgb = decode(&png, &Limits::default(), true).unwrap();
                    assert_eq!(
                        rgb.as_rgb8().unwrap(),
                        &want.to_rgb8(),
                        "{color:?} {w}x{h} {f:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn rows_of_every_filter_in_any_order_decode_as_the_png_crate_does() {
        // Stored (uncompressed) streams, so each row's filter type is ours to choose: a
        // random one per row, over random bytes, for every layout.
        let mut s = 3u64;
        for (color, ch) in [(0u8, 1usize), (4, 2), (2, 3), (6, 4)] {
            for (w, h) in [(1usize, 7usize), (5, 6), (31, 9)] {
                let mut rows = Vec::new();
                for _ in 0..h {
                    s = crate::rng::mix(s);
                    rows.push((s % 5) as u8);
                    rows.extend(pixels(w * ch, s));
                }
                let png = stored_png_of(w as u32, h as u32, color, &rows);
                let want = reference(&png).unwrap();
                assert_eq!(
                    decode(&png, &Limits::default(), false).unwrap(),
                    want,
                    "{color} {w}x{h}"
                );
                let rgb = decode(&png, &Limits::default(), true).unwrap();
                assert_eq!(rgb.as_rgb8().unwrap(), &want.to_rgb8(), "{color} {w}x{h}");
            }
        }
    }

    #[test]
    fn anything_irregular_is_left_to_the_reference() {
        let px = pixels(16 * 12 * 3, 5);
        let good = encode(16, 12, png::ColorType::Rgb, Some(png::Filter::Paeth), &px);
        assert!(decode(&good, &Limits::default(), true).is_some());
        // A flipped byte anywhere: either this path declines or both agree on the pixels.
        let mut s = 11u64;
        for i in 0..good.len() {
            let mut bad = good.clone();
            s = crate::rng::mix(s);
            bad[i] ^= 1 << (s % 8);
            if let Some(got) = decode(&bad, &Limits::default(), false) {
                assert_eq!(Some(got), reference(&bad), "byte {i} flipped");
            }
        }
        // The same inside the IDAT chunk with its CRC made right again, so that the zlib
        // stream, the filter bytes and the samples themselves are what is damaged.
        let (at, len) = idat_span(&good);
        for i in at..at + len {
            for bit in [0, 3, 7] {
                let mut bad = good.clone();
                bad[i] ^= 1 << bit;
                fix_crc(&mut bad, at, len);
                if let Some(got) = decode(&bad, &Limits::default(), false) {
                    assert_eq!(Some(got), reference(&bad), "IDAT byte {i}");
                }
            }
        }
        // A filter type above 4 (the first row's filter byte, after the 2-byte zlib header of
        // an uncompressed stream): declined, and the reference refuses it.
        let stored = stored_png(
            3,
            2,
            &[5, 1, 2, 3, 4, 5, 6, 7, 8, 9, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9],
        );
        assert!(reference(&stored).is_none());
        assert!(decode(&stored, &Limits::default(), true).is_none());
        let fine = stored_png(
            3,
            2,
            &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 2, 1, 2, 3, 4, 5, 6, 7, 8, 9],
        );
        assert_eq!(decode(&fine, &Limits::default(), false), reference(&fine));
        // Truncated anywhere: never decoded here.
        for n in 0..good.len() {
            assert!(
                decode(&good[..n], &Limits::default(), true).is_none(),
                "{n} bytes"
            );
        }
        // Above the limits: the reference refuses it, with its message.
        assert!(decode(&good, &Limits::with_max_alloc(16 * 12 * 3 - 1), true).is_none());
        // Grey 16-bit, a palette, interlaced: not this path's layout.
        let g16 = {
            let mut out = Vec::new();
            let mut enc = png::Encoder::new(&mut out, 2, 2);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Sixteen);
            enc.write_header()
                .unwrap()
                .write_image_data(&[0; 8])
                .unwrap();
            out
        };
        assert!(decode(&g16, &Limits::default(), true).is_none());
    }
}
