//! Brightness, contrast and gamma, as GOAT's (CREStereo-derived) `DataAugmentation` applies them
//! but with factors drawn per sample: brightness scales values (PIL `ImageEnhance.Brightness`),
//! contrast blends with the image's mean luma (PIL `ImageEnhance.Contrast`), gamma maps
//! `255·(v/255)^γ`. The three compose into one 256-entry table per channel value, applied once.

use ::image::RgbImage;
use serde::Serialize;

/// Factors of one view.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChromaticFactors {
    /// Brightness factor (1 = unchanged).
    pub brightness: f32,
    /// Contrast factor (1 = unchanged).
    pub contrast: f32,
    /// Gamma (1 = unchanged).
    pub gamma: f32,
}

fn clamp_u8(v: f32) -> u8 {
    v.round().clamp(0.0, 255.0) as u8
}

/// Applies the factors in place: brightness, then contrast around the mean luma of the
/// brightened image, then gamma.
pub fn apply_chromatic(img: &mut RgbImage, f: ChromaticFactors) {
    let bright: [u8; 256] = std::array::from_fn(|v| clamp_u8(v as f32 * f.brightness));
    // Mean luma (ITU-R 601 weights, as PIL's "L" mode) of the brightened image, from the
    // per-channel sums so the pass over the pixels is three table loads and adds.
    let n = (img.width() as u64 * img.height() as u64).max(1);
    let mut sums = [0u64; 3];
    for p in img.as_raw().chunks_exact(3) {
        sums[0] += u64::from(bright[p[0] as usize]);
        sums[1] += u64::from(bright[p[1] as usize]);
        sums[2] += u64::from(bright[p[2] as usize]);
    }
    let mean = (0.299 * sums[0] as f64 + 0.587 * sums[1] as f64 + 0.114 * sums[2] as f64) as f32
        / n as f32;
    let lut: [u8; 256] = std::array::from_fn(|v| {
        let b = f32::from(bright[v]);
        let c = clamp_u8(mean + (b - mean) * f.contrast);
        clamp_u8(255.0 * (f32::from(c) / 255.0).powf(f.gamma))
    });
    for v in img.as_mut().iter_mut() {
        *v = lut[*v as usize];
    }
}
