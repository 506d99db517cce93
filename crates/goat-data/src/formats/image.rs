//! Colour and grey images (PNG 8/16-bit, JPEG, PPM/PGM) through the `image` crate, with our
//! [`Limits`] applied before decoding.

use std::io::Cursor;

pub use ::image::DynamicImage;
use ::image::{ImageFormat, ImageReader};

use crate::error::{Error, Result};
use crate::limits::Limits;

const CTX: &str = "image";

/// Output encodings for [`encode`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageEncoding {
    /// Lossless PNG (8 or 16 bit, as the image is).
    Png,
    /// JPEG at quality 95 (8-bit only).
    Jpeg,
    /// Binary PPM (colour) or PGM (grey).
    Pnm,
}

/// The width and height an image's header declares (format guessed from the bytes), read
/// from `r` without decoding any pixel.
pub(crate) fn header_size_of<R: std::io::BufRead + std::io::Seek>(r: R) -> Result<(u32, u32)> {
    ImageReader::new(r)
        .with_guessed_format()
        .map_err(|e| Error::decode(CTX, format!("unreadable image header: {e}")))?
        .into_dimensions()
        .map_err(|e| Error::decode(CTX, format!("unreadable image header: {e}")))
}

/// The width and height an in-memory image's header declares, without decoding any pixel.
pub fn header_size(bytes: &[u8]) -> Result<(u32, u32)> {
    header_size_of(Cursor::new(bytes))
}

/// Refuses a stereo pair whose views differ in size: "left image is WxH but the right one
/// (RIGHT) is WxH", naming the left file, with the sizes as data.
pub fn check_pair_size(
    context: &'static str,
    (left, l): (&std::path::Path, (usize, usize)),
    (right, r): (&std::path::Path, (usize, usize)),
) -> Result<()> {
    same_size(context, left, l, r, || {
        format!(
            "left image is {}x{} but the right one ({}) is {}x{}",
            l.0,
            l.1,
            right.display(),
            r.0,
            r.1
        )
    })
}

/// Refuses a file of a frame whose size is not the frame's: "is WxH but REFERENCE is WxH",
/// naming the file, with the sizes as data (`want` expected, `got` found).
pub fn check_size(
    context: &'static str,
    (path, got): (&std::path::Path, (usize, usize)),
    reference: &str,
    want: (usize, usize),
) -> Result<()> {
    same_size(context, path, want, got, || {
        format!(
            "is {}x{} but {reference} is {}x{}",
            got.0, got.1, want.0, want.1
        )
    })
}

/// Refuses sizes `want` (expected) and `got` (found) that differ: a size-mismatch error at
/// `path` with `message()`, the sizes as data.
fn same_size(
    context: &'static str,
    path: &std::path::Path,
    want: (usize, usize),
    got: (usize, usize),
    message: impl FnOnce() -> String,
) -> Result<()> {
    if got == want {
        return Ok(());
    }
    Err(Error::size_mismatch(context, message(), want, got).at(path))
}

/// Decodes an image, guessing its format from the bytes.
///
/// The header is read first; its dimensions and the decoded buffer (at the real bytes per pixel
/// of its colour type) are checked against `limits`, so a refusal is ours and names the
/// dimensions. The `image` crate's own limit (`max_alloc`, for its decoders' internal buffers)
/// is set from `limits` too; its refusals are reported with the dimensions.
pub fn decode(bytes: &[u8], limits: &Limits) -> Result<DynamicImage> {
    // The decoders are not hardened against every hostile file: a panic inside one must come
    // out as an error, never abort a batch run.
    std::panic::catch_unwind(|| decode_unguarded(bytes, limits)).unwrap_or_else(|_| {
        Err(Error::decode(
            CTX,
            "the image decoder panicked on malformed data",
        ))
    })
}

fn decode_unguarded(bytes: &[u8], limits: &Limits) -> Result<DynamicImage> {
    use ::image::ImageDecoder;
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        super::png_io::check_chunks(bytes, CTX)?;
    }
    let mut reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| Error::decode(CTX, e.to_string()))?;
    if reader.format().is_none() {
        let head: String = bytes.iter().take(8).map(|b| format!("{b:02x}")).collect();
        return Err(Error::decode(
            CTX,
            format!(
                "unknown image format (first bytes {head}, {} bytes)",
                bytes.len()
            ),
        ));
    }
    let mut l = ::image::Limits::no_limits();
    l.max_alloc = Some(limits.max_alloc);
    reader.limits(l);
    let decoder = reader.into_decoder().map_err(|e| image_err(e, None))?;
    let (w, h) = decoder.dimensions();
    let color = decoder.color_type();
    let channels = u64::from(color.channel_count());
    let what = format!("{color:?} image");
    limits.check_buffer(
        CTX,
        &what,
        u64::from(w),
        u64::from(h),
        channels,
        u64::from(color.bytes_per_pixel()) / channels.max(1),
    )?;
    DynamicImage::from_decoder(decoder).map_err(|e| image_err(e, Some((w, h, color))))
}

/// Decodes an image as 8-bit RGB (what the stereo tools feed a network), checking the
/// conversion's buffer (3 bytes per pixel) against `limits` before making it; an 8-bit RGB file
/// is not copied.
pub fn decode_rgb8(bytes: &[u8], limits: &Limits) -> Result<::image::RgbImage> {
    // An 8-bit RGB or RGBA PNG is unfiltered by formats::png_rows (four rows at once): the
    // same pixels and, where it declines, the `image` crate's decode and its error.
    let png = std::panic::catch_unwind(|| png_window(bytes, limits, None)).unwrap_or(None);
    if let Some(img) = png {
        return Ok(img);
    }
    let img = decode(bytes, limits)?;
    if let DynamicImage::ImageRgb8(rgb) = img {
        return Ok(rgb);
    }
    let what = format!("8-bit RGB conversion of a {:?} image", img.color());
    limits.check_buffer(
        CTX,
        &what,
        u64::from(img.width()),
        u64::from(img.height()),
        3,
        1,
    )?;
    Ok(img.to_rgb8())
}

/// [`decode_rgb8`] of the window `win` of the image, decoding no more than it needs: of an
/// 8-bit (after palette and low-depth expansion) non-interlaced PNG, the rows down to the
/// window's last, converting only the window's pixels; anything else decoded whole and cropped.
/// The same pixels as the whole image cropped. The rows below the window are not inflated:
/// their chunks' checksums and the file's chunk structure are checked first (a file with a bad
/// checksum, a truncated or missing `IDAT`, goes the whole way and gets its error), not their
/// deflate data.
pub fn decode_rgb8_window(
    bytes: &[u8],
    limits: &Limits,
    win: crate::augment::CropWindow,
) -> Result<::image::RgbImage> {
    let png = std::panic::catch_unwind(|| png_window(bytes, limits, Some(win))).unwrap_or(None);
    if let Some(img) = png {
        return Ok(img);
    }
    let img = decode_rgb8(bytes, limits)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    if win.x0 + win.width > w || win.y0 + win.height > h {
        return Err(Error::config(
            CTX,
            format!(
                "crop {}x{} at ({}, {}) is outside the {w}x{h} image",
                win.height, win.width, win.x0, win.y0
            ),
        ));
    }
    Ok(crate::augment::geometry::crop_image(
        &img, win.x0, win.y0, win.width, win.height,
    ))
}

/// The window of a PNG [`decode_rgb8_window`] decodes row by row, read as the `image` crate
/// reads it (the `png` crate with `EXPAND`, the same limits); `None` for anything else, and
/// on any error (the whole decode reports it). Without a window, the whole image of an 8-bit
/// RGB or RGBA PNG through formats::png_rows only ([`decode_rgb8`]), `None` for the rest.
fn png_window(
    bytes: &[u8],
    limits: &Limits,
    win: Option<crate::augment::CropWindow>,
) -> Option<::image::RgbImage> {
    use png::ColorType as C;
    if !bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        return None;
    }
    super::png_io::check_chunks(bytes, CTX).ok()?;
    let budget = usize::try_from(limits.max_alloc).unwrap_or(usize::MAX);
    let mut dec = png::Decoder::new_with_limits(Cursor::new(bytes), png::Limits { bytes: budget });
    dec.set_ignore_text_chunk(false);
    dec.set_transformations(png::Transformations::EXPAND);
    let mut r = dec.read_info().ok()?;
    let (color, depth) = r.output_color_type();
    let (w, h) = (r.info().width, r.info().height);
    if r.info().interlaced || depth != png::BitDepth::Eight {
        return None;
    }
    let channels = color.samples();
    // The checks of the whole decode: its buffer, and the RGB conversion's.
    limits
        .check_buffer(CTX, "", w.into(), h.into(), channels as u64, 1)
        .ok()?;
    limits
        .check_buffer(CTX, "", w.into(), h.into(), 3, 1)
        .ok()?;
    let whole = crate::augment::CropWindow {
        x0: 0,
        y0: 0,
        width: w as usize,
        height: h as usize,
    };
    let (win, crate_rows) = win.map_or((whole, false), |win| (win, true));
    let (x0, cw) = (win.x0, win.width);
    if x0 + cw > w as usize || win.y0 + win.height > h as usize {
        return None;
    }
    // 8-bit RGB and RGBA are unfiltered here, several rows at once and only the window's
    // columns (formats::png_rows); the crate reads anything that path turns down.
    let bpp = match (r.info().color_type, r.info().bit_depth) {
        (C::Rgb, png::BitDepth::Eight) => Some(3),
        (C::Rgba, png::BitDepth::Eight) => Some(4),
        _ => None,
    };
    // Both paths stop short of what the whole decode checks unless the image data's chunks are
    // whole: their checksums, walked only for a file one of them takes.
    if (bpp.is_none() && !crate_rows) || !super::png_rows::idat_intact(bytes) {
        return None;
    }
    let rows = bpp.and_then(|bpp| {
        let at = (x0, win.y0);
        super::png_rows::rgb_window(bytes, (w as usize, bpp), at, (cw, win.height))
    });
    if let Some(px) = rows {
        return ::image::RgbImage::from_raw(cw as u32, win.height as u32, px);
    }
    if !crate_rows {
        return None;
    }
    let mut out = Vec::with_capacity(cw * win.height * 3);
    let mut row = vec![0u8; r.output_line_size(w)?];
    for y in 0..win.y0 + win.height {
        r.read_row(&mut row).ok()??;
        if y < win.y0 {
            continue;
        }
        let px = &row[x0 * channels..(x0 + cw) * channels];
        match color {
            C::Rgb => out.extend_from_slice(px),
            C::Rgba => px
                .chunks_exact(4)
                .for_each(|p| out.extend_from_slice(&p[..3])),
            C::Grayscale => px.iter().for_each(|&g| out.extend_from_slice(&[g; 3])),
            C::GrayscaleAlpha => px
                .chunks_exact(2)
                .for_each(|p| out.extend_from_slice(&[p[0]; 3])),
            C::Indexed => return None,
        }
    }
    ::image::RgbImage::from_raw(cw as u32, win.height as u32, out)
}

fn image_err(e: ::image::ImageError, at: Option<(u32, u32, ::image::ColorType)>) -> Error {
    let dims = at.map_or_else(String::new, |(w, h, c)| format!("{w}x{h} {c:?} image: "));
    match e {
        ::image::ImageError::Limits(e) => Error::limit(CTX, format!("{dims}{e}")),
        e => Error::decode(CTX, format!("{dims}{e}")),
    }
}

/// Encodes an image.
pub fn encode(img: &DynamicImage, encoding: ImageEncoding) -> Result<Vec<u8>> {
    let mut out = Cursor::new(Vec::new());
    let res = match encoding {
        ImageEncoding::Png => img.write_to(&mut out, ImageFormat::Png),
        ImageEncoding::Pnm => img.write_to(&mut out, ImageFormat::Pnm),
        ImageEncoding::Jpeg => {
            let rgb = img.to_rgb8();
            let enc = ::image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 95);
            rgb.write_with_encoder(enc)
        }
    };
    res.map_err(|e| Error::encode(CTX, e.to_string()))?;
    Ok(out.into_inner())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use ::image::{ImageBuffer, Luma, Rgb};

    /// A PNG of `w x h` pseudo-random pixels of `color` and `depth` (palette files with a
    /// 16-entry palette, `trns` adds a transparency chunk), every row filter in turn.
    fn png_of(
        size: (u32, u32),
        color: png::ColorType,
        depth: png::BitDepth,
        trns: bool,
        seed: u64,
    ) -> Vec<u8> {
        png_filtered(size, color, depth, trns, seed, png::Filter::Adaptive)
    }

    /// [`png_of`] with every row filtered by `filter`.
    fn png_filtered(
        (w, h): (u32, u32),
        color: png::ColorType,
        depth: png::BitDepth,
        trns: bool,
        seed: u64,
        filter: png::Filter,
    ) -> Vec<u8> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(color);
        enc.set_depth(depth);
        enc.set_filter(filter);
        let bits = depth as usize;
        if color == png::ColorType::Indexed {
            enc.set_palette(
                (0..16 * 3)
                    .map(|i| (i * 37 % 256) as u8)
                    .collect::<Vec<_>>(),
            );
        }
        if trns {
            enc.set_trns(match color {
                png::ColorType::Indexed => vec![0, 128, 255],
                png::ColorType::Rgb => vec![0, 7, 0, 9, 0, 11],
                _ => vec![0, 5],
            });
        }
        let mut x = seed;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 33) as u8
        };
        let line = (w as usize * color.samples() * bits).div_ceil(8);
        // Smooth rows with noise, so every filter type gets picked somewhere.
        let data: Vec<u8> = (0..line * h as usize)
            .map(|i| {
                let v = (i % line) as u8 / 3 + next() % 8;
                if color == png::ColorType::Indexed && bits == 8 {
                    v % 16
                } else {
                    v
                }
            })
            .collect();
        let mut wr = enc.write_header().unwrap();
        wr.write_image_data(&data).unwrap();
        wr.finish().unwrap();
        out
    }

    /// The `image` crate's whole decode as RGB: the reference the faster paths are held to.
    fn crate_rgb8(bytes: &[u8]) -> ::image::RgbImage {
        decode(bytes, &Limits::default()).unwrap().to_rgb8()
    }

    /// `bytes` with each chunk's data replaced by `f(kind, data)` and its checksum recomputed
    /// (where `crc` says; otherwise the old one is kept).
    pub(crate) fn rechunk(
        bytes: &[u8],
        crc: bool,
        mut f: impl FnMut(&[u8], Vec<u8>) -> Vec<u8>,
    ) -> Vec<u8> {
        let mut out = bytes[..8].to_vec();
        let mut p = &bytes[8..];
        while p.len() >= 12 {
            let len = u32::from_be_bytes(p[..4].try_into().unwrap()) as usize;
            let kind = &p[4..8];
            let data = f(kind, p[8..8 + len].to_vec());
            out.extend((data.len() as u32).to_be_bytes());
            out.extend(kind);
            out.extend(&data);
            let mut c = flate2::Crc::new();
            c.update(kind);
            c.update(&data);
            out.extend(if crc {
                c.sum().to_be_bytes()
            } else {
                p[8 + len..12 + len].try_into().unwrap()
            });
            p = &p[12 + len..];
        }
        out
    }

    /// The inflated image data of `bytes` (its `IDAT` chunks' data joined, one zlib stream).
    pub(crate) fn inflated(bytes: &[u8]) -> Vec<u8> {
        let mut data = Vec::new();
        rechunk(bytes, true, |kind, d| {
            if kind == b"IDAT" {
                data.extend_from_slice(&d);
            }
            d
        });
        let mut plain = Vec::new();
        std::io::Read::read_to_end(&mut flate2::read::ZlibDecoder::new(&data[..]), &mut plain)
            .unwrap();
        plain
    }

    /// `data` as a zlib stream; without `finish`, flushed but with no last block or checksum.
    pub(crate) fn deflated(data: &[u8], finish: bool) -> Vec<u8> {
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        std::io::Write::write_all(&mut z, data).unwrap();
        if finish {
            z.finish().unwrap()
        } else {
            std::io::Write::flush(&mut z).unwrap();
            z.get_ref().clone()
        }
    }

    /// `bytes` (with one `IDAT` chunk) with its image data replaced by the stream `z`.
    pub(crate) fn with_stream(bytes: &[u8], z: &[u8]) -> Vec<u8> {
        rechunk(
            bytes,
            true,
            |kind, d| if kind == b"IDAT" { z.to_vec() } else { d },
        )
    }

    /// `bytes` (with one `IDAT` chunk) with its inflated image data changed by `edit` and
    /// deflated again.
    pub(crate) fn restream(bytes: &[u8], edit: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
        let mut plain = inflated(bytes);
        edit(&mut plain);
        with_stream(bytes, &deflated(&plain, true))
    }

    /// One chunk: length, `kind`, `data` and its checksum.
    fn rechunk_one(kind: &[u8; 4], data: &[u8]) -> Vec<u8> {
        let mut out = (data.len() as u32).to_be_bytes().to_vec();
        out.extend(kind);
        out.extend(data);
        let mut c = flate2::Crc::new();
        c.update(kind);
        c.update(data);
        out.extend(c.sum().to_be_bytes());
        out
    }

    fn window(x0: usize, y0: usize, width: usize, height: usize) -> crate::augment::CropWindow {
        crate::augment::CropWindow {
            x0,
            y0,
            width,
            height,
        }
    }

    /// The rows formats::png_rows unfilters itself (8-bit RGB and RGBA, with and without
    /// tRNS): every filter alone and adaptive, sizes from one pixel to wider than a group of
    /// rows, windows at every edge, image data in one chunk or split into several; each the
    /// whole decode cropped, and each taken by that path.
    #[test]
    fn own_unfiltering_equals_the_whole_decode_for_every_filter() {
        use png::{BitDepth as B, ColorType as C, Filter as F};
        let limits = Limits::default();
        let filters = [F::NoFilter, F::Sub, F::Up, F::Avg, F::Paeth, F::Adaptive];
        let layouts = [(C::Rgb, false), (C::Rgb, true), (C::Rgba, false)];
        let mut checked = 0;
        for (w, h) in [(1u32, 1u32), (2, 9), (37, 23), (130, 11)] {
            let (w_, h_) = (w as usize, h as usize);
            let windows = [
                window(0, 0, w_, h_),
                window(0, 0, 1, 1),
                window(w_ - 1, h_ - 1, 1, 1),
                window(w_ / 3, h_ / 4, w_ - w_ / 3, h_ - h_ / 4),
                window(0, h_ / 2, w_.div_ceil(2), h_ - h_ / 2),
            ];
            for (f, filter) in filters.into_iter().enumerate() {
                for (l, (color, trns)) in layouts.into_iter().enumerate() {
                    let seed = (w * 100 + h) as u64 * 100 + f as u64 * 10 + l as u64;
                    let file = png_filtered((w, h), color, B::Eight, trns, seed, filter);
                    let split = split_idat(&file, 3);
                    let whole = crate_rgb8(&file);
                    for bytes in [&file, &split] {
                        // The whole image: formats::png_rows, the crate's pixels.
                        assert!(png_window(bytes, &limits, None).is_some());
                        assert_eq!(decode_rgb8(bytes, &limits).unwrap(), whole);
                        for win in windows {
                            let (x, y) = (win.x0, win.y0);
                            let want = crate::augment::geometry::crop_image(
                                &whole, x, y, win.width, win.height,
                            );
                            let bpp = color.samples();
                            let own = crate::formats::png_rows::rgb_window(
                                bytes,
                                (w_, bpp),
                                (x, y),
                                (win.width, win.height),
                            );
                            let what = format!("{w}x{h} {filter:?} {color:?} {trns} {win:?}");
                            assert_eq!(own.as_deref(), Some(want.as_raw().as_slice()), "{what}");
                            let got = decode_rgb8_window(bytes, &limits, win).unwrap();
                            assert_eq!(got, want, "{what}");
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert_eq!(checked, 4 * 6 * 3 * 2 * 5);
    }

    /// `bytes` with its one `IDAT` chunk split into `parts` chunks.
    fn split_idat(bytes: &[u8], parts: usize) -> Vec<u8> {
        let mut out = bytes[..8].to_vec();
        let mut p = &bytes[8..];
        while p.len() >= 12 {
            let len = u32::from_be_bytes(p[..4].try_into().unwrap()) as usize;
            let kind: [u8; 4] = p[4..8].try_into().unwrap();
            let data = &p[8..8 + len];
            if &kind == b"IDAT" {
                for part in data.chunks(len.div_ceil(parts).max(1)) {
                    out.extend(rechunk_one(b"IDAT", part));
                }
            } else {
                out.extend(&p[..12 + len]);
            }
            p = &p[12 + len..];
        }
        out
    }

    #[test]
    fn a_window_decodes_to_the_whole_image_cropped_in_every_layout() {
        use png::{BitDepth as B, ColorType as C};
        let limits = Limits::default();
        let (w, h) = (37u32, 23u32);
        let windows = [
            window(0, 0, 37, 23),
            window(0, 0, 1, 1),
            window(36, 22, 1, 1),
            window(5, 3, 20, 9),
            window(11, 0, 26, 23),
            window(0, 17, 37, 6),
        ];
        let layouts = [
            (C::Grayscale, B::One, false),
            (C::Grayscale, B::Two, false),
            (C::Grayscale, B::Four, false),
            (C::Grayscale, B::Eight, false),
            (C::Grayscale, B::Eight, true),
            (C::Grayscale, B::Sixteen, false),
            (C::GrayscaleAlpha, B::Eight, false),
            (C::GrayscaleAlpha, B::Sixteen, false),
            (C::Rgb, B::Eight, false),
            (C::Rgb, B::Eight, true),
            (C::Rgb, B::Sixteen, false),
            (C::Rgba, B::Eight, false),
            (C::Rgba, B::Sixteen, false),
            (C::Indexed, B::Four, false),
            (C::Indexed, B::Eight, false),
            (C::Indexed, B::Eight, true),
        ];
        let mut rowwise = 0;
        for (i, (color, depth, trns)) in layouts.into_iter().enumerate() {
            let file = png_of((w, h), color, depth, trns, i as u64);
            let whole = crate_rgb8(&file);
            for win in windows {
                let got = decode_rgb8_window(&file, &limits, win).unwrap();
                let want = crate::augment::geometry::crop_image(
                    &whole, win.x0, win.y0, win.width, win.height,
                );
                assert_eq!(got, want, "{color:?} {depth:?} trns {trns} {win:?}");
            }
            // Every layout but 16-bit goes row by row.
            let fast = png_window(&file, &limits, Some(windows[3])).is_some();
            assert_eq!(fast, depth != B::Sixteen, "{color:?} {depth:?}");
            rowwise += usize::from(fast);
        }
        assert_eq!(rowwise, 12);
        // Interlaced files, PPM and a window outside the image: the whole decode, cropped.
        let levels: Vec<u8> = (0..35u8).map(|v| v * 7).collect();
        let interlaced = crate::formats::png_io::tests::interlaced_grey8(7, 5, &levels);
        assert!(png_window(&interlaced, &limits, Some(window(1, 1, 3, 2))).is_none());
        let got = decode_rgb8_window(&interlaced, &limits, window(1, 1, 3, 2)).unwrap();
        assert_eq!(got.get_pixel(0, 0).0, [levels[8]; 3]);
        let rgb = ImageBuffer::from_fn(5, 3, |x, y| Rgb([x as u8 * 40, y as u8 * 70, 9]));
        let ppm = encode(&DynamicImage::ImageRgb8(rgb.clone()), ImageEncoding::Pnm).unwrap();
        let got = decode_rgb8_window(&ppm, &limits, window(2, 1, 3, 2)).unwrap();
        assert_eq!(got, crate::augment::geometry::crop_image(&rgb, 2, 1, 3, 2));
        assert!(decode_rgb8_window(&ppm, &limits, window(3, 0, 3, 1)).is_err());
    }

    #[test]
    fn a_window_refuses_what_the_whole_decode_refuses_but_bad_deflate_below_it() {
        let limits = Limits::default();
        let file = png_of(
            (40, 30),
            png::ColorType::Rgb,
            png::BitDepth::Eight,
            false,
            1,
        );
        let top = window(0, 0, 40, 2);
        assert!(png_window(&file, &limits, Some(top)).is_some());
        // A wrong checksum of the image data, anywhere in it: refused as the decoder does.
        let bad_crc = rechunk(&file, false, |kind, mut data| {
            if kind == b"IDAT" {
                *data.last_mut().unwrap() ^= 1;
            }
            data
        });
        assert!(decode_rgb8(&bad_crc, &limits).is_err());
        let err = decode_rgb8_window(&bad_crc, &limits, top).unwrap_err();
        assert_eq!(
            err.to_string(),
            decode_rgb8(&bad_crc, &limits).unwrap_err().to_string()
        );
        // Cut inside the image data, or no chunk after it.
        let idat_end = file.len() - 12;
        for cut in [file.len() / 2, idat_end, idat_end + 4] {
            assert!(
                decode_rgb8_window(&file[..cut], &limits, top).is_err(),
                "{cut}"
            );
        }
        // Image data that ends early, with valid checksums: the rows it holds decode in a
        // window, the whole image does not (the deflate data below a window is not decoded).
        let short = restream(&file, |raw| raw.truncate(raw.len() / 2));
        assert!(decode_rgb8(&short, &limits).is_err());
        // The image data split by another chunk: the whole decode reads the first run only
        // and refuses it (too little data), and so does a window, whatever the second run holds.
        let mut split = Vec::new();
        let mut first = true;
        let _ = rechunk(&file, true, |kind, data| {
            if kind == b"IDAT" && first {
                first = false;
                let half = data.len() / 2;
                split.push((*b"IDAT", data[..half].to_vec()));
                split.push((*b"tEXt", b"a\0b".to_vec()));
                split.push((*b"IDAT", data[half..].to_vec()));
            } else {
                split.push((kind.try_into().unwrap(), data.clone()));
            }
            data
        });
        let mut parted = file[..8].to_vec();
        for (kind, data) in &split {
            parted.extend(rechunk_one(kind, data));
        }
        assert!(decode_rgb8(&parted, &limits).is_err());
        assert!(!super::super::png_rows::idat_intact(&parted));
        assert!(decode_rgb8_window(&parted, &limits, top).is_err());
        let whole = crate_rgb8(&file);
        let got = decode_rgb8_window(&short, &limits, top).unwrap();
        assert_eq!(
            got,
            crate::augment::geometry::crop_image(&whole, 0, 0, 40, 2)
        );
        assert!(decode_rgb8_window(&short, &limits, window(0, 20, 40, 10)).is_err());
    }

    #[test]
    fn png_8_and_16_bit_and_ppm_round_trip_exactly() {
        let rgb = ImageBuffer::from_fn(5, 3, |x, y| Rgb([x as u8 * 40, y as u8 * 70, 9]));
        let img = DynamicImage::ImageRgb8(rgb);
        for enc in [ImageEncoding::Png, ImageEncoding::Pnm] {
            let back = decode(&encode(&img, enc).unwrap(), &Limits::default()).unwrap();
            assert_eq!(back, img);
        }
        let g16 = ImageBuffer::from_fn(4, 4, |x, y| Luma([(x * 16000 + y) as u16]));
        let img = DynamicImage::ImageLuma16(g16);
        let back = decode(
            &encode(&img, ImageEncoding::Png).unwrap(),
            &Limits::default(),
        )
        .unwrap();
        assert_eq!(back, img);
    }

    #[test]
    fn jpeg_decodes_and_limits_apply() {
        let rgb = ImageBuffer::from_fn(32, 16, |x, _| Rgb([x as u8 * 8, 128, 64]));
        let bytes = encode(&DynamicImage::ImageRgb8(rgb), ImageEncoding::Jpeg).unwrap();
        let back = decode(&bytes, &Limits::default()).unwrap();
        assert_eq!((back.width(), back.height()), (32, 16));
        let tight = Limits {
            max_width: 8,
            ..Default::default()
        };
        assert_eq!(
            decode(&bytes, &tight).unwrap_err().kind(),
            crate::ErrorKind::Limit
        );
        assert!(decode(b"garbage", &Limits::default()).is_err());
    }
}
