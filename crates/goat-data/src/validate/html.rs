//! goat-validate's HTML report (`--html DIR`): one self-contained page that a browser opens from
//! disk, with no server and no external URL (`docs/tools/goat-validate.md`).
//!
//! The page has, in order: the totals; per (dataset, split) the sample counts and problems; per
//! family histograms of disparity, valid fraction and occluded fraction; per problem class a strip
//! of its worst frames (left image, colourised disparity, occlusion overlay, the file the problem
//! names outlined); every problem, each linked to its frame; and a card per frame with problems.
//!
//! Safety of a page made from someone else's dataset: every string taken from the dataset (keys,
//! paths, dataset and split names, messages quoting them) is HTML-escaped, and the page's content
//! security policy allows no network at all, images only as `data:` URIs, and only the page's own
//! script (by its SHA-256), so a string that escaped escaping could still not run or fetch. Its
//! size is bounded whatever the dataset: thumbnails per class, rows and frame cards are capped,
//! and long strings are cut.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use image::imageops::FilterType;
use image::{Rgb, RgbImage};
use rayon::prelude::*;
use sha2::{Digest, Sha256};

use super::{Issue, Report, Severity};
use crate::dataset::Family;
use crate::disparity::Mask;
use crate::error::{Error, Problem};
use crate::formats;
use crate::loader::{read_truth, OcclusionRule};
use crate::manifest::Entry;
use crate::occlusion::{Convention, LeftOnly};
use crate::paths::InputRoot;
use crate::Limits;

/// The `generator` the page names in its head: how a rerun recognises its own earlier report
/// (which it may replace) among a user's files (which it never replaces).
pub const HTML_GENERATOR: &str = "goat-validate";

/// What [`render_html`] puts on the page.
#[derive(Debug, Clone, Copy)]
pub struct HtmlOptions {
    /// Frames shown as thumbnails per problem class, the worst first.
    pub thumbs_per_class: usize,
    /// Width of a thumbnail in pixels (its height follows the frame's aspect ratio, at most twice
    /// the width).
    pub thumb_width: u32,
    /// Problems listed, and frame cards shown, at most (the text and JSON reports list all).
    pub max_listed: usize,
    /// Decoding limits.
    pub limits: Limits,
    /// Read files that resolve outside the root (as the validation itself did).
    pub allow_outside_root: bool,
}

impl Default for HtmlOptions {
    fn default() -> Self {
        Self {
            thumbs_per_class: 6,
            thumb_width: 192,
            max_listed: 2000,
            limits: Limits::default(),
            allow_outside_root: false,
        }
    }
}

/// Whether `path` holds a report as [`render_html`] writes one (so a rerun may replace it).
pub fn is_html_report(path: &Path) -> bool {
    let small = std::fs::symlink_metadata(path).is_ok_and(|m| m.is_file() && m.len() < 1 << 30);
    let needle = format!("<meta name=\"generator\" content=\"{HTML_GENERATOR}\">");
    small
        && std::fs::read(path).is_ok_and(|b| {
            b.starts_with(b"<!DOCTYPE html>")
                && b.windows(needle.len()).any(|w| w == needle.as_bytes())
        })
}

/// The page's file name inside the report directory.
pub const HTML_FILE: &str = "index.html";

/// The page's path inside report directory `dir`, after the checks every output passes: `dir` is
/// not inside the dataset `root` (symlinks resolved) unless `inside_root` says it may be, and an
/// existing page there is a report of an earlier run ([`is_html_report`]), never a user's file.
pub fn html_report_path(dir: &Path, root: &Path, inside_root: bool) -> crate::Result<PathBuf> {
    if std::fs::metadata(dir).is_ok_and(|m| !m.is_dir()) {
        return Err(Error::config(
            "validate",
            "--html names a directory for the report (its index.html); this is a file",
        )
        .at(dir));
    }
    let real_dir = crate::paths::resolve_output(&dir.join(HTML_FILE));
    let real_root = std::fs::canonicalize(root).map_err(|e| Error::io(root, e))?;
    if !inside_root && real_dir.starts_with(&real_root) {
        return Err(Error::config(
            "validate",
            format!(
                "--html directory {} is inside the dataset {}: a report never goes into the data \
                 it describes unless asked (--html-inside-root)",
                dir.display(),
                root.display()
            ),
        )
        .with_problem(Problem::OutputInsideInput)
        .at(dir));
    }
    let page = dir.join(HTML_FILE);
    if std::fs::symlink_metadata(&page).is_ok() && !is_html_report(&page) {
        return Err(Error::config(
            "validate",
            format!(
                "{} exists and is not a goat-validate report; it is never replaced: choose \
                 another --html directory",
                page.display()
            ),
        )
        .with_problem(Problem::NotOurs)
        .at(&page));
    }
    Ok(page)
}

/// Whether `c` changes how text around it is shown without being visible itself: control
/// characters, the bidirectional embeddings, overrides and isolates (a U+202E in a file name
/// shows the rest of the line reversed), zero-width characters and line separators.
fn invisible(c: char) -> bool {
    c.is_control()
        || matches!(c, '\u{061c}' | '\u{200b}'..='\u{200f}' | '\u{2028}'..='\u{202e}'
            | '\u{2060}'..='\u{2069}' | '\u{feff}' | '\u{fff9}'..='\u{fffb}')
}

/// `s` escaped for HTML text and double- or single-quoted attributes; invisible characters
/// ([`invisible`]: a key may carry them) are written as `\u{..}`, and the result is cut to `max`
/// characters.
fn esc_cut(s: &str, max: usize) -> String {
    let mut out = String::with_capacity(s.len().min(max) + 8);
    for (n, c) in s.chars().enumerate() {
        if n == max {
            out.push('…');
            break;
        }
        match c {
            '&' => out += "&amp;",
            '<' => out += "&lt;",
            '>' => out += "&gt;",
            '"' => out += "&quot;",
            '\'' => out += "&#39;",
            c if invisible(c) => out += &c.escape_unicode().to_string(),
            c => out.push(c),
        }
    }
    out
}

/// [`esc_cut`] at the page's length for one string.
fn esc(s: &str) -> String {
    esc_cut(s, 400)
}

/// Bins of the disparity histograms: 1 px wide from 0, the last holding everything above.
const DISP_BINS: usize = 1024;
/// Bins of the fraction histograms (valid, occluded) over [0, 1].
const FRACTION_BINS: usize = 20;

/// What one frame's ground truth says, read as the Python dataset reads it (occlusion `auto`).
#[derive(Debug, Clone, Default)]
struct FrameStats {
    /// Valid fraction of the left disparity.
    valid: Option<f64>,
    /// Occluded fraction of the left mask, and where the mask came from.
    occluded: Option<(f64, &'static str)>,
}

/// Per family: histograms summed over its frames (integer counts: the same at any thread count).
#[derive(Debug, Clone)]
struct FamilyAcc {
    frames: usize,
    unread: usize,
    disp: Vec<u64>,
    valid: [u64; FRACTION_BINS],
    occluded: [u64; FRACTION_BINS],
    no_mask: usize,
}

impl FamilyAcc {
    fn new() -> Self {
        Self {
            frames: 0,
            unread: 0,
            disp: vec![0; DISP_BINS],
            valid: [0; FRACTION_BINS],
            occluded: [0; FRACTION_BINS],
            no_mask: 0,
        }
    }

    fn merge(&mut self, o: &Self) {
        self.frames += o.frames;
        self.unread += o.unread;
        self.no_mask += o.no_mask;
        for (a, b) in self.disp.iter_mut().zip(&o.disp) {
            *a += b;
        }
        for (a, b) in self.valid.iter_mut().zip(&o.valid) {
            *a += b;
        }
        for (a, b) in self.occluded.iter_mut().zip(&o.occluded) {
            *a += b;
        }
    }
}

fn fraction_bin(f: f64) -> usize {
    ((f * FRACTION_BINS as f64) as usize).min(FRACTION_BINS - 1)
}

/// The family name a frame is grouped under (`other` for a dataset goat-data does not know).
fn family_name(e: &Entry) -> String {
    crate::dataset::info(&e.dataset)
        .map(|d| family_label(d.family))
        .unwrap_or_else(|| "other".to_string())
}

fn family_label(f: Family) -> String {
    serde_json::to_value(f)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{f:?}"))
}

/// A frame's ground truth, as the dataset reader gives it.
fn read_frame(root: &InputRoot, e: &Entry, limits: &Limits) -> crate::Result<crate::loader::Truth> {
    let left = root.resolve(&e.left)?;
    let (w, h) = formats::image_size(&left, limits)?;
    read_truth(
        root,
        e,
        (w as usize, h as usize),
        OcclusionRule::Auto,
        Convention::Sttr,
        &LeftOnly::default(),
    )
}

/// A frame's share of its family's histograms, from its ground truth as read (`None`: it
/// could not be read).
fn frame_stats(truth: Option<&crate::loader::Truth>, acc: &mut FamilyAcc) -> FrameStats {
    acc.frames += 1;
    let Some(t) = truth else {
        acc.unread += 1;
        return FrameStats::default();
    };
    let mut s = FrameStats::default();
    if let Some(d) = &t.maps.disp_left {
        let n = d.data().len().max(1);
        let mut valid = 0usize;
        for &v in d.data() {
            if v.is_finite() {
                valid += 1;
                acc.disp[(v.max(0.0) as usize).min(DISP_BINS - 1)] += 1;
            }
        }
        let f = valid as f64 / n as f64;
        acc.valid[fraction_bin(f)] += 1;
        s.valid = Some(f);
    }
    match (&t.maps.occ_left, t.source) {
        (Some(m), Some(src)) => {
            let f = m.count() as f64 / m.data().len().max(1) as f64;
            acc.occluded[fraction_bin(f)] += 1;
            s.occluded = Some((f, src.name()));
        }
        _ => acc.no_mask += 1,
    }
    s
}

/// The size of a thumbnail of a `width` x `height` picture at `w` px wide (height by aspect
/// ratio, at most `2 w`).
fn thumb_size((width, height): (u32, u32), w: u32) -> (u32, u32) {
    let tw = w.min(width).max(1);
    let th = ((u64::from(height) * u64::from(tw)) / u64::from(width.max(1)))
        .clamp(1, 2 * u64::from(tw)) as u32;
    (tw, th)
}

/// A thumbnail of `img` at `w` px wide ([`thumb_size`]).
fn thumb(img: &RgbImage, w: u32, filter: FilterType) -> RgbImage {
    let (tw, th) = thumb_size(img.dimensions(), w);
    image::imageops::resize(img, tw, th, filter)
}

/// The source pixel of thumbnail pixel `t` of `n` along an axis of `size` (nearest).
fn nearest(t: u32, n: u32, size: usize) -> usize {
    (t as usize * size / n.max(1) as usize).min(size.saturating_sub(1))
}

/// The colourised disparity `d` at thumbnail size: sampled nearest first, coloured on the
/// whole map's maximum, so that no full-size colour image is made (an 8000² map is 64 M
/// pixels).
fn disparity_thumb(d: &crate::DisparityMap, w: u32) -> RgbImage {
    let max = crate::colormap::largest_valid(d);
    let (dw, dh) = (d.width(), d.height());
    let (tw, th) = thumb_size((dw as u32, dh as u32), w);
    let mut data = Vec::with_capacity(tw as usize * th as usize);
    for y in 0..th {
        let sy = nearest(y, th, dh);
        data.extend((0..tw).map(|x| d.get(nearest(x, tw, dw), sy)));
    }
    match crate::DisparityMap::new(tw as usize, th as usize, data) {
        Ok(small) => crate::colormap::colorize(&small, Some(max)),
        Err(_) => RgbImage::new(tw, th),
    }
}

fn data_uri(img: &RgbImage, jpeg: bool) -> Option<String> {
    let dynamic = image::DynamicImage::ImageRgb8(img.clone());
    let mut out = std::io::Cursor::new(Vec::new());
    let ok = if jpeg {
        let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 85);
        dynamic.write_with_encoder(enc).is_ok()
    } else {
        dynamic.write_to(&mut out, image::ImageFormat::Png).is_ok()
    };
    ok.then(|| {
        format!(
            "data:image/{};base64,{}",
            if jpeg { "jpeg" } else { "png" },
            base64::engine::general_purpose::STANDARD.encode(out.into_inner())
        )
    })
}

/// The three pictures of a frame: left image, colourised disparity, occlusion overlay (occluded
/// pixels red over the image), each a data URI or why it is missing.
struct Pictures {
    left: Result<String, String>,
    disp: Result<String, String>,
    overlay: Result<String, String>,
}

fn pictures(
    root: Option<&InputRoot>,
    e: &Entry,
    truth: &crate::Result<crate::loader::Truth>,
    opts: &HtmlOptions,
) -> Pictures {
    let unreadable = |m: String| Pictures {
        left: Err(m.clone()),
        disp: Err(m.clone()),
        overlay: Err(m),
    };
    let Some(root) = root else {
        return unreadable("the root cannot be read".into());
    };
    let w = opts.thumb_width;
    let left = root
        .resolve(&e.left)
        .and_then(|p| formats::read_rgb8(&p, &opts.limits).map_err(|err| err.at(&p)));
    let left = match left {
        Ok(img) => img,
        Err(err) => return unreadable(err.message().to_string()),
    };
    let small = thumb(&left, w, FilterType::Triangle);
    drop(left);
    let disp = match truth {
        Ok(t) => match &t.maps.disp_left {
            Some(d) => {
                data_uri(&disparity_thumb(d, w), false).ok_or_else(|| "cannot encode".to_string())
            }
            None => Err("no left disparity".into()),
        },
        Err(err) => Err(err.message().to_string()),
    };
    let overlay = match truth {
        Ok(t) => match &t.maps.occ_left {
            Some(m) => Ok(overlay(&small, m)),
            None => Err("no occlusion mask".into()),
        },
        Err(err) => Err(err.message().to_string()),
    }
    .and_then(|img| data_uri(&img, true).ok_or_else(|| "cannot encode".to_string()));
    Pictures {
        left: data_uri(&small, true).ok_or_else(|| "cannot encode".to_string()),
        disp,
        overlay,
    }
}

/// `img` (a thumbnail) with the pixels `m` marks occluded, sampled nearest, tinted red.
fn overlay(img: &RgbImage, m: &Mask) -> RgbImage {
    let (tw, th) = img.dimensions();
    let (mw, mh) = (m.width(), m.height());
    RgbImage::from_fn(tw, th, |x, y| {
        let (mx, my) = (nearest(x, tw, mw), nearest(y, th, mh));
        let p = img.get_pixel(x, y).0;
        if m.get(mx, my) {
            Rgb([
                (u16::from(p[0]) / 3 + 170) as u8,
                (u16::from(p[1]) / 3) as u8,
                (u16::from(p[2]) / 3) as u8,
            ])
        } else {
            Rgb(p)
        }
    })
}

/// An inline SVG bar chart of `bins`, labelled at both ends.
fn bars(title: &str, bins: &[u64], lo: &str, hi: &str) -> String {
    let max = bins.iter().copied().max().unwrap_or(0).max(1) as f64;
    let (w, h) = (240.0, 80.0);
    let bw = w / bins.len().max(1) as f64;
    let mut s = format!(
        "<figure class=\"hist\"><figcaption>{}</figcaption><svg width=\"{w}\" height=\"{}\" viewBox=\"0 0 {w} {}\" role=\"img\">",
        esc(title),
        h + 14.0,
        h + 14.0
    );
    for (i, &b) in bins.iter().enumerate() {
        let bh = h * b as f64 / max;
        let _ = write!(
            s,
            "<rect x=\"{:.2}\" y=\"{:.2}\" width=\"{:.2}\" height=\"{bh:.2}\"><title>{b}</title></rect>",
            i as f64 * bw,
            h - bh,
            (bw - 0.5).max(0.5)
        );
    }
    let _ = write!(
        s,
        "<text x=\"0\" y=\"{}\">{}</text><text x=\"{w}\" y=\"{}\" text-anchor=\"end\">{}</text></svg></figure>",
        h + 12.0,
        esc(lo),
        h + 12.0,
        esc(hi)
    );
    s
}

/// The disparity histogram grouped into at most 48 bars up to its largest non-empty bin.
fn disparity_bars(disp: &[u64]) -> String {
    let top = disp.iter().rposition(|&c| c > 0).unwrap_or(0) + 1;
    let width = top.div_ceil(48).max(1);
    let grouped: Vec<u64> = disp[..top].chunks(width).map(|c| c.iter().sum()).collect();
    let hi = if top >= DISP_BINS {
        format!("≥ {} px", DISP_BINS - 1)
    } else {
        format!("{top} px")
    };
    bars("disparity (valid pixels)", &grouped, "0", &hi)
}

const STYLE: &str = "body{font:14px/1.4 system-ui,sans-serif;margin:1.5em;color:#111}\
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;text-align:left;vertical-align:top}\
.error{color:#b00}.warning{color:#a60}.hist{display:inline-block;margin:0 1em 1em 0}.hist rect{fill:#36c}\
.hist text{font-size:10px;fill:#444}.strip{display:flex;flex-wrap:wrap;gap:8px}.cell{border:1px solid #ddd;padding:4px;max-width:600px}\
.cell img,.cell .missing{margin:2px;border:2px solid transparent;vertical-align:top}.cell .marked{border-color:#e00}\
.missing{display:inline-block;background:#eee;color:#555;font-size:11px;padding:4px;width:180px}.card{border:1px solid #ccc;margin:.5em 0;padding:.4em}\
code{font-size:12px}";

/// The page's own script: after load it records how many images failed to decode and how long
/// the page took, as attributes a test (or a user) can read.
const SCRIPT: &str = "window.addEventListener('load',function(){var b=0;\
for(var i of document.images){if(!i.complete||i.naturalWidth===0)b++;}\
var r=document.documentElement;r.dataset.brokenImages=String(b);r.dataset.images=String(document.images.length);\
r.dataset.loadMs=String(Math.round(performance.now()));r.dataset.ready='1';});";

/// A problem class (an issue kind) and its worst frames.
struct Class {
    /// The worst severity of the kind.
    severity: Severity,
    /// Its problems over all frames.
    problems: usize,
    /// (worst severity in the frame, problems of the kind in the frame, frame), worst first.
    worst: Vec<(Severity, usize, usize)>,
}

/// The frame of `candidates` (the entries with the issue's key) that `issue` is about: the only
/// one, or, where entries share a key, the one whose files include the issue's file; none when
/// that cannot tell (the issue is then listed with the dataset's, under its key).
fn frame_of(entries: &[Entry], candidates: &[usize], issue: &Issue) -> Option<usize> {
    match candidates {
        [one] => Some(*one),
        many => {
            let path = issue.path.as_deref()?;
            let mut with = many
                .iter()
                .copied()
                .filter(|&f| entries[f].files().iter().any(|(_, p)| *p == path));
            let first = with.next()?;
            with.next().is_none().then_some(first)
        }
    }
}

/// Problems listed on one frame's card, at most (the card says how many more).
const CARD_ISSUES: usize = 20;

/// What the page is made of, gathered before it is written.
struct Page<'a> {
    entries: &'a [Entry],
    report: &'a Report,
    opts: &'a HtmlOptions,
    families: Vec<String>,
    stats: Vec<FrameStats>,
    by_family: BTreeMap<String, FamilyAcc>,
    /// Issues per frame (by the first entry of a key), in frame order.
    by_frame: BTreeMap<usize, Vec<&'a Issue>>,
    /// Issues of no frame (dataset-level, or of a key no entry has).
    dataset_level: Vec<&'a Issue>,
    classes: BTreeMap<&'static str, Class>,
    pictures: HashMap<usize, Pictures>,
    /// The frames with problems the page lists (a card each, their problems in the table):
    /// every frame of a strip, then the others worst first (errors before warnings, then frame
    /// order), at most [`HtmlOptions::max_listed`] beyond the strips'; in frame order.
    listed: Vec<usize>,
}

impl<'a> Page<'a> {
    fn gather(
        root: &Path,
        entries: &'a [Entry],
        report: &'a Report,
        opts: &'a HtmlOptions,
    ) -> Self {
        let inside = InputRoot::new(root, opts.allow_outside_root).ok();
        let inside = inside.as_ref();
        let families: Vec<String> = entries.iter().map(family_name).collect();
        let mut index: HashMap<&str, Vec<usize>> = HashMap::new();
        for (i, e) in entries.iter().enumerate() {
            index.entry(e.key.as_str()).or_default().push(i);
        }
        let mut by_frame: BTreeMap<usize, Vec<&Issue>> = BTreeMap::new();
        let mut dataset_level = Vec::new();
        for i in &report.issues {
            match i.key.as_deref().and_then(|k| index.get(k)) {
                Some(f) => match frame_of(entries, f, i) {
                    Some(f) => by_frame.entry(f).or_default().push(i),
                    None => dataset_level.push(i),
                },
                None => dataset_level.push(i),
            }
        }
        // Worst first: errors before warnings, then more issues of the kind, then frame order.
        let mut classes: BTreeMap<&'static str, Class> = BTreeMap::new();
        for (&f, issues) in &by_frame {
            let mut kinds: BTreeMap<&'static str, (Severity, usize)> = BTreeMap::new();
            for i in issues {
                let k = kinds.entry(i.kind).or_insert((i.severity, 0));
                k.0 = k.0.max(i.severity);
                k.1 += 1;
            }
            for (kind, (sev, n)) in kinds {
                let c = classes.entry(kind).or_insert(Class {
                    severity: sev,
                    problems: 0,
                    worst: Vec::new(),
                });
                c.severity = c.severity.max(sev);
                c.problems += n;
                c.worst.push((sev, n, f));
            }
        }
        for c in classes.values_mut() {
            c.worst
                .sort_by(|a, b| b.0.cmp(&a.0).then(b.1.cmp(&a.1)).then(a.2.cmp(&b.2)));
            c.worst.truncate(opts.thumbs_per_class);
        }
        let mut shown: Vec<usize> = classes
            .values()
            .flat_map(|c| c.worst.iter().map(|t| t.2))
            .collect();
        shown.sort_unstable();
        shown.dedup();
        // One read of each frame, in parallel: its share of the family histograms and, for a
        // frame shown, its pictures; merged in a fixed order.
        let per: Vec<(FrameStats, FamilyAcc, Option<Pictures>)> = entries
            .par_iter()
            .enumerate()
            .map(|(f, e)| {
                let mut acc = FamilyAcc::new();
                let truth = match inside {
                    Some(r) => read_frame(r, e, &opts.limits),
                    None => Err(crate::Error::config("html", "the root cannot be read")),
                };
                let s = frame_stats(truth.as_ref().ok(), &mut acc);
                let p = shown
                    .binary_search(&f)
                    .is_ok()
                    .then(|| pictures(inside, e, &truth, opts));
                (s, acc, p)
            })
            .collect();
        let mut by_family: BTreeMap<String, FamilyAcc> = BTreeMap::new();
        let mut stats = Vec::with_capacity(per.len());
        let mut pictures = HashMap::new();
        for (f, ((s, acc, p), name)) in per.into_iter().zip(&families).enumerate() {
            by_family
                .entry(name.clone())
                .or_insert_with(FamilyAcc::new)
                .merge(&acc);
            stats.push(s);
            if let Some(p) = p {
                pictures.insert(f, p);
            }
        }
        let worst = |f: usize| by_frame[&f].iter().map(|i| i.severity).max();
        let mut rest: Vec<usize> = by_frame
            .keys()
            .copied()
            .filter(|f| shown.binary_search(f).is_err())
            .collect();
        rest.sort_by_key(|&f| (std::cmp::Reverse(worst(f)), f));
        rest.truncate(opts.max_listed.saturating_sub(shown.len()));
        let mut listed = shown.clone();
        listed.extend(rest);
        listed.sort_unstable();
        Self {
            entries,
            report,
            opts,
            families,
            stats,
            by_family,
            by_frame,
            dataset_level,
            classes,
            pictures,
            listed,
        }
    }

    fn head(&self, h: &mut String, root: &Path) {
        let script_hash = base64::engine::general_purpose::STANDARD.encode(Sha256::digest(SCRIPT));
        let root_name = esc(&root.display().to_string());
        let r = self.report;
        let _ = write!(
            h,
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n\
             <meta name=\"generator\" content=\"{HTML_GENERATOR}\">\n\
             <meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; style-src 'unsafe-inline'; script-src 'sha256-{script_hash}'\">\n\
             <title>goat-validate: {root_name}</title><style>{STYLE}</style></head><body>\n\
             <h1>goat-validate report</h1><p>Dataset <code>{root_name}</code>: {} samples, {} files, \
             <span class=\"error\">{} errors</span>, <span class=\"warning\">{} warnings</span>.</p>\n",
            r.samples, r.files, r.errors, r.warnings
        );
        *h += "<nav><a href=\"#splits\">Splits</a> · <a href=\"#families\">Families</a> · <a href=\"#classes\">Problem classes</a> · <a href=\"#problems\">Problems</a> · <a href=\"#frames\">Frames</a></nav>\n";
    }

    fn splits(&self, h: &mut String) {
        // samples, frames with errors, frames with warnings only, problems
        let mut splits: BTreeMap<String, [usize; 4]> = BTreeMap::new();
        for (i, e) in self.entries.iter().enumerate() {
            let s = splits
                .entry(format!(
                    "{}/{}",
                    e.dataset,
                    e.split.as_deref().unwrap_or("-")
                ))
                .or_default();
            s[0] += 1;
            if let Some(v) = self.by_frame.get(&i) {
                if v.iter().any(|i| i.severity == Severity::Error) {
                    s[1] += 1;
                } else {
                    s[2] += 1;
                }
                s[3] += v.len();
            }
        }
        *h += "<h2 id=\"splits\">Splits</h2><table><tr><th>dataset/split</th><th>samples</th><th>frames with errors</th><th>frames with warnings only</th><th>problems</th></tr>\n";
        for (k, [n, e, w, p]) in splits.iter().take(self.opts.max_listed) {
            let _ = writeln!(
                h,
                "<tr><td>{}</td><td>{n}</td><td class=\"error\">{e}</td><td class=\"warning\">{w}</td><td>{p}</td></tr>",
                esc(k)
            );
        }
        *h += "</table>\n";
        if splits.len() > self.opts.max_listed {
            let _ = writeln!(
                h,
                "<p>{} more dataset/splits are not shown (the page lists {}).</p>",
                splits.len() - self.opts.max_listed,
                self.opts.max_listed
            );
        }
    }

    fn families(&self, h: &mut String) {
        *h += "<h2 id=\"families\">Families</h2>\n";
        for (name, a) in &self.by_family {
            let _ = write!(
                h,
                "<section><h3>{}</h3><p>{} frames; {} could not be read; {} without an occlusion mask.</p>",
                esc(name),
                a.frames,
                a.unread,
                a.no_mask
            );
            *h += &disparity_bars(&a.disp);
            *h += &bars("valid fraction (frames)", &a.valid, "0", "1");
            *h += &bars("occluded fraction (frames)", &a.occluded, "0", "1");
            *h += "</section>\n";
        }
    }

    fn classes(&self, h: &mut String) {
        *h += "<h2 id=\"classes\">Problem classes</h2>\n";
        if self.classes.is_empty() {
            *h += "<p>No frame has a problem.</p>\n";
        }
        for (kind, c) in &self.classes {
            let _ = write!(
                h,
                "<section id=\"c-{k}\"><h3 class=\"{s}\">{k} ({s}): {} problems</h3><div class=\"strip\">",
                c.problems,
                k = esc(kind),
                s = sev_name(c.severity),
            );
            for &(_, _, f) in &c.worst {
                self.cell(h, kind, f);
            }
            *h += "</div></section>\n";
        }
    }

    /// One frame of a class's strip: its pictures, the one the problem names outlined.
    fn cell(&self, h: &mut String, kind: &str, f: usize) {
        let e = &self.entries[f];
        let this: Vec<&Issue> = self.by_frame[&f]
            .iter()
            .copied()
            .filter(|i| i.kind == kind)
            .collect();
        let names =
            |p: Option<&Path>| p.is_some_and(|p| this.iter().any(|i| i.path.as_deref() == Some(p)));
        let mark_left = names(Some(&e.left));
        let mark_disp = names(e.disp_left.as_deref()) || names(e.disp_right.as_deref());
        let mark_occ = names(e.occ_left.as_deref())
            || names(e.occ_right.as_deref())
            || names(e.nocc_left.as_deref());
        let _ = write!(
            h,
            "<div class=\"cell\"><a href=\"#f{f}\"><code>{}</code></a><br>",
            esc(&e.key)
        );
        if let Some(p) = self.pictures.get(&f) {
            for (what, pic, mark) in [
                ("left image", &p.left, mark_left),
                ("disparity", &p.disp, mark_disp),
                ("occlusion", &p.overlay, mark_occ),
            ] {
                match pic {
                    Ok(uri) => {
                        let class = if mark { " class=\"marked\"" } else { "" };
                        let _ = write!(
                            h,
                            "<img{class} src=\"{uri}\" alt=\"{what}\" title=\"{what}\">"
                        );
                    }
                    Err(why) => {
                        let class = if mark { " marked" } else { "" };
                        let _ = write!(
                            h,
                            "<span class=\"missing{class}\">{what}: {}</span>",
                            esc_cut(why, 160)
                        );
                    }
                }
            }
        }
        for i in this.iter().take(3) {
            let _ = write!(
                h,
                "<div class=\"{}\">{}</div>",
                sev_name(i.severity),
                esc(&i.message)
            );
        }
        *h += "</div>";
    }

    fn problems(&self, h: &mut String) {
        *h += "<h2 id=\"problems\">Problems</h2><table><tr><th>severity</th><th>kind</th><th>frame</th><th>file</th><th>message</th></tr>\n";
        let max = self.opts.max_listed;
        let mut listed = 0;
        for &f in &self.listed {
            for i in self.by_frame[&f].iter().take(max - listed) {
                listed += 1;
                let _ = writeln!(
                    h,
                    "<tr><td class=\"{s}\">{s}</td><td><a href=\"#c-{k}\">{k}</a></td><td><a href=\"#f{f}\"><code>{}</code></a></td><td><code>{}</code></td><td>{}</td></tr>",
                    esc(&self.entries[f].key),
                    i.path.as_ref().map_or(String::new(), |p| esc(&p.display().to_string())),
                    esc(&i.message),
                    s = sev_name(i.severity),
                    k = esc(i.kind),
                );
            }
        }
        for i in self.dataset_level.iter().take(max - listed) {
            listed += 1;
            let _ = writeln!(
                h,
                "<tr><td class=\"{s}\">{s}</td><td>{}</td><td>{}</td><td></td><td>{}</td></tr>",
                esc(i.kind),
                i.key.as_ref().map_or("(dataset)".to_string(), |k| format!(
                    "<code>{}</code>",
                    esc(k)
                )),
                esc(&i.message),
                s = sev_name(i.severity),
            );
        }
        *h += "</table>\n";
        let all = self.report.issues.len();
        if all > listed {
            let _ = writeln!(
                h,
                "<p>{} more problems are not listed here (the page lists {max}): see the text or JSON report.</p>",
                all - listed
            );
        }
    }

    fn frames(&self, h: &mut String) {
        *h += "<h2 id=\"frames\">Frames</h2>\n";
        if self.by_frame.is_empty() {
            *h += "<p>No frame has a problem.</p>\n";
        }
        for &f in &self.listed {
            let issues = &self.by_frame[&f];
            let e = &self.entries[f];
            let s = &self.stats[f];
            let _ = write!(
                h,
                "<div class=\"card\" id=\"f{f}\"><b><code>{}</code></b> · {} · {} · family {}<br>",
                esc(&e.key),
                esc(&e.dataset),
                esc(e.split.as_deref().unwrap_or("-")),
                esc(&self.families[f])
            );
            let valid = s
                .valid
                .map_or("not read".to_string(), |v| format!("{:.1} %", 100.0 * v));
            let occ = s.occluded.map_or("none".to_string(), |(v, src)| {
                format!("{:.1} % ({src})", 100.0 * v)
            });
            let _ = write!(h, "valid {valid}; occluded {occ}<br><small>");
            for (name, p) in e.files() {
                let _ = write!(h, "{name}: <code>{}</code> ", esc(&p.display().to_string()));
            }
            *h += "</small><ul>";
            for i in issues.iter().take(CARD_ISSUES) {
                let _ = write!(
                    h,
                    "<li class=\"{}\"><a href=\"#c-{k}\">{k}</a>: {}</li>",
                    sev_name(i.severity),
                    esc(&i.message),
                    k = esc(i.kind)
                );
            }
            if issues.len() > CARD_ISSUES {
                let _ = write!(
                    h,
                    "<li>{} more problems of this frame (see the text or JSON report)</li>",
                    issues.len() - CARD_ISSUES
                );
            }
            *h += "</ul></div>\n";
        }
        let more = self.by_frame.len() - self.listed.len();
        if more > 0 {
            let _ = writeln!(h, "<p>{more} more frames with problems are not shown.</p>");
        }
    }
}

/// Renders the report of `report` (the validation of `entries`, paths relative to `root`) as one
/// self-contained HTML page. The same inputs give the same bytes at any thread count.
pub fn render_html(root: &Path, entries: &[Entry], report: &Report, opts: &HtmlOptions) -> String {
    let page = Page::gather(root, entries, report, opts);
    let mut h = String::new();
    page.head(&mut h, root);
    page.splits(&mut h);
    page.families(&mut h);
    page.classes(&mut h);
    page.problems(&mut h);
    page.frames(&mut h);
    let _ = write!(h, "<script>{SCRIPT}</script>\n</body></html>\n");
    h
}

fn sev_name(s: Severity) -> &'static str {
    match s {
        Severity::Error => "error",
        Severity::Warning => "warning",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escaping_leaves_no_markup_and_cuts_long_strings() {
        let s = esc("<script>alert('x')</script>&\"\u{7}");
        assert!(!s.contains('<') && !s.contains('>') && !s.contains('\''));
        assert_eq!(
            s,
            "&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt;&amp;&quot;\\u{7}"
        );
        assert_eq!(esc_cut("abcdef", 3), "abc…");
    }

    #[test]
    fn histograms_group_to_at_most_48_bars() {
        let mut d = vec![0u64; DISP_BINS];
        d[500] = 3;
        d[0] = 1;
        let svg = disparity_bars(&d);
        // 501 bins (0..=500 px) at ceil(501 / 48) = 11 px a bar: 46 bars.
        assert_eq!(svg.matches("<rect").count(), 46);
        assert!(svg.contains("501 px"));
        let empty = disparity_bars(&vec![0; DISP_BINS]);
        assert_eq!(empty.matches("<rect").count(), 1);
    }

    #[test]
    fn thumbnails_keep_aspect_and_bound_height() {
        let img = RgbImage::new(1000, 100);
        assert_eq!(
            thumb(&img, 200, FilterType::Nearest).dimensions(),
            (200, 20)
        );
        let tall = RgbImage::new(10, 10_000);
        assert_eq!(
            thumb(&tall, 200, FilterType::Nearest).dimensions(),
            (10, 20)
        );
    }

    fn issue(key: &str, path: &str, kind: &'static str) -> Issue {
        Issue {
            severity: Severity::Error,
            kind,
            key: Some(key.to_string()),
            path: Some(PathBuf::from(path)),
            message: format!("{kind} at {path}"),
        }
    }

    fn report(entries: &[Entry], issues: Vec<Issue>) -> Report {
        Report {
            samples: entries.len(),
            files: 0,
            errors: issues.len(),
            warnings: 0,
            issues,
            counts: BTreeMap::new(),
        }
    }

    #[test]
    fn bidi_overrides_and_separators_are_escaped() {
        let s = esc("a\u{202e}b\u{2028}c\u{200b}d\u{1b}e");
        assert_eq!(s, "a\\u{202e}b\\u{2028}c\\u{200b}d\\u{1b}e");
    }

    #[test]
    fn the_page_is_bounded_by_splits_and_by_one_frames_problems() {
        let tmp = tempfile::tempdir().unwrap();
        let long = "S".repeat(300);
        let entries: Vec<Entry> = (0..3000)
            .map(|i| {
                let mut e = Entry::new("x", format!("{i}.png").into(), "r.png".into());
                e.key = "same".into();
                e.split = Some(format!("{i}-{long}"));
                e
            })
            .collect();
        let issues = (0..3000)
            .map(|i| issue("same", &format!("{i}.png"), "missing-file"))
            .collect();
        let opts = HtmlOptions {
            max_listed: 100,
            ..Default::default()
        };
        let r = report(&entries, issues);
        let html = render_html(tmp.path(), &entries, &r, &opts);
        let splits =
            &html[html.find("id=\"splits\"").unwrap()..html.find("id=\"families\"").unwrap()];
        assert_eq!(splits.matches("<tr>").count(), 101, "header and 100 rows");
        assert!(splits.contains("2900 more dataset/splits"));
        assert!(html.matches("<li").count() <= 100 * (CARD_ISSUES + 1));
        assert!(html.len() < 1 << 20, "{} bytes", html.len());
    }

    #[test]
    fn problems_of_a_shared_key_go_to_the_frame_of_their_file() {
        let tmp = tempfile::tempdir().unwrap();
        let mut a = Entry::new("x", "a/im0.png".into(), "a/im1.png".into());
        let mut b = Entry::new("x", "b/im0.png".into(), "b/im1.png".into());
        a.key = "k".into();
        b.key = "k".into();
        b.disp_left = Some("b/disp0.pfm".into());
        let entries = [a, b];
        let issues = vec![
            issue("k", "b/disp0.pfm", "pfm-length"),
            issue("k", "elsewhere", "unreadable"),
        ];
        let r = report(&entries, issues);
        let html = render_html(tmp.path(), &entries, &r, &HtmlOptions::default());
        // The PFM's problem is on frame 1's card (b), never on frame 0's (a).
        assert!(html.contains("id=\"f1\""));
        assert!(!html.contains("id=\"f0\""));
        let card = &html[html.find("id=\"f1\"").unwrap()..];
        assert!(card[..card.find("</div>").unwrap()].contains("pfm-length"));
        // One no file decides is listed with the dataset's problems, under its key.
        assert!(html.contains("<td>unreadable</td><td><code>k</code></td>"));
    }
}
