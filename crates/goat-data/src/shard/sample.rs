//! A sample's members from its manifest entry: the images (PNGs copied byte for byte, or decoded,
//! augmented and encoded), the disparities with their validity, the occlusion masks (read, or
//! computed by the run's convention when the manifest names none) and the metadata, named and
//! ordered as the layout table ([`super::layout`]) gives them.

use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use super::layout::{DISP, DISP_RIGHT, JSON, LEFT, OCC, OCC_RIGHT, RIGHT, VALID};
use super::ShardOptions;
use crate::augment::StereoSample;
use crate::disparity::{DisparityMap, Mask};
use crate::error::{Error, Result};
use crate::formats::{self, npy};
use crate::manifest::Entry;
use crate::occlusion::Convention;
use crate::paths::InputRoot;
use crate::Limits;

fn npy_disp(d: &DisparityMap) -> Result<(Vec<u8>, Option<Vec<u8>>)> {
    // Shards store 0.0 for "no ground truth" (safe in losses), with the exact mask beside it.
    let bytes = npy::encode_f32_with(d.width(), d.height(), d.data(), |v| {
        if v.is_finite() {
            v
        } else {
            0.0
        }
    });
    let valid = (d.valid_count() < d.data().len())
        .then(|| npy::encode_mask(&d.validity()))
        .transpose()?;
    Ok((bytes, valid))
}

/// Refuses a disparity map with negative values: a shard holds disparities >= 0 (with 0.0 also
/// where there is no ground truth), and `verify` rejects any other. Negative maps are what the
/// SceneFlow DispNet/FlowNet2.0 "subset" stores (negated); training on them silently is worse
/// than a sample left out with its file named.
fn check_not_negative(d: &DisparityMap) -> Result<()> {
    let (count, least) = negatives(d.data());
    if count > 0 {
        return Err(Error::decode(
            "shard",
            format!(
                "{count} negative disparities (the least {least}); shards hold disparities >= 0 \
                 (the SceneFlow DispNet subset stores them negated)"
            ),
        ));
    }
    Ok(())
}

/// How many of `values` are negative (`-0.0` is not), and the least of them (0.0 if none).
pub(super) fn negatives(values: &[f32]) -> (usize, f32) {
    values
        .iter()
        .filter(|v| **v < 0.0)
        .fold((0, 0.0f32), |(n, m), &v| (n + 1, m.min(v)))
}

/// A sample's tar members: field name (`left.png`, `disp.npy`, ...) and bytes, in order.
pub(super) type Members = Vec<(String, Vec<u8>)>;

/// A sample's ground truth as read from its files, or computed (the occlusion masks, by the
/// run's convention, when the manifest names none).
struct Truth {
    disp_left: Option<DisparityMap>,
    disp_right: Option<DisparityMap>,
    occ_left: Option<Mask>,
    occ_right: Option<Mask>,
    convention: Option<Convention>,
}

/// Reads `e`'s disparities and masks, each limited to the images' size `size` (larger ones are
/// refused from their headers), and computes the masks from both disparities when none is named.
fn read_truth(
    root: &InputRoot,
    e: &Entry,
    size: (usize, usize),
    left_path: &Path,
    opts: &ShardOptions,
) -> Result<Truth> {
    let limits = Limits::default().within(size.0 as u32, size.1 as u32);
    let read = e.read_options(limits);
    let disp = |p: &Option<PathBuf>| {
        p.as_ref()
            .map(|p| {
                let path = root.resolve(p)?;
                let (d, _) = formats::read_disparity(&path, &read)?;
                check_not_negative(&d).map_err(|e| e.at(&path))?;
                Ok(d)
            })
            .transpose()
    };
    let mask = |p: &Option<PathBuf>| {
        p.as_ref()
            .map(|p| formats::read_occlusion_mask(&root.resolve(p)?, &limits).map(|m| m.occluded))
            .transpose()
    };
    let mut t = Truth {
        disp_left: disp(&e.disp_left)?,
        disp_right: disp(&e.disp_right)?,
        occ_left: mask(&e.occ_left)?,
        occ_right: mask(&e.occ_right)?,
        convention: e.occ_convention,
    };
    if t.occ_left.is_none() {
        if let (Some(l), Some(r)) = (&t.disp_left, &t.disp_right) {
            let (ll, lr) = opts
                .convention
                .check()
                .run(l, r)
                .map_err(|err| err.at(left_path))?;
            t.occ_left = Some(ll.occlusion_mask());
            t.occ_right = Some(lr.occlusion_mask());
            t.convention = Some(opts.convention);
        }
    }
    Ok(t)
}

/// Builds one sample's members (name suffix, bytes), in the order they are written.
pub(super) fn build_sample(
    root: &InputRoot,
    e: &Entry,
    copy: usize,
    opts: &ShardOptions,
) -> Result<Members> {
    let (left_path, right_path) = (root.resolve(&e.left)?, root.resolve(&e.right)?);
    let limits = Limits::default();
    let left_bytes = crate::io::read_file_limited(&left_path, &limits)?;
    let right_bytes = crate::io::read_file_limited(&right_path, &limits)?;
    // Sizes from the headers first: a pair that disagrees is refused before anything large is
    // decoded.
    let size = |b: &[u8], p: &Path| {
        formats::image::header_size(b)
            .map(|(w, h)| (w as usize, h as usize))
            .map_err(|e| e.at(p))
    };
    let (ls, rs) = (
        size(&left_bytes, &left_path)?,
        size(&right_bytes, &right_path)?,
    );
    formats::image::check_pair_size("shard", (&left_path, ls), (&right_path, rs))?;
    let truth = read_truth(root, e, ls, &left_path, opts)?;
    let convention = truth.convention;
    let limits = Limits::default();
    let is_png = |b: &[u8]| b.starts_with(b"\x89PNG");
    let (left_png, right_png, s, log) = match &opts.pipeline {
        // Untouched PNGs are copied byte for byte, after decoding them once: a shard holds
        // only images that `verify` (and a reader) can decode.
        None if is_png(&left_bytes) && is_png(&right_bytes) => {
            for (b, p) in [(&left_bytes, &left_path), (&right_bytes, &right_path)] {
                formats::image::decode(b, &limits).map_err(|err| err.at(p))?;
            }
            (left_bytes, right_bytes, (truth, ls), Value::Null)
        }
        pipeline => {
            let decode = |b: &[u8], p: &Path| {
                formats::image::decode(b, &limits)
                    .map(|i| i.to_rgb8())
                    .map_err(|err| err.at(p))
            };
            let (l, r) = (
                decode(&left_bytes, &left_path)?,
                decode(&right_bytes, &right_path)?,
            );
            let mut s = StereoSample::new(l, r).map_err(|err| err.at(&left_path))?;
            s.disp_left = truth.disp_left;
            s.disp_right = truth.disp_right;
            s.occ_left = truth.occ_left;
            s.occ_right = truth.occ_right;
            s.check().map_err(|err| err.at(&left_path))?;
            let mut log = Value::Null;
            if let Some(p) = pipeline {
                let (out, l) = p.apply_owned(s, opts.seed, &format!("{}/copy{copy}", e.key))?;
                s = out;
                log = Value::Array(l);
            }
            let enc = |img: &::image::RgbImage| {
                formats::image::encode(
                    &::image::DynamicImage::ImageRgb8(img.clone()),
                    formats::image::ImageEncoding::Png,
                )
            };
            let size = s.size();
            let (lp, rp) = (enc(&s.left)?, enc(&s.right)?);
            let truth = Truth {
                disp_left: s.disp_left,
                disp_right: s.disp_right,
                occ_left: s.occ_left,
                occ_right: s.occ_right,
                convention,
            };
            (lp, rp, (truth, size), log)
        }
    };
    let (truth, size) = s;
    let meta = json!({
        "key": e.key,
        "dataset": e.dataset,
        "split": e.split,
        "source": {"left": e.left, "right": e.right, "disp_left": e.disp_left, "disp_right": e.disp_right, "occ_left": e.occ_left, "occ_right": e.occ_right},
        "width": size.0,
        "height": size.1,
        "occlusion_convention": convention,
        "no_ground_truth_value": 0.0,
        "copy": copy,
        "seed": opts.seed,
        "augmentation": log,
    });
    members(left_png, right_png, truth, size, &meta).map_err(|err| err.at(&left_path))
}

/// A sample's members in the order they are written: images, disparities (with validity),
/// masks, metadata.
fn members(
    left_png: Vec<u8>,
    right_png: Vec<u8>,
    truth: Truth,
    size: (usize, usize),
    meta: &Value,
) -> Result<Members> {
    let mut members = vec![
        (LEFT.name.to_string(), left_png),
        (RIGHT.name.to_string(), right_png),
    ];
    if let Some(d) = &truth.disp_left {
        Error::check_sizes(
            "shard",
            ("disparity", (d.width(), d.height())),
            ("the image", size),
        )?;
        let (bytes, valid) = npy_disp(d)?;
        members.push((DISP.name.into(), bytes));
        if let Some(v) = valid {
            members.push((VALID.name.into(), v));
        }
    }
    // Every array has the images' size (`verify` rejects a member of another).
    let same = |what: &str, got: (usize, usize)| {
        Error::check_sizes("shard", (what, got), ("the image", size))
    };
    if let Some(d) = &truth.disp_right {
        same("right disparity", (d.width(), d.height()))?;
        members.push((DISP_RIGHT.name.into(), npy_disp(d)?.0));
    }
    if let Some(m) = &truth.occ_left {
        same("left occlusion mask", (m.width(), m.height()))?;
        members.push((OCC.name.into(), npy::encode_mask(m)?));
    }
    if let Some(m) = &truth.occ_right {
        same("right occlusion mask", (m.width(), m.height()))?;
        members.push((OCC_RIGHT.name.into(), npy::encode_mask(m)?));
    }
    members.push((
        JSON.name.into(),
        serde_json::to_vec(meta).expect("serialisable"),
    ));
    for d in [truth.disp_left, truth.disp_right].into_iter().flatten() {
        crate::io::recycle(d.into_data());
    }
    Ok(members)
}
