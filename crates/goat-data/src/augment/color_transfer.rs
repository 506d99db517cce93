//! LAB colour-domain adaptation (GOAT `ada_color_transfer.py`): sRGB → linear → XYZ (D65) →
//! CIELAB, shift and scale each channel to target statistics, back to sRGB, clipped.

use crate::srgb::{from_linear, to_linear};
use ::image::RgbImage;
use serde::{Deserialize, Serialize};

/// Per-channel LAB mean and standard deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LabStats {
    /// Mean of L, a, b.
    pub mean: [f64; 3],
    /// Standard deviation of L, a, b (unbiased, as `torch.std`).
    pub std: [f64; 3],
}

impl LabStats {
    /// GOAT's running estimate: `(1 − γ)·self + γ·new` (GOAT uses γ = 0.95).
    pub fn update_running(&mut self, new: &LabStats, gamma: f64) {
        for k in 0..3 {
            self.mean[k] = (1.0 - gamma) * self.mean[k] + gamma * new.mean[k];
            self.std[k] = (1.0 - gamma) * self.std[k] + gamma * new.std[k];
        }
    }
}

const WHITE: [f64; 3] = [0.950_47, 1.0, 1.088_83];

fn f(t: f64) -> f64 {
    if t > 0.008_856 {
        t.cbrt()
    } else {
        7.787 * t + 4.0 / 29.0
    }
}

fn f_inv(t: f64) -> f64 {
    if t > 0.206_893 {
        t * t * t
    } else {
        (t - 4.0 / 29.0) / 7.787
    }
}

/// One sRGB pixel (0-255) to CIELAB.
pub fn srgb_to_lab(rgb: [u8; 3]) -> [f64; 3] {
    let [r, g, b] = rgb.map(|v| to_linear(f64::from(v) / 255.0));
    let x = (0.412_453 * r + 0.357_580 * g + 0.180_423 * b) / WHITE[0];
    let y = (0.212_671 * r + 0.715_160 * g + 0.072_169 * b) / WHITE[1];
    let z = (0.019_334 * r + 0.119_193 * g + 0.950_227 * b) / WHITE[2];
    let (fx, fy, fz) = (f(x), f(y), f(z));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// CIELAB to one sRGB pixel, clipped to 0-255.
pub fn lab_to_srgb(lab: [f64; 3]) -> [u8; 3] {
    let fy = (lab[0] + 16.0) / 116.0;
    let fx = fy + lab[1] / 500.0;
    let fz = fy - lab[2] / 200.0;
    let (x, y, z) = (
        f_inv(fx) * WHITE[0],
        f_inv(fy) * WHITE[1],
        f_inv(fz) * WHITE[2],
    );
    let r = 3.240_481_343_200_527 * x - 1.537_151_516_271_318_5 * y - 0.498_536_326_168_888 * z;
    let g =
        -0.969_254_949_996_568_2 * x + 1.875_990_001_489_890_7 * y + 0.041_555_926_558_292_8 * z;
    let b = 0.055_646_639_135_177_2 * x - 0.204_041_338_366_511_2 * y + 1.057_311_069_645_344_3 * z;
    [r, g, b].map(|c| {
        (from_linear(c.clamp(0.0, 1.0)) * 255.0)
            .round()
            .clamp(0.0, 255.0) as u8
    })
}

/// Running sums for [`LabStats`]; partial sums from several threads merge with [`LabSums::merge`].
#[derive(Debug, Clone, Copy, Default)]
pub struct LabSums {
    n: f64,
    sum: [f64; 3],
    sq: [f64; 3],
}

impl LabSums {
    /// Adds every pixel of `img`.
    pub fn add(&mut self, img: &RgbImage) {
        for p in img.pixels() {
            let lab = srgb_to_lab(p.0);
            for ((s, q), v) in self.sum.iter_mut().zip(&mut self.sq).zip(lab) {
                *s += v;
                *q += v * v;
            }
            self.n += 1.0;
        }
    }

    /// Adds another set of sums.
    pub fn merge(mut self, o: LabSums) -> LabSums {
        self.n += o.n;
        for k in 0..3 {
            self.sum[k] += o.sum[k];
            self.sq[k] += o.sq[k];
        }
        self
    }

    /// The statistics (`None` for fewer than two pixels).
    pub fn stats(&self) -> Option<LabStats> {
        let n = self.n;
        if n < 2.0 {
            return None;
        }
        let mean = self.sum.map(|s| s / n);
        let std = std::array::from_fn(|k| {
            ((self.sq[k] - n * mean[k] * mean[k]) / (n - 1.0))
                .max(0.0)
                .sqrt()
        });
        Some(LabStats { mean, std })
    }
}

/// LAB statistics over the pixels of several images together.
pub fn lab_stats<'a>(images: impl IntoIterator<Item = &'a RgbImage>) -> Option<LabStats> {
    let mut sums = LabSums::default();
    for img in images {
        sums.add(img);
    }
    sums.stats()
}

/// Moves `img`'s LAB statistics to `target` in place; returns the image's statistics before.
pub fn transfer_lab(img: &mut RgbImage, target: &LabStats) -> Option<LabStats> {
    let src = lab_stats(std::iter::once(&*img))?;
    for p in img.pixels_mut() {
        let lab = srgb_to_lab(p.0);
        let moved: [f64; 3] = std::array::from_fn(|k| {
            (lab[k] - src.mean[k]) * (target.std[k] / (src.std[k] + 1e-6)) + target.mean[k]
        });
        p.0 = lab_to_srgb(moved);
    }
    Some(src)
}
