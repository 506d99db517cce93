//! `goat-augment preview`: an offline HTML page and PNGs showing samples and their augmented
//! variants side by side (left, right, colourised disparity, occlusion overlaid on the left
//! image), captioned with the parameters drawn, plus one contact-sheet PNG.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use ::image::{imageops, DynamicImage, Rgb, RgbImage};
use rayon::prelude::*;
use serde_json::Value;

use super::{Pipeline, StereoSample};
use crate::colormap::colorize;
use crate::error::Result;
use crate::formats::write_image;
use crate::io::write_atomic;

/// A sample to preview, with its key (the augmentation seed depends on it).
#[derive(Debug, Clone)]
pub struct PreviewSample {
    /// Stable key.
    pub key: String,
    /// The sample.
    pub sample: StereoSample,
}

/// The left image with occluded pixels tinted red.
fn overlay(img: &RgbImage, occ: &crate::Mask) -> RgbImage {
    let mut out = img.clone();
    for (i, p) in out.pixels_mut().enumerate() {
        if occ.data()[i] {
            p.0 = [((u16::from(p[0]) + 255) / 2) as u8, p[1] / 2, p[2] / 2];
        }
    }
    out
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A short caption: the ops that applied and their drawn values.
fn caption(log: &[Value]) -> String {
    let parts: Vec<String> = log
        .iter()
        .filter(|v| v.get("applied").and_then(Value::as_bool) != Some(false))
        .map(|v| {
            let mut v = v.clone();
            if let Some(o) = v.as_object_mut() {
                o.remove("applied");
            }
            v.to_string()
        })
        .collect();
    if parts.is_empty() {
        "no op applied".into()
    } else {
        parts.join("; ")
    }
}

/// Writes `index.html`, the PNGs it links and `contact-sheet.png` under `out`; returns the
/// HTML's path. Variant 0 of each sample is the original; variant `v` is the pipeline applied
/// with key `KEY/copyV`, as the shard writer names copies.
pub fn write_preview(
    out: &Path,
    samples: &[PreviewSample],
    pipeline: &Pipeline,
    seed: u64,
    variants: usize,
) -> Result<PathBuf> {
    // Per sample, per variant: (files written, caption, left thumbnail).
    type Cell = (Vec<(String, String)>, String, RgbImage);
    let rows: Vec<Result<Vec<Cell>>> = samples
        .par_iter()
        .enumerate()
        .map(|(i, ps)| {
            let mut cells = Vec::new();
            for v in 0..=variants {
                let (s, cap) = if v == 0 {
                    (ps.sample.clone(), "original".to_string())
                } else {
                    let (s, log) =
                        pipeline.apply(&ps.sample, seed, &format!("{}/copy{v}", ps.key))?;
                    (s, caption(&log))
                };
                let mut files = Vec::new();
                let mut save = |what: &str, img: &RgbImage| -> Result<()> {
                    let name = format!("s{i:03}-v{v}-{what}.png");
                    write_image(&out.join(&name), &DynamicImage::ImageRgb8(img.clone()))?;
                    files.push((what.to_string(), name));
                    Ok(())
                };
                save("left", &s.left)?;
                save("right", &s.right)?;
                if let Some(d) = &s.disp_left {
                    save("disparity", &colorize(d, None))?;
                }
                if let Some(o) = &s.occ_left {
                    save("occlusion", &overlay(&s.left, o))?;
                }
                let tw = 240u32;
                let th = (s.left.height() * tw / s.left.width().max(1)).max(1);
                let thumb = imageops::resize(&s.left, tw, th, imageops::FilterType::Triangle);
                cells.push((files, cap, thumb));
            }
            Ok(cells)
        })
        .collect();
    let mut html = String::from(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>goat-augment preview</title>\n<style>body{font-family:sans-serif;background:#222;color:#ddd}img{max-width:320px;margin:2px}td{vertical-align:top;padding:4px}.cap{font-size:11px;max-width:1300px;word-break:break-all}</style></head><body>\n<h1>goat-augment preview</h1>\n",
    );
    let _ = writeln!(html, "<p>seed {seed}, {variants} variants per sample</p>");
    let mut sheet_cells = Vec::new();
    for (ps, row) in samples.iter().zip(rows) {
        let row = row?;
        let _ = writeln!(html, "<h2>{}</h2>\n<table>", escape(&ps.key));
        for (v, (files, cap, thumb)) in row.into_iter().enumerate() {
            html += "<tr><td>";
            for (what, name) in &files {
                let _ = write!(html, "<img src=\"{name}\" alt=\"{what}\" title=\"{what}\">");
            }
            let _ = writeln!(
                html,
                "<div class=\"cap\">variant {v}: {}</div></td></tr>",
                escape(&cap)
            );
            sheet_cells.push((sheet_cells.len(), v, thumb));
        }
        html += "</table>\n";
    }
    html += "<p>contact sheet: <img src=\"contact-sheet.png\" alt=\"contact sheet\"></p>\n</body></html>\n";
    // Contact sheet: one row per sample, one column per variant.
    let cols = variants + 1;
    let cw = 240u32;
    let chh = sheet_cells.iter().map(|c| c.2.height()).max().unwrap_or(1);
    let rows_n = samples.len().max(1) as u32;
    let mut sheet = RgbImage::from_pixel(cw * cols as u32, chh * rows_n, Rgb([32, 32, 32]));
    for (k, v, thumb) in &sheet_cells {
        let r = (*k / cols) as u32;
        imageops::overlay(
            &mut sheet,
            thumb,
            i64::from(cw * *v as u32),
            i64::from(chh * r),
        );
    }
    write_image(
        &out.join("contact-sheet.png"),
        &DynamicImage::ImageRgb8(sheet),
    )?;
    let index = out.join("index.html");
    write_atomic(&index, html.as_bytes())?;
    Ok(index)
}
