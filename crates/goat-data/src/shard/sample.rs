//! A sample's members from its manifest entry: the images (PNGs copied byte for byte, or decoded,
//! augmented and encoded), the disparities with their validity, the occlusion masks (read, or
//! computed by the run's convention when the manifest names none) and the metadata, named and
//! ordered as the layout table ([`super::layout`]) gives them.

use std::path::Path;

use serde_json::{json, Value};

use super::layout::{
    DISP, DISP_RIGHT, JSON, LEFT, LR_ERROR, LR_ERROR_RIGHT, OCC, OCC_RIGHT, RIGHT, VALID,
};
use super::ShardOptions;
use crate::disparity::DisparityMap;
use crate::error::{Error, Result};
use crate::formats::{self, npy};
use crate::loader::{read_pair_files, read_truth, OcclusionRule, Truth};
use crate::manifest::Entry;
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

/// A sample's tar members: field name (`left.png`, `disp.npy`, ...) and bytes, in order.
pub(super) type Members = Vec<(String, Vec<u8>)>;

/// Builds one sample's members (name suffix, bytes), in the order they are written.
pub(super) fn build_sample(
    root: &InputRoot,
    e: &Entry,
    copy: usize,
    opts: &ShardOptions,
) -> Result<Members> {
    let pair = read_pair_files(root, e, &Limits::default())?;
    let (left_path, right_path, ls) = (pair.left_path, pair.right_path, pair.size);
    let (left_bytes, right_bytes) = (pair.left, pair.right);
    // Masks from the files the entry names, else from the run's check of both views (shards
    // leave one-view samples without masks).
    let truth = read_truth(
        root,
        e,
        ls,
        OcclusionRule::FilesOrCheck(opts.convention),
        opts.convention,
        &Default::default(),
    )?;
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
                formats::image::decode_rgb8(b, &limits).map_err(|err| err.at(p))
            };
            let (l, r) = (
                decode(&left_bytes, &left_path)?,
                decode(&right_bytes, &right_path)?,
            );
            let mut s = truth.into_sample((l, r), &left_path)?;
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
                maps: s.truth,
                convention,
                ..Truth::default()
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
    let mut meta = meta;
    // Named only where the sample carries them (read with masks from files), so the metadata
    // of samples without is as it was.
    for (k, p, read) in [
        (
            "lr_error_left",
            &e.lr_error_left,
            truth.maps.lr_error_left.is_some(),
        ),
        (
            "lr_error_right",
            &e.lr_error_right,
            truth.maps.lr_error_right.is_some(),
        ),
    ] {
        if let (Some(p), true) = (p, read) {
            meta["source"][k] = json!(p);
        }
    }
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
    if let Some(d) = &truth.maps.disp_left {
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
    if let Some(d) = &truth.maps.disp_right {
        same("right disparity", (d.width(), d.height()))?;
        members.push((DISP_RIGHT.name.into(), npy_disp(d)?.0));
    }
    if let Some(m) = &truth.maps.occ_left {
        same("left occlusion mask", (m.width(), m.height()))?;
        members.push((OCC.name.into(), npy::encode_mask(m)?));
    }
    if let Some(m) = &truth.maps.occ_right {
        same("right occlusion mask", (m.width(), m.height()))?;
        members.push((OCC_RIGHT.name.into(), npy::encode_mask(m)?));
    }
    // The masks' confidences: float32, NaN where undefined.
    for (d, member) in [
        (&truth.maps.lr_error_left, &LR_ERROR),
        (&truth.maps.lr_error_right, &LR_ERROR_RIGHT),
    ] {
        if let Some(d) = d {
            same("lr_error", (d.width(), d.height()))?;
            let v = |x: f32| if x.is_finite() { x } else { f32::NAN };
            members.push((
                member.name.into(),
                npy::encode_f32_with(d.width(), d.height(), d.data(), v),
            ));
        }
    }
    members.push((
        JSON.name.into(),
        serde_json::to_vec(meta).expect("serialisable"),
    ));
    for d in [truth.maps.disp_left, truth.maps.disp_right]
        .into_iter()
        .flatten()
    {
        crate::io::recycle(d.into_data());
    }
    Ok(members)
}
