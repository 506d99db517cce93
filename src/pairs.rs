//! Finding frames with disparity for both views in dataset layouts.
//!
//! A [`DisparityPair`] names a frame's left and right disparity files (relative to the dataset
//! root), its images when they exist, and where its outputs go (relative stems that mirror the
//! dataset, so the root is never written to). Discovery walks the tree once and returns pairs in
//! a stable (sorted) order, so `--worker I --workers N` shares are the same on every machine.

use std::path::{Component, Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};

/// Which layouts to look for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PairLayout {
    /// Everything below the root that matches a known layout.
    Auto,
    /// SceneFlow (FlyingThings3D, Monkaa, Driving; goat-synth's `sceneflow/`):
    /// `.../disparity/.../left/NAME.pfm` with `.../disparity/.../right/NAME.pfm`.
    Sceneflow,
    /// Middlebury 2014 / MiddEval3 (`disp0GT.pfm` + `disp1GT.pfm`, or `disp0.pfm` + `disp1.pfm`),
    /// and goat-synth's `middlebury/`.
    Middlebury,
    /// Middlebury 2003/2005/2006 scaled 8-bit maps: `disp2.pgm` + `disp6.pgm`, `disp1.png` +
    /// `disp5.png`.
    MiddleburyScaled,
}

/// One frame with disparity for both views.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DisparityPair {
    /// A stable key (the left disparity's relative path without extension).
    pub key: String,
    /// Left disparity, relative to the root.
    pub left: PathBuf,
    /// Right disparity, relative to the root.
    pub right: PathBuf,
    /// Left image, relative to the root, when found.
    pub left_image: Option<PathBuf>,
    /// Right image, relative to the root, when found.
    pub right_image: Option<PathBuf>,
    /// Output stem for the left view (relative, no extension).
    pub out_left: PathBuf,
    /// Output stem for the right view (relative, no extension).
    pub out_right: PathBuf,
    /// Scale of 8-bit maps (Middlebury 2003-2006), when the layout implies one.
    pub scale: Option<f32>,
}

fn rel(root: &Path, p: &Path) -> PathBuf {
    p.strip_prefix(root).unwrap_or(p).to_path_buf()
}

fn stem_key(p: &Path) -> String {
    p.with_extension("").to_string_lossy().replace('\\', "/")
}

/// Replaces the last path component equal to `from` with `to`.
pub(crate) fn replace_component(p: &Path, from: &str, to: &str) -> Option<PathBuf> {
    let comps: Vec<Component> = p.components().collect();
    let i = comps.iter().rposition(|c| c.as_os_str() == from)?;
    let mut out = PathBuf::new();
    for (j, c) in comps.iter().enumerate() {
        if j == i {
            out.push(to);
        } else {
            out.push(c.as_os_str());
        }
    }
    Some(out)
}

fn existing(root: &Path, candidates: impl IntoIterator<Item = PathBuf>) -> Option<PathBuf> {
    candidates.into_iter().find(|c| root.join(c).is_file())
}

/// Image directories tried for a SceneFlow disparity path, in order.
const SCENEFLOW_IMAGE_DIRS: [&str; 5] = [
    "frames_cleanpass",
    "RGB_cleanpass",
    "frames_finalpass",
    "RGB_finalpass",
    "images",
];

fn sceneflow_pair(
    root: &Path,
    left: &Path,
    pass_first: Option<&str>,
) -> Option<Result<DisparityPair>> {
    let r = rel(root, left);
    if r.parent()?.file_name()? != "left" || !r.components().any(|c| c.as_os_str() == "disparity") {
        return None;
    }
    let right = replace_component(&r, "left", "right")?;
    if !root.join(&right).is_file() {
        return Some(Err(Error::config(
            "pairs",
            format!(
                "no right-view disparity {} for this left one",
                right.display()
            ),
        )
        .at(left)));
    }
    let dirs: Vec<&str> = pass_first.into_iter().chain(SCENEFLOW_IMAGE_DIRS).collect();
    let image = |p: &Path| {
        existing(
            root,
            dirs.iter()
                .filter_map(|d| replace_component(p, "disparity", d))
                .map(|q| q.with_extension("png")),
        )
    };
    let out = replace_component(&r, "disparity", "occlusion")?.with_extension("");
    let out_right = replace_component(&out, "left", "right")?;
    Some(Ok(DisparityPair {
        key: stem_key(&r),
        left_image: image(&r),
        right_image: image(&right),
        left: r,
        right,
        out_left: out,
        out_right,
        scale: None,
    }))
}

/// The files of one Middlebury scene layout.
struct MiddleburyFiles {
    left: &'static str,
    right: &'static str,
    left_image: &'static str,
    right_image: &'static str,
    out_left: &'static str,
    out_right: &'static str,
    /// Scale of the 8-bit maps (None for PFM).
    scale: Option<f32>,
}

const fn mb(files: [&'static str; 6], scale: Option<f32>) -> MiddleburyFiles {
    let [left, right, left_image, right_image, out_left, out_right] = files;
    MiddleburyFiles {
        left,
        right,
        left_image,
        right_image,
        out_left,
        out_right,
        scale,
    }
}

/// 2014 / MiddEval3 (GT and plain names), 2003 quarter size (scale 4), 2005/2006 third size
/// (scale 3).
const MIDDLEBURY: [MiddleburyFiles; 4] = [
    mb(
        [
            "disp0GT.pfm",
            "disp1GT.pfm",
            "im0.png",
            "im1.png",
            "occ0",
            "occ1",
        ],
        None,
    ),
    mb(
        [
            "disp0.pfm",
            "disp1.pfm",
            "im0.png",
            "im1.png",
            "occ0",
            "occ1",
        ],
        None,
    ),
    mb(
        [
            "disp2.pgm",
            "disp6.pgm",
            "im2.ppm",
            "im6.ppm",
            "occ2",
            "occ6",
        ],
        Some(4.0),
    ),
    mb(
        [
            "disp1.png",
            "disp5.png",
            "view1.png",
            "view5.png",
            "occ1",
            "occ5",
        ],
        Some(3.0),
    ),
];

fn middlebury_pair(
    root: &Path,
    left: &Path,
    scaled: bool,
    scale: Option<f32>,
) -> Option<Result<DisparityPair>> {
    let name = left.file_name()?.to_str()?;
    let m = MIDDLEBURY.iter().find(|m| m.left == name)?;
    if m.scale.is_some() != scaled {
        return None;
    }
    let dir = rel(root, left.parent()?);
    let right = dir.join(m.right);
    if !root.join(&right).is_file() {
        return None; // left-only Middlebury scenes are for the flipped-inference pipeline
    }
    let img = |n: &str| existing(root, [dir.join(n)]);
    Some(Ok(DisparityPair {
        key: stem_key(&dir.join(name)),
        left: dir.join(name),
        right,
        left_image: img(m.left_image),
        right_image: img(m.right_image),
        out_left: dir.join(m.out_left),
        out_right: dir.join(m.out_right),
        scale: scale.or(m.scale),
    }))
}

/// Finds every pair below `root` for `layout`, sorted by key. A left disparity whose right
/// counterpart is missing (SceneFlow) is returned as an error item, so a batch reports it and
/// goes on. `pass` puts `frames_finalpass` or another image directory first when looking for
/// SceneFlow images; `scale` overrides the 8-bit scale of Middlebury 2003-2006.
pub fn discover(
    root: &Path,
    layout: PairLayout,
    pass: Option<&str>,
    scale: Option<f32>,
) -> Result<(Vec<DisparityPair>, Vec<Error>)> {
    if !root.is_dir() {
        return Err(Error::config("pairs", "dataset root is not a directory").at(root));
    }
    let want = |l: PairLayout| layout == PairLayout::Auto || layout == l;
    let mut pairs = Vec::new();
    let mut errors = Vec::new();
    for entry in walkdir::WalkDir::new(root).sort_by_file_name() {
        let entry = match entry {
            Ok(e) => e,
            Err(e) => {
                let p = e
                    .path()
                    .map(Path::to_path_buf)
                    .unwrap_or_else(|| root.to_path_buf());
                errors.push(Error::config("pairs", format!("cannot walk: {e}")).at(&p));
                continue;
            }
        };
        if !entry.file_type().is_file() {
            continue;
        }
        let p = entry.path();
        let found = None
            .or_else(|| {
                want(PairLayout::Sceneflow)
                    .then(|| sceneflow_pair(root, p, pass))
                    .flatten()
            })
            .or_else(|| {
                want(PairLayout::Middlebury)
                    .then(|| middlebury_pair(root, p, false, scale))
                    .flatten()
            })
            .or_else(|| {
                want(PairLayout::MiddleburyScaled)
                    .then(|| middlebury_pair(root, p, true, scale))
                    .flatten()
            });
        match found {
            Some(Ok(pair)) => pairs.push(pair),
            Some(Err(e)) => errors.push(e),
            None => {}
        }
    }
    pairs.sort_by(|a, b| a.key.cmp(&b.key));
    pairs.dedup_by(|a, b| a.key == b.key);
    Ok((pairs, errors))
}

/// Reads pairs from a list file: one frame a line, `LEFT_DISP RIGHT_DISP [LEFT_IMAGE
/// RIGHT_IMAGE]`, whitespace-separated, relative to `root`; `#` starts a comment. Outputs mirror
/// the disparity paths (`NAME.pfm` → `NAME` stems).
pub fn from_list(root: &Path, list: &Path, text: &str) -> Result<Vec<DisparityPair>> {
    let mut pairs = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let cols: Vec<&str> = line.split_whitespace().collect();
        if cols.len() != 2 && cols.len() != 4 {
            return Err(Error::config(
                "pairs",
                format!(
                    "line {}: expected 2 or 4 paths, got {}: {line:?}",
                    n + 1,
                    cols.len()
                ),
            )
            .at(list));
        }
        let (l, r) = (PathBuf::from(cols[0]), PathBuf::from(cols[1]));
        let out_left = l.with_extension("");
        let mut out_right = r.with_extension("");
        if out_right == out_left {
            out_right = PathBuf::from(format!("{}.right", out_right.display()));
        }
        pairs.push(DisparityPair {
            key: stem_key(&l),
            left_image: cols
                .get(2)
                .map(PathBuf::from)
                .filter(|p| root.join(p).is_file()),
            right_image: cols
                .get(3)
                .map(PathBuf::from)
                .filter(|p| root.join(p).is_file()),
            left: l,
            right: r,
            out_left,
            out_right,
            scale: None,
        });
    }
    Ok(pairs)
}

/// A frame with left-view ground truth only (KITTI 2012/2015), paths relative to the root.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LeftOnlyFrame {
    /// Stable key (the left image's relative path without extension).
    pub key: String,
    /// Left image.
    pub left_image: PathBuf,
    /// Right image.
    pub right_image: PathBuf,
    /// Left disparity.
    pub disp: PathBuf,
}

/// KITTI layouts: (left images, right images, left disparity) directory names.
const KITTI_DIRS: [(&str, &str, &str); 2] = [
    ("image_2", "image_3", "disp_occ_0"),
    ("colored_0", "colored_1", "disp_occ"),
];

/// Finds KITTI 2015 (`image_2`, `image_3`, `disp_occ_0`) and KITTI 2012 (`colored_0`,
/// `colored_1`, `disp_occ`) frames below `root`, sorted by key; frames without their right image
/// or ground truth are left out.
pub fn discover_kitti(root: &Path) -> Result<Vec<LeftOnlyFrame>> {
    if !root.is_dir() {
        return Err(Error::config("pairs", "dataset root is not a directory").at(root));
    }
    let mut out = Vec::new();
    for entry in walkdir::WalkDir::new(root)
        .sort_by_file_name()
        .into_iter()
        .flatten()
    {
        let p = entry.path();
        if !entry.file_type().is_file() || p.extension().is_none_or(|e| e != "png") {
            continue;
        }
        let r = rel(root, p);
        for (l, rr, d) in KITTI_DIRS {
            if r.parent().and_then(Path::file_name).is_some_and(|n| n == l) {
                let right = replace_component(&r, l, rr);
                let disp = replace_component(&r, l, d);
                if let (Some(right), Some(disp)) = (right, disp) {
                    if root.join(&right).is_file() && root.join(&disp).is_file() {
                        out.push(LeftOnlyFrame {
                            key: stem_key(&r),
                            left_image: r.clone(),
                            right_image: right,
                            disp,
                        });
                    }
                }
            }
        }
    }
    out.sort_by(|a, b| a.key.cmp(&b.key));
    Ok(out)
}

/// Pairs from manifest entries that have disparity for both views (others are left out).
/// Outputs mirror the disparity paths (`disparity/` becomes `occlusion/`, `NAME.pfm` the stem
/// `NAME`), as discovery does.
pub fn from_manifest(entries: &[crate::manifest::Entry]) -> Vec<DisparityPair> {
    entries
        .iter()
        .filter_map(|e| {
            let (l, r) = (e.disp_left.clone()?, e.disp_right.clone()?);
            let stem = |p: &Path| {
                replace_component(p, "disparity", "occlusion")
                    .unwrap_or_else(|| p.to_path_buf())
                    .with_extension("")
            };
            let (out_left, mut out_right) = (stem(&l), stem(&r));
            if out_right == out_left {
                out_right = PathBuf::from(format!("{}.right", out_right.display()));
            }
            Some(DisparityPair {
                key: e.key.clone(),
                left_image: Some(e.left.clone()),
                right_image: Some(e.right.clone()),
                left: l,
                right: r,
                out_left,
                out_right,
                scale: e.disp_scale,
            })
        })
        .collect()
}

/// `path` relative to `base` (both absolute), with `..` where needed.
pub fn relative_path(path: &Path, base: &Path) -> PathBuf {
    let p: Vec<Component> = path.components().collect();
    let b: Vec<Component> = base.components().collect();
    let common = p.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..b.len() {
        out.push("..");
    }
    for c in &p[common..] {
        out.push(c.as_os_str());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::touch;

    #[test]
    fn finds_sceneflow_and_middlebury_pairs_in_stable_order() {
        let t = tempfile::tempdir().unwrap();
        let r = t.path();
        for f in [
            "ft/disparity/TRAIN/A/0001/left/0006.pfm",
            "ft/disparity/TRAIN/A/0001/right/0006.pfm",
            "ft/frames_finalpass/TRAIN/A/0001/left/0006.png",
            "ft/disparity/TRAIN/A/0000/left/0007.pfm",
            "ft/disparity/TRAIN/A/0000/right/0007.pfm",
            "ft/disparity/TRAIN/A/0000/left/0008.pfm", // right missing
            "mb/Motorcycle/disp0GT.pfm",
            "mb/Motorcycle/disp1GT.pfm",
            "mb/Motorcycle/im0.png",
            "mb/LeftOnly/disp0GT.pfm",
            "old/teddy/disp2.pgm",
            "old/teddy/disp6.pgm",
        ] {
            touch(r, f);
        }
        let (pairs, errors) = discover(r, PairLayout::Auto, None, None).unwrap();
        let keys: Vec<&str> = pairs.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(
            keys,
            [
                "ft/disparity/TRAIN/A/0000/left/0007",
                "ft/disparity/TRAIN/A/0001/left/0006",
                "mb/Motorcycle/disp0GT",
                "old/teddy/disp2"
            ]
        );
        assert_eq!(errors.len(), 1);
        assert!(errors[0].to_string().contains("0008.pfm"), "{}", errors[0]);
        let ft = &pairs[1];
        assert_eq!(
            ft.out_left,
            Path::new("ft/occlusion/TRAIN/A/0001/left/0006")
        );
        assert_eq!(
            ft.out_right,
            Path::new("ft/occlusion/TRAIN/A/0001/right/0006")
        );
        assert_eq!(
            ft.left_image.as_deref(),
            Some(Path::new("ft/frames_finalpass/TRAIN/A/0001/left/0006.png"))
        );
        assert_eq!(ft.right_image, None);
        assert_eq!(pairs[2].out_right, Path::new("mb/Motorcycle/occ1"));
        assert_eq!(pairs[3].scale, Some(4.0));
        let (only_mb, _) = discover(r, PairLayout::Middlebury, None, None).unwrap();
        assert_eq!(only_mb.len(), 1);
    }

    #[test]
    fn finds_kitti_frames_with_their_right_image_and_ground_truth() {
        let t = tempfile::tempdir().unwrap();
        let r = t.path();
        for f in [
            "training/image_2/000000_10.png",
            "training/image_3/000000_10.png",
            "training/disp_occ_0/000000_10.png",
            "training/image_2/000001_10.png", // no right image
            "training/disp_occ_0/000001_10.png",
            "k12/colored_0/000005_10.png",
            "k12/colored_1/000005_10.png",
            "k12/disp_occ/000005_10.png",
        ] {
            touch(r, f);
        }
        let frames = discover_kitti(r).unwrap();
        let keys: Vec<&str> = frames.iter().map(|f| f.key.as_str()).collect();
        assert_eq!(
            keys,
            ["k12/colored_0/000005_10", "training/image_2/000000_10"]
        );
        assert_eq!(
            frames[1].disp,
            Path::new("training/disp_occ_0/000000_10.png")
        );
    }

    #[test]
    fn list_files_and_relative_paths() {
        let t = tempfile::tempdir().unwrap();
        let pairs = from_list(t.path(), Path::new("l.txt"), "# c\na/l.pfm b/r.pfm\n\n").unwrap();
        assert_eq!(pairs.len(), 1);
        assert_eq!(pairs[0].out_right, Path::new("b/r"));
        let e = from_list(t.path(), Path::new("l.txt"), "a b c\n").unwrap_err();
        assert!(
            e.to_string()
                .contains("l.txt: pairs: line 1: expected 2 or 4 paths, got 3"),
            "{e}"
        );
        assert_eq!(
            relative_path(Path::new("/d/out/x.npy"), Path::new("/d/root")),
            Path::new("../out/x.npy")
        );
        assert_eq!(
            relative_path(Path::new("/d/root/x"), Path::new("/d/root")),
            Path::new("x")
        );
    }
}
