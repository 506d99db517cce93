//! Occlusion masks: one rule for "occluded" per encoding, for every reader (goat-eval,
//! goat-validate, goat-shards). `docs/conventions.md` ("Labels and mask files") has the
//! encodings and where each comes from.
//!
//! | encoding | occluded | no ground truth |
//! |---|---|---|
//! | `bool` / `uint8` `.npy` (GOAT's loaders, `goat-occgen`) | true / non-zero | – |
//! | `float32` / `float64` `.npy` (a model's occlusion output, `model_occ.npy`) | > 0.5 | – |
//! | Middlebury mask (`mask0nocc.png`, `*.nocc.png`; or levels 0/128/255 with a 128) | 128 | 0 |
//! | any other grey PNG/PGM (STTR's 1-bit masks, 8-bit binary masks) | non-zero | – |

use std::path::Path;

use super::{detect, npy, read_grey8, FileKind};
use crate::disparity::Mask;
use crate::error::Result;
use crate::limits::Limits;

/// An occlusion mask as read: the occluded pixels, and where the encoding says so, the pixels
/// with ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct OcclusionMask {
    /// True = occluded.
    pub occluded: Mask,
    /// True = the pixel has ground truth (Middlebury masks' non-zero levels); `None` when the
    /// encoding has no "unknown".
    pub known: Option<Mask>,
}

/// Whether a file name is a Middlebury mask's (`mask0nocc.png`, goat-occgen's `*.nocc.png`).
fn middlebury_name(path: &Path) -> bool {
    path.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.to_ascii_lowercase().contains("nocc"))
}

/// Reads an occlusion mask in any of the encodings above.
pub fn read_occlusion_mask(path: &Path, limits: &Limits) -> Result<OcclusionMask> {
    let bytes = crate::io::read_file_limited(path, limits)?;
    if detect(&bytes) == Some(FileKind::Npy) {
        let occluded = match npy::decode_mask(&bytes, limits) {
            Ok(m) => m,
            Err(mask_err) => match npy::decode_disparity(&bytes, limits) {
                Ok(p) => Mask::new(
                    p.width(),
                    p.height(),
                    p.data().iter().map(|&v| v.is_finite() && v > 0.5).collect(),
                )?,
                Err(_) => return Err(mask_err.at(path)),
            },
        };
        return Ok(OcclusionMask {
            occluded,
            known: None,
        });
    }
    let (w, h, levels) = read_grey8(path, limits)?;
    let levels_ok = levels.iter().all(|&v| v == 0 || v == 128 || v == 255);
    if levels_ok && (levels.contains(&128) || middlebury_name(path)) {
        return Ok(OcclusionMask {
            occluded: Mask::new(w, h, levels.iter().map(|&v| v == 128).collect())?,
            known: Some(Mask::new(w, h, levels.iter().map(|&v| v != 0).collect())?),
        });
    }
    Ok(OcclusionMask {
        occluded: Mask::new(w, h, levels.iter().map(|&v| v != 0).collect())?,
        known: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, levels: &[u8]) -> std::path::PathBuf {
        let p = dir.join(name);
        let img = ::image::GrayImage::from_raw(levels.len() as u32, 1, levels.to_vec()).unwrap();
        img.save(&p).unwrap();
        p
    }

    #[test]
    fn one_rule_per_encoding() {
        let t = tempfile::tempdir().unwrap();
        let l = Limits::default();
        // Middlebury levels: 128 occluded, 0 unknown, 255 visible, by level or by name.
        let m = read_occlusion_mask(&write(t.path(), "a.png", &[255, 128, 0]), &l).unwrap();
        assert_eq!(m.occluded.data(), &[false, true, false]);
        assert_eq!(m.known.unwrap().data(), &[true, true, false]);
        let m = read_occlusion_mask(&write(t.path(), "mask0nocc.png", &[255, 0, 255]), &l).unwrap();
        assert_eq!(
            m.occluded.data(),
            &[false, false, false],
            "no occlusion at all"
        );
        // A binary mask: non-zero = occluded.
        let m = read_occlusion_mask(&write(t.path(), "b.png", &[255, 0, 7]), &l).unwrap();
        assert_eq!(m.occluded.data(), &[true, false, true]);
        assert_eq!(m.known, None);
        // Bool and float .npy.
        let mask = Mask::new(2, 1, vec![true, false]).unwrap();
        std::fs::write(t.path().join("m.npy"), npy::encode_mask(&mask).unwrap()).unwrap();
        let m = read_occlusion_mask(&t.path().join("m.npy"), &l).unwrap();
        assert_eq!(m.occluded, mask);
        std::fs::write(
            t.path().join("p.npy"),
            npy::encode_f32_with(3, 1, &[0.9, 0.5, f32::NAN], |v| v),
        )
        .unwrap();
        let m = read_occlusion_mask(&t.path().join("p.npy"), &l).unwrap();
        assert_eq!(m.occluded.data(), &[true, false, false]);
    }
}
