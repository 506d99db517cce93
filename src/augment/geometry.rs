//! Geometric ops on whole samples: flips, crops, the swap-flip, and the right image's vertical
//! offset. Disparity and masks are only ever moved, never resampled.

use ::image::{Rgb, RgbImage};

use super::StereoSample;
use crate::disparity::{DisparityMap, Mask};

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
    (w, h, v.chunks_exact(w).rev().flatten().copied().collect())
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
    let data = v
        .chunks_exact(w)
        .skip(y0)
        .take(ch)
        .flat_map(|r| &r[x0..x0 + cw])
        .copied()
        .collect();
    (cw, ch, data)
}

/// Flips every piece upside down (images, disparities, masks together).
pub fn vertical_flip(s: &mut StereoSample) {
    ::image::imageops::flip_vertical_in_place(&mut s.left);
    ::image::imageops::flip_vertical_in_place(&mut s.right);
    for d in [&mut s.disp_left, &mut s.disp_right].into_iter().flatten() {
        *d = map_disp(d, flip_rows);
    }
    for m in [&mut s.occ_left, &mut s.occ_right].into_iter().flatten() {
        *m = map_mask(m, flip_rows);
    }
}

/// Crops every piece to `cw x ch` at `(x0, y0)` (caller checks bounds).
pub fn crop(s: &mut StereoSample, x0: usize, y0: usize, cw: usize, ch: usize) {
    s.left =
        ::image::imageops::crop_imm(&s.left, x0 as u32, y0 as u32, cw as u32, ch as u32).to_image();
    s.right = ::image::imageops::crop_imm(&s.right, x0 as u32, y0 as u32, cw as u32, ch as u32)
        .to_image();
    for d in [&mut s.disp_left, &mut s.disp_right].into_iter().flatten() {
        *d = map_disp(d, |v, w, _| crop_rows(v, w, x0, y0, cw, ch));
    }
    for m in [&mut s.occ_left, &mut s.occ_right].into_iter().flatten() {
        *m = map_mask(m, |v, w, _| crop_rows(v, w, x0, y0, cw, ch));
    }
}

/// Swaps the views and mirrors them: the new left is the flipped right image, its disparity the
/// flipped right disparity (STTR's `horizontal_flip`, the geometry of flipped inference).
pub fn swap_flip(s: &mut StereoSample) {
    std::mem::swap(&mut s.left, &mut s.right);
    ::image::imageops::flip_horizontal_in_place(&mut s.left);
    ::image::imageops::flip_horizontal_in_place(&mut s.right);
    std::mem::swap(&mut s.disp_left, &mut s.disp_right);
    std::mem::swap(&mut s.occ_left, &mut s.occ_right);
    for d in [&mut s.disp_left, &mut s.disp_right].into_iter().flatten() {
        *d = map_disp(d, flip_cols);
    }
    for m in [&mut s.occ_left, &mut s.occ_right].into_iter().flatten() {
        *m = map_mask(m, flip_cols);
    }
}

/// The image moved by `dy` rows (content at row `y + dy` lands on row `y`), bilinear between
/// rows, borders replicated. An integer `dy` moves rows exactly.
pub fn vertical_offset(img: &RgbImage, dy: f32) -> RgbImage {
    let (w, h) = (img.width(), img.height());
    let base = dy.floor();
    let t = dy - base;
    let base = base as i64;
    let row = |y: i64| y.clamp(0, h as i64 - 1) as u32;
    let mut out = RgbImage::new(w, h);
    for y in 0..h {
        let (y0, y1) = (row(y as i64 + base), row(y as i64 + base + 1));
        for x in 0..w {
            let (a, b) = (img.get_pixel(x, y0), img.get_pixel(x, y1));
            let px = std::array::from_fn(|k| {
                if t == 0.0 {
                    a[k]
                } else {
                    (f32::from(a[k]) * (1.0 - t) + f32::from(b[k]) * t).round() as u8
                }
            });
            out.put_pixel(x, y, Rgb(px));
        }
    }
    out
}
