//! `goat-augment preview`: an offline HTML page and PNGs showing samples and their augmented
//! variants side by side (left, right, colourised disparity, occlusion overlaid on the left
//! image), captioned with the parameters drawn (one line per op, rounded for people, with the
//! exact JSON one click away), plus one contact-sheet PNG.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use ::image::{imageops, DynamicImage, Rgb, RgbImage};
use rayon::prelude::*;
use serde_json::Value;

use super::{Pipeline, StereoSample};
use crate::colormap::colorize;
use crate::dataset::{both_view_frames, left_only_frames, PairLayout};
use crate::error::{Error, Result};
use crate::formats::{self, ReadOptions};
use crate::io::write_atomic;
use crate::paths::InputRoot;
use crate::{Convention, Limits};

/// A sample to preview, with its key (the augmentation seed depends on it).
#[derive(Debug, Clone)]
pub struct PreviewSample {
    /// Stable key.
    pub key: String,
    /// The sample.
    pub sample: StereoSample,
    /// The files it was read from (none of them is ever an output of the preview).
    pub sources: Vec<PathBuf>,
}

/// Where a preview takes its samples from.
#[derive(Debug, Clone, Copy)]
pub enum PreviewSource<'a> {
    /// One sample named file by file (keyed by the left image's stem); with `root`, the files
    /// are relative to it and must resolve inside it, as a manifest's do.
    Files {
        /// The dataset root the files are named in, if one was given.
        root: Option<&'a Path>,
        /// Left image.
        left: &'a Path,
        /// Right image.
        right: &'a Path,
        /// Left disparity.
        disp: Option<&'a Path>,
        /// Right disparity.
        disp_right: Option<&'a Path>,
    },
    /// The first entries of a manifest whose paths are relative to `root`.
    Manifest {
        /// Dataset root.
        root: &'a Path,
        /// The manifest file.
        manifest: &'a Path,
    },
    /// The frames found under a dataset root: left-only ground truth (KITTI) first, then the
    /// layouts with disparity for both views.
    Root(&'a Path),
}

/// Reads one sample from files named relative to `root` (each must resolve inside it, unless
/// the root allows otherwise: no byte of a file outside is read), or as given where there is no
/// root; where both views have disparity, the occlusion of the overlay comes from the
/// left-right check (Middlebury convention).
fn load(
    root: Option<&InputRoot>,
    (left, right): (&Path, &Path),
    (disp, disp_right): (Option<&Path>, Option<&Path>),
    opts: &ReadOptions,
) -> Result<(StereoSample, Vec<PathBuf>)> {
    let resolve = |p: &Path| match root {
        Some(r) => r.resolve(p),
        None => Ok(p.to_path_buf()),
    };
    let (left, right) = (resolve(left)?, resolve(right)?);
    let (disp, disp_right) = (
        disp.map(resolve).transpose()?,
        disp_right.map(resolve).transpose()?,
    );
    let l = Limits::default();
    let mut s = StereoSample::new(
        formats::read_rgb8(&left, &l)?,
        formats::read_rgb8(&right, &l)?,
    )?;
    let read = |p: &PathBuf| formats::read_disparity(p, opts).map(|(d, _)| d);
    s.truth.disp_left = disp.as_ref().map(read).transpose()?;
    s.truth.disp_right = disp_right.as_ref().map(read).transpose()?;
    if let (Some(dl), Some(dr)) = (&s.truth.disp_left, &s.truth.disp_right) {
        let (ll, lr) = Convention::Middlebury.check().run(dl, dr)?;
        s.truth.occ_left = Some(ll.occlusion_mask());
        s.truth.occ_right = Some(lr.occlusion_mask());
    }
    s.check().map_err(|e| e.at(&left))?;
    let sources = [Some(left), Some(right), disp, disp_right]
        .into_iter()
        .flatten()
        .collect();
    Ok((s, sources))
}

/// Reads up to `limit` samples of `source` (an explicit sample always). A sample of a manifest
/// or a root that cannot be read goes to `on_error`, as it fails, and the others go on; an
/// explicit sample that cannot be read, or a manifest or root that cannot be listed, is the
/// error. Files named in a root must resolve inside it unless `allow_outside`.
pub fn load_samples(
    source: PreviewSource,
    limit: usize,
    allow_outside: bool,
    mut on_error: impl FnMut(Error),
) -> Result<Vec<PreviewSample>> {
    let mut samples = Vec::new();
    let mut add = |samples: &mut Vec<PreviewSample>,
                   key: &str,
                   loaded: Result<(StereoSample, Vec<PathBuf>)>| match loaded {
        Ok((sample, sources)) => samples.push(PreviewSample {
            key: key.to_string(),
            sample,
            sources,
        }),
        Err(e) => on_error(e),
    };
    let confined = |root: &Path| InputRoot::new(root, allow_outside);
    match source {
        PreviewSource::Files {
            root,
            left,
            right,
            disp,
            disp_right,
        } => {
            let root = root.map(confined).transpose()?;
            let key = left.file_stem().unwrap_or_default().to_string_lossy();
            let views = (left, right);
            let sample = load(
                root.as_ref(),
                views,
                (disp, disp_right),
                &ReadOptions::default(),
            )?;
            add(&mut samples, &key, Ok(sample));
        }
        PreviewSource::Manifest { root, manifest } => {
            let inside = confined(root)?;
            for e in crate::manifest::read(manifest)?.iter().take(limit) {
                let opts = e.read_options(Limits::default());
                let disps = (e.disp_left.as_deref(), e.disp_right.as_deref());
                let s = load(Some(&inside), (&e.left, &e.right), disps, &opts);
                add(&mut samples, &e.key, s);
            }
        }
        PreviewSource::Root(root) => {
            let inside = confined(root)?;
            for f in left_only_frames(root)?.iter().take(limit) {
                let read = ReadOptions {
                    format: f.format,
                    ..Default::default()
                };
                let views = (f.left_image.as_path(), f.right_image.as_path());
                let s = load(Some(&inside), views, (Some(&f.disp), None), &read);
                add(&mut samples, &f.key, s);
            }
            let (pairs, _) = both_view_frames(root, PairLayout::Auto, None, None)?;
            let with_images = pairs
                .iter()
                .filter_map(|p| Some((p, p.left_image.as_deref()?, p.right_image.as_deref()?)));
            for (p, l, r) in with_images.take(limit.saturating_sub(samples.len())) {
                let read = ReadOptions {
                    scale: p.scale,
                    format: p.format,
                    ..Default::default()
                };
                let disps = (Some(p.left.as_path()), Some(p.right.as_path()));
                let s = load(Some(&inside), (l, r), disps, &read);
                add(&mut samples, &p.key, s);
            }
        }
    }
    Ok(samples)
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

/// A number for people: two decimals.
fn num(v: &Value) -> String {
    v.as_f64()
        .map_or_else(|| v.to_string(), |x| format!("{x:.2}"))
}

/// A whole number (a size or a position).
fn int(v: &Value) -> String {
    v.as_u64().map_or_else(|| v.to_string(), |x| x.to_string())
}

/// `brightness 0.97, contrast 0.93, gamma 1.13` of one view's chromatic factors.
fn factors(v: &Value) -> String {
    ["brightness", "contrast", "gamma"]
        .iter()
        .map(|k| format!("{k} {}", num(&v[k])))
        .collect::<Vec<_>>()
        .join(", ")
}

/// `L 52.3±20.1, a 1.2±4.0, b 3.1±7.9` of LAB statistics.
fn lab(v: &Value) -> String {
    (0..3)
        .map(|i| {
            let f = |x: &Value| {
                x.as_f64()
                    .map_or_else(|| x.to_string(), |x| format!("{x:.1}"))
            };
            let (m, s) = (f(&v["mean"][i]), f(&v["std"][i]));
            format!("{} {m}±{s}", ["L", "a", "b"][i])
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// `74x73 at (185, 233)`: a rectangle's size and top-left corner.
fn rect(v: &Value) -> String {
    let (w, h) = (int(&v["width"]), int(&v["height"]));
    format!("{w}x{h} at ({}, {})", int(&v["x0"]), int(&v["y0"]))
}

/// One op's record (as [`Pipeline::apply`] logs it) for people: the op and its drawn values,
/// rounded. `None` for an op that was not applied and says no reason.
fn describe(r: &Value) -> Option<String> {
    let op = r["op"].as_str().unwrap_or("?");
    if r["applied"] == Value::Bool(false) {
        return r["reason"]
            .as_str()
            .map(|why| format!("{op}: not applied ({why})"));
    }
    Some(match op {
        "chromatic" if r["asymmetric"] == Value::Bool(true) => format!(
            "chromatic: left {}; right {} (drawn per view)",
            factors(&r["left"]),
            factors(&r["right"])
        ),
        "chromatic" => format!("chromatic: {} (same both views)", factors(&r["left"])),
        "lab_transfer" => format!(
            "lab_transfer: to {} (left was {}; right was {})",
            lab(&r["target"]),
            lab(&r["source_left"]),
            lab(&r["source_right"])
        ),
        "vertical_offset" => {
            let dy = r["dy"].as_f64().unwrap_or(0.0);
            let way = if dy > 0.0 {
                " up"
            } else if dy < 0.0 {
                " down"
            } else {
                ""
            };
            format!("vertical_offset: right view moved {:.2} px{way}", dy.abs())
        }
        "vertical_flip" => "vertical_flip: both views upside down".to_string(),
        "asymmetric_mask" => {
            let rects = r["rects"].as_array().map_or(&[][..], Vec::as_slice);
            let rects: Vec<String> = rects.iter().map(rect).collect();
            let newly = int(&r["newly_occluded"]);
            let rects = rects.join(", ");
            format!("asymmetric_mask: right view {rects}, {newly} left pixels newly occluded")
        }
        "random_crop" => format!("random_crop: {}", rect(r)),
        "swap_flip" => "swap_flip: views swapped and mirrored".to_string(),
        _ => {
            let mut v = r.clone();
            if let Some(o) = v.as_object_mut() {
                o.remove("applied");
            }
            v.to_string()
        }
    })
}

/// The caption of a variant: one line per op that applied (or says why not), then the exact
/// JSON of every record in a `<details>` element.
fn caption(log: &[Value]) -> String {
    let lines: Vec<String> = log.iter().filter_map(describe).collect();
    let mut html = String::from("<ul>");
    if lines.is_empty() {
        html += "<li>no op applied</li>";
    }
    for l in &lines {
        let _ = write!(html, "<li>{}</li>", escape(l));
    }
    let records: Vec<String> = log.iter().map(|r| format!("  {r}")).collect();
    let json = format!("[\n{}\n]", records.join(",\n"));
    let _ = write!(
        html,
        "</ul><details><summary>JSON</summary><pre>{}</pre></details>",
        escape(&json)
    );
    html
}

const STYLE: &str = "body{font-family:sans-serif;background:#222;color:#ddd}\
img{max-width:320px;margin:2px}td{vertical-align:top;padding:4px}\
.cap{font-size:13px;line-height:1.4;max-width:1300px}.cap ul{margin:2px 0;padding-left:20px}\
summary{cursor:pointer;color:#9ab}\
pre{font-size:11px;white-space:pre-wrap;word-break:break-all;background:#111;padding:4px}";

/// Writes `index.html`, the PNGs it links and `contact-sheet.png` under `out`; returns the
/// HTML's path. Variant 0 of each sample is the original; variant `v` is the pipeline applied
/// with key `KEY/copyV`, as the shard writer names copies. No sample is an error.
pub fn write_preview(
    out: &Path,
    other_inputs: &[&Path],
    samples: &[PreviewSample],
    pipeline: &Pipeline,
    seed: u64,
    variants: usize,
) -> Result<PathBuf> {
    if samples.is_empty() {
        return Err(Error::config("augment", "no sample with both images found"));
    }
    // Every image is made in memory before the first file is written, so a run refused on the
    // way (a crop larger than the images) leaves nothing behind: bounded here up front.
    // Per variant (the original is one more): 4 images per sample, each held as RGB and as
    // PNG bytes (about 1.7 times the RGB size measured; 2 here).
    let largest = samples
        .iter()
        .map(|ps| u64::from(ps.sample.left.width()) * u64::from(ps.sample.left.height()) * 3)
        .max()
        .unwrap_or(0);
    let per_variant = 4 * 2 * largest * samples.len() as u64;
    Limits::default().check_flag(
        "augment",
        "--variants",
        variants as u64,
        ("preview variants of every sample", per_variant, per_variant),
    )?;
    // No output may be one of the inputs.
    let inputs = crate::paths::Inputs::of(
        samples
            .iter()
            .flat_map(|s| s.sources.iter().map(PathBuf::as_path))
            .chain(other_inputs.iter().copied()),
    );
    // Per sample, per variant: (files and their bytes, caption, left thumbnail).
    type Cell = (Vec<(String, String, Vec<u8>)>, String, RgbImage);
    let rows: Vec<Result<Vec<Cell>>> = samples
        .par_iter()
        .enumerate()
        .map(|(i, ps)| {
            let mut cells = Vec::new();
            for v in 0..=variants {
                let (s, cap) = if v == 0 {
                    (ps.sample.clone(), "<ul><li>original</li></ul>".to_string())
                } else {
                    let (s, log) =
                        pipeline.apply(&ps.sample, seed, &format!("{}/copy{v}", ps.key))?;
                    (s, caption(&log))
                };
                let mut files = Vec::new();
                let mut save = |what: &str, img: &RgbImage| -> Result<()> {
                    let name = format!("s{i:03}-v{v}-{what}.png");
                    let bytes = formats::image::encode(
                        &DynamicImage::ImageRgb8(img.clone()),
                        formats::image::ImageEncoding::Png,
                    )?;
                    files.push((what.to_string(), name, bytes));
                    Ok(())
                };
                save("left", &s.left)?;
                save("right", &s.right)?;
                if let Some(d) = &s.truth.disp_left {
                    save("disparity", &colorize(d, None))?;
                }
                if let Some(o) = &s.truth.occ_left {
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
    let mut html = format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>goat-augment preview</title>\n<style>{STYLE}</style></head><body>\n<h1>goat-augment preview</h1>\n"
    );
    let _ = writeln!(html, "<p>seed {seed}, {variants} variants per sample</p>");
    let mut sheet_cells = Vec::new();
    let rows: Vec<Vec<Cell>> = rows.into_iter().collect::<Result<_>>()?;
    let mut writes: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    for (ps, row) in samples.iter().zip(rows) {
        let _ = writeln!(html, "<h2>{}</h2>\n<table>", escape(&ps.key));
        for (v, (files, cap, thumb)) in row.into_iter().enumerate() {
            html += "<tr><td>";
            for (what, name, bytes) in files {
                writes.push((out.join(&name), bytes));
                let _ = write!(html, "<img src=\"{name}\" alt=\"{what}\" title=\"{what}\">");
            }
            let _ = writeln!(
                html,
                "<div class=\"cap\"><b>variant {v}</b>{cap}</div></td></tr>"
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
    let sheet = formats::image::encode(
        &DynamicImage::ImageRgb8(sheet),
        formats::image::ImageEncoding::Png,
    )?;
    writes.push((out.join("contact-sheet.png"), sheet));
    let index = out.join("index.html");
    writes.push((index.clone(), html.into_bytes()));
    for (path, _) in &writes {
        inputs.check_output("--out", path)?;
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    for (path, bytes) in &writes {
        write_atomic(path, bytes)?;
    }
    Ok(index)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn one(r: Value) -> String {
        describe(&r).expect("a line")
    }

    #[test]
    fn chromatic_captions_round_the_factors() {
        let f = json!({"brightness": 0.9682919979095459, "contrast": 0.93, "gamma": 1.1349});
        let g = json!({"brightness": 1.2, "contrast": 0.8, "gamma": 1.0});
        assert_eq!(
            one(
                json!({"op": "chromatic", "applied": true, "asymmetric": false, "left": f, "right": f})
            ),
            "chromatic: brightness 0.97, contrast 0.93, gamma 1.13 (same both views)"
        );
        assert_eq!(
            one(
                json!({"op": "chromatic", "applied": true, "asymmetric": true, "left": f, "right": g})
            ),
            "chromatic: left brightness 0.97, contrast 0.93, gamma 1.13; right brightness 1.20, \
             contrast 0.80, gamma 1.00 (drawn per view)"
        );
    }

    #[test]
    fn lab_transfer_caption_gives_target_and_sources() {
        let s = |m: f64| json!({"mean": [m, 1.25, -3.0], "std": [20.04, 4.0, 7.96]});
        assert_eq!(
            one(json!({"op": "lab_transfer", "applied": true, "source_left": s(45.0),
                "source_right": s(46.0), "target": s(52.34)})),
            "lab_transfer: to L 52.3±20.0, a 1.2±4.0, b -3.0±8.0 (left was L 45.0±20.0, a 1.2±4.0, \
             b -3.0±8.0; right was L 46.0±20.0, a 1.2±4.0, b -3.0±8.0)"
        );
    }

    #[test]
    fn vertical_offset_caption_says_which_way() {
        let r = |dy: f64| one(json!({"op": "vertical_offset", "applied": true, "dy": dy}));
        assert_eq!(r(1.234), "vertical_offset: right view moved 1.23 px up");
        assert_eq!(r(-0.5), "vertical_offset: right view moved 0.50 px down");
        assert_eq!(r(0.0), "vertical_offset: right view moved 0.00 px");
    }

    #[test]
    fn flip_captions() {
        assert_eq!(
            one(json!({"op": "vertical_flip", "applied": true})),
            "vertical_flip: both views upside down"
        );
        assert_eq!(
            one(json!({"op": "swap_flip", "applied": true})),
            "swap_flip: views swapped and mirrored"
        );
        assert_eq!(
            one(json!({"op": "swap_flip", "applied": false, "reason": "no right-view disparity"})),
            "swap_flip: not applied (no right-view disparity)"
        );
        assert_eq!(
            describe(&json!({"op": "swap_flip", "applied": false})),
            None
        );
    }

    #[test]
    fn mask_and_crop_captions_give_sizes_and_corners() {
        let rect = |x0, y0, w, h| json!({"x0": x0, "y0": y0, "width": w, "height": h});
        assert_eq!(
            one(json!({"op": "asymmetric_mask", "applied": true,
                "rects": [rect(185, 233, 74, 73)], "newly_occluded": 0})),
            "asymmetric_mask: right view 74x73 at (185, 233), 0 left pixels newly occluded"
        );
        assert_eq!(
            one(json!({"op": "asymmetric_mask", "applied": true,
                "rects": [rect(1, 2, 3, 4), rect(5, 6, 7, 8)], "newly_occluded": 12})),
            "asymmetric_mask: right view 3x4 at (1, 2), 7x8 at (5, 6), 12 left pixels newly occluded"
        );
        let mut crop = rect(12, 5, 640, 320);
        crop["op"] = json!("random_crop");
        assert_eq!(one(crop), "random_crop: 640x320 at (12, 5)");
    }

    #[test]
    fn unknown_ops_show_their_record() {
        assert_eq!(
            one(json!({"op": "new_op", "applied": true, "k": 1})),
            r#"{"k":1,"op":"new_op"}"#
        );
    }

    #[test]
    fn captions_list_each_op_and_keep_the_json() {
        let log = [
            json!({"op": "vertical_flip", "applied": true}),
            json!({"op": "vertical_offset", "applied": false}),
            json!({"op": "random_crop", "x0": 1, "y0": 2, "width": 3, "height": 4}),
        ];
        let html = caption(&log);
        assert!(html.starts_with(
            "<ul><li>vertical_flip: both views upside down</li><li>random_crop: 3x4 at (1, 2)</li></ul>"
        ), "{html}");
        assert!(
            html.contains("<details><summary>JSON</summary><pre>[\n  {&quot;applied&quot;:true")
        );
        assert!(
            html.contains("{&quot;applied&quot;:false,&quot;op&quot;:&quot;vertical_offset&quot;}")
        );
        assert!(caption(&log[1..2]).starts_with("<ul><li>no op applied</li></ul>"));
    }

    #[test]
    fn captions_of_a_real_pipeline_name_every_applied_op() {
        let s = StereoSample::new(RgbImage::new(700, 400), RgbImage::new(700, 400)).unwrap();
        let (_, log) = super::super::goat_pipeline().apply(&s, 3, "k").unwrap();
        let lines: Vec<String> = log.iter().filter_map(describe).collect();
        let applied = log.iter().filter(|r| r["applied"] != json!(false)).count();
        assert_eq!(lines.len(), applied);
        assert!(lines.iter().all(|l| !l.contains('{')), "{lines:?}");
    }
}
