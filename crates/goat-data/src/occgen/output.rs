//! What a job writes per view: the output formats and the files of one view's mask.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};
use crate::formats::{self, middlebury};
use crate::io::recycle;
use crate::labels::LabelMap;
use crate::paths::OutDir;

/// Which files to write per view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct OutputFormats {
    /// `STEM.npy`: bool, true = occluded (GOAT's loaders read these).
    pub npy: bool,
    /// `STEM.png`: 1-bit PNG, white = occluded (STTR's format).
    pub png: bool,
    /// `STEM.nocc.png`: Middlebury levels, 255 visible, 128 occluded, 0 unknown.
    pub middlebury: bool,
}

impl Default for OutputFormats {
    fn default() -> Self {
        Self {
            npy: true,
            png: true,
            middlebury: false,
        }
    }
}

impl OutputFormats {
    /// The files of one view with output stem `stem`, in the order they are written.
    pub fn files(&self, stem: &Path) -> Vec<PathBuf> {
        [
            (self.npy, ".npy"),
            (self.png, ".png"),
            (self.middlebury, ".nocc.png"),
        ]
        .into_iter()
        .filter(|(on, _)| *on)
        .map(|(_, suffix)| with_suffix(stem, suffix))
        .collect()
    }
}

/// `stem` with `suffix` appended to its file name (`a/b` + `.npy` = `a/b.npy`).
pub(crate) fn with_suffix(stem: &Path, suffix: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_os_string();
    s.push(suffix);
    PathBuf::from(s)
}

/// Writes one view's files under `out`, adding their names to `files`; returns its occluded
/// fraction (occluded or out of view).
pub(crate) fn write_view(
    out: &OutDir,
    stem: &Path,
    labels: &LabelMap,
    formats_: &OutputFormats,
    files: &mut Vec<PathBuf>,
) -> Result<f64> {
    let (npy_bytes, png, occluded) = formats::encode_occlusion(labels, formats_.png)?;
    let mut put = |suffix: &str, bytes: &[u8]| {
        let p = with_suffix(stem, suffix);
        out.write(&p, bytes)?;
        files.push(p);
        Ok::<(), Error>(())
    };
    if formats_.npy {
        put(".npy", &npy_bytes)?;
    }
    if let Some(png) = png {
        put(".png", &png)?;
    }
    if formats_.middlebury {
        put(".nocc.png", &middlebury::encode_mask(labels)?)?;
    }
    recycle(npy_bytes);
    Ok(occluded as f64 / labels.data().len() as f64)
}
