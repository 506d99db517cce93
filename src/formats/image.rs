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

/// Decodes an image, guessing its format from the bytes.
pub fn decode(bytes: &[u8], limits: &Limits) -> Result<DynamicImage> {
    let mut reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| Error::decode(CTX, e.to_string()))?;
    if reader.format().is_none() {
        return Err(Error::decode(CTX, "unknown image format"));
    }
    let mut l = ::image::Limits::default();
    l.max_image_width = Some(limits.max_width);
    l.max_image_height = Some(limits.max_height);
    l.max_alloc = Some(limits.max_alloc);
    reader.limits(l);
    reader.decode().map_err(|e| match e {
        ::image::ImageError::Limits(e) => Error::limit(CTX, e.to_string()),
        e => Error::decode(CTX, e.to_string()),
    })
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
