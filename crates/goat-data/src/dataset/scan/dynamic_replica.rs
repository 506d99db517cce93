//! Dynamic Replica (facebookresearch/dynamic_stereo): the samples an annotation file
//! `SPLIT/frame_annotations_SPLIT.jgz` lists (`docs/dataset-families.md`, Dynamic Replica).
//!
//! The release is not found by globbing: its reader loads the gzipped JSON list of frame
//! annotations (Implicitron `FrameAnnotation`s with a `camera_name`), groups them by
//! `sequence_name` and camera, and pairs the i-th left frame of a sequence with its i-th right
//! frame. Paths are relative to the split directory. Depth is float16 in a 16-bit PNG
//! ([`crate::formats::depth::decode_png_f16`]) and becomes disparity with
//! `fx · (T_right.x - T_left.x)` of the frame's PyTorch3D cameras: the left camera's focal length
//! in pixels times the baseline (its `depth2disparity_scale`, through
//! `opencv_from_cameras_projection`, which negates T's x), for both views.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::Scanner;
use crate::error::{Error, Result};
use crate::manifest::{DispEncoding, Entry};

/// The annotation file of a split: `frame_annotations_{split}.jgz`.
pub(super) fn split_of_annotations(file: &str) -> Option<&str> {
    file.strip_prefix("frame_annotations_")?
        .strip_suffix(".jgz")
        .filter(|s| !s.is_empty())
}

/// The most an annotation file may hold decompressed: beyond it the file is refused. It is
/// parsed as it is decompressed (only the fields read are kept, a few hundred bytes a frame).
pub const MAX_ANNOTATIONS_BYTES: u64 = 2 << 30;

/// A reader that counts the bytes it hands over.
struct Counting<R> {
    inner: R,
    n: u64,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let k = self.inner.read(buf)?;
        self.n += k as u64;
        Ok(k)
    }
}

#[derive(Debug, Deserialize)]
struct Frame {
    sequence_name: String,
    #[serde(default)]
    camera_name: Option<String>,
    image: Media,
    #[serde(default)]
    depth: Option<Media>,
    #[serde(default)]
    viewpoint: Option<Viewpoint>,
}

#[derive(Debug, Deserialize)]
struct Media {
    path: String,
    /// (height, width).
    #[serde(default)]
    size: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
struct Viewpoint {
    #[serde(rename = "T")]
    t: [f64; 3],
    focal_length: [f64; 2],
    #[serde(default = "ndc_norm_image_bounds")]
    intrinsics_format: String,
}

fn ndc_norm_image_bounds() -> String {
    "ndc_norm_image_bounds".to_string()
}

/// The left camera's focal length in pixels: the annotation's NDC focal length rescaled by half
/// the image's width (`ndc_norm_image_bounds`) or half its smaller side (`ndc_isotropic`), as
/// `_get_pytorch3d_camera` converts it.
fn focal_px(v: &Viewpoint, size: Option<[f64; 2]>) -> Option<f64> {
    let [h, w] = size?;
    let rescale = match v.intrinsics_format.to_ascii_lowercase().as_str() {
        "ndc_norm_image_bounds" => w / 2.0,
        "ndc_isotropic" => w.min(h) / 2.0,
        _ => return None,
    };
    Some(v.focal_length[0] * rescale).filter(|f| f.is_finite() && *f > 0.0)
}

/// Reads and parses the annotation file at `path`, at most [`MAX_ANNOTATIONS_BYTES`]
/// decompressed.
fn read_annotations(path: &Path) -> Result<Vec<Frame>> {
    let file = crate::io::InputFile::open(path)?.into_file();
    let gz = flate2::read::GzDecoder::new(std::io::BufReader::new(file));
    let mut counted = Counting {
        inner: gz.take(MAX_ANNOTATIONS_BYTES + 1),
        n: 0,
    };
    let parsed: std::result::Result<Vec<Frame>, _> =
        serde_json::from_reader(std::io::BufReader::new(&mut counted));
    if counted.n > MAX_ANNOTATIONS_BYTES {
        return Err(Error::limit(
            "dynamic-replica",
            format!("annotations larger than {MAX_ANNOTATIONS_BYTES} bytes decompressed"),
        )
        .at(path));
    }
    parsed.map_err(|e| {
        let what = if e.is_io() {
            "not a gzip file"
        } else {
            "not a list of frame annotations"
        };
        Error::decode("dynamic-replica", format!("{what}: {e}")).at(path)
    })
}

impl Scanner<'_> {
    /// The samples of the annotation file `rel` (`SPLIT/frame_annotations_SPLIT.jgz`): one per
    /// left frame whose two images exist inside the root. A path that is not plain relative
    /// (absolute, or with `..`) is refused with the file's error.
    pub(super) fn dynamic_replica(&self, rel: &Path, split: &str) -> Result<Vec<Entry>> {
        let path = self.root.join(rel);
        let frames = read_annotations(&path)?;
        let dir = rel.parent().unwrap_or(Path::new(""));
        let at = |p: &str| -> Result<PathBuf> {
            let p = Path::new(p);
            if !crate::paths::is_plain_relative(p) {
                return Err(Error::decode(
                    "dynamic-replica",
                    format!(
                        "frame path {:?} is not a plain relative path (no root, no `..`)",
                        p.display().to_string()
                    ),
                )
                .at(&path));
            }
            Ok(dir.join(p))
        };
        // Per sequence, per camera, in the file's order (the reader pairs them by position).
        let mut seqs: BTreeMap<&str, [Vec<&Frame>; 2]> = BTreeMap::new();
        for f in &frames {
            let cam = match f.camera_name.as_deref() {
                Some("left") => 0,
                Some("right") => 1,
                _ => continue,
            };
            seqs.entry(f.sequence_name.as_str()).or_default()[cam].push(f);
        }
        let mut out = Vec::new();
        for [lefts, rights] in seqs.values() {
            for (l, r) in lefts.iter().zip(rights) {
                let (left, right) = (at(&l.image.path)?, at(&r.image.path)?);
                if !self.exists(&left) || !self.exists(&right) {
                    continue;
                }
                let depth = |f: &Frame| -> Result<Option<PathBuf>> {
                    Ok(match &f.depth {
                        Some(d) => self.some_if(at(&d.path)?),
                        None => None,
                    })
                };
                let mut e = Entry::new(&self.name(&left, "dynamicreplica", None), left, right);
                e.split = Some(split.to_string());
                e.disp_left = depth(l)?;
                e.disp_right = depth(r)?;
                if e.disp_left.is_some() || e.disp_right.is_some() {
                    e.disp_format = Some(DispEncoding::DepthPngF16);
                    if let (Some(vl), Some(vr)) = (&l.viewpoint, &r.viewpoint) {
                        e.fx = focal_px(vl, l.image.size);
                        let b = vr.t[0] - vl.t[0];
                        e.baseline = Some(b).filter(|b| b.is_finite() && *b != 0.0);
                    }
                }
                out.push(e);
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn focal_length_follows_the_intrinsics_format() {
        let v = |format: &str| Viewpoint {
            t: [0.0; 3],
            focal_length: [2.0, 2.0],
            intrinsics_format: format.to_string(),
        };
        // 1280x720: half the width, or half the smaller side.
        let size = Some([720.0, 1280.0]);
        assert_eq!(focal_px(&v("ndc_norm_image_bounds"), size), Some(1280.0));
        assert_eq!(focal_px(&v("ndc_isotropic"), size), Some(720.0));
        assert_eq!(focal_px(&v("pixels"), size), None);
        assert_eq!(focal_px(&v("ndc_isotropic"), None), None);
    }

    #[test]
    fn annotation_file_names_give_the_split() {
        assert_eq!(
            split_of_annotations("frame_annotations_train.jgz"),
            Some("train")
        );
        assert_eq!(split_of_annotations("frame_annotations_.jgz"), None);
        assert_eq!(split_of_annotations("frame_annotations_train.json"), None);
    }
}
