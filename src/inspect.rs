//! Summaries of disparity files for `goat-inspect`: format, size, valid fraction, range, and
//! warnings about content that usually means a loader bug or a wrong release.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::disparity::DisparityMap;
use crate::error::Result;
use crate::formats::{self, DisparityFormat, ReadOptions};

/// Statistics of a disparity map's valid pixels.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stats {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Number of pixels with ground truth.
    pub valid: usize,
    /// `valid / (width · height)`.
    pub valid_fraction: f64,
    /// Smallest valid value (`None` when no pixel is valid).
    pub min: Option<f32>,
    /// Largest valid value.
    pub max: Option<f32>,
    /// Mean of the valid values.
    pub mean: Option<f64>,
    /// Number of valid pixels below zero.
    pub negative: usize,
    /// Number of valid pixels at or beyond the image width.
    pub beyond_width: usize,
}

impl Stats {
    /// Computes the statistics of `map`.
    pub fn of(map: &DisparityMap) -> Stats {
        let (mut n, mut sum, mut min, mut max) = (0usize, 0f64, f32::INFINITY, f32::NEG_INFINITY);
        let (mut neg, mut wide) = (0usize, 0usize);
        let w = map.width() as f32;
        for &v in map.data() {
            if v.is_finite() {
                n += 1;
                sum += f64::from(v);
                min = min.min(v);
                max = max.max(v);
                neg += usize::from(v < 0.0);
                wide += usize::from(v.abs() >= w);
            }
        }
        Stats {
            width: map.width(),
            height: map.height(),
            valid: n,
            valid_fraction: n as f64 / map.data().len() as f64,
            min: (n > 0).then_some(min),
            max: (n > 0).then_some(max),
            mean: (n > 0).then(|| sum / n as f64),
            negative: neg,
            beyond_width: wide,
        }
    }

    /// Human-readable warnings about suspicious content.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if self.valid == 0 {
            w.push("no pixel has ground truth".to_string());
        } else if self.negative == self.valid {
            w.push(format!(
                "all {} valid disparities are negative (max {}): the SceneFlow DispNet/FlowNet2.0 \"subset\" release stores them negated; negate them before use",
                self.valid,
                self.max.unwrap_or(0.0)
            ));
        } else if self.negative > 0 {
            w.push(format!(
                "{} valid disparities are negative (min {})",
                self.negative,
                self.min.unwrap_or(0.0)
            ));
        }
        if self.beyond_width > 0 {
            w.push(format!(
                "{} disparities are at or beyond the image width {} (max {}): wrong scale or units?",
                self.beyond_width,
                self.width,
                self.max.unwrap_or(0.0)
            ));
        }
        w
    }
}

/// The report for one file.
#[derive(Debug, Clone, Serialize)]
pub struct FileReport {
    /// The file.
    pub path: PathBuf,
    /// The format it was read as.
    pub format: DisparityFormat,
    /// Statistics.
    #[serde(flatten)]
    pub stats: Stats,
    /// Warnings.
    pub warnings: Vec<String>,
}

impl FileReport {
    /// One human-readable block.
    pub fn render_text(&self) -> String {
        let s = &self.stats;
        let f = |v: Option<f32>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
        let mut out = format!(
            "{}\n  format  {}\n  size    {}x{}\n  valid   {} of {} ({:.2}%)\n  range   {} .. {}   mean {}\n",
            self.path.display(),
            self.format.name(),
            s.width,
            s.height,
            s.valid,
            s.width * s.height,
            100.0 * s.valid_fraction,
            f(s.min),
            f(s.max),
            s.mean.map_or("-".to_string(), |v| format!("{v:.4}")),
        );
        for w in &self.warnings {
            out += &format!("  warning: {w}\n");
        }
        out
    }
}

/// Reads `path` and reports on it; returns the map too, for conversion or colouring.
pub fn inspect_file(path: &Path, opts: &ReadOptions) -> Result<(FileReport, DisparityMap)> {
    let (map, format) = formats::read_disparity(path, opts)?;
    let stats = Stats::of(&map);
    let warnings = stats.warnings();
    Ok((
        FileReport {
            path: path.to_path_buf(),
            format,
            stats,
            warnings,
        },
        map,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warns_on_negated_subset_and_beyond_width() {
        let m = DisparityMap::new(4, 1, vec![-1.0, -2.5, f32::INFINITY, -3.0]).unwrap();
        let s = Stats::of(&m);
        assert_eq!(
            (s.valid, s.negative, s.min, s.max),
            (3, 3, Some(-3.0), Some(-1.0))
        );
        let w = s.warnings();
        assert!(w[0].contains("negated"), "{w:?}");
        let m = DisparityMap::new(4, 1, vec![1.0, 2.0, 4.0, 9.0]).unwrap();
        let w = Stats::of(&m).warnings();
        assert!(
            w.len() == 1 && w[0].contains("2 disparities are at or beyond the image width 4"),
            "{w:?}"
        );
        assert!(
            Stats::of(&DisparityMap::filled(2, 2, f32::NAN)).warnings()[0].contains("no pixel")
        );
    }
}
