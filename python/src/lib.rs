//! `goat_data._native`: the goat-data library for Python (PyO3, abi3), numpy in and out.
//!
//! Every function here is a thin conversion around the library: arrays become the library's
//! types, the computation runs with the GIL released, results go back as numpy arrays that take
//! over the library's buffers (no copy). Errors become `GoatError` (a `ValueError`) or `OSError`
//! with the library's message, which names the file and the offending value. The Python package
//! (`goat_data/__init__.py`) documents the API.

use std::path::PathBuf;

mod dataset;

use goat_data::augment::{Pipeline, StereoSample};
use goat_data::formats::{self, image::ImageEncoding, npy};
use goat_data::{metrics, Convention, DisparityMap, ErrorKind, Label, Limits, Mask};
use image::RgbImage;
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray, PyReadonlyArray2,
    PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

create_exception!(
    _native,
    GoatError,
    PyValueError,
    "A goat-data error: a file that is not what it claims, a value a format cannot hold, \
     inputs that disagree. The message names the file and the offending value."
);

/// The library's error as a Python exception: file-system errors as `OSError`, the rest as
/// `GoatError`.
fn py_err(e: goat_data::Error) -> PyErr {
    match e.kind() {
        ErrorKind::Io => PyOSError::new_err(e.to_string()),
        _ => GoatError::new_err(e.to_string()),
    }
}

type PyRes<T> = PyResult<T>;

/// A `[H, W]` float32 array from numpy: a disparity map.
type Disp<'py> = PyReadonlyArray2<'py, f32>;

/// The two views' arrays of one kind.
type Views<'py, T> = (Bound<'py, PyArray2<T>>, Bound<'py, PyArray2<T>>);

/// An array's buffer where it holds the elements in row-major order (C-contiguous); `None` for
/// other layouts. `as_slice` alone also accepts a Fortran-ordered buffer, whose column-major
/// order would be read as rows.
fn c_slice<'a, T: numpy::Element, D: numpy::ndarray::Dimension>(
    a: &'a PyReadonlyArray<'_, T, D>,
) -> Option<&'a [T]> {
    a.is_c_contiguous().then(|| a.as_slice().ok()).flatten()
}

/// An array's elements in row-major order: one copy of numpy's buffer when it is C-contiguous,
/// else an element-by-element walk (a strided view, Fortran order). The copy is held to the
/// library's allocation limit ([`goat_data::Limits`]): a broadcast view (zero strides) can
/// stand for far more elements than its buffer holds.
fn row_major<T: numpy::Element + Copy, D: numpy::ndarray::Dimension>(
    a: &PyReadonlyArray<'_, T, D>,
) -> PyRes<Vec<T>> {
    let bytes = (a.len() as u64).saturating_mul(std::mem::size_of::<T>() as u64);
    goat_data::Limits::default()
        .check_bytes("array", "a copy of the array", bytes)
        .map_err(py_err)?;
    Ok(match c_slice(a) {
        Some(s) => s.to_vec(),
        None => a.as_array().iter().copied().collect(),
    })
}

/// A `[H, W]` float32 array as a disparity map (NaN and inf become "no ground truth").
fn to_map(a: &Disp<'_>) -> PyRes<DisparityMap> {
    let (h, w) = (a.shape()[0], a.shape()[1]);
    DisparityMap::new(w, h, row_major(a)?).map_err(py_err)
}

/// A `[H, W]` bool array as a mask.
fn to_mask(a: &PyReadonlyArray2<'_, bool>) -> PyRes<Mask> {
    let (h, w) = (a.shape()[0], a.shape()[1]);
    Mask::new(w, h, row_major(a)?).map_err(py_err)
}

/// A `[H, W, 3]` uint8 array as an RGB image.
fn to_rgb(a: &PyReadonlyArray3<'_, u8>) -> PyRes<RgbImage> {
    let s = a.shape();
    if s[2] != 3 {
        return Err(GoatError::new_err(format!(
            "an image must be [H, W, 3] uint8, got [{}, {}, {}]",
            s[0], s[1], s[2]
        )));
    }
    RgbImage::from_raw(s[1] as u32, s[0] as u32, row_major(a)?)
        .ok_or_else(|| GoatError::new_err("image buffer does not match its shape"))
}

/// `v` (row-major, `h` rows of `w`) as a `[H, W]` array that owns the buffer.
fn array2<'py, T: numpy::Element>(
    py: Python<'py>,
    v: Vec<T>,
    w: usize,
    h: usize,
) -> PyRes<Bound<'py, PyArray2<T>>> {
    PyArray1::from_vec(py, v).reshape([h, w])
}

/// The value a pixel without ground truth holds in a disparity array for `invalid`: NaN
/// (`"nan"`), +inf (`"inf"`, the library's own) or 0 (`"zero"`); anything else is an error.
fn no_truth_value(invalid: &str) -> PyRes<f32> {
    match invalid {
        "nan" => Ok(f32::NAN),
        "inf" => Ok(f32::INFINITY),
        "zero" => Ok(0.0),
        other => Err(GoatError::new_err(format!(
            "invalid={other:?}: choose \"nan\", \"inf\" or \"zero\""
        ))),
    }
}

/// A disparity map as float32 `[H, W]`, no ground truth as `fill` (see [`no_truth_value`]).
fn map_array<'py>(py: Python<'py>, d: DisparityMap, fill: f32) -> PyRes<Bound<'py, PyArray2<f32>>> {
    let (w, h) = (d.width(), d.height());
    let mut v = d.into_data();
    if fill != f32::INFINITY {
        // A select and a store for every value, which vectorises: the branch on each value
        // that a filter takes mispredicts on sparse ground truth (5 % of a cropped KITTI
        // sample, docs/python.md).
        v.iter_mut()
            .for_each(|x| *x = if x.is_infinite() { fill } else { *x });
    }
    array2(py, v, w, h)
}

fn mask_array<'py>(py: Python<'py>, m: &Mask) -> PyRes<Bound<'py, PyArray2<bool>>> {
    array2(py, m.data().to_vec(), m.width(), m.height())
}

fn rgb_array<'py>(py: Python<'py>, img: RgbImage) -> PyRes<Bound<'py, PyArray3<u8>>> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    PyArray1::from_vec(py, img.into_raw()).reshape([h, w, 3])
}

/// Reads a disparity file of any format the library knows; returns the map and the format's
/// name. `scale`: the factor of 8-bit maps (Middlebury 2003-2006) or the divisor of 16-bit ones,
/// which their bytes do not say. `family` (a dataset name as manifests record it: `sintel`,
/// `crestereo`, `instereo2k`, `fsd`, `vkitti2`, `tartanair`, `spring`, ...) reads the file the
/// way that dataset's release stores it; `encoding` (a manifest `disp_format`: `png16`,
/// `sintel-rgb`, `fsd-rgb`, `depth-npy`, ...) names the encoding itself, with `fx` and
/// `baseline` for depth.
#[pyfunction]
#[pyo3(signature = (path, scale=None, invalid="nan", family=None, encoding=None, fx=None, baseline=None))]
#[allow(clippy::too_many_arguments)]
fn read_disparity<'py>(
    py: Python<'py>,
    path: PathBuf,
    scale: Option<f32>,
    invalid: &str,
    family: Option<&str>,
    encoding: Option<&str>,
    fx: Option<f64>,
    baseline: Option<f64>,
) -> PyRes<(Bound<'py, PyArray2<f32>>, String)> {
    let encoding = encoding
        .map(|name| {
            goat_data::manifest::DispEncoding::from_name(name).ok_or_else(|| {
                GoatError::new_err(format!(
                    "{}: unknown encoding {name:?} (a manifest disp_format: png16, \
                         sintel-rgb, fsd-rgb, depth-npy, ...)",
                    path.display()
                ))
            })
        })
        .transpose()?;
    let release = goat_data::dataset::ReleaseRead {
        family,
        encoding,
        scale,
        fx,
        baseline,
    };
    let read = goat_data::dataset::release_read_options(&path, release, Limits::default())
        .map_err(py_err)?;
    let (d, f) = py
        .detach(|| formats::read_disparity(&path, &read))
        .map_err(py_err)?;
    Ok((
        map_array(py, d, no_truth_value(invalid)?)?,
        f.name().to_string(),
    ))
}

/// Writes a disparity map in the format its extension names (`.pfm`, `.png` KITTI 16-bit,
/// `.npy`, `.exr`); NaN and inf are "no ground truth". Returns the format's name.
#[pyfunction]
fn write_disparity(py: Python<'_>, path: PathBuf, disp: Disp<'_>) -> PyRes<String> {
    let d = to_map(&disp)?;
    let f = py
        .detach(|| formats::write_disparity(&path, &d, &Default::default()))
        .map_err(py_err)?;
    Ok(f.name().to_string())
}

/// Reads a binary mask (`.npy` bool or 0/1, a PNG: non-zero is true).
#[pyfunction]
fn read_mask<'py>(py: Python<'py>, path: PathBuf) -> PyRes<Bound<'py, PyArray2<bool>>> {
    let m = py
        .detach(|| formats::read_binary_mask(&path, &Limits::default()))
        .map_err(py_err)?;
    mask_array(py, &m)
}

/// Writes a mask as `.npy` bool (GOAT's) or a 1-bit `.png` (STTR's), by extension, through a
/// temporary file and a rename.
#[pyfunction]
fn write_mask(py: Python<'_>, path: PathBuf, mask: PyReadonlyArray2<'_, bool>) -> PyRes<()> {
    let m = to_mask(&mask)?;
    py.detach(|| {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        let bytes = match ext.to_ascii_lowercase().as_str() {
            "npy" => npy::encode_mask(&m)?,
            "png" => formats::encode_mask_png(&m)?,
            _ => {
                return Err(goat_data::Error::config(
                    "mask",
                    format!("cannot tell a mask format from extension {ext:?} (use .npy or .png)"),
                )
                .at(&path))
            }
        };
        goat_data::io::write_atomic(&path, &bytes)
    })
    .map_err(py_err)
}

/// Refuses a knob that is NaN, infinite, negative (or zero, unless `zero_ok`), as the CLI's
/// flags do.
fn finite_positive(name: &str, v: f32, zero_ok: bool) -> PyRes<()> {
    if v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) {
        return Ok(());
    }
    let bound = if zero_ok { ">= 0" } else { "> 0" };
    Err(GoatError::new_err(format!(
        "{name}={v}: must be a finite number {bound}"
    )))
}

/// The left-right check of a convention, with overrides.
fn check_of(
    convention: &str,
    threshold: Option<f32>,
    rounding: Option<&str>,
) -> PyRes<goat_data::LrCheck> {
    let c: Convention = convention.parse().map_err(py_err)?;
    let mut check = c.check();
    if let Some(t) = threshold {
        // As goat-occgen's --threshold: NaN or a negative threshold is refused, not used.
        if !(t.is_finite() && t >= 0.0) {
            return Err(GoatError::new_err(format!(
                "threshold={t}: must be a finite number >= 0 (pixels)"
            )));
        }
        check.threshold = t;
    }
    if let Some(r) = rounding {
        check.rounding = match r {
            "round" => goat_data::Rounding::Round,
            "floor" => goat_data::Rounding::Floor,
            "bilinear" => goat_data::Rounding::Bilinear,
            other => {
                return Err(GoatError::new_err(format!(
                    "rounding={other:?}: choose \"round\", \"floor\" or \"bilinear\""
                )))
            }
        };
    }
    Ok(check)
}

/// Both views' labels by the left-right check as `[H, W]` arrays of `code(label)`, written by
/// the check's own loop (no label maps and no second pass over them). C-contiguous arrays of
/// one shape are read in place (no copies into maps: a fifth of the call's time on a 960x540
/// pair), with the GIL held, so that no Python thread writes to them meanwhile; others are
/// copied first and checked with the GIL released, as everywhere here.
fn check_arrays<'py, T: numpy::Element + Copy + Send>(
    py: Python<'py>,
    dl: &Disp<'_>,
    dr: &Disp<'_>,
    check: &goat_data::LrCheck,
    code: fn(Label) -> T,
) -> PyRes<Views<'py, T>> {
    let codes = Label::ALL.map(code);
    let ((l, r), (w, h)) = match (c_slice(dl), c_slice(dr)) {
        (Some(l), Some(r)) if dl.shape() == dr.shape() => {
            let size = (dl.shape()[1], dl.shape()[0]);
            (
                check.run_rows_coded(l, r, size, codes).map_err(py_err)?,
                size,
            )
        }
        _ => {
            let (l, r) = (to_map(dl)?, to_map(dr)?);
            let size = (l.width(), l.height());
            let (l, r) = py.detach(|| check.run(&l, &r)).map_err(py_err)?;
            let coded = |m: goat_data::LabelMap| m.into_data().into_iter().map(code).collect();
            ((coded(l), coded(r)), size)
        }
    };
    Ok((array2(py, l, w, h)?, array2(py, r, w, h)?))
}

/// `occlusion` and `labels` take the same arguments and run the same check; they differ only in
/// what each label becomes. PyO3 wants one `#[pyfunction]` per Python name, so this writes the
/// signature once: `$name -> T, code` with `code: fn(Label) -> T`.
macro_rules! lr_function {
    ($(#[$doc:meta])* $name:ident -> $t:ty, $code:expr) => {
        $(#[$doc])*
        #[pyfunction]
        #[pyo3(signature = (disp_left, disp_right, convention="sttr", threshold=None, rounding=None))]
        fn $name<'py>(
            py: Python<'py>,
            disp_left: Disp<'_>,
            disp_right: Disp<'_>,
            convention: &str,
            threshold: Option<f32>,
            rounding: Option<&str>,
        ) -> PyRes<Views<'py, $t>> {
            let check = check_of(convention, threshold, rounding)?;
            check_arrays(py, &disp_left, &disp_right, &check, $code)
        }
    };
}

lr_function! {
    /// Occlusion masks of both views (true = occluded or out of view), as `goat-occgen lr` writes
    /// them.
    occlusion -> bool, Label::is_occluded
}

lr_function! {
    /// The four-way labels of both views: 0 unknown, 1 visible, 2 occluded, 3 out of view.
    labels -> u8, |x: Label| x as u8
}

/// A score of `pred` against `gt` (`None` where no pixel counts), computed with the GIL
/// released: what `epe`, `bad` and `kitti_d1` share.
fn score(
    py: Python<'_>,
    pred: &Disp<'_>,
    gt: &Disp<'_>,
    f: impl FnOnce(&DisparityMap, &DisparityMap) -> goat_data::Result<Option<f64>> + Send,
) -> PyRes<Option<f64>> {
    let (p, g) = (to_map(pred)?, to_map(gt)?);
    py.detach(|| f(&p, &g)).map_err(py_err)
}

/// The errors of `p` against `g`, with bad-pixel counts at `thresholds`.
fn errors(
    p: &DisparityMap,
    g: &DisparityMap,
    thresholds: &[f32],
) -> goat_data::Result<metrics::DisparityErrors> {
    let mut e = metrics::DisparityErrors::new(thresholds);
    e.add(p, g, None)?;
    Ok(e)
}

/// End-point error (mean |pred - gt|) over pixels with ground truth and a prediction.
#[pyfunction]
fn epe(py: Python<'_>, pred: Disp<'_>, gt: Disp<'_>) -> PyRes<Option<f64>> {
    score(py, &pred, &gt, |p, g| Ok(errors(p, g, &[])?.epe()))
}

/// Percentage of predicted ground-truth pixels with |pred - gt| > `threshold`.
#[pyfunction]
#[pyo3(signature = (pred, gt, threshold=3.0))]
fn bad(py: Python<'_>, pred: Disp<'_>, gt: Disp<'_>, threshold: f32) -> PyRes<Option<f64>> {
    finite_positive("threshold", threshold, true)?;
    score(py, &pred, &gt, |p, g| {
        Ok(errors(p, g, &[threshold])?.bad_percent(0))
    })
}

/// KITTI 2015 D1-all (%), as the devkit computes it (missing predictions interpolated).
#[pyfunction]
fn kitti_d1(py: Python<'_>, pred: Disp<'_>, gt: Disp<'_>) -> PyRes<Option<f64>> {
    score(py, &pred, &gt, |p, g| {
        Ok(metrics::kitti2015_d1(p, g, None)?.all.percent())
    })
}

/// MiddEval3 `evaldisp`: `{"bad", "invalid", "total_bad", "avg_err", "rms"}` (percentages and
/// pixels at ground-truth resolution).
#[pyfunction]
#[pyo3(signature = (pred, gt, max_disp, bad_threshold=2.0, mask=None, round=false))]
#[allow(clippy::too_many_arguments)]
fn middlebury_evaldisp<'py>(
    py: Python<'py>,
    pred: Disp<'_>,
    gt: Disp<'_>,
    max_disp: f32,
    bad_threshold: f32,
    mask: Option<PyReadonlyArray2<'_, u8>>,
    round: bool,
) -> PyRes<Bound<'py, PyDict>> {
    finite_positive("bad_threshold", bad_threshold, true)?;
    finite_positive("max_disp", max_disp, false)?;
    let (p, g) = (to_map(&pred)?, to_map(&gt)?);
    let m: Option<Vec<u8>> = mask.map(|m| m.as_array().iter().copied().collect());
    let opts = metrics::MiddleburyOptions {
        bad_threshold,
        max_disp,
        round,
    };
    let r = py
        .detach(|| metrics::middlebury(&p, &g, m.as_deref(), &opts))
        .map_err(py_err)?;
    let names = ["bad", "invalid", "total_bad", "avg_err", "rms"];
    let (bad, invalid, total) = (r.bad_percent(), r.invalid_percent(), r.total_bad_percent());
    dict_of(py, names, [bad, invalid, total, r.avg_err(), r.rms()])
}

/// A dict of the results `values` under `names` (`None` where a metric has no pixels to count).
fn dict_of<'py, const N: usize>(
    py: Python<'py>,
    names: [&str; N],
    values: [Option<f64>; N],
) -> PyRes<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in names.into_iter().zip(values) {
        d.set_item(k, v)?;
    }
    Ok(d)
}

/// Occlusion scores of a predicted mask against the truth (optionally where `valid`):
/// `{"precision", "recall", "iou_occluded", "iou_visible", "mean_iou"}`.
#[pyfunction]
#[pyo3(signature = (pred, truth, valid=None))]
fn occlusion_scores<'py>(
    py: Python<'py>,
    pred: PyReadonlyArray2<'_, bool>,
    truth: PyReadonlyArray2<'_, bool>,
    valid: Option<PyReadonlyArray2<'_, bool>>,
) -> PyRes<Bound<'py, PyDict>> {
    let (p, t) = (to_mask(&pred)?, to_mask(&truth)?);
    let v = valid.map(|v| to_mask(&v)).transpose()?;
    let s = py
        .detach(|| metrics::OcclusionScores::of(&p, &t, v.as_ref()))
        .map_err(py_err)?;
    let names = [
        "precision",
        "recall",
        "iou_occluded",
        "iou_visible",
        "mean_iou",
    ];
    let (iou_occ, iou_vis) = (s.iou_occluded(), s.iou_visible());
    dict_of(
        py,
        names,
        [s.precision(), s.recall(), iou_occ, iou_vis, s.mean_iou()],
    )
}

/// Decodes an image file's bytes (PNG, JPEG, PPM) to `[H, W, 3]` uint8, within the library's
/// limits.
#[pyfunction]
fn decode_image<'py>(py: Python<'py>, data: &[u8]) -> PyRes<Bound<'py, PyArray3<u8>>> {
    let bytes = data.to_vec();
    let img = py
        .detach(|| formats::image::decode_rgb8(&bytes, &Limits::default()))
        .map_err(py_err)?;
    rgb_array(py, img)
}

/// Reads an image file to `[H, W, 3]` uint8.
#[pyfunction]
fn read_image<'py>(py: Python<'py>, path: PathBuf) -> PyRes<Bound<'py, PyArray3<u8>>> {
    let img = py
        .detach(|| formats::read_rgb8(&path, &Limits::default()))
        .map_err(py_err)?;
    rgb_array(py, img)
}

/// Encodes `[H, W, 3]` uint8 as PNG bytes.
#[pyfunction]
fn encode_png<'py>(
    py: Python<'py>,
    image: PyReadonlyArray3<'_, u8>,
) -> PyRes<Bound<'py, pyo3::types::PyBytes>> {
    let img = to_rgb(&image)?;
    let png = py
        .detach(|| formats::image::encode(&image::DynamicImage::ImageRgb8(img), ImageEncoding::Png))
        .map_err(py_err)?;
    Ok(pyo3::types::PyBytes::new(py, &png))
}

/// A goat-shards sample's hash (`blake3`, `sha256` or `none`) over its `(name, data)` members,
/// as `{shard}.samples.json` records it.
#[pyfunction]
fn sample_hash(
    py: Python<'_>,
    algorithm: &str,
    members: Vec<(String, Vec<u8>)>,
) -> PyRes<Option<String>> {
    let algo: goat_data::shard::HashAlgorithm =
        serde_json::from_value(serde_json::Value::String(algorithm.to_string())).map_err(|_| {
            GoatError::new_err(format!(
                "hash algorithm {algorithm:?}: choose \"blake3\", \"sha256\" or \"none\""
            ))
        })?;
    Ok(py.detach(|| {
        goat_data::shard::hash::sample_hash(
            algo,
            members.iter().map(|(n, d)| (n.as_str(), d.as_slice())),
        )
    }))
}

/// The goat-shards layout table (`goat_data::shard::layout`) as JSON text: every member a sample
/// may have (`name`, Parquet `column`, `kind`, GOAT's `goat_key`, `required`), in the order a
/// shard holds them, and the names of the files beside the shards (`index`, `stats_suffix`,
/// `samples_suffix`, ...). `goat_data.shards` takes its names from it.
#[pyfunction]
fn shard_layout() -> String {
    goat_data::shard::layout::describe().to_string()
}

/// GOAT's augmentation pipeline with a run seed (`goat-augment`, `goat-shards --augment`).
#[pyclass(frozen, module = "goat_data._native")]
struct Augment {
    pipeline: Pipeline,
    seed: u64,
}

/// `d[k]`, unless missing or `None`.
fn item<'py>(d: &Bound<'py, PyDict>, k: &str) -> PyRes<Option<Bound<'py, PyAny>>> {
    Ok(d.get_item(k)?.filter(|v| !v.is_none()))
}

#[pymethods]
impl Augment {
    /// `pipeline`: the pipeline's JSON text (`goat-augment`'s format), or `None` for GOAT's.
    #[new]
    #[pyo3(signature = (pipeline=None, seed=0))]
    fn new(pipeline: Option<&str>, seed: u64) -> PyRes<Self> {
        let pipeline = match pipeline {
            Some(text) => Pipeline::from_json(text).map_err(py_err)?,
            None => goat_data::augment::goat_pipeline(),
        };
        Ok(Self { pipeline, seed })
    }

    /// Applies the pipeline to `sample` (`left`, `right` `[H, W, 3]` uint8; optional `disp`,
    /// `disp_right` float32, `occ`, `occ_right` bool) with the generator of (seed, `key`).
    /// Returns the new sample and the drawn parameters as JSON text.
    fn apply<'py>(
        &self,
        py: Python<'py>,
        sample: &Bound<'py, PyDict>,
        key: &str,
    ) -> PyRes<(Bound<'py, PyDict>, String)> {
        let need = |k: &str| {
            item(sample, k)?.ok_or_else(|| GoatError::new_err(format!("the sample has no {k:?}")))
        };
        let img =
            |k: &str| -> PyRes<RgbImage> { to_rgb(&need(k)?.extract::<PyReadonlyArray3<u8>>()?) };
        let disp = |k: &str| -> PyRes<Option<DisparityMap>> {
            item(sample, k)?
                .map(|v| to_map(&v.extract::<PyReadonlyArray2<f32>>()?))
                .transpose()
        };
        let mask = |k: &str| -> PyRes<Option<Mask>> {
            item(sample, k)?
                .map(|v| to_mask(&v.extract::<PyReadonlyArray2<bool>>()?))
                .transpose()
        };
        let mut s = StereoSample::new(img("left")?, img("right")?).map_err(py_err)?;
        s.truth.disp_left = disp("disp")?;
        s.truth.disp_right = disp("disp_right")?;
        s.truth.occ_left = mask("occ")?;
        s.truth.occ_right = mask("occ_right")?;
        let (pipeline, seed) = (&self.pipeline, self.seed);
        let (out, log) = py
            .detach(|| pipeline.apply_owned(s, seed, key))
            .map_err(py_err)?;
        let d = PyDict::new(py);
        d.set_item("left", rgb_array(py, out.left)?)?;
        d.set_item("right", rgb_array(py, out.right)?)?;
        if let Some(m) = out.truth.disp_left {
            d.set_item("disp", map_array(py, m, f32::NAN)?)?;
        }
        if let Some(m) = out.truth.disp_right {
            d.set_item("disp_right", map_array(py, m, f32::NAN)?)?;
        }
        if let Some(m) = &out.truth.occ_left {
            d.set_item("occ", mask_array(py, m)?)?;
        }
        if let Some(m) = &out.truth.occ_right {
            d.set_item("occ_right", mask_array(py, m)?)?;
        }
        Ok((d, serde_json::Value::Array(log).to_string()))
    }
}

/// Runs the `goat-*` tool `name` on `args` (its command line, the program name first) as its
/// binary would, and returns its exit code: what the console scripts call
/// (`goat_data/_cli.py`). The GIL is released for the whole run.
#[pyfunction]
fn run_tool(py: Python<'_>, name: &str, args: Vec<std::ffi::OsString>) -> PyResult<u8> {
    if !goat_cli::TOOLS.iter().any(|(n, _)| *n == name) {
        return Err(GoatError::new_err(format!(
            "no goat-data tool named {name:?}"
        )));
    }
    // A panic ends the run with 101, as it ends a Rust binary (the default panic hook has
    // printed it), not with a Python traceback and 1, which means "found problems".
    Ok(py.detach(|| {
        std::panic::catch_unwind(|| goat_cli::run(name, args).unwrap_or(goat_cli::EXIT_ERROR))
            .unwrap_or(101)
    }))
}

/// The names of the `goat-*` tools.
#[pyfunction]
fn tool_names() -> Vec<&'static str> {
    goat_cli::TOOLS.iter().map(|(n, _)| *n).collect()
}

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("GoatError", m.py().get_type::<GoatError>())?;
    m.add("MAX_WORLD_SIZE", goat_data::loader::order::MAX_WORLD_SIZE)?;
    m.add_class::<Augment>()?;
    m.add_class::<dataset::Dataset>()?;
    for f in [
        wrap_pyfunction!(read_disparity, m)?,
        wrap_pyfunction!(write_disparity, m)?,
        wrap_pyfunction!(read_mask, m)?,
        wrap_pyfunction!(write_mask, m)?,
        wrap_pyfunction!(occlusion, m)?,
        wrap_pyfunction!(labels, m)?,
        wrap_pyfunction!(epe, m)?,
        wrap_pyfunction!(bad, m)?,
        wrap_pyfunction!(kitti_d1, m)?,
        wrap_pyfunction!(middlebury_evaldisp, m)?,
        wrap_pyfunction!(occlusion_scores, m)?,
        wrap_pyfunction!(decode_image, m)?,
        wrap_pyfunction!(read_image, m)?,
        wrap_pyfunction!(encode_png, m)?,
        wrap_pyfunction!(sample_hash, m)?,
        wrap_pyfunction!(run_tool, m)?,
        wrap_pyfunction!(tool_names, m)?,
        wrap_pyfunction!(shard_layout, m)?,
        wrap_pyfunction!(dataset::scan, m)?,
        wrap_pyfunction!(dataset::epoch_share, m)?,
        wrap_pyfunction!(dataset::epoch_position, m)?,
    ] {
        m.add_function(f)?;
    }
    Ok(())
}
