//! `goat-eval occ` and `goat-eval shipped`: predicted occlusion masks scored against true ones
//! (a mask file, or the masks a dataset ships).

use std::path::Path;

use rayon::prelude::*;

use crate::disparity::Mask;
use crate::error::{Error, Result};
use crate::formats::{self, ReadOptions};
use crate::report::Table;

/// Occlusion scores of the mask `pred` against `gt` (pixels without ground truth, a Middlebury
/// mask's 0 and `valid`'s invalid disparities, excluded), as a one-row table named after
/// `pred`.
pub fn occlusion_table(
    pred: &Path,
    gt: &Path,
    valid: Option<&Path>,
    limits: &crate::Limits,
) -> Result<Table> {
    let (p, _) = read_occlusion(pred, limits)?;
    let (truth, known) = read_occlusion(gt, limits)?;
    let mut keep = known;
    if let Some(v) = valid {
        let (d, _) = formats::read_disparity(
            v,
            &ReadOptions {
                limits: *limits,
                ..Default::default()
            },
        )?;
        let v = d.validity();
        keep = Some(match keep {
            Some(k) => Mask::new(
                v.width(),
                v.height(),
                v.data()
                    .iter()
                    .zip(k.data())
                    .map(|(a, b)| *a && *b)
                    .collect(),
            )?,
            None => v,
        });
    }
    let s =
        crate::metrics::OcclusionScores::of(&p, &truth, keep.as_ref()).map_err(|e| e.at(pred))?;
    let mut t = Table::new(&crate::metrics::OcclusionScores::COLUMNS);
    t.push(
        pred.file_stem().unwrap_or_default().to_string_lossy(),
        s.row(),
    );
    Ok(t)
}

/// Which shipped masks a frame's occlusion is scored against ([`shipped_occlusion`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShippedTruth {
    /// The dataset's occlusion mask alone (Sintel's `occlusions/`: matches hidden by a nearer
    /// surface).
    Occlusions,
    /// Its occlusion mask united with its out-of-frame mask (Sintel's `outofframe/`: matches
    /// outside the other image), the pixels a left-right check marks (torchvision's Sintel
    /// reader uses this union as its mask too).
    WithOutOfFrame,
}

/// Scores predicted occlusion masks against the masks a dataset ships (entries with
/// `occ_left`, e.g. MPI Sintel): frame `KEY`'s prediction is `pred_dir/KEY.occ.npy`, what
/// `goat-occgen flip` writes. One row per frame, then the pooled `all frames` row; a frame
/// without its prediction or with unreadable masks is an error item (the others go on).
pub fn shipped_occlusion(
    root: &crate::paths::InputRoot,
    entries: &[crate::manifest::Entry],
    pred_dir: &Path,
    truth: ShippedTruth,
    limits: &crate::Limits,
) -> Result<(Table, Vec<String>)> {
    let frames: Vec<&crate::manifest::Entry> =
        entries.iter().filter(|e| e.occ_left.is_some()).collect();
    if frames.is_empty() {
        return Err(Error::config(
            "eval",
            "no sample in the manifest has a shipped occlusion mask (occ_left)",
        )
        .at(root.path()));
    }
    let score = |e: &crate::manifest::Entry| -> Result<crate::metrics::OcclusionScores> {
        let pred_path = pred_dir.join(format!("{}.occ.npy", e.key));
        let (pred, _) = read_occlusion(&pred_path, limits)?;
        let occ = e.occ_left.as_ref().expect("filtered");
        let (mut t, _) = read_occlusion(&root.resolve(occ)?, limits)?;
        if truth == ShippedTruth::WithOutOfFrame {
            if let Some(oof) = crate::dataset::out_of_frame_mask(e) {
                let oof = root.resolve(&oof)?;
                let (o, _) = read_occlusion(&oof, limits)?;
                Error::check_sizes(
                    "eval",
                    ("out-of-frame mask", (o.width(), o.height())),
                    ("the occlusion mask", (t.width(), t.height())),
                )
                .map_err(|e| e.at(&oof))?;
                let u = t
                    .data()
                    .iter()
                    .zip(o.data())
                    .map(|(a, b)| *a || *b)
                    .collect();
                t = Mask::new(t.width(), t.height(), u)?;
            }
        }
        crate::metrics::OcclusionScores::of(&pred, &t, None).map_err(|e| e.at(&pred_path))
    };
    let results: Vec<Result<crate::metrics::OcclusionScores>> =
        frames.par_iter().map(|e| score(e)).collect();
    let mut t = Table::new(&crate::metrics::OcclusionScores::COLUMNS);
    let mut pooled = crate::metrics::OcclusionScores::default();
    let (mut errors, mut good) = (Vec::new(), 0);
    for (e, r) in frames.iter().zip(results) {
        match r {
            Ok(s) => {
                t.push(e.key.clone(), s.row());
                pooled += s;
                good += 1;
            }
            Err(err) => errors.push(format!("{}: {err}", e.key)),
        }
    }
    if good > 1 {
        t.push("all frames", pooled.row());
    }
    Ok((t, errors))
}

/// Reads an occlusion mask for scoring ([`formats::read_occlusion_mask`], the one rule): the
/// occluded pixels and, for Middlebury masks, the pixels with ground truth.
fn read_occlusion(path: &Path, limits: &crate::Limits) -> Result<(Mask, Option<Mask>)> {
    let m = formats::read_occlusion_mask(path, limits)?;
    Ok((m.occluded, m.known))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float_npy_occlusion_is_thresholded_at_one_half() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("model_occ.npy");
        let probs = [0.1f32, 0.5, 0.51, 0.9, f32::NAN, 1.0];
        std::fs::write(&p, formats::npy::encode_f32_with(3, 2, &probs, |v| v)).unwrap();
        let (m, known) = read_occlusion(&p, &Default::default()).unwrap();
        assert_eq!(m.data(), &[false, false, true, true, false, true]);
        assert!(known.is_none());
        let bad = tmp.path().join("i.npy");
        std::fs::write(&bad, b"\x93NUMPY\x01\x00v\x00{'descr': '<i8', 'fortran_order': False, 'shape': (1, 1), }                                                           \n\x00\x00\x00\x00\x00\x00\x00\x00").unwrap();
        let e = read_occlusion(&bad, &Default::default()).unwrap_err();
        assert!(e.to_string().contains("i.npy"), "{e}");
    }
}
