//! Downsampling by an integer factor exactly as PyTorch's `F.interpolate` does it, for GOAT's
//! Middlebury resolutions (`docs/goat.md`, "Middlebury half resolution (make_mid)").
//!
//! GOAT makes half-size Middlebury with `F.interpolate(img, scale_factor=1/2, mode='bilinear',
//! align_corners=False)` for images and `F.interpolate(disp, scale_factor=1/2, mode='nearest') *
//! 0.5` for disparities, NaN and inf then set to 0. With a scale factor given (and
//! `recompute_scale_factor` unset) PyTorch sizes the output `floor(n · s)` and maps output pixel
//! `i` to source coordinate `(i + 0.5) / s − 0.5` (bilinear, clamped at 0) or `floor(i / s)`
//! (nearest), clamped to the last pixel. For `s = 1/k` with `k` = 2 or 4 every bilinear weight
//! is exactly 0.5, so the float results are exact; the recipe keeps them as floats, and an
//! 8-bit PNG needs one more step, which is ours: round to nearest, ties to even (NumPy's
//! `rint`), clamped to 0–255.

use image::RgbImage;

use crate::disparity::DisparityMap;
use crate::error::{Error, Result};

/// The output length of `n` pixels downsampled by `k` (`floor(n / k)`); an error when that is 0.
fn out_len(n: usize, k: usize, what: &str) -> Result<usize> {
    let m = n / k;
    if m == 0 || k == 0 {
        return Err(Error::config(
            "resample",
            format!("a {what} of {n} pixels cannot be downsampled by {k}"),
        ));
    }
    Ok(m)
}

/// Source pixels and the weight of the second one for output pixel `i` (bilinear,
/// `align_corners=False`, source clamped at 0 and at the last pixel).
fn taps(i: usize, k: usize, n: usize) -> (usize, usize, f32) {
    let src = ((i as f32 + 0.5) * k as f32 - 0.5).max(0.0);
    let i0 = (src.floor() as usize).min(n - 1);
    let i1 = (i0 + 1).min(n - 1);
    (i0, i1, src - i0 as f32)
}

/// The bilinear downsample of `img` by `k` as float values, row-major RGB (PyTorch's
/// `upsample_bilinear2d` arithmetic: `h0·(w0·a + w1·b) + h1·(w0·c + w1·d)` in f32).
pub fn bilinear_f32(img: &RgbImage, k: usize) -> Result<(usize, usize, Vec<f32>)> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let (ow, oh) = (out_len(w, k, "width")?, out_len(h, k, "height")?);
    let px = img.as_raw();
    let at = |x: usize, y: usize, c: usize| f32::from(px[(y * w + x) * 3 + c]);
    let cols: Vec<(usize, usize, f32)> = (0..ow).map(|x| taps(x, k, w)).collect();
    let mut out = Vec::with_capacity(ow * oh * 3);
    for y in 0..oh {
        let (y0, y1, h1) = taps(y, k, h);
        let h0 = 1.0 - h1;
        for &(x0, x1, w1) in &cols {
            let w0 = 1.0 - w1;
            for c in 0..3 {
                let top = w0 * at(x0, y0, c) + w1 * at(x1, y0, c);
                let bottom = w0 * at(x0, y1, c) + w1 * at(x1, y1, c);
                out.push(h0 * top + h1 * bottom);
            }
        }
    }
    Ok((ow, oh, out))
}

/// [`bilinear_f32`] as an 8-bit image: rounded to nearest, ties to even, clamped.
pub fn bilinear_rgb8(img: &RgbImage, k: usize) -> Result<RgbImage> {
    let (ow, oh, v) = bilinear_f32(img, k)?;
    let bytes = v
        .iter()
        .map(|&x| x.round_ties_even().clamp(0.0, 255.0) as u8)
        .collect();
    Ok(RgbImage::from_raw(ow as u32, oh as u32, bytes).expect("sized"))
}

/// GOAT's disparity downsample by `k`: nearest (`floor(i · k)`), values divided by `k`, and
/// every pixel without ground truth (NaN, inf: [`DisparityMap::INVALID`]) set to 0 as GOAT
/// does, so the written map holds 0 where it has no ground truth.
pub fn nearest_disparity(d: &DisparityMap, k: usize) -> Result<DisparityMap> {
    let (w, h) = (d.width(), d.height());
    let (ow, oh) = (out_len(w, k, "width")?, out_len(h, k, "height")?);
    let mut out = Vec::with_capacity(ow * oh);
    for y in 0..oh {
        let row = d.row((y * k).min(h - 1));
        for x in 0..ow {
            let v = row[(x * k).min(w - 1)];
            out.push(if v.is_finite() { v / k as f32 } else { 0.0 });
        }
    }
    DisparityMap::new(ow, oh, out)
}

/// A disparity map with GOAT's treatment of missing ground truth: NaN and inf set to 0 (the
/// recipe at factor 1).
pub fn zero_invalid(d: &DisparityMap) -> Result<DisparityMap> {
    let v = d
        .data()
        .iter()
        .map(|&x| if x.is_finite() { x } else { 0.0 })
        .collect();
    DisparityMap::new(d.width(), d.height(), v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_size_is_the_mean_of_each_two_by_two_block() {
        // 5x3: the output is 2x1 (floor), from the top-left 4x2 blocks.
        let px: Vec<u8> = (0..15u8).flat_map(|i| [i * 10, i, 255 - i]).collect();
        let img = RgbImage::from_raw(5, 3, px).unwrap();
        let (ow, oh, v) = bilinear_f32(&img, 2).unwrap();
        assert_eq!((ow, oh), (2, 1));
        // Pixels 0, 1, 5, 6 (values i·10): mean 30.
        assert_eq!(v[0], 30.0);
        assert_eq!(v[3], (20.0 + 30.0 + 70.0 + 80.0) / 4.0);
        let q = bilinear_rgb8(&img, 2).unwrap();
        assert_eq!(q.get_pixel(0, 0).0, [30, 3, 252]);
    }

    #[test]
    fn quarter_size_samples_the_centre_of_each_four_by_four_block() {
        let px: Vec<u8> = (0..64u8).flat_map(|i| [i, i, i]).collect();
        let img = RgbImage::from_raw(8, 8, px).unwrap();
        let (_, _, v) = bilinear_f32(&img, 4).unwrap();
        // Source coordinate 1.5: pixels 1 and 2 of rows 1 and 2: (9 + 10 + 17 + 18) / 4.
        assert_eq!(v[0], 13.5);
        assert_eq!(bilinear_rgb8(&img, 4).unwrap().get_pixel(0, 0).0[0], 14);
    }

    #[test]
    fn disparity_is_sampled_halved_and_zeroed_where_invalid() {
        let d = DisparityMap::new(
            3,
            2,
            vec![10.0, 11.0, DisparityMap::INVALID, 12.0, 13.0, 14.0],
        )
        .unwrap();
        let h = nearest_disparity(&d, 2).unwrap();
        assert_eq!((h.width(), h.height()), (1, 1));
        assert_eq!(h.data(), &[5.0]);
        let z = zero_invalid(&d).unwrap();
        assert_eq!(z.data()[2], 0.0);
        assert!(nearest_disparity(&d, 4).is_err());
    }
}
