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
    // Mean luma (ITU-R 601, as PIL's "L" mode) of the brightened image.
    let n = (img.width() as u64 * img.height() as u64).max(1);
    let mut sum = 0u64;
    for p in img.pixels() {
        let (r, g, b) = (
            bright[p[0] as usize] as u64,
            bright[p[1] as usize] as u64,
            bright[p[2] as usize] as u64,
        );
        sum += (r * 299 + g * 587 + b * 114) / 1000;
    }
    let mean = sum as f32 / n as f32;
    let lut: [u8; 256] = std::array::from_fn(|v| {
        let b = f32::from(bright[v]);
        let c = clamp_u8(mean + (b - mean) * f.contrast);
        clamp_u8(255.0 * (f32::from(c) / 255.0).powf(f.gamma))
    });
    for v in img.as_mut().iter_mut() {
        *v = lut[*v as usize];
    }
}
