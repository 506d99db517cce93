//! Geometric ops on whole samples: flips, crops, the swap-flip, and the right image's vertical
//! offset. Disparity and masks are only ever moved, never resampled.

use ::image::RgbImage;

use super::{GroundTruth, StereoSample};
use crate::disparity::{DisparityMap, Mask};

impl GroundTruth {
    /// The float maps (disparities and their confidences), which every geometric op moves as
    /// one.
    fn maps_mut(&mut self) -> impl Iterator<Item = &mut DisparityMap> {
        [
            &mut self.disp_left,
            &mut self.disp_right,
            &mut self.lr_error_left,
            &mut self.lr_error_right,
        ]
        .into_iter()
        .flatten()
    }
}

impl StereoSample {
    /// [`GroundTruth::maps_mut`] of the sample's truth.
    fn maps_mut(&mut self) -> impl Iterator<Item = &mut DisparityMap> {
        self.truth.maps_mut()
    }
}

fn map_disp(
    d: &DisparityMap,
    f: impl Fn(&[f32], usize, usize) -> (usize, usize, Vec<f32>),
) -> DisparityMap {
    let (w, h, data) = f(d.data(), d.width(), d.height());
    DisparityMap::new(w, h, data).expect("consistent size")
}

fn map_mask(m: &Mask, f: impl Fn(&[bool], usize, usize) -> (usize, usize, Vec<bool>)) -> Mask {
    let (w, h, data) = f(m.data(), m.width(), m.height());
    Mask::new(w, h, data).expect("consistent size")
}

fn flip_rows<T: Copy>(v: &[T], w: usize, h: usize) -> (usize, usize, Vec<T>) {
    let mut out = Vec::with_capacity(v.len());
    for row in v.chunks_exact(w).rev() {
        out.extend_from_slice(row);
    }
    (w, h, out)
}

fn flip_cols<T: Copy>(v: &[T], w: usize, h: usize) -> (usize, usize, Vec<T>) {
    (
        w,
        h,
        v.chunks_exact(w)
            .flat_map(|r| r.iter().rev())
            .copied()
            .collect(),
    )
}

fn crop_rows<T: Copy>(
    v: &[T],
    w: usize,
    x0: usize,
    y0: usize,
    cw: usize,
    ch: usize,
) -> (usize, usize, Vec<T>) {
    let mut out = Vec::with_capacity(cw * ch);
    for row in v.chunks_exact(w).skip(y0).take(ch) {
        out.extend_from_slice(&row[x0..x0 + cw]);
    }
    (cw, ch, out)
}

/// `img` cropped to `cw x ch` at `(x0, y0)` (caller checks bounds).
pub(crate) fn crop_image(img: &RgbImage, x0: usize, y0: usize, cw: usize, ch: usize) -> RgbImage {
    let w = img.width() as usize;
    let (_, _, data) = crop_rows(img.as_raw(), w * 3, x0 * 3, y0, cw * 3, ch);
    RgbImage::from_raw(cw as u32, ch as u32, data).expect("size")
}

/// Flips every piece upside down (images, disparities, masks together).
pub fn vertical_flip(s: &mut StereoSample) {
    ::image::imageops::flip_vertical_in_place(&mut s.left);
    ::image::imageops::flip_vertical_in_place(&mut s.right);
    for d in s.maps_mut() {
        *d = map_disp(d, flip_rows);
    }
    for m in [&mut s.truth.occ_left, &mut s.truth.occ_right]
        .into_iter()
        .flatten()
    {
        *m = map_mask(m, flip_rows);
    }
}

/// Crops every piece to `cw x ch` at `(x0, y0)` (caller checks bounds).
pub fn crop(s: &mut StereoSample, x0: usize, y0: usize, cw: usize, ch: usize) {
    s.left = crop_image(&s.left, x0, y0, cw, ch);
    s.right = crop_image(&s.right, x0, y0, cw, ch);
    crop_truth(&mut s.truth, x0, y0, cw, ch);
}

/// Crops every map of `t` to `cw x ch` at `(x0, y0)` (caller checks bounds).
pub fn crop_truth(t: &mut GroundTruth, x0: usize, y0: usize, cw: usize, ch: usize) {
    for d in t.maps_mut() {
        *d = map_disp(d, |v, w, _| crop_rows(v, w, x0, y0, cw, ch));
    }
    for m in [&mut t.occ_left, &mut t.occ_right].into_iter().flatten() {
        *m = map_mask(m, |v, w, _| crop_rows(v, w, x0, y0, cw, ch));
    }
}

/// Swaps the views and mirrors them: the new left is the flipped right image, its disparity the
/// flipped right disparity (STTR's `horizontal_flip`, the geometry of flipped inference).
pub fn swap_flip(s: &mut StereoSample) {
    std::mem::swap(&mut s.left, &mut s.right);
    ::image::imageops::flip_horizontal_in_place(&mut s.left);
    ::image::imageops::flip_horizontal_in_place(&mut s.right);
    std::mem::swap(&mut s.truth.disp_left, &mut s.truth.disp_right);
    std::mem::swap(&mut s.truth.occ_left, &mut s.truth.occ_right);
    std::mem::swap(&mut s.truth.lr_error_left, &mut s.truth.lr_error_right);
    for d in s.maps_mut() {
        *d = map_disp(d, flip_cols);
    }
    for m in [&mut s.truth.occ_left, &mut s.truth.occ_right]
        .into_iter()
        .flatten()
    {
        *m = map_mask(m, flip_cols);
    }
}

/// The image moved by `dy` rows (content at row `y + dy` lands on row `y`), bilinear between
/// rows, borders replicated. An integer `dy` moves rows exactly. Rows are blended as whole
/// slices with 8-bit fixed-point weights (rounded to 1/256 of a pixel), which vectorises.
pub fn vertical_offset(img: &RgbImage, dy: f32) -> RgbImage {
    let mut out = img.clone();
    vertical_offset_in_place(&mut out, dy);
    out
}

/// [`vertical_offset`] without a second buffer: rows are produced in the order that reads only
/// rows not yet overwritten (top down for a downward read, bottom up otherwise).
pub fn vertical_offset_in_place(img: &mut RgbImage, dy: f32) {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let base = dy.floor();
    let wb = ((dy - base) * 256.0).round() as u32; // weight of the lower row, 0..=256
    let (base, wb) = if wb == 256 {
        (base as i64 + 1, 0)
    } else {
        (base as i64, wb)
    };
    let stride = w * 3;
    let buf: &mut [u8] = img.as_mut();
    let clamp = |y: i64| y.clamp(0, h as i64 - 1) as usize;
    let mut scratch = vec![0u8; stride];
    let mut produce = |y: usize, buf: &mut [u8]| {
        let (ya, yb) = (clamp(y as i64 + base), clamp(y as i64 + base + 1));
        if wb == 0 {
            if ya != y {
                buf.copy_within(ya * stride..(ya + 1) * stride, y * stride);
            }
            return;
        }
        let wa = 256 - wb;
        {
            let (a, b) = (
                &buf[ya * stride..(ya + 1) * stride],
                &buf[yb * stride..(yb + 1) * stride],
            );
            for ((d, &x), &z) in scratch.iter_mut().zip(a).zip(b) {
                *d = ((u32::from(x) * wa + u32::from(z) * wb + 128) >> 8) as u8;
            }
        }
        buf[y * stride..(y + 1) * stride].copy_from_slice(&scratch);
    };
    if base >= 0 {
        for y in 0..h {
            produce(y, buf);
        }
    } else {
        for y in (0..h).rev() {
            produce(y, buf);
        }
    }
}
