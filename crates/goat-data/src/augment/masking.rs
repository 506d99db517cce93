//! Asymmetric masking: rectangles of the right image replaced by its mean colour, with the left
//! occlusion mask kept true (the left pixels whose match is hidden become occluded).

use serde::Serialize;

use super::StereoSample;

/// A rectangle of the right image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct MaskRect {
    /// Left column.
    pub x0: usize,
    /// Top row.
    pub y0: usize,
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
}

impl MaskRect {
    fn contains(&self, x: i64, y: usize) -> bool {
        x >= self.x0 as i64
            && x < (self.x0 + self.width) as i64
            && y >= self.y0
            && y < self.y0 + self.height
    }
}

/// Fills `rects` of the right image with its mean colour. With `update_occlusion` and a left
/// disparity and occlusion mask present, every left pixel whose match (column `x − d` rounded
/// half away from zero, as the Middlebury check) lands in a rectangle becomes occluded. Returns
/// how many left pixels became occluded.
pub fn mask_right(s: &mut StereoSample, rects: &[MaskRect], update_occlusion: bool) -> usize {
    let n = (s.right.width() as u64 * s.right.height() as u64).max(1);
    let mut sum = [0u64; 3];
    for p in s.right.as_raw().chunks_exact(3) {
        sum[0] += u64::from(p[0]);
        sum[1] += u64::from(p[1]);
        sum[2] += u64::from(p[2]);
    }
    let mean = ::image::Rgb(sum.map(|v| ((v as f64 / n as f64).round()) as u8));
    for r in rects {
        for y in r.y0..r.y0 + r.height {
            for x in r.x0..r.x0 + r.width {
                s.right.put_pixel(x as u32, y as u32, mean);
            }
        }
    }
    let mut newly = 0;
    if let (true, Some(d), Some(occ)) = (update_occlusion, &s.truth.disp_left, &s.truth.occ_left) {
        let (w, h) = (d.width(), d.height());
        let mut data = occ.data().to_vec();
        // Only rows a rectangle covers can change.
        let rows = rects.iter().flat_map(|r| r.y0..(r.y0 + r.height).min(h));
        let mut rows: Vec<usize> = rows.collect();
        rows.sort_unstable();
        rows.dedup();
        for y in rows {
            for x in 0..w {
                let Some(v) = d.valid(x, y) else { continue };
                let target = (x as f64 - f64::from(v)).round() as i64;
                if !data[y * w + x] && rects.iter().any(|r| r.contains(target, y)) {
                    data[y * w + x] = true;
                    newly += 1;
                }
            }
        }
        s.truth.occ_left = Some(crate::Mask::new(w, h, data).expect("same size"));
    }
    newly
}
