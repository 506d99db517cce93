//! `goat-eval`: benchmark metrics for predictions against ground truth, per frame and pooled.
//!
//! A [`Frame`] names a prediction, its ground truth and optionally a region file telling
//! non-occluded from occluded pixels: a Middlebury mask (8-bit: 255 non-occluded, 128 occluded),
//! a KITTI `disp_noc_0` map (16-bit: its valid pixels are the non-occluded ones) or a bool `.npy`
//! occlusion mask (true = occluded). [`evaluate`] computes the chosen [`Benchmark`]'s metrics
//! with [`crate::metrics`] and returns a [`Table`] with one row per frame and a pooled row.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::disparity::{DisparityMap, Mask};
use crate::error::{Error, Result};
use crate::formats::{self, FileKind, ReadOptions};
use crate::io;
use crate::metrics::{
    self, DisparityErrors, Kitti2012, KittiD1, MiddleburyErrors, MiddleburyOptions,
};
use crate::report::Table;

/// Which benchmark's rules to apply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Benchmark {
    /// EPE, RMS and bad-τ over ground-truth pixels (SceneFlow, ETH3D style).
    Generic,
    /// KITTI 2015 D1 (background / foreground / all) with the devkit's interpolation.
    Kitti2015,
    /// KITTI 2012 Out-1..5 and average error.
    Kitti2012,
    /// MiddEval3 `evaldisp`: bad, invalid, total bad, avgErr, RMS.
    Middlebury,
    /// ETH3D two-view: coverage, bad 0.5/1/2/4 over estimated pixels, avgerr, RMS, A50-A99
    /// ([`metrics::Eth3dErrors`]), for all pixels and the non-occluded region (`mask0nocc.png`).
    Eth3d,
}

/// Options of an evaluation.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// The rules.
    pub benchmark: Benchmark,
    /// Bad-pixel thresholds (generic: every one; Middlebury: the first).
    pub bad: Vec<f32>,
    /// Middlebury: maximum disparity at the prediction's resolution.
    pub max_disp: f32,
    /// Middlebury: round predictions first.
    pub round: bool,
    /// How to read disparity files.
    pub read: ReadOptions,
}

/// One frame to evaluate.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Row name.
    pub name: String,
    /// Predicted disparity.
    pub pred: PathBuf,
    /// Ground-truth disparity.
    pub gt: PathBuf,
    /// Non-occluded/occluded region file, if any.
    pub region: Option<PathBuf>,
    /// KITTI object map (non-zero = foreground), if any.
    pub obj_map: Option<PathBuf>,
    /// The ground truth's encoding where its bytes do not say (a manifest entry's: Sintel RGB,
    /// InStereo2K's v / 100, TartanAir depth, ...); None: as the predictions are read.
    pub gt_format: Option<formats::DisparityFormat>,
}

/// A region file, decoded: which ground-truth pixels are non-occluded, and the Middlebury levels
/// when the file was a Middlebury mask.
struct Region {
    noc: Mask,
    levels: Option<Vec<u8>>,
}

fn load_region(path: &Path, opts: &ReadOptions) -> Result<Region> {
    let bytes = io::read_file(path)?;
    let l = &opts.limits;
    let region = match formats::detect(&bytes) {
        Some(FileKind::Png { bit_depth: 16, .. }) => {
            let noc = formats::kitti::decode(&bytes, l).map_err(|e| e.at(path))?;
            Region {
                noc: noc.validity(),
                levels: None,
            }
        }
        Some(FileKind::Npy) => {
            let occ = formats::npy::decode_mask(&bytes, l).map_err(|e| e.at(path))?;
            let noc = occ.data().iter().map(|&o| !o).collect();
            Region {
                noc: Mask::new(occ.width(), occ.height(), noc)?,
                levels: None,
            }
        }
        _ => {
            let labels = formats::middlebury::decode_mask(&bytes, l).map_err(|e| e.at(path))?;
            let levels = labels.middlebury_levels();
            let noc = levels.iter().map(|&v| v == 255).collect();
            Region {
                noc: Mask::new(labels.width(), labels.height(), noc)?,
                levels: Some(levels),
            }
        }
    };
    Ok(region)
}

impl Benchmark {
    /// The bad-pixel thresholds reported when none are asked for: 2 px for Middlebury (its
    /// `bad 2.0`), else 1 and 3.
    pub fn default_bad(self) -> Vec<f32> {
        if self == Benchmark::Middlebury {
            vec![2.0]
        } else {
            vec![1.0, 3.0]
        }
    }
}

/// Where `goat-eval disp` takes its frames from.
#[derive(Debug, Clone)]
pub struct FrameSource<'a> {
    /// Prediction: a file or a directory.
    pub pred: &'a Path,
    /// Ground truth: a file or a directory; with `manifest`, the dataset root.
    pub gt: &'a Path,
    /// A manifest whose entries give ground truth and region.
    pub manifest: Option<&'a Path>,
    /// Non-occluded region (file or directory).
    pub region: Option<&'a Path>,
    /// KITTI object map (file or directory).
    pub obj_map: Option<&'a Path>,
    /// With `manifest`: read its files even where they resolve outside the root
    /// (`--allow-outside-root`); by default such an entry is an error item and is not read.
    pub allow_outside_root: bool,
}

/// The frames of `source`: a manifest's samples, two directories matched by relative path and
/// stem, or one pair of files. Frames that cannot be matched are returned as messages.
pub fn frames(source: &FrameSource) -> Result<(Vec<Frame>, Vec<String>)> {
    if let Some(m) = source.manifest {
        let entries = crate::manifest::read(m)?;
        let root = crate::paths::InputRoot::new(source.gt, source.allow_outside_root)?;
        return Ok(frames_from_manifest(source.pred, &root, &entries));
    }
    if source.gt.is_dir() {
        return pair_directories(source.pred, source.gt, source.region, source.obj_map);
    }
    let name = source
        .gt
        .file_stem()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    let frame = Frame {
        name,
        pred: source.pred.to_path_buf(),
        gt: source.gt.to_path_buf(),
        region: source.region.map(Path::to_path_buf),
        obj_map: source.obj_map.map(Path::to_path_buf),
        gt_format: None,
    };
    Ok((vec![frame], Vec::new()))
}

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

fn load_obj_map(path: &Path, opts: &ReadOptions) -> Result<Mask> {
    let (w, h, levels) = formats::read_grey8(path, &opts.limits)?;
    Mask::new(w, h, levels.iter().map(|&v| v != 0).collect())
}

/// Ground truth restricted to `keep` pixels.
fn restrict(gt: &DisparityMap, keep: &Mask) -> Result<DisparityMap> {
    if (keep.width(), keep.height()) != (gt.width(), gt.height()) {
        return Err(Error::config(
            "eval",
            format!(
                "region is {}x{} but ground truth is {}x{}",
                keep.width(),
                keep.height(),
                gt.width(),
                gt.height()
            ),
        ));
    }
    let data = gt
        .data()
        .iter()
        .zip(keep.data())
        .map(|(&g, &k)| if k { g } else { DisparityMap::INVALID })
        .collect();
    DisparityMap::new(gt.width(), gt.height(), data)
}

/// Per-frame accumulators of one benchmark: [all, non-occluded, occluded] where defined.
#[derive(Debug, Clone)]
enum Acc {
    Generic([Option<DisparityErrors>; 3]),
    Kitti2015([Option<KittiD1>; 2]),
    Kitti2012([Option<Kitti2012>; 2]),
    Middlebury([Option<MiddleburyErrors>; 2]),
    Eth3d([Option<metrics::Eth3dErrors>; 2]),
}

fn add_opt<T: Clone>(a: &mut Option<T>, b: &Option<T>, f: impl Fn(&mut T, &T)) {
    match (a.as_mut(), b) {
        (Some(x), Some(y)) => f(x, y),
        (None, Some(y)) => *a = Some(y.clone()),
        _ => {}
    }
}

impl Acc {
    fn merge(&mut self, o: &Acc) {
        match (self, o) {
            (Acc::Generic(a), Acc::Generic(b)) => {
                for (x, y) in a.iter_mut().zip(b) {
                    add_opt(x, y, |x, y| *x += y);
                }
            }
            (Acc::Kitti2015(a), Acc::Kitti2015(b)) => {
                for (x, y) in a.iter_mut().zip(b) {
                    add_opt(x, y, |x, y| *x += *y);
                }
            }
            (Acc::Kitti2012(a), Acc::Kitti2012(b)) => {
                for (x, y) in a.iter_mut().zip(b) {
                    add_opt(x, y, |x, y| *x += *y);
                }
            }
            (Acc::Middlebury(a), Acc::Middlebury(b)) => {
                for (x, y) in a.iter_mut().zip(b) {
                    add_opt(x, y, |x, y| *x += *y);
                }
            }
            (Acc::Eth3d(a), Acc::Eth3d(b)) => {
                for (x, y) in a.iter_mut().zip(b) {
                    add_opt(x, y, |x, y| x.merge(y));
                }
            }
            _ => unreachable!("one benchmark per run"),
        }
    }
}

const REGIONS: [&str; 3] = ["", "-noc", "-occ"];

/// The columns of a benchmark's table.
pub fn columns(opts: &EvalOptions) -> Vec<String> {
    let mut c = Vec::new();
    match opts.benchmark {
        Benchmark::Generic => {
            for r in REGIONS {
                c.push(format!("epe{r}"));
                c.push(format!("rms{r}"));
                for t in &opts.bad {
                    c.push(format!("bad{t}{r}"));
                }
                c.push(format!("missing{r}"));
            }
        }
        Benchmark::Kitti2015 => {
            for r in ["", "-noc"] {
                for p in ["d1-bg", "d1-fg", "d1-all"] {
                    c.push(format!("{p}{r}"));
                }
            }
            c.push("density".into());
        }
        Benchmark::Kitti2012 => {
            for r in ["", "-noc"] {
                for k in 1..=5 {
                    c.push(format!("out{k}{r}"));
                }
                c.push(format!("avg{r}"));
            }
        }
        Benchmark::Middlebury => {
            let t = opts.bad.first().copied().unwrap_or(2.0);
            for r in ["-all", "-nonocc"] {
                for p in [
                    format!("bad{t}"),
                    "invalid".into(),
                    "totbad".into(),
                    "avgerr".into(),
                    "rms".into(),
                ] {
                    c.push(format!("{p}{r}"));
                }
            }
        }
        Benchmark::Eth3d => {
            for r in ["-all", "-noc"] {
                c.push(format!("coverage{r}"));
                for t in metrics::ETH3D_BAD {
                    c.push(format!("bad{t}{r}"));
                }
                c.push(format!("avgerr{r}"));
                c.push(format!("rms{r}"));
                for q in ["a50", "a90", "a95", "a99"] {
                    c.push(format!("{q}{r}"));
                }
            }
        }
    }
    c
}

fn row(acc: &Acc, opts: &EvalOptions) -> Vec<Option<f64>> {
    let mut v = Vec::new();
    match acc {
        Acc::Generic(rs) => {
            for r in rs {
                match r {
                    Some(e) => {
                        v.push(e.epe());
                        v.push(e.rms());
                        v.extend((0..opts.bad.len()).map(|i| e.bad_percent(i)));
                        v.push((e.pixels > 0).then(|| 100.0 * e.missing as f64 / e.pixels as f64));
                    }
                    None => v.extend(std::iter::repeat_n(None, 3 + opts.bad.len())),
                }
            }
        }
        Acc::Kitti2015(rs) => {
            for r in rs {
                match r {
                    Some(d) => v.extend([d.bg.percent(), d.fg.percent(), d.all.percent()]),
                    None => v.extend([None; 3]),
                }
            }
            v.push(rs[0].map(|d| 100.0 * d.density()));
        }
        Acc::Kitti2012(rs) => {
            for r in rs {
                match r {
                    Some(k) => {
                        v.extend(k.out.iter().map(|c| c.percent()));
                        v.push(k.avg());
                    }
                    None => v.extend([None; 6]),
                }
            }
        }
        Acc::Middlebury(rs) => {
            for r in rs {
                match r {
                    Some(m) => v.extend([
                        m.bad_percent(),
                        m.invalid_percent(),
                        m.total_bad_percent(),
                        m.avg_err(),
                        m.rms(),
                    ]),
                    None => v.extend([None; 5]),
                }
            }
        }
        Acc::Eth3d(rs) => {
            for r in rs {
                match r {
                    Some(e) => {
                        let m = e.metrics();
                        v.push(Some(100.0 * m.coverage));
                        v.extend(m.bad.map(|b| Some(100.0 * b)));
                        v.extend([Some(m.avgerr), Some(m.rms)]);
                        v.extend(m.quantiles.map(Some));
                    }
                    None => v.extend([None; 11]),
                }
            }
        }
    }
    v
}

fn eval_frame(f: &Frame, opts: &EvalOptions) -> Result<Acc> {
    let (pred, _) = formats::read_disparity(&f.pred, &opts.read)?;
    let gt_read = ReadOptions {
        format: f.gt_format.or(opts.read.format),
        ..opts.read
    };
    let (gt, _) = formats::read_disparity(&f.gt, &gt_read)?;
    let region = f
        .region
        .as_deref()
        .map(|p| load_region(p, &opts.read))
        .transpose()?;
    let noc_gt = region
        .as_ref()
        .map(|r| restrict(&gt, &r.noc))
        .transpose()
        .map_err(|e| e.at(&f.gt))?;
    Ok(match opts.benchmark {
        Benchmark::Generic => {
            let mut all = DisparityErrors::new(&opts.bad);
            all.add(&pred, &gt, None).map_err(|e| e.at(&f.pred))?;
            let (mut noc, mut occ) = (None, None);
            if let Some(r) = &region {
                let mut n = DisparityErrors::new(&opts.bad);
                n.add(&pred, &gt, Some(&r.noc)).map_err(|e| e.at(&f.pred))?;
                let occ_mask = Mask::new(
                    r.noc.width(),
                    r.noc.height(),
                    r.noc.data().iter().map(|&b| !b).collect(),
                )?;
                let mut o = DisparityErrors::new(&opts.bad);
                o.add(&pred, &gt, Some(&occ_mask))
                    .map_err(|e| e.at(&f.pred))?;
                noc = Some(n);
                occ = Some(o);
            }
            Acc::Generic([Some(all), noc, occ])
        }
        Benchmark::Kitti2015 => {
            let fg = f
                .obj_map
                .as_deref()
                .map(|p| load_obj_map(p, &opts.read))
                .transpose()?;
            let all = metrics::kitti2015_d1(&pred, &gt, fg.as_ref()).map_err(|e| e.at(&f.pred))?;
            let noc = noc_gt
                .as_ref()
                .map(|g| metrics::kitti2015_d1(&pred, g, fg.as_ref()))
                .transpose()
                .map_err(|e| e.at(&f.pred))?;
            Acc::Kitti2015([Some(all), noc])
        }
        Benchmark::Kitti2012 => {
            let all = metrics::kitti2012(&pred, &gt).map_err(|e| e.at(&f.pred))?;
            let noc = noc_gt
                .as_ref()
                .map(|g| metrics::kitti2012(&pred, g))
                .transpose()
                .map_err(|e| e.at(&f.pred))?;
            Acc::Kitti2012([Some(all), noc])
        }
        Benchmark::Middlebury => {
            let mo = MiddleburyOptions {
                bad_threshold: opts.bad.first().copied().unwrap_or(2.0),
                max_disp: opts.max_disp,
                round: opts.round,
            };
            let all = metrics::middlebury(&pred, &gt, None, &mo).map_err(|e| e.at(&f.pred))?;
            let levels = region.as_ref().map(|r| {
                r.levels.clone().unwrap_or_else(|| {
                    r.noc
                        .data()
                        .iter()
                        .map(|&b| if b { 255 } else { 128 })
                        .collect()
                })
            });
            let noc = levels
                .as_deref()
                .map(|l| metrics::middlebury(&pred, &gt, Some(l), &mo))
                .transpose()
                .map_err(|e| e.at(&f.pred))?;
            Acc::Middlebury([Some(all), noc])
        }
        Benchmark::Eth3d => {
            let mut all = metrics::Eth3dErrors::default();
            all.add(&pred, &gt, None).map_err(|e| e.at(&f.pred))?;
            let noc = match &region {
                Some(r) => {
                    let levels = r.levels.clone().unwrap_or_else(|| {
                        r.noc
                            .data()
                            .iter()
                            .map(|&b| if b { 255 } else { 0 })
                            .collect()
                    });
                    let mut n = metrics::Eth3dErrors::default();
                    n.add(&pred, &gt, Some(&levels))
                        .map_err(|e| e.at(&f.pred))?;
                    Some(n)
                }
                None => None,
            };
            Acc::Eth3d([Some(all), noc])
        }
    })
}

/// Evaluates every frame (in parallel) and returns the table (one row per good frame, then a
/// pooled `all frames` row) and the errors of bad frames.
pub fn evaluate(frames: &[Frame], opts: &EvalOptions) -> (Table, Vec<String>) {
    let cols = columns(opts);
    let mut table = Table {
        columns: cols,
        rows: Vec::new(),
    };
    let results: Vec<Result<Acc>> = frames.par_iter().map(|f| eval_frame(f, opts)).collect();
    let mut pooled: Option<Acc> = None;
    let mut errors = Vec::new();
    for (f, r) in frames.iter().zip(results) {
        match r {
            Ok(acc) => {
                table.push(f.name.clone(), row(&acc, opts));
                match &mut pooled {
                    Some(p) => p.merge(&acc),
                    None => pooled = Some(acc),
                }
            }
            Err(e) => errors.push(format!("{}: {e}", f.name)),
        }
    }
    if let Some(p) = &pooled {
        if frames.len() > 1 {
            table.push("all frames", row(p, opts));
        }
    }
    (table, errors)
}

const DISPARITY_EXTENSIONS: [&str; 5] = ["pfm", "png", "npy", "exr", "pgm"];

/// Frames from a manifest: each entry with a left disparity is evaluated against the prediction
/// `pred_dir/KEY.{pfm,png,npy,exr,pgm}`; its `nocc_left` mask (if any) is the region. Entries
/// without a prediction are error items; entries without ground truth are skipped.
pub fn frames_from_manifest(
    pred_dir: &Path,
    root: &crate::paths::InputRoot,
    entries: &[crate::manifest::Entry],
) -> (Vec<Frame>, Vec<String>) {
    let mut frames = Vec::new();
    let mut errors = Vec::new();
    for e in entries {
        let Some(gt) = &e.disp_left else { continue };
        // Confined like every tool's manifest files: an outside file is never opened.
        let resolved = root.resolve(gt).and_then(|gt| {
            let region = e.nocc_left.as_ref().map(|p| root.resolve(p)).transpose()?;
            Ok((gt, region))
        });
        let (gt, region) = match resolved {
            Ok(r) => r,
            Err(err) => {
                errors.push(format!("{}: {err}", e.key));
                continue;
            }
        };
        let pred = DISPARITY_EXTENSIONS
            .iter()
            .map(|x| pred_dir.join(format!("{}.{x}", e.key)))
            .find(|p| p.is_file());
        match pred {
            Some(pred) => frames.push(Frame {
                name: e.key.clone(),
                pred,
                gt,
                region,
                obj_map: None,
                gt_format: e.read_options(crate::Limits::default()).format,
            }),
            None => errors.push(format!(
                "{}: no prediction in {}",
                e.key,
                pred_dir.display()
            )),
        }
    }
    (frames, errors)
}

/// Pairs the files of a prediction directory with those of a ground-truth directory by their
/// relative path without extension (`000000_10.png` with `000000_10.pfm`, say); `region_dir`
/// and `obj_dir` are matched the same way. A ground-truth file with no prediction is an error
/// item (the benchmark would count it as a failure), as is a missing region file.
pub fn pair_directories(
    pred_dir: &Path,
    gt_dir: &Path,
    region_dir: Option<&Path>,
    obj_dir: Option<&Path>,
) -> Result<(Vec<Frame>, Vec<String>)> {
    let find = |dir: &Path, stem: &Path| {
        DISPARITY_EXTENSIONS
            .iter()
            .map(|e| dir.join(stem).with_extension(e))
            .find(|p| p.is_file())
    };
    let mut frames = Vec::new();
    let mut errors = Vec::new();
    for entry in walkdir::WalkDir::new(gt_dir).sort_by_file_name() {
        let entry =
            entry.map_err(|e| Error::config("eval", format!("cannot walk: {e}")).at(gt_dir))?;
        let p = entry.path();
        let ext_ok = p
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| DISPARITY_EXTENSIONS.contains(&e));
        if !entry.file_type().is_file() || !ext_ok {
            continue;
        }
        let rel = p.strip_prefix(gt_dir).unwrap_or(p).with_extension("");
        let name = rel.to_string_lossy().replace('\\', "/");
        let Some(pred) = find(pred_dir, &rel) else {
            errors.push(format!("{name}: no prediction in {}", pred_dir.display()));
            continue;
        };
        let region = match region_dir {
            Some(d) => match find(d, &rel) {
                Some(r) => Some(r),
                None => {
                    errors.push(format!("{name}: no region file in {}", d.display()));
                    continue;
                }
            },
            None => None,
        };
        let obj_map = obj_dir.and_then(|d| find(d, &rel));
        frames.push(Frame {
            name,
            pred,
            gt: p.to_path_buf(),
            region,
            obj_map,
            gt_format: None,
        });
    }
    Ok((frames, errors))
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
