//! Grey PNG decoding and encoding shared by the KITTI, scaled-8-bit, mask and depth codecs.
//!
//! The `png` crate is used directly (not through `image`) because these codecs must know the
//! stored bit depth and colour type exactly: an 8-bit PNG where KITTI's 16-bit one is expected is
//! an error, and a palette mask must decode to its grey levels, not its indices.
//!
//! Decoding goes a row at a time from the PNG straight into the caller's output type (`f32`
//! disparity, `u8` levels): the only whole-image buffer is the output, checked against
//! [`Limits`] at its real size before it is allocated; the `png` crate's own buffers, and
//! `png_rows`' (the deflate window of 32 KiB and a few rows), are small. An interlaced file
//! needs its whole frame first (its rows come in seven passes), which is checked too.

use std::io::Cursor;

use crate::disparity::DisparityMap;
use crate::error::{Error, Result};
use crate::limits::{try_vec, try_with_capacity, Limits};

/// A decoded grey image.
#[derive(Debug)]
pub(crate) struct Grey<T> {
    pub width: usize,
    pub height: usize,
    pub data: Vec<T>,
}

/// Most bytes the `png` crate may allocate for its own use (rows, palette, transparency):
/// metadata chunks (text, ICC profiles) are skipped unread.
const PNG_CRATE_BYTES: usize = 16 << 20;

fn png_err(ctx: &'static str, e: png::DecodingError) -> Error {
    match e {
        png::DecodingError::LimitsExceeded => Error::limit(
            ctx,
            format!("invalid PNG: the decoder needs more than {PNG_CRATE_BYTES} bytes of its own"),
        ),
        e => Error::decode(ctx, format!("invalid PNG: {e}")),
    }
}

/// Refuses chunk tables the `png` crate mishandles, before it sees them: a `PLTE` whose length
/// is not a whole number of 1 to 256 RGB entries (the crate panics on a 26-byte one; the PNG
/// specification calls it an error). Stops at the first chunk that runs past the data, which
/// the decoder reports itself.
pub(crate) fn check_chunks(bytes: &[u8], ctx: &'static str) -> Result<()> {
    let mut p = bytes.get(8..).unwrap_or_default();
    while p.len() >= 12 {
        let len = u32::from_be_bytes([p[0], p[1], p[2], p[3]]) as usize;
        let kind = &p[4..8];
        if kind == b"PLTE" && (len == 0 || !len.is_multiple_of(3) || len > 768) {
            return Err(Error::decode(
                ctx,
                format!(
                    "invalid PNG: PLTE chunk of {len} bytes, expected 1 to 256 three-byte entries"
                ),
            ));
        }
        if kind == b"IEND" || len > p.len() - 12 {
            break;
        }
        p = &p[12 + len..];
    }
    Ok(())
}

/// Runs a decode, turning a panic inside the `png` crate on malformed data into an error (the
/// crate is not hardened against every hostile file; a batch run must not abort).
fn guarded<T>(ctx: &'static str, f: impl FnOnce() -> Result<T>) -> Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|_| {
        Err(Error::decode(
            ctx,
            "invalid PNG: the decoder panicked on malformed data",
        ))
    })
}

fn reader<'a>(
    bytes: &'a [u8],
    limits: &Limits,
    ctx: &'static str,
    transform: png::Transformations,
) -> Result<png::Reader<Cursor<&'a [u8]>>> {
    if bytes.get(..8) != Some(&b"\x89PNG\r\n\x1a\n"[..]) {
        return Err(Error::decode(
            ctx,
            if bytes.is_empty() {
                "not a PNG file: the file is empty (0 bytes)".to_string()
            } else {
                let head: String = bytes.iter().take(8).map(|b| format!("{b:02x}")).collect();
                format!("not a PNG file (bad signature; first bytes {head})")
            },
        ));
    }
    check_chunks(bytes, ctx)?;
    let budget = usize::try_from(limits.max_alloc)
        .unwrap_or(usize::MAX)
        .min(PNG_CRATE_BYTES);
    let mut dec = png::Decoder::new_with_limits(Cursor::new(bytes), png::Limits { bytes: budget });
    dec.set_transformations(transform);
    dec.set_ignore_text_chunk(true);
    dec.set_ignore_iccp_chunk(true);
    let r = dec.read_info().map_err(|e| png_err(ctx, e))?;
    let info = r.info();
    limits.check(ctx, u64::from(info.width), u64::from(info.height), 1, 1)?;
    Ok(r)
}

/// Hands every row of the image (top first, in the reader's output colour type) to `f`.
///
/// Where the reader's rows are the stored ones (8-bit grey, grey-alpha, RGB and RGBA, 16-bit
/// grey; no palette, tRNS or low depth to expand) and the file is not interlaced,
/// [`super::png_rows`] unfilters them (four at once where it can); the crate reads whatever
/// that path declines, from the row it stopped at, and reports what it finds. A row `f`
/// refuses is handed over again by the crate (so `f` must take a row it refused once more):
/// the crate holds a row back until it has inflated 32 KiB past it (or the frame's end), so
/// deflate damage that close below the row is its error, as before. A refused file is
/// inflated twice.
fn for_each_row(
    bytes: &[u8],
    r: &mut png::Reader<Cursor<&[u8]>>,
    limits: &Limits,
    ctx: &'static str,
    mut f: impl FnMut(&[u8]) -> Result<()>,
) -> Result<()> {
    let mut skip = 0;
    let mut refused = None;
    let info = r.info();
    let stored = (info.color_type, info.bit_depth);
    let bpp = stored.0.samples() * stored.1 as usize / 8;
    if !info.interlaced
        && r.output_color_type() == stored
        && stored.0 != png::ColorType::Indexed
        && stored.1 as usize >= 8
        && bpp <= 4
        && super::png_rows::idat_intact(bytes)
    {
        let (w, h) = (info.width as usize, info.height as usize);
        match super::png_rows::for_each_row(bytes, (w, bpp), (w, h), &mut f) {
            super::png_rows::Outcome::Done => return Ok(()),
            super::png_rows::Outcome::Refused { row, error } => {
                (skip, refused) = (row, Some(error))
            }
            super::png_rows::Outcome::Declined { delivered } => skip = delivered,
        }
    }
    if r.info().interlaced {
        let (w, h) = r.info().size();
        let (color, depth) = r.output_color_type();
        let size = r
            .output_buffer_size()
            .ok_or_else(|| Error::limit(ctx, "decoded image size overflows"))?;
        let what = format!(
            "the deinterlaced {w}x{h} {}-bit {color:?} frame",
            depth as u8
        );
        let size = limits.check_bytes(ctx, &what, size as u64)?;
        let mut buf = try_vec(ctx, size, 0u8)?;
        let out = r.next_frame(&mut buf).map_err(|e| png_err(ctx, e))?;
        for row in buf[..out.buffer_size()].chunks_exact(out.line_size.max(1)) {
            f(row)?;
        }
        return Ok(());
    }
    let rows = r.info().height;
    let mut got = 0u32;
    while let Some(row) = r.next_row().map_err(|e| png_err(ctx, e))? {
        if got as usize >= skip {
            f(row.data())?;
        }
        got += 1;
    }
    if let Some(e) = refused {
        // Reached only if the crate handed `f` other bytes for the refused row than png_rows
        // did (the same file, so never): the refusal stands.
        return Err(e);
    }
    if got != rows {
        return Err(Error::decode(
            ctx,
            format!("invalid PNG: {got} of {rows} rows decoded"),
        ));
    }
    Ok(())
}

fn describe(color: png::ColorType, depth: png::BitDepth) -> String {
    format!("{}-bit {:?}", depth as u8, color)
}

/// A stored PNG layout a codec reads, named by the sample each pixel decodes to: `u16` for
/// 16-bit grey (big-endian samples), `[u8; 3]` for 8-bit RGB (a disparity packed into colour
/// channels, not a picture), `u8` for a grey level of 8 bits or fewer. [`decode_with`] is the
/// one row decoder; this says which files it accepts and what each pixel's bytes hold.
pub(crate) trait Sample: Sized {
    /// The `png` crate transformations the file is read with.
    const TRANSFORM: png::Transformations;
    /// How the accepted file's pixels are laid out in the rows the reader hands over.
    type Rows: Copy;
    /// Refuses a file this layout is not (before the output is allocated), naming what it holds.
    fn accept(r: &png::Reader<Cursor<&[u8]>>, ctx: &'static str) -> Result<Self::Rows>;
    /// Appends the samples of one row (`row`, the reader's bytes of row `y`; its first `w`
    /// pixels), each mapped through `f`, to `out`. A whole row at a time, so the common layouts
    /// are one tight loop.
    fn extend_row<T>(
        rows: Self::Rows,
        row: &[u8],
        wy: (usize, usize),
        out: (&mut Vec<T>, &impl Fn(Self) -> T),
        ctx: &'static str,
    ) -> Result<()>;
}

/// A layout read as stored: one fixed-size sample a pixel, its `Bytes` as the file stores them,
/// from a file of exactly one colour type and bit depth; anything else is an error naming
/// what the file holds, with it as a [`crate::Problem::PngType`].
pub(crate) trait Stored: Sized {
    /// The colour type and bit depth the file must have, and how a message names them.
    const STORED: (png::ColorType, png::BitDepth, &'static str);
    /// One pixel's stored bytes, `[u8; N]` (alignment 1, so a row is a slice of them).
    type Bytes: bytemuck::Pod;
    /// The sample of one pixel's stored bytes.
    fn from_stored(b: Self::Bytes) -> Self;
}

impl<S: Stored> Sample for S {
    const TRANSFORM: png::Transformations = png::Transformations::IDENTITY;
    type Rows = ();

    fn accept(r: &png::Reader<Cursor<&[u8]>>, ctx: &'static str) -> Result<()> {
        let (want_color, want_depth, name) = S::STORED;
        let (color, depth) = (r.info().color_type, r.info().bit_depth);
        if color == want_color && depth == want_depth {
            return Ok(());
        }
        Err(Error::decode(
            ctx,
            format!("expected {name} PNG, got {}", describe(color, depth)),
        )
        .with_problem(crate::Problem::PngType {
            bit_depth: depth as u8,
            color_type: color as u8,
        }))
    }

    fn extend_row<T>(
        (): (),
        row: &[u8],
        (w, _): (usize, usize),
        (out, f): (&mut Vec<T>, &impl Fn(S) -> T),
        _: &'static str,
    ) -> Result<()> {
        // The row as a slice of fixed-size pixels (not `chunks_exact` of a runtime size) so
        // that the loop, `f` inlined, is one vectorised pass.
        let pixel = std::mem::size_of::<S::Bytes>();
        let n = (row.len() / pixel).min(w);
        let pixels: &[S::Bytes] = bytemuck::cast_slice(&row[..n * pixel]);
        out.extend(pixels.iter().map(|&p| f(S::from_stored(p))));
        Ok(())
    }
}

/// 16-bit grey, big-endian.
impl Stored for u16 {
    const STORED: (png::ColorType, png::BitDepth, &'static str) = (
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        "a 16-bit grey",
    );

    type Bytes = [u8; 2];

    fn from_stored(b: [u8; 2]) -> u16 {
        u16::from_be_bytes(b)
    }
}

/// 8-bit RGB, `[r, g, b]` a pixel (a grey or 16-bit file is not such a map).
impl Stored for [u8; 3] {
    const STORED: (png::ColorType, png::BitDepth, &'static str) =
        (png::ColorType::Rgb, png::BitDepth::Eight, "an 8-bit RGB");

    type Bytes = [u8; 3];

    fn from_stored(p: [u8; 3]) -> [u8; 3] {
        p
    }
}

/// 8-bit RGBA, `[r, g, b, a]` a pixel (TartanAir V2's float32 depth packed into the four
/// channels).
impl Stored for [u8; 4] {
    const STORED: (png::ColorType, png::BitDepth, &'static str) =
        (png::ColorType::Rgba, png::BitDepth::Eight, "an 8-bit RGBA");

    type Bytes = [u8; 4];

    fn from_stored(p: [u8; 4]) -> [u8; 4] {
        p
    }
}

/// An 8-bit-or-less grey level: grey (1-8 bit, scaled to 0-255 as the PNG spec says),
/// grey+alpha (alpha dropped), palette or RGB whose colours are grey. A 16-bit file or a real
/// colour is an error.
impl Sample for u8 {
    const TRANSFORM: png::Transformations = png::Transformations::EXPAND;
    /// The colour type rows come in after expansion.
    type Rows = png::ColorType;

    fn accept(r: &png::Reader<Cursor<&[u8]>>, ctx: &'static str) -> Result<png::ColorType> {
        let (color, depth) = (r.info().color_type, r.info().bit_depth);
        if depth == png::BitDepth::Sixteen {
            return Err(Error::decode(
                ctx,
                format!("expected an 8-bit PNG, got {}", describe(color, depth)),
            ));
        }
        let (out_color, _) = r.output_color_type();
        if out_color == png::ColorType::Indexed {
            return Err(Error::decode(ctx, "palette was not expanded"));
        }
        Ok(out_color)
    }

    fn extend_row<T>(
        color: png::ColorType,
        row: &[u8],
        (w, y): (usize, usize),
        (out, f): (&mut Vec<T>, &impl Fn(u8) -> T),
        ctx: &'static str,
    ) -> Result<()> {
        match color {
            png::ColorType::Grayscale => out.extend(row.iter().take(w).map(|&v| f(v))),
            png::ColorType::GrayscaleAlpha => {
                out.extend(row.chunks_exact(2).take(w).map(|p| f(p[0])))
            }
            _ => {
                for (x, p) in row.chunks_exact(color.samples()).take(w).enumerate() {
                    if p[0] != p[1] || p[1] != p[2] {
                        return Err(Error::decode(
                            ctx,
                            format!(
                                "expected grey levels, but pixel ({x}, {y}) has colour ({}, {}, {})",
                                p[0], p[1], p[2]
                            ),
                        ));
                    }
                    out.push(f(p[0]));
                }
            }
        }
        Ok(())
    }
}

/// Decodes a PNG stored as the layout `S` (see [`Sample`]) into `T`s, each pixel's sample
/// mapped through `f` as it is decoded; the `width x height` output of `size_of::<T>()`-byte
/// values, named `what` in a refusal, is the one whole-image allocation.
pub(crate) fn decode_with<S: Sample, T>(
    bytes: &[u8],
    limits: &Limits,
    ctx: &'static str,
    what: &str,
    f: impl Fn(S) -> T,
) -> Result<Grey<T>> {
    guarded(ctx, || {
        let mut r = reader(bytes, limits, ctx, S::TRANSFORM)?;
        let rows = S::accept(&r, ctx)?;
        let (w, h) = (r.info().width as usize, r.info().height as usize);
        let size = std::mem::size_of::<T>();
        let n = limits.check_buffer(ctx, what, w as u64, h as u64, 1, size as u64)? / size.max(1);
        let mut data = try_with_capacity(ctx, n)?;
        let mut y = 0;
        for_each_row(bytes, &mut r, limits, ctx, |row| {
            // A row refused once comes again (see `for_each_row`): what it pushed goes first,
            // so the output never outgrows the capacity checked above.
            data.truncate(y * w);
            S::extend_row(rows, row, (w, y), (&mut data, &f), ctx)?;
            y += 1;
            Ok(())
        })?;
        Ok(Grey {
            width: w,
            height: h,
            data,
        })
    })
}

/// [`decode_with`] into a disparity map, each sample mapped through `f` to a canonical value
/// (finite, or [`DisparityMap::INVALID`]).
pub(crate) fn decode_map<S: Sample>(
    bytes: &[u8],
    limits: &Limits,
    ctx: &'static str,
    f: impl Fn(S) -> f32,
) -> Result<DisparityMap> {
    let g = decode_with(bytes, limits, ctx, "f32 disparity map", f)?;
    DisparityMap::from_canonical(g.width, g.height, g.data)
}

/// [`decode_with`] keeping the stored 16-bit values.
#[cfg(test)]
pub(crate) fn decode_grey16(bytes: &[u8], limits: &Limits, ctx: &'static str) -> Result<Grey<u16>> {
    decode_with(bytes, limits, ctx, "16-bit grey image", |v: u16| v)
}

/// [`decode_with`] keeping the 8-bit levels.
#[cfg(test)]
pub(crate) fn decode_grey8(bytes: &[u8], limits: &Limits, ctx: &'static str) -> Result<Grey<u8>> {
    decode_with(bytes, limits, ctx, "8-bit grey image", |v: u8| v)
}

/// Encodes `raw`, the rows of a `w x h` image of `color` samples at `depth` as a PNG stores
/// them, as a PNG; `filter`, where given, is used for every row.
fn encode_rows(
    (w, h): (usize, usize),
    (color, depth): (png::ColorType, png::BitDepth),
    raw: &[u8],
    filter: Option<png::Filter>,
    ctx: &'static str,
) -> Result<Vec<u8>> {
    let (w32, h32) = match (u32::try_from(w), u32::try_from(h)) {
        (Ok(a), Ok(b)) => (a, b),
        _ => return Err(Error::encode(ctx, format!("{w}x{h} is too large for PNG"))),
    };
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w32, h32);
    enc.set_color(color);
    enc.set_depth(depth);
    enc.set_compression(png::Compression::Fast);
    let mut wr = enc
        .write_header()
        .map_err(|e| Error::encode(ctx, format!("PNG header: {e}")))?;
    if let Some(filter) = filter {
        wr.set_filter(filter);
    }
    wr.write_image_data(raw)
        .map_err(|e| Error::encode(ctx, format!("PNG data: {e}")))?;
    wr.finish()
        .map_err(|e| Error::encode(ctx, format!("PNG data: {e}")))?;
    Ok(out)
}

/// A pixel of 8-bit samples and the PNG colour type that stores it: `u8` grey, `[r, g, b]` RGB,
/// `[r, g, b, a]` RGBA.
pub(crate) trait Pixel8: bytemuck::Pod {
    /// The colour type of an 8-bit PNG of such pixels.
    const COLOR: png::ColorType;
}

impl Pixel8 for u8 {
    const COLOR: png::ColorType = png::ColorType::Grayscale;
}

impl Pixel8 for [u8; 3] {
    const COLOR: png::ColorType = png::ColorType::Rgb;
}

impl Pixel8 for [u8; 4] {
    const COLOR: png::ColorType = png::ColorType::Rgba;
}

/// Encodes 8-bit pixels, row-major, as an 8-bit PNG of their colour type ([`Pixel8`]).
pub(crate) fn encode8<P: Pixel8>(
    w: usize,
    h: usize,
    data: &[P],
    ctx: &'static str,
) -> Result<Vec<u8>> {
    let kind = (P::COLOR, png::BitDepth::Eight);
    encode_rows((w, h), kind, bytemuck::cast_slice(data), None, ctx)
}

/// Encodes `u16` grey samples as a 16-bit grey PNG.
pub(crate) fn encode_grey16(
    w: usize,
    h: usize,
    data: &[u16],
    ctx: &'static str,
) -> Result<Vec<u8>> {
    let raw: Vec<u8> = data.iter().flat_map(|v| v.to_be_bytes()).collect();
    let grey16 = (png::ColorType::Grayscale, png::BitDepth::Sixteen);
    encode_rows((w, h), grey16, &raw, None, ctx)
}

/// Encodes a binary mask as a 1-bit grey PNG (true = 1, shown white), the format of STTR's
/// SceneFlow occlusion masks, from one 0/1 byte per pixel (a `bool` slice cast, or the payload
/// of a `|b1` `.npy`). Bits are packed most significant first, each row padded to a byte.
pub(crate) fn encode_bits(w: usize, h: usize, data: &[u8], ctx: &'static str) -> Result<Vec<u8>> {
    let stride = w.div_ceil(8);
    let mut packed = vec![0u8; stride * h];
    for (row, bits) in packed.chunks_exact_mut(stride).zip(data.chunks_exact(w)) {
        let full = bits.chunks_exact(8);
        let tail = full.remainder();
        for (byte, eight) in row.iter_mut().zip(full) {
            *byte = pack8(eight.try_into().expect("chunks of 8"));
        }
        if !tail.is_empty() {
            row[stride - 1] = pack8(std::array::from_fn(|i| tail.get(i).copied().unwrap_or(0)));
        }
    }
    encode_packed(w, h, &packed, ctx)
}

/// Encodes rows already packed eight pixels a byte (MSB first, each row padded to a whole
/// byte) as a 1-bit grey PNG.
pub(crate) fn encode_packed(
    w: usize,
    h: usize,
    packed: &[u8],
    ctx: &'static str,
) -> Result<Vec<u8>> {
    let grey1 = (png::ColorType::Grayscale, png::BitDepth::One);
    // Filters work on whole bytes, which mix eight pixels here; on bilevel masks they cost more
    // than they save (libpng's advice for bit depths below 8 is no filtering, too).
    encode_rows((w, h), grey1, packed, Some(png::Filter::NoFilter), ctx)
}

/// Eight 0/1 bytes as one byte, the first in the most significant bit: one multiply gathers
/// the eight low bits (byte `i` of the big-endian word lands on bit `7 − i` of the top byte;
/// no two partial products overlap, so nothing carries).
#[inline]
pub(crate) fn pack8(bits: [u8; 8]) -> u8 {
    (u64::from_be_bytes(bits).wrapping_mul(0x0102_0408_1020_4080) >> 56) as u8
}

/// Width, height, bit depth and colour type from a PNG's IHDR, without decoding.
pub(crate) fn peek(bytes: &[u8]) -> Option<(u32, u32, u8, u8)> {
    if bytes.len() < 29 || &bytes[..8] != b"\x89PNG\r\n\x1a\n" || &bytes[12..16] != b"IHDR" {
        return None;
    }
    let w = u32::from_be_bytes(bytes[16..20].try_into().ok()?);
    let h = u32::from_be_bytes(bytes[20..24].try_into().ok()?);
    Some((w, h, bytes[24], bytes[25]))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn pack8_puts_the_first_pixel_in_the_top_bit() {
        for byte in 0..=255u8 {
            let bits: [u8; 8] = std::array::from_fn(|i| (byte >> (7 - i)) & 1);
            assert_eq!(pack8(bits), byte);
        }
    }

    /// A `w x h` 8-bit grey PNG of `levels`, Adam7-interlaced (the encoder does not write
    /// interlaced files): each pass's sub-image, rows unfiltered, in one zlib stream.
    pub(crate) fn interlaced_grey8(w: usize, h: usize, levels: &[u8]) -> Vec<u8> {
        const PASSES: [(usize, usize, usize, usize); 7] = [
            (0, 0, 8, 8),
            (4, 0, 8, 8),
            (0, 4, 4, 8),
            (2, 0, 4, 4),
            (0, 2, 2, 4),
            (1, 0, 2, 2),
            (0, 1, 1, 2),
        ];
        let mut raw = Vec::new();
        for (x0, y0, dx, dy) in PASSES {
            if x0 >= w || y0 >= h {
                continue;
            }
            for y in (y0..h).step_by(dy) {
                raw.push(0); // filter type None
                raw.extend((x0..w).step_by(dx).map(|x| levels[y * w + x]));
            }
        }
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
        std::io::Write::write_all(&mut z, &raw).unwrap();
        let idat = z.finish().unwrap();
        let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
        let mut chunk = |kind: &[u8; 4], data: &[u8]| {
            out.extend((data.len() as u32).to_be_bytes());
            out.extend(kind);
            out.extend(data);
            let mut crc = flate2::Crc::new();
            crc.update(kind);
            crc.update(data);
            out.extend(crc.sum().to_be_bytes());
        };
        let mut ihdr = (w as u32).to_be_bytes().to_vec();
        ihdr.extend((h as u32).to_be_bytes());
        ihdr.extend([8, 0, 0, 0, 1]);
        chunk(b"IHDR", &ihdr);
        chunk(b"IDAT", &idat);
        chunk(b"IEND", &[]);
        out
    }

    #[test]
    fn interlaced_files_decode_and_their_frame_is_counted() {
        for (w, h) in [(1, 1), (3, 2), (9, 10), (17, 5)] {
            let levels: Vec<u8> = (0..w * h).map(|i| (i * 37 % 251) as u8).collect();
            let png = interlaced_grey8(w, h, &levels);
            let g = decode_grey8(&png, &Limits::default(), "t").unwrap();
            assert_eq!((g.width, g.height), (w, h));
            assert_eq!(g.data, levels, "{w}x{h}");
        }
        // 64x64: a 4096-byte deinterlaced frame beside the 4096-byte output. Each fits a
        // 4096-byte limit; the frame does not fit a smaller one, and is named.
        let levels = vec![9u8; 64 * 64];
        let png = interlaced_grey8(64, 64, &levels);
        assert!(decode_grey8(&png, &Limits::with_max_alloc(4096), "t").is_ok());
        let e = decode_with(&png, &Limits::with_max_alloc(4095), "t", "x", |v: u8| v).unwrap_err();
        assert!(e.message().contains("needs 4096 bytes"), "{e}");
        let mut limits = Limits::with_max_alloc(1 << 20);
        limits.max_width = 64;
        let e = decode_with(&png, &limits, "t", "f32 map", <f32 as From<u8>>::from).unwrap();
        assert_eq!(e.data.len(), 64 * 64);
    }

    #[test]
    fn rows_go_straight_into_the_output_type() {
        // An RGBA file of grey pixels: each 4-byte pixel becomes one output value, and the
        // output is the only whole-image buffer (checked at its own size).
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, 3, 2);
            enc.set_color(png::ColorType::Rgba);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().unwrap();
            let px: Vec<u8> = (0..6u8)
                .flat_map(|v| [v * 10, v * 10, v * 10, 255])
                .collect();
            wr.write_image_data(&px).unwrap();
        }
        let g = decode_with(&out, &Limits::with_max_alloc(24), "t", "f32", |v: u8| {
            f32::from(v) / 2.0
        })
        .unwrap();
        assert_eq!(g.data, vec![0.0, 5.0, 10.0, 15.0, 20.0, 25.0]);
        let e = decode_with(
            &out,
            &Limits::with_max_alloc(23),
            "t",
            "f32 map",
            |v: u8| f32::from(v),
        )
        .unwrap_err();
        assert_eq!(
            e.message(),
            "3x2x1 f32 map at 4 bytes per value needs 24 bytes, above the limit of 23 bytes"
        );
    }

    /// Every row as decoded, through `for_each_row`.
    fn rows_of(bytes: &[u8], transform: png::Transformations) -> Result<Vec<u8>> {
        let limits = Limits::default();
        guarded("t", || {
            let mut r = reader(bytes, &limits, "t", transform)?;
            let mut got = Vec::new();
            for_each_row(bytes, &mut r, &limits, "t", |row| {
                got.extend_from_slice(row);
                Ok(())
            })?;
            Ok(got)
        })
    }

    /// A PNG of the stored rows `raw`, every row filtered by `filter`, compressed by zlib (the
    /// fast compression stores data unfiltered where filtering does not pay).
    fn filtered(
        (w, h): (usize, usize),
        (color, depth): (png::ColorType, png::BitDepth),
        raw: &[u8],
        filter: png::Filter,
    ) -> Vec<u8> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, w as u32, h as u32);
        enc.set_color(color);
        enc.set_depth(depth);
        enc.set_compression(png::Compression::Balanced);
        enc.set_filter(filter);
        let mut wr = enc.write_header().unwrap();
        wr.write_image_data(raw).unwrap();
        wr.finish().unwrap();
        out
    }

    /// The filter type of each row of a PNG of `line`-byte rows (filter byte included).
    fn filters_of(bytes: &[u8], line: usize) -> Vec<u8> {
        let plain = crate::formats::image::tests::inflated(bytes);
        plain.chunks(line).map(|r| r[0]).collect()
    }

    /// The crate's error for `bytes` (read alone), as this module words it.
    fn crates_error(bytes: &[u8]) -> String {
        let mut dec = png::Decoder::new(Cursor::new(bytes));
        dec.set_transformations(png::Transformations::IDENTITY);
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        png_err("t", r.next_frame(&mut buf).unwrap_err())
            .message()
            .to_string()
    }

    /// The layouts png_rows unfilters itself: every filter alone and adaptive, sizes from a
    /// pixel to wider than a group of rows, each file's rows exactly the rows encoded, each
    /// taken by that path. Files it declines midway (a filter type 9 in a row, image data
    /// ending early) get the crate's error, the rows before handed over once.
    #[test]
    fn own_rows_are_the_stored_rows_and_refusals_the_crates() {
        use png::{BitDepth as B, ColorType as C, Filter as F};
        let layouts = [
            (C::Grayscale, B::Eight, 1),
            (C::GrayscaleAlpha, B::Eight, 2),
            (C::Grayscale, B::Sixteen, 2),
            (C::Rgb, B::Eight, 3),
            (C::Rgba, B::Eight, 4),
        ];
        let filters = [F::NoFilter, F::Sub, F::Up, F::Avg, F::Paeth, F::Adaptive];
        let mut checked = 0;
        let mut used = std::collections::BTreeSet::new();
        for (color, depth, bpp) in layouts {
            for (w, h) in [(1usize, 1usize), (3, 5), (37, 23), (130, 9)] {
                for filter in filters {
                    let seed = (w * 1000 + h * 10 + bpp) as u64;
                    let noise = crate::rng::test_values(seed, w * h * bpp, |v| (v % 4) as u8);
                    // Smooth rows with a little noise: compressible (the encoder stores
                    // incompressible data unfiltered), and adaptive filtering picks every type.
                    let raw: Vec<u8> = (0..w * h * bpp)
                        .map(|i| {
                            (((i % (w * bpp)) / 2 + i / (w * bpp)) as u8).wrapping_add(noise[i])
                        })
                        .collect();
                    let file = filtered((w, h), (color, depth), &raw, filter);
                    let what = format!("{color:?} {depth:?} {w}x{h} {filter:?}");
                    let types = filters_of(&file, w * bpp + 1);
                    if filter != F::Adaptive {
                        let by = types.iter().filter(|&&t| t == filter as u8).count();
                        assert!(by + 1 >= h, "{what}: {types:?}");
                    }
                    used.extend(types);
                    assert!(super::super::png_rows::idat_intact(&file), "{what}");
                    let own = super::super::png_rows::for_each_row(&file, (w, bpp), (w, h), |_| {
                        Ok::<(), ()>(())
                    });
                    assert!(
                        matches!(own, super::super::png_rows::Outcome::Done),
                        "{what}"
                    );
                    let got = rows_of(&file, png::Transformations::IDENTITY).unwrap();
                    assert_eq!(got, raw, "{what}");
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 5 * 4 * 6);
        assert_eq!(used.into_iter().collect::<Vec<_>>(), [0, 1, 2, 3, 4]);

        // Declined midway: a 37x23 16-bit grey file, Paeth, its stream re-written.
        let (w, h) = (37usize, 23usize);
        let raw: Vec<u8> = (0..w * h * 2).map(|i| (i % 74 + i / 74) as u8).collect();
        let file = filtered((w, h), (C::Grayscale, B::Sixteen), &raw, F::Paeth);
        let restream = |edit: &dyn Fn(&mut Vec<u8>)| {
            crate::formats::image::tests::restream(&file, |plain| edit(plain))
        };
        let line = w * 2 + 1;
        let bad_filter = restream(&|plain| plain[6 * line] = 9);
        let short = restream(&|plain| plain.truncate(10 * line + 5));
        for (bad, delivered) in [(&bad_filter, 4), (&short, 8)] {
            let mut seen = 0;
            let own = super::super::png_rows::for_each_row(bad, (w, 2), (w, h), |_| {
                seen += 1;
                Ok::<(), ()>(())
            });
            let declined = super::super::png_rows::Outcome::<()>::Declined { delivered };
            assert_eq!(format!("{own:?}"), format!("{declined:?}"));
            assert_eq!(seen, delivered);
            let err = rows_of(bad, png::Transformations::IDENTITY).unwrap_err();
            assert_eq!(err.message(), crates_error(bad));
        }
        // A handler's refusal ends the rows with its error, the refused row handed over again
        // by the crate (which would report deflate damage close below it first).
        let mut r = reader(
            &file,
            &Limits::default(),
            "t",
            png::Transformations::IDENTITY,
        )
        .unwrap();
        let mut n = 0;
        let sixth = &raw[5 * w * 2..6 * w * 2];
        let err = for_each_row(&file, &mut r, &Limits::default(), "t", |row| {
            n += 1;
            if row == sixth {
                return Err(Error::decode("t", "row 6"));
            }
            Ok(())
        })
        .unwrap_err();
        assert_eq!((err.message(), n), ("row 6", 7));
    }

    /// A codec's refusal of a row (a colour where grey levels are expected) yields to deflate
    /// damage close below it, as the crate reported it before `png_rows` (it holds rows back
    /// until it has inflated 32 KiB past them): from a review.
    #[test]
    fn a_refused_row_yields_to_deflate_damage_just_below_it() {
        let (w, h) = (100usize, 400usize);
        let line = 1 + 3 * w;
        let mut plain = vec![0u8; line * h];
        plain[60 * line + 1..60 * line + 4].copy_from_slice(&[1, 2, 3]);
        use crate::formats::image::tests::{deflated, with_stream};
        let mut stream = deflated(&plain[..133 * line], false);
        stream.extend([0xff; 16]);
        let file = encode_rows(
            (w, h),
            (png::ColorType::Rgb, png::BitDepth::Eight),
            &[0; 3 * 100 * 400],
            None,
            "t",
        )
        .unwrap();
        let bad = with_stream(&file, &stream);
        let err = decode_grey8(&bad, &Limits::default(), "t").unwrap_err();
        assert_eq!(err.message(), crates_error(&bad));
        assert!(err.message().contains("deflate"), "{}", err.message());
        // Without the damage, the row's colour is the error.
        let good = with_stream(&file, &deflated(&plain, true));
        let err = decode_grey8(&good, &Limits::default(), "t").unwrap_err();
        assert!(err.message().contains("(1, 2, 3)"), "{}", err.message());
    }

    /// What the crate alone makes of `bytes`: its rows, read as this module read them before
    /// png_rows (`next_row` to the end), or its error.
    fn crates_rows(bytes: &[u8]) -> std::result::Result<Vec<u8>, String> {
        let mut dec = png::Decoder::new(Cursor::new(bytes));
        dec.set_transformations(png::Transformations::IDENTITY);
        let mut r = dec
            .read_info()
            .map_err(|e| png_err("t", e).message().to_string())?;
        let mut got = Vec::new();
        while let Some(row) = r
            .next_row()
            .map_err(|e| png_err("t", e).message().to_string())?
        {
            got.extend_from_slice(row.data());
        }
        Ok(got)
    }

    /// After the last row the crate reads the rest of the image data's chunks (their checksums)
    /// but inflates no more: what it judged of the stream past the rows is what its read-ahead
    /// (up to 8 KiB) reached. These files (a stream that goes on past the rows, ends without its
    /// last block or checksum, a second stream or garbage after it, corrupt right after the
    /// rows or after 3000 more bytes) get the crate's verdict on the whole-image path too.
    #[test]
    fn what_follows_the_last_row_is_judged_as_the_crate_judges_it() {
        for (w, h) in [(37usize, 23usize), (300, 100), (1000, 61)] {
            trailing_cases((w, h));
        }
    }

    fn trailing_cases((w, h): (usize, usize)) {
        use png::{BitDepth as B, ColorType as C, Filter as F};
        let raw: Vec<u8> = (0..w * h * 3)
            .map(|i| (i % 111 / 3 + i / 111) as u8)
            .collect();
        let file = filtered((w, h), (C::Rgb, B::Eight), &raw, F::Paeth);
        use crate::formats::image::tests::{deflated as deflate, inflated, with_stream};
        let plain = inflated(&file);
        let mut extra = plain.clone();
        extra.extend(std::iter::repeat_n(7u8, 3000));
        let whole = deflate(&plain, true);
        let cases: Vec<(&str, Vec<u8>)> = vec![
            ("as written", whole.clone()),
            ("rows of data past the image", deflate(&extra, true)),
            ("no last block", deflate(&plain, false)),
            ("no checksum", whole[..whole.len() - 4].to_vec()),
            ("a bad checksum", {
                let mut z = whole.clone();
                *z.last_mut().unwrap() ^= 1;
                z
            }),
            (
                "a second stream after it",
                [whole.clone(), whole.clone()].concat(),
            ),
            ("garbage after it", [whole.clone(), vec![0xff; 40]].concat()),
            (
                "corrupt after the rows",
                [deflate(&plain, false), vec![0xff; 40]].concat(),
            ),
            (
                "corrupt after more data",
                [deflate(&extra, false), vec![0xfe; 9]].concat(),
            ),
        ];
        for (what, z) in cases {
            let bytes = with_stream(&file, &z);
            let ours = rows_of(&bytes, png::Transformations::IDENTITY)
                .map_err(|e| e.message().to_string());
            assert_eq!(ours, crates_rows(&bytes), "{w}x{h}: {what}");
        }
    }

    #[test]
    fn one_bit_masks_round_trip_at_every_row_padding() {
        for w in 1..=19 {
            let h = 3;
            let data = crate::rng::test_values(w as u64, w * h, |s| s.is_multiple_of(3));
            let png = encode_bits(w, h, bytemuck::cast_slice(&data), "test").unwrap();
            let grey = decode_grey8(&png, &Limits::default(), "test").unwrap();
            let back: Vec<bool> = grey.data.iter().map(|&v| v == 255).collect();
            assert!(grey.data.iter().all(|&v| v == 0 || v == 255));
            assert_eq!(back, data, "width {w}");
        }
    }
}
