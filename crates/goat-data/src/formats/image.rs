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
mod tests {
    use super::*;
    use ::image::{ImageBuffer, Luma, Rgb};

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
