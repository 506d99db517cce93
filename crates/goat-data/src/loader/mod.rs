//! Training samples read straight from a dataset tree: both images, the disparities with their
//! validity, occlusion masks by a named rule, and the augmentation, for one manifest entry at a
//! time (what the Python `StereoDataset` and the shard writer decode), and the order in which an
//! epoch visits them ([`order`]).
//!
//! Where the occlusion of a sample comes from ([`OcclusionRule::Auto`], `docs/python.md`):
//! the occlusion masks the entry names (a dataset's own, as Sintel's, or pseudo masks of
//! `goat-occgen flip`); else the left-right check of both views' disparities, by GOAT's
//! (STTR's) convention unless another is given, bit for bit what `goat-occgen goat` and
//! `goat-shards` compute; else a Middlebury-style `mask0nocc.png` the dataset ships (ETH3D,
//! MiddEval3: 128 = occluded); else, for dense left ground truth, the left-only rule
//! ([`crate::LeftOnly`], `docs/left-only.md`); else none (the sparse LiDAR ground truth of
//! KITTI, DrivingStereo and Argoverse, where no rule is exact).
//!
//! A sample's randomness (its augmentation and crop) is keyed on the run seed, the epoch and the
//! sample's key ([`augment_key`]), never on which process or thread decodes it.

pub mod order;
mod samples;

pub use samples::{Samples, Source};

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::Value;

use crate::augment::{CropWindow, GroundTruth, Op, Pipeline, StereoSample};
use crate::disparity::{DisparityMap, Mask};
use crate::error::{Error, Result};
use crate::formats;
use crate::labels::{Label, LabelMap};
use crate::manifest::Entry;
use crate::occlusion::{Convention, LeftOnly};
use crate::paths::InputRoot;
use crate::Limits;

/// How a sample gets its occlusion masks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OcclusionRule {
    /// The first that applies: the entry's occlusion mask files, the left-right check of both
    /// views' disparities, its Middlebury-style `nocc_left` mask, the left-only rule on dense
    /// left ground truth, none.
    Auto,
    /// Only the entry's mask files (occlusion masks, else `nocc_left`; none where it names
    /// none).
    Files,
    /// The entry's occlusion mask files, else the left-right check by this convention (what
    /// `goat-shards write` does: one-view samples get no masks).
    FilesOrCheck(Convention),
    /// The left-right check by this convention (none without both views' disparities).
    Check(Convention),
    /// The left-only rule on the left disparity (an error on sparse ground truth).
    LeftOnly,
    /// No occlusion masks.
    None,
}

impl OcclusionRule {
    /// Parses `auto`, `files`, `sttr`, `middlebury`, `left-only` or `none`.
    pub fn parse(name: &str) -> Result<Self> {
        Ok(match name {
            "auto" => Self::Auto,
            "files" => Self::Files,
            "sttr" => Self::Check(Convention::Sttr),
            "middlebury" => Self::Check(Convention::Middlebury),
            "left-only" | "left_only" => Self::LeftOnly,
            "none" => Self::None,
            _ => {
                return Err(Error::config(
                    "occlusion",
                    format!(
                        "unknown occlusion rule {name:?} (auto, files, sttr, middlebury, \
                         left-only, none)"
                    ),
                ))
            }
        })
    }
}

/// Where a sample's masks came from, as its metadata records it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum OcclusionSource {
    /// The mask files the entry names.
    Files,
    /// The left-right check by this convention.
    Check(Convention),
    /// The left-only rule.
    LeftOnly,
    /// No masks: none named, no right-view disparity, and the left one too sparse for the
    /// left-only rule (or the rule asked for none).
    None,
}

impl OcclusionSource {
    /// The name the metadata records (`files`, `sttr`, `middlebury`, `left-only`, `none`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Files => "files",
            Self::Check(c) => c.name(),
            Self::LeftOnly => LeftOnly::NAME,
            Self::None => "none",
        }
    }
}

/// How [`read_sample`] reads and augments a sample.
#[derive(Debug, Clone)]
pub struct SampleOptions {
    /// Where the occlusion masks come from.
    pub occlusion: OcclusionRule,
    /// The convention of [`OcclusionRule::Auto`]'s left-right check (GOAT's: STTR's).
    pub convention: Convention,
    /// The left-only rule's parameters.
    pub left_only: LeftOnly,
    /// The augmentation, applied after reading (a crop is its last op: [`with_crop`]).
    pub pipeline: Option<Pipeline>,
    /// The run seed of the augmentation.
    pub seed: u64,
    /// Decoding limits.
    pub limits: Limits,
}

impl Default for SampleOptions {
    fn default() -> Self {
        Self {
            occlusion: OcclusionRule::Auto,
            convention: Convention::Sttr,
            left_only: LeftOnly::default(),
            pipeline: None,
            seed: 0,
            limits: Limits::default(),
        }
    }
}

/// `pipeline` (none: an empty one) with a random crop of `[height, width]` as its last op.
pub fn with_crop(pipeline: Option<Pipeline>, crop: Option<[u32; 2]>) -> Result<Option<Pipeline>> {
    let Some(size) = crop else {
        return Ok(pipeline);
    };
    let mut p = pipeline.unwrap_or_else(|| Pipeline { ops: Vec::new() });
    p.ops.push(Op::RandomCrop { size });
    p.validate()?;
    Ok(Some(p))
}

/// The key a sample's augmentation is drawn with in `epoch`: `{key}/epoch{epoch}` (the shard
/// writer's is `{key}/copy{copy}`).
pub fn augment_key(key: &str, epoch: u64) -> String {
    format!("{key}/epoch{epoch}")
}

/// One decoded training sample.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Images, disparities (NaN where there is no ground truth) and masks, augmented.
    pub data: StereoSample,
    /// Where the masks came from.
    pub occlusion: OcclusionSource,
    /// The augmentation's record, one value per op (empty without augmentation).
    pub augmentation: Vec<Value>,
}

/// A sample's ground truth as read from its files, or computed.
#[derive(Debug, Default)]
pub struct Truth {
    /// The maps; a mask's confidence (`lr_error_*`) is read only with masks that came from the
    /// entry's files.
    pub maps: GroundTruth,
    /// Where the masks came from.
    pub source: Option<OcclusionSource>,
    /// The convention of the masks, where the entry or the check says.
    pub convention: Option<Convention>,
}

impl Truth {
    /// The sample of the two decoded images with this ground truth, its sizes checked; an
    /// error names `left_path`.
    pub fn into_sample(
        self,
        (left, right): (image::RgbImage, image::RgbImage),
        left_path: &Path,
    ) -> Result<StereoSample> {
        let mut s = StereoSample::new(left, right).map_err(|err| err.at(left_path))?;
        s.truth = self.maps;
        s.check().map_err(|err| err.at(left_path))?;
        Ok(s)
    }
}

/// The entry's optional file `p` (`what`, resolved in `root`) decoded by `decode`: refused
/// when its size (`dims`) is not the images' `size` (a larger one is refused from its header by
/// the decoder's limits already), then where `check` refuses it; every error names the file.
fn read_map<T>(
    (root, what, size): (&InputRoot, &str, (usize, usize)),
    p: &Option<PathBuf>,
    decode: impl FnOnce(&Path) -> Result<T>,
    dims: impl FnOnce(&T) -> (usize, usize),
    check: impl FnOnce(&T) -> Result<()>,
) -> Result<Option<T>> {
    let Some(p) = p else {
        return Ok(None);
    };
    let path = root.resolve(p)?;
    let map = decode(&path)?;
    Error::check_sizes("sample", (what, dims(&map)), ("the images", size))
        .and_then(|()| check(&map))
        .map_err(|e| e.at(&path))?;
    Ok(Some(map))
}

/// Refuses a disparity map with negative values: training data holds disparities >= 0, and a
/// negative map is what the SceneFlow DispNet/FlowNet2.0 "subset" stores (negated); training on
/// it silently is worse than an error naming the file.
pub fn check_not_negative(d: &DisparityMap) -> Result<()> {
    let (count, least) = negatives(d.data());
    if count > 0 {
        return Err(Error::decode(
            "sample",
            format!(
                "{count} negative disparities (the least {least}); training data holds \
                 disparities >= 0 (the SceneFlow DispNet subset stores them negated)"
            ),
        ));
    }
    Ok(())
}

/// How many of `values` are negative (`-0.0` and NaN are not), and the least of them (0.0 if
/// none).
pub fn negatives(values: &[f32]) -> (usize, f32) {
    // Counted first, in a loop without branches that vectorises (32-bit counts per chunk: twice
    // the lanes of one `usize` count): a map without negatives (the usual case) is read once,
    // and the least value is looked for only when there are some (one loop doing both was 4 %
    // of a SceneFlow sample in the Python dataset).
    let n = values
        .chunks(1 << 20)
        .map(|c| c.iter().map(|&v| u32::from(v < 0.0)).sum::<u32>() as usize)
        .sum();
    if n == 0 {
        return (0, 0.0);
    }
    let least = values
        .iter()
        .filter(|v| **v < 0.0)
        .fold(0.0f32, |m, &v| m.min(v));
    (n, least)
}

/// Reads `e`'s disparities and masks, each limited to the images' size `size` (larger ones are
/// refused from their headers), and computes the masks by `rule` (`convention` for
/// [`OcclusionRule::Auto`]'s check; the left-only rule with `left_only`'s parameters). Errors
/// name the file.
pub fn read_truth(
    root: &InputRoot,
    e: &Entry,
    size: (usize, usize),
    rule: OcclusionRule,
    convention: Convention,
    left_only: &LeftOnly,
) -> Result<Truth> {
    read_truth_in(root, e, size, (rule, convention, left_only), None)
}

/// [`read_truth`], every map cropped to `window` where one is given: the files are read and
/// checked whole (the same errors), and the left-right check, a check of each row on its own,
/// labels only the window's rows.
fn read_truth_in(
    root: &InputRoot,
    e: &Entry,
    size: (usize, usize),
    (rule, convention, left_only): (OcclusionRule, Convention, &LeftOnly),
    window: Option<CropWindow>,
) -> Result<Truth> {
    let limits = Limits::default().within(size.0 as u32, size.1 as u32);
    let read = e.read_options(limits);
    let place = |what| (root, what, size);
    let dims = |d: &DisparityMap| (d.width(), d.height());
    let disp = |p: &Option<PathBuf>, what: &'static str| {
        let decode = |path: &Path| formats::read_disparity(path, &read).map(|(d, _)| d);
        read_map(place(what), p, decode, dims, check_not_negative)
    };
    let mask = |p: &Option<PathBuf>, what: &'static str| {
        let decode = |path: &Path| Ok(formats::read_occlusion_mask(path, &limits)?.occluded);
        read_map(
            place(what),
            p,
            decode,
            |m: &Mask| (m.width(), m.height()),
            |_| Ok(()),
        )
    };
    // A confidence map: float32 px, NaN where undefined (decoded as not finite).
    let confidence_read = crate::ReadOptions {
        limits,
        ..Default::default()
    };
    let confidence = |p: &Option<PathBuf>, what: &'static str| {
        let decode = |path: &Path| formats::read_disparity(path, &confidence_read).map(|(d, _)| d);
        read_map(place(what), p, decode, dims, |d| {
            let (count, least) = negatives(d.data());
            if count == 0 {
                return Ok(());
            }
            Err(Error::decode(
                "sample",
                format!(
                    "{what}: {count} negative values (the least {least}); a left-right \
                     disagreement is >= 0 px, or NaN where undefined"
                ),
            ))
        })
    };
    let mut t = Truth::default();
    'read: {
        t.maps.disp_left = disp(&e.disp_left, "left disparity")?;
        t.maps.disp_right = disp(&e.disp_right, "right disparity")?;
        let files = matches!(
            rule,
            OcclusionRule::Auto | OcclusionRule::Files | OcclusionRule::FilesOrCheck(_)
        );
        if files {
            t.maps.occ_left = mask(&e.occ_left, "left occlusion mask")?;
            t.maps.occ_right = mask(&e.occ_right, "right occlusion mask")?;
            // A mask file of either view is the entry's word: never replaced by a computed one.
            let any = t.maps.occ_left.is_some() || t.maps.occ_right.is_some();
            if any || (rule == OcclusionRule::Files && e.nocc_left.is_none()) {
                t.source = Some(if any {
                    // Each view's confidence with that view's mask only.
                    if t.maps.occ_left.is_some() {
                        t.maps.lr_error_left = confidence(&e.lr_error_left, "left lr_error")?;
                    }
                    if t.maps.occ_right.is_some() {
                        t.maps.lr_error_right = confidence(&e.lr_error_right, "right lr_error")?;
                    }
                    OcclusionSource::Files
                } else {
                    OcclusionSource::None
                });
                t.convention = e.occ_convention;
                break 'read;
            }
        }
        let at = || root.path().join(e.disp_left.as_deref().unwrap_or(&e.left));
        let check = match rule {
            OcclusionRule::Auto => Some(convention),
            OcclusionRule::Check(c) | OcclusionRule::FilesOrCheck(c) => Some(c),
            _ => None,
        };
        if let (Some(c), Some(l), Some(r)) = (check, &t.maps.disp_left, &t.maps.disp_right) {
            let (occ_left, occ_right) = match window {
                None => {
                    let (ll, lr) = c.check().run(l, r).map_err(|err| err.at(&at()))?;
                    (ll.occlusion_mask(), lr.occlusion_mask())
                }
                Some(win) => {
                    let (ll, lr) = check_window(c, l, r, win).map_err(|err| err.at(&at()))?;
                    crate::augment::crop_truth(&mut t.maps, win.x0, win.y0, win.width, win.height);
                    (ll, lr)
                }
            };
            t.maps.occ_left = Some(occ_left);
            t.maps.occ_right = Some(occ_right);
            t.source = Some(OcclusionSource::Check(c));
            t.convention = Some(c);
            break 'read;
        }
        // A Middlebury-style mask the dataset ships (ETH3D's and MiddEval3's `mask0nocc.png`,
        // 128 = occluded), where no check of both views is possible: GOAT's masks of scenes
        // with both views come from the check, whose convention the mask's is not.
        if matches!(rule, OcclusionRule::Auto | OcclusionRule::Files) {
            let decode = |path: &Path| formats::read_middlebury_mask(path, &limits);
            let dims = |l: &LabelMap| (l.width(), l.height());
            if let Some(labels) =
                read_map(place("nocc mask"), &e.nocc_left, decode, dims, |_| Ok(()))?
            {
                t.maps.occ_left = Some(labels.occlusion_mask());
                t.source = Some(OcclusionSource::Files);
                t.convention = Some(Convention::Middlebury);
                break 'read;
            }
        }
        let left_only_applies = match rule {
            OcclusionRule::LeftOnly => true,
            OcclusionRule::Auto => t
                .maps
                .disp_left
                .as_ref()
                .is_some_and(|l| left_only.check_density(l).is_ok()),
            _ => false,
        };
        if left_only_applies {
            let l = t.maps.disp_left.as_ref().ok_or_else(|| {
                Error::config(
                    "occlusion",
                    "the left-only rule needs a left disparity; the entry has none",
                )
                .at(&root.path().join(&e.left))
            })?;
            t.maps.occ_left = Some(
                left_only
                    .run(l)
                    .map_err(|err| err.at(&at()))?
                    .occlusion_mask(),
            );
            t.source = Some(OcclusionSource::LeftOnly);
            break 'read;
        }
        // Mask files would have ended the block above: nothing gives this sample masks.
        t.source = Some(OcclusionSource::None);
    }
    if let Some(w) = window {
        // The check's masks, and the disparities it read, come cropped already.
        if !matches!(t.source, Some(OcclusionSource::Check(_))) {
            crate::augment::crop_truth(&mut t.maps, w.x0, w.y0, w.width, w.height);
        }
    }
    Ok(t)
}

/// The occlusion masks of the left-right check by `c` of `l` and `r` inside `win`: the check of
/// a row needs only that row of both views, so only the window's rows are checked (whole), and
/// the labels are cropped to its columns. The masks of the whole frame, cropped.
fn check_window(
    c: Convention,
    l: &DisparityMap,
    r: &DisparityMap,
    win: CropWindow,
) -> Result<(Mask, Mask)> {
    let w = l.width();
    let band = win.y0 * w..(win.y0 + win.height) * w;
    let (lb, rb) = (l.data().get(band.clone()), r.data().get(band));
    // The masks come straight from the check's loop (no label maps in between).
    let (ll, lr) = c.check().run_rows_coded(
        lb.unwrap_or_default(),
        rb.unwrap_or_default(),
        (w, win.height),
        Label::ALL.map(Label::is_occluded),
    )?;
    let crop = |m: Vec<bool>| {
        let data = if win.x0 == 0 && win.width == w {
            m
        } else {
            // Row by row into a buffer of the window's size (a `flat_map` collected one byte at
            // a time: 7 % of a SceneFlow sample in the Python dataset).
            let mut out = Vec::with_capacity(win.width * win.height);
            for row in m.chunks_exact(w) {
                out.extend_from_slice(&row[win.x0..win.x0 + win.width]);
            }
            out
        };
        Mask::new(win.width, win.height, data)
    };
    Ok((crop(ll)?, crop(lr)?))
}

/// A sample's two image files, read but not decoded.
#[derive(Debug)]
pub struct PairFiles {
    /// The left image's path, resolved inside the root.
    pub left_path: PathBuf,
    /// The right image's path.
    pub right_path: PathBuf,
    /// The left image's bytes.
    pub left: Vec<u8>,
    /// The right image's bytes.
    pub right: Vec<u8>,
    /// The size both headers declare (width, height).
    pub size: (usize, usize),
}

/// The first bytes of an image file read before the rest: its header (a PNG's or PNM's is in
/// the first few dozen bytes, a JPEG's frame header after its metadata segments).
const IMAGE_HEAD: usize = 64 << 10;

/// An image file opened and its header read: the size it declares, checked against `limits`
/// for an 8-bit RGB buffer, before the rest of the file is read.
fn open_image(
    path: &Path,
    limits: &Limits,
) -> Result<(crate::io::InputFile, Vec<u8>, (usize, usize))> {
    let mut input = crate::io::InputFile::open(path)?;
    limits
        .check_file_len("io", input.len())
        .map_err(|e| e.at(path))?;
    let mut head = Vec::new();
    input.fill_to(&mut head, IMAGE_HEAD)?;
    let size = match formats::image::header_size(&head) {
        Ok(s) => s,
        // A header beyond the first bytes (a JPEG with large metadata): the whole file, of a
        // format the first bytes name (anything else is refused from them).
        Err(_) if (head.len() as u64) < input.len() && ::image::guess_format(&head).is_ok() => {
            input.read_rest(&mut head)?;
            formats::image::header_size(&head).map_err(|e| e.at(path))?
        }
        Err(e) => return Err(e.at(path)),
    };
    limits
        .check_buffer(
            "sample",
            "8-bit RGB image",
            size.0.into(),
            size.1.into(),
            3,
            1,
        )
        .map_err(|e| e.at(path))?;
    Ok((input, head, (size.0 as usize, size.1 as usize)))
}

/// Reads `e`'s two images (each within `limits`), after checking from their headers, before
/// either is read whole, that the sizes they declare agree and fit `limits`. Errors name the
/// file.
pub fn read_pair_files(root: &InputRoot, e: &Entry, limits: &Limits) -> Result<PairFiles> {
    let (left_path, right_path) = (root.resolve(&e.left)?, root.resolve(&e.right)?);
    let (mut li, mut left, ls) = open_image(&left_path, limits)?;
    let (mut ri, mut right, rs) = open_image(&right_path, limits)?;
    formats::image::check_pair_size("sample", (&left_path, ls), (&right_path, rs))?;
    li.read_rest(&mut left)?;
    ri.read_rest(&mut right)?;
    Ok(PairFiles {
        left_path,
        right_path,
        left,
        right,
        size: ls,
    })
}

/// Reads, checks and augments `e` (paths relative to `root`) for `epoch`.
///
/// Where the pipeline is a crop alone, only the crop's window is decoded and checked: an
/// image's rows below it are not inflated, nor its pixels outside it converted, and the
/// left-right check labels only its rows (`docs/python.md`). The sample is the one the whole
/// frame would give, cropped; the files are read whole and checked as for the whole frame,
/// except the compressed pixels of an image's rows below the window (their chunks' checksums
/// are checked, their deflate data is not decoded).
pub fn read_sample(
    root: &InputRoot,
    e: &Entry,
    epoch: u64,
    opts: &SampleOptions,
) -> Result<Sample> {
    let limits = &opts.limits;
    let pair = read_pair_files(root, e, limits)?;
    let (left_path, right_path, ls) = (pair.left_path, pair.right_path, pair.size);
    let (left_bytes, right_bytes) = (pair.left, pair.right);
    // A crop larger than the frame is reported by the pipeline below, after the files' errors.
    let window = opts.pipeline.as_ref().and_then(|p| {
        CropWindow::of_crop_only(p, ls, opts.seed, &augment_key(&e.key, epoch)).and_then(Result::ok)
    });
    let truth = read_truth_in(
        root,
        e,
        ls,
        (opts.occlusion, opts.convention, &opts.left_only),
        window,
    )?;
    let decode = |b: &[u8], p: &Path| {
        match window {
            None => formats::image::decode_rgb8(b, limits),
            Some(w) => formats::image::decode_rgb8_window(b, limits, w),
        }
        .map_err(|err| err.at(p))
    };
    let l = decode(&left_bytes, &left_path)?;
    let r = decode(&right_bytes, &right_path).map_err(|err| {
        // The whole frame's error first: the left image's, where its rows below the window
        // hold one (the right image's otherwise).
        match window.map(|_| formats::image::decode_rgb8(&left_bytes, limits)) {
            Some(Err(left)) => left.at(&left_path),
            _ => err,
        }
    })?;
    drop((left_bytes, right_bytes));
    let occlusion = truth.source.unwrap_or(OcclusionSource::None);
    let mut s = truth.into_sample((l, r), &left_path)?;
    if let Some(w) = window {
        return Ok(Sample {
            data: s,
            occlusion,
            augmentation: vec![w.record()],
        });
    }
    let mut augmentation = Vec::new();
    if let Some(p) = &opts.pipeline {
        let (out, log) = p
            .apply_owned(s, opts.seed, &augment_key(&e.key, epoch))
            .map_err(|err| err.at(&left_path))?;
        s = out;
        augmentation = log;
    }
    Ok(Sample {
        data: s,
        occlusion,
        augmentation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A goat-synth tree of `layout` and what a scan finds in it (nothing where this build
    /// lacks the feature its files need: EXR, HDF5).
    fn synth_tree_scanned(layout: crate::synth::Layout) -> (tempfile::TempDir, Vec<Entry>) {
        let dir = tempfile::tempdir().unwrap();
        let cfg = crate::synth::SynthConfig {
            width: 64,
            height: 48,
            max_disparity: 12.0,
            ..Default::default()
        };
        crate::synth::write_dataset(
            dir.path(),
            &cfg,
            2,
            &[layout],
            Default::default(),
            false,
            &crate::batch::NoProgress,
        )
        .unwrap();
        let entries = crate::dataset::scan(dir.path()).unwrap();
        (dir, entries)
    }

    fn synth_tree(layout: crate::synth::Layout) -> (tempfile::TempDir, Vec<Entry>) {
        let (dir, entries) = synth_tree_scanned(layout);
        assert!(!entries.is_empty(), "{layout:?}");
        (dir, entries)
    }

    #[test]
    fn auto_takes_files_then_the_check_then_the_left_only_rule() {
        let (dir, entries) = synth_tree(crate::synth::Layout::Sceneflow);
        let root = InputRoot::new(dir.path(), false).unwrap();
        let e = &entries[0];
        assert!(e.disp_right.is_some());
        let s = read_sample(&root, e, 0, &SampleOptions::default()).unwrap();
        assert_eq!(s.occlusion, OcclusionSource::Check(Convention::Sttr));
        // The same masks as the check run on the files directly.
        let read = |p: &Path| {
            formats::read_disparity(&dir.path().join(p), &Default::default())
                .unwrap()
                .0
        };
        let (l, r) = (
            read(e.disp_left.as_ref().unwrap()),
            read(e.disp_right.as_ref().unwrap()),
        );
        let (ll, _) = Convention::Sttr.check().run(&l, &r).unwrap();
        assert_eq!(
            s.data.truth.occ_left.as_ref().unwrap(),
            &ll.occlusion_mask()
        );
        // Without the right view: the left-only rule on the dense left map.
        let mut one = e.clone();
        one.disp_right = None;
        let s1 = read_sample(&root, &one, 0, &SampleOptions::default()).unwrap();
        assert_eq!(s1.occlusion, OcclusionSource::LeftOnly);
        assert_eq!(
            s1.data.truth.occ_left.unwrap(),
            LeftOnly::default().run(&l).unwrap().occlusion_mask()
        );
        assert!(s1.data.truth.occ_right.is_none());
        // Asked for none.
        let none = SampleOptions {
            occlusion: OcclusionRule::None,
            ..Default::default()
        };
        let s2 = read_sample(&root, e, 0, &none).unwrap();
        assert_eq!(s2.occlusion, OcclusionSource::None);
        assert!(s2.data.truth.occ_left.is_none());
        // A right mask file alone is taken as it is, not replaced by the check of both views.
        let mask = dir.path().join("right_occ.npy");
        let occ = crate::Mask::new(l.width(), l.height(), vec![true; l.width() * l.height()]);
        std::fs::write(&mask, formats::npy::encode_mask(&occ.unwrap()).unwrap()).unwrap();
        let mut right_only = e.clone();
        right_only.occ_right = Some("right_occ.npy".into());
        let s3 = read_sample(&root, &right_only, 0, &SampleOptions::default()).unwrap();
        assert_eq!(s3.occlusion, OcclusionSource::Files);
        assert!(s3.data.truth.occ_right.unwrap().data().iter().all(|&o| o));
        assert!(s3.data.truth.occ_left.is_none());
    }

    #[test]
    fn crops_are_keyed_on_seed_epoch_and_key() {
        let (dir, entries) = synth_tree(crate::synth::Layout::Sceneflow);
        let root = InputRoot::new(dir.path(), false).unwrap();
        let opts = SampleOptions {
            pipeline: with_crop(None, Some([16, 24])).unwrap(),
            seed: 3,
            ..Default::default()
        };
        let a = read_sample(&root, &entries[0], 0, &opts).unwrap();
        assert_eq!(a.data.size(), (24, 16));
        let again = read_sample(&root, &entries[0], 0, &opts).unwrap();
        assert_eq!(a.data, again.data);
        let windows: std::collections::HashSet<String> = (0..8)
            .map(|epoch| {
                let s = read_sample(&root, &entries[0], epoch, &opts).unwrap();
                s.augmentation[0].to_string()
            })
            .collect();
        assert!(windows.len() > 1, "the crop changes with the epoch");
        assert!(with_crop(None, Some([0, 4])).is_err());
    }

    /// `read_sample` without the window shortcut: the whole frame read, then the pipeline.
    fn whole_then_pipeline(
        root: &InputRoot,
        e: &Entry,
        epoch: u64,
        opts: &SampleOptions,
    ) -> Result<Sample> {
        let whole = SampleOptions {
            pipeline: None,
            ..opts.clone()
        };
        let s = read_sample(root, e, epoch, &whole)?;
        let p = opts.pipeline.as_ref().unwrap();
        let (data, augmentation) = p
            .apply_owned(s.data, opts.seed, &augment_key(&e.key, epoch))
            .map_err(|err| err.at(&root.resolve(&e.left).unwrap()))?;
        Ok(Sample {
            data,
            augmentation,
            ..s
        })
    }

    #[test]
    fn a_crop_alone_decodes_its_window_to_the_same_sample_in_every_layout() {
        let rules = [
            OcclusionRule::Auto,
            OcclusionRule::Check(Convention::Middlebury),
            OcclusionRule::LeftOnly,
            OcclusionRule::Files,
            OcclusionRule::None,
        ];
        let (mut compared, mut layouts) = (0, 0);
        for layout in crate::synth::Layout::ALL {
            let (dir, entries) = synth_tree_scanned(layout);
            if entries.is_empty() {
                continue;
            }
            layouts += 1;
            let root = InputRoot::new(dir.path(), false).unwrap();
            for (i, rule) in rules.into_iter().enumerate() {
                // A corner, a strip and the whole frame (48x64).
                for crop in [[16, 24], [1, 64], [48, 1], [48, 64]] {
                    let opts = SampleOptions {
                        occlusion: rule,
                        pipeline: with_crop(None, Some(crop)).unwrap(),
                        seed: 7 + i as u64,
                        ..Default::default()
                    };
                    for (epoch, e) in entries.iter().enumerate().take(2) {
                        let epoch = epoch as u64 * 3;
                        let want = whole_then_pipeline(&root, e, epoch, &opts);
                        let got = read_sample(&root, e, epoch, &opts);
                        match (want, got) {
                            (Ok(want), Ok(got)) => {
                                assert_eq!(got.data, want.data, "{layout:?} {rule:?} {crop:?}");
                                assert_eq!(got.augmentation, want.augmentation);
                                assert_eq!(got.occlusion, want.occlusion);
                                compared += 1;
                            }
                            (Err(want), Err(got)) => {
                                assert_eq!(got.to_string(), want.to_string(), "{layout:?}")
                            }
                            (want, got) => panic!("{layout:?} {rule:?}: {want:?} against {got:?}"),
                        }
                    }
                }
            }
        }
        // Every layout where the formats' features are on (the default build).
        if cfg!(all(feature = "exr", feature = "hdf5")) {
            assert_eq!(layouts, crate::synth::Layout::ALL.len());
        }
        assert!(
            layouts >= 25 && compared > 300,
            "{compared} samples of {layouts} layouts"
        );
        // A crop larger than the frame: the pipeline's error, as without the shortcut.
        let (dir, entries) = synth_tree(crate::synth::Layout::Sceneflow);
        let root = InputRoot::new(dir.path(), false).unwrap();
        let opts = SampleOptions {
            pipeline: with_crop(None, Some([49, 8])).unwrap(),
            ..Default::default()
        };
        let err = read_sample(&root, &entries[0], 0, &opts).unwrap_err();
        assert!(
            err.to_string().contains("larger than the sample 48x64"),
            "{err}"
        );
    }

    #[test]
    fn a_window_reports_the_left_images_error_first_as_the_whole_frame_does() {
        let (dir, entries) = synth_tree(crate::synth::Layout::Sceneflow);
        let root = InputRoot::new(dir.path(), false).unwrap();
        let e = &entries[0];
        let (left, right) = (
            root.resolve(&e.left).unwrap(),
            root.resolve(&e.right).unwrap(),
        );
        // The left image's data ends at half its rows (checksums right); the right image's
        // data has a wrong checksum.
        let short = formats::image::tests::restream(&std::fs::read(&left).unwrap(), |raw| {
            raw.truncate(raw.len() / 2)
        });
        std::fs::write(&left, short).unwrap();
        let mut bad = std::fs::read(&right).unwrap();
        let at = bad.windows(4).position(|w| w == b"IDAT").unwrap() + 8;
        bad[at] ^= 0x55;
        std::fs::write(&right, bad).unwrap();
        let short = std::fs::read(&left).unwrap();
        let mut left_window_decoded = 0;
        for epoch in 0..40 {
            let opts = SampleOptions {
                pipeline: with_crop(None, Some([1, 64])).unwrap(),
                ..Default::default()
            };
            let want = whole_then_pipeline(&root, e, epoch, &opts).unwrap_err();
            assert!(
                want.to_string().contains(&left.display().to_string()),
                "{want}"
            );
            let got = read_sample(&root, e, epoch, &opts).unwrap_err();
            assert_eq!(got.to_string(), want.to_string());
            // The epochs whose window the short left image holds: there only the right
            // image's decode fails.
            let p = opts.pipeline.as_ref().unwrap();
            let win = CropWindow::of_crop_only(p, (64, 48), 0, &augment_key(&e.key, epoch));
            let win = win.unwrap().unwrap();
            left_window_decoded +=
                usize::from(formats::image::decode_rgb8_window(&short, &opts.limits, win).is_ok());
        }
        assert!(left_window_decoded > 5, "{left_window_decoded} of 40");
    }

    #[test]
    fn negative_disparities_are_refused_and_sparse_ground_truth_gets_no_left_only_mask() {
        assert_eq!(negatives(&[1.0, -2.0, -0.0, -1.0]), (2, -2.0));
        assert!(check_not_negative(&DisparityMap::new(2, 1, vec![1.0, -3.0]).unwrap()).is_err());
        // goat-synth's KITTI ground truth is LiDAR-sparse, like KITTI's.
        let (dir, entries) = synth_tree(crate::synth::Layout::Kitti2015);
        let root = InputRoot::new(dir.path(), false).unwrap();
        let e = &entries[0];
        let auto = read_sample(&root, e, 0, &SampleOptions::default()).unwrap();
        assert_eq!(auto.occlusion, OcclusionSource::None);
        assert!(auto.data.truth.occ_left.is_none() && auto.data.truth.disp_left.is_some());
        let opts = SampleOptions {
            occlusion: OcclusionRule::LeftOnly,
            ..Default::default()
        };
        let err = read_sample(&root, e, 0, &opts).unwrap_err();
        assert!(
            matches!(
                err.problem(),
                Some(crate::Problem::SparseGroundTruth { .. })
            ),
            "{err}"
        );
        let p = dir.path().join(e.disp_left.as_ref().unwrap());
        assert!(err.to_string().contains(&p.display().to_string()), "{err}");
        assert!(OcclusionRule::parse("nope").is_err());
        assert_eq!(
            OcclusionRule::parse("left-only").unwrap(),
            OcclusionRule::LeftOnly
        );
    }
}
