//! Frames with disparity for both views, as `goat-occgen lr` takes them.
//!
//! A [`DisparityPair`] names a frame's left and right disparity files (relative to the dataset
//! root), its images when they exist, and where its outputs go (relative stems that mirror the
//! dataset, so the root is never written to). Datasets give them through
//! [`crate::dataset::both_view_frames`]; a list file through [`from_list`].

use std::path::{Component, Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};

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
    /// The disparity encoding, where the bytes do not say (Falling Things depth, KITTI PNG).
    #[serde(skip)]
    pub format: Option<crate::DisparityFormat>,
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

/// The rows of a list file (`list`, its `text`): each line's whitespace-separated columns,
/// `#` starting a comment, blank lines skipped. A row whose column count is not one of
/// `counts` is an error naming the file, the line and `expected` (what a row holds).
pub(crate) fn list_rows<'t>(
    list: &Path,
    text: &'t str,
    counts: &[usize],
    expected: &str,
) -> Result<Vec<Vec<&'t str>>> {
    let mut rows = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let cols: Vec<&str> = line.split_whitespace().collect();
        if !counts.contains(&cols.len()) {
            return Err(Error::config(
                "pairs",
                format!(
                    "line {}: expected {expected}, got {} fields: {line:?}",
                    n + 1,
                    cols.len()
                ),
            )
            .at(list));
        }
        rows.push(cols);
    }
    Ok(rows)
}

/// Reads pairs from a list file: one frame a line, `LEFT_DISP RIGHT_DISP [LEFT_IMAGE
/// RIGHT_IMAGE]`, whitespace-separated, relative to `root`; `#` starts a comment. Outputs mirror
/// the disparity paths (`NAME.pfm` → `NAME` stems).
pub fn from_list(root: &Path, list: &Path, text: &str) -> Result<Vec<DisparityPair>> {
    let mut pairs = Vec::new();
    for cols in list_rows(list, text, &[2, 4], "2 or 4 paths")? {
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
            format: None,
        });
    }
    Ok(pairs)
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

    #[test]
    fn list_files_and_relative_paths() {
        let t = tempfile::tempdir().unwrap();
        let pairs = from_list(t.path(), Path::new("l.txt"), "# c\na/l.pfm b/r.pfm\n\n").unwrap();
        assert_eq!(pairs.len(), 1);
        assert_eq!(pairs[0].out_right, Path::new("b/r"));
        let e = from_list(t.path(), Path::new("l.txt"), "a b c\n").unwrap_err();
        assert!(
            e.to_string()
                .contains("l.txt: pairs: line 1: expected 2 or 4 paths, got 3 fields"),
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
