//! The native side of `goat_data.StereoDataset`: the sample records live here, in Rust (a
//! forked DataLoader worker touching them copies no Python objects), and a sample is decoded,
//! checked, given its masks and augmented in one call with the GIL released
//! (`goat_data::loader`).

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use goat_data::augment::Pipeline;
use goat_data::dataset::{self, Group};
use goat_data::loader::{self, order, OcclusionRule, Sample, SampleOptions, Samples, Source};
use goat_data::manifest::{self, Entry};
use goat_data::paths::InputRoot;
use goat_data::Convention;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{map_array, mask_array, no_truth_value, py_err, rgb_array, GoatError, PyRes};

/// One source as Python gives it: a root, optionally a manifest of paths relative to it, and
/// a weight.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct SourceSpec {
    root: PathBuf,
    manifest: Option<PathBuf>,
    weight: f64,
    /// Manifest records given directly (`read_sample`), instead of a scan or a manifest file.
    #[serde(default)]
    entries: Option<Vec<Entry>>,
}

/// What a dataset was made with, as it is pickled (with its entries: a worker never rescans).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Options {
    occlusion: String,
    convention: String,
    pipeline: Option<String>,
    crop: Option<[u32; 2]>,
    seed: u64,
    threads: usize,
    allow_outside_root: bool,
}

#[derive(Serialize, Deserialize)]
struct State {
    roots: Vec<PathBuf>,
    options: Options,
    sources: Vec<u32>,
    entries: Vec<Entry>,
}

fn sample_options(o: &Options) -> PyRes<SampleOptions> {
    if o.threads == 0 {
        return Err(GoatError::new_err("threads must be at least 1"));
    }
    let pipeline = match o.pipeline.as_deref() {
        None => None,
        Some("goat") => Some(goat_data::augment::goat_pipeline()),
        Some(text) => Some(Pipeline::from_json(text).map_err(py_err)?),
    };
    Ok(SampleOptions {
        occlusion: OcclusionRule::parse(&o.occlusion).map_err(py_err)?,
        convention: o.convention.parse::<Convention>().map_err(py_err)?,
        pipeline: loader::with_crop(pipeline, o.crop).map_err(py_err)?,
        seed: o.seed,
        ..Default::default()
    })
}

/// Which datasets `family` keeps: a group as `goat-manifest scan --layout` names it
/// (`kitti`, `sceneflow`, `fallingthings`, `goat-synth`, ...) or one dataset by the name
/// manifests record (`kitti2015`, `flyingthings3d`, `goat-synth/sintel`, ...).
enum Keep {
    Group(Group),
    Dataset(String),
}

impl Keep {
    fn parse(name: &str) -> PyRes<Self> {
        if let Some(g) = Group::parse(name) {
            return Ok(Keep::Group(g));
        }
        if dataset::info(name).is_some() {
            return Ok(Keep::Dataset(name.to_string()));
        }
        Err(GoatError::new_err(format!(
            "unknown family {name:?}: a layout family as goat-manifest scan --layout names it \
             (sceneflow, kitti, middlebury, eth3d, fallingthings, sintel, crestereo, \
             instereo2k, tartanair, vkitti2, spring, drivingstereo, booster, unrealstereo4k, \
             argoverse, fsd, holopix50k, goat-synth) or a dataset name (kitti2015, \
             flyingthings3d, goat-synth/sintel, ...)"
        )))
    }

    fn contains(&self, dataset: &str) -> bool {
        match self {
            Keep::Group(g) => g.contains(dataset),
            Keep::Dataset(d) => d == dataset,
        }
    }
}

/// The entries of `root` (scanned) or of `manifest`, keeping `split` and `family` when given;
/// with the files a scan left out because they resolve outside the root.
pub(crate) fn entries_of(
    root: &std::path::Path,
    manifest: Option<&std::path::Path>,
    split: Option<&str>,
    family: Option<&str>,
) -> PyRes<(Vec<Entry>, Vec<String>)> {
    let keep = family
        .filter(|f| *f != "auto")
        .map(Keep::parse)
        .transpose()?;
    let (mut entries, outside) = match manifest {
        Some(m) => (manifest::read(m).map_err(py_err)?, Vec::new()),
        None => {
            let s = dataset::scan_tree(root).map_err(py_err)?;
            let left_out = s.left_out_messages(root);
            (s.entries, left_out)
        }
    };
    entries.retain(|e| {
        split.is_none_or(|s| e.split.as_deref() == Some(s))
            && keep.as_ref().is_none_or(|k| k.contains(&e.dataset))
    });
    Ok((entries, outside))
}

/// The thread pool of this process (rebuilt in a forked child, whose copy has no threads).
struct Pool {
    pid: u32,
    pool: Arc<rayon::ThreadPool>,
}

/// A dataset's samples and how to read them.
#[pyclass(frozen, module = "goat_data._native")]
pub(crate) struct Dataset {
    samples: Samples,
    options: Options,
    read: SampleOptions,
    pool: Mutex<Option<Pool>>,
}

impl Dataset {
    fn build(samples: Samples, options: Options) -> PyRes<Self> {
        let read = sample_options(&options)?;
        Ok(Self {
            samples,
            options,
            read,
            pool: Mutex::new(None),
        })
    }

    fn pool(&self) -> PyRes<Arc<rayon::ThreadPool>> {
        let pid = std::process::id();
        let mut g = self.pool.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(p) = g.as_ref().filter(|p| p.pid == pid) {
            return Ok(p.pool.clone());
        }
        // A pool inherited through fork has no threads: it is forgotten, never joined.
        if let Some(stale) = g.take() {
            std::mem::forget(stale);
        }
        let pool = Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(self.options.threads)
                .build()
                .map_err(|e| GoatError::new_err(format!("thread pool: {e}")))?,
        );
        *g = Some(Pool {
            pid,
            pool: pool.clone(),
        });
        Ok(pool)
    }

    fn sample_dict<'py>(
        &self,
        py: Python<'py>,
        i: usize,
        epoch: u64,
        s: Sample,
        fill: f32,
    ) -> PyRes<Bound<'py, PyDict>> {
        let (root, e) = self.samples.get(i).expect("read before");
        let d = PyDict::new(py);
        let data = s.data;
        d.set_item("img_left", rgb_array(py, data.left)?)?;
        d.set_item("img_right", rgb_array(py, data.right)?)?;
        if let Some(m) = data.truth.disp_left {
            d.set_item("valid", mask_array(py, &m.validity())?)?;
            d.set_item("gt_disp", map_array(py, m, fill)?)?;
        }
        if let Some(m) = data.truth.disp_right {
            d.set_item("valid_right", mask_array(py, &m.validity())?)?;
            d.set_item("disp_right", map_array(py, m, fill)?)?;
        }
        if let Some(m) = &data.truth.occ_left {
            d.set_item("occu_left", mask_array(py, m)?)?;
        }
        if let Some(m) = &data.truth.occ_right {
            d.set_item("occu_right", mask_array(py, m)?)?;
        }
        // The pseudo masks' confidences: float32 px, NaN where undefined.
        for (k, m) in [
            ("lr_error_left", data.truth.lr_error_left),
            ("lr_error_right", data.truth.lr_error_right),
        ] {
            if let Some(m) = m {
                d.set_item(k, map_array(py, m, f32::NAN)?)?;
            }
        }
        let meta = PyDict::new(py);
        meta.set_item("key", &e.key)?;
        meta.set_item("dataset", &e.dataset)?;
        meta.set_item("split", &e.split)?;
        meta.set_item("index", i)?;
        meta.set_item("epoch", epoch)?;
        meta.set_item("root", root.path())?;
        let files = PyDict::new(py);
        for (name, p) in e.files() {
            files.set_item(name, root.path().join(p))?;
        }
        meta.set_item("files", files)?;
        meta.set_item("occlusion", s.occlusion.name())?;
        // What a pixel without ground truth holds in this sample's disparities.
        meta.set_item("no_ground_truth_value", f64::from(fill))?;
        meta.set_item(
            "augmentation",
            if s.augmentation.is_empty() {
                PyList::empty(py).into_any()
            } else {
                let text = serde_json::Value::Array(s.augmentation).to_string();
                py.import("json")?.call_method1("loads", (text,))?
            },
        )?;
        d.set_item("meta", meta)?;
        Ok(d)
    }
}

#[pymethods]
impl Dataset {
    /// `sources`: JSON list of `{"root", "manifest", "weight"}`; `options`: JSON of the
    /// reading options. Returns the dataset and one message per file a scan left out (outside a
    /// root, not UTF-8, a FIFO).
    #[new]
    #[pyo3(signature = (sources, options, length=None, split=None, family=None))]
    fn new(
        py: Python<'_>,
        sources: &str,
        options: &str,
        length: Option<usize>,
        split: Option<String>,
        family: Option<String>,
    ) -> PyRes<(Self, Vec<String>)> {
        let specs: Vec<SourceSpec> = serde_json::from_str(sources)
            .map_err(|e| GoatError::new_err(format!("sources: {e}")))?;
        let options: Options = serde_json::from_str(options)
            .map_err(|e| GoatError::new_err(format!("options: {e}")))?;
        if specs.is_empty() {
            return Err(GoatError::new_err("no source"));
        }
        let allow = options.allow_outside_root;
        let (samples, outside) = py.detach(|| -> PyRes<_> {
            let mut srcs = Vec::new();
            let mut outside = Vec::new();
            for s in &specs {
                let root = InputRoot::new(&s.root, allow).map_err(py_err)?;
                let (entries, out) = match &s.entries {
                    Some(given) => (given.clone(), Vec::new()),
                    None => entries_of(
                        &s.root,
                        s.manifest.as_deref(),
                        split.as_deref(),
                        family.as_deref(),
                    )?,
                };
                if entries.is_empty() {
                    return Err(GoatError::new_err(format!(
                        "{}: no sample found{}{}",
                        s.manifest.as_ref().unwrap_or(&s.root).display(),
                        match (&split, &family) {
                            (None, None) => String::new(),
                            _ => format!(
                                " (split {}, family {})",
                                split.as_deref().unwrap_or("any"),
                                family.as_deref().unwrap_or("any")
                            ),
                        },
                        match out.first() {
                            None => String::new(),
                            Some(m) => format!(
                                "; {} files or directories of the tree were left out (e.g. {m}; \
                                 a scan follows no symbolic link out of its root, whatever \
                                 allow_outside_root says; a manifest with \
                                 allow_outside_root=True reads them)",
                                out.len(),
                            ),
                        }
                    )));
                }
                outside.extend(out);
                srcs.push(Source {
                    root,
                    entries,
                    weight: s.weight,
                });
            }
            let samples = Samples::new(srcs, length).map_err(py_err)?;
            Ok((samples, outside))
        })?;
        Ok((Self::build(samples, options)?, outside))
    }

    /// The number of samples.
    fn __len__(&self) -> usize {
        self.samples.len()
    }

    /// Sample `i`'s manifest record (JSON, `goat-manifest`'s fields) and its root.
    fn record(&self, i: usize) -> PyRes<(String, PathBuf)> {
        let (root, e) = self
            .samples
            .get(i)
            .ok_or_else(|| GoatError::new_err(format!("index {i} out of range")))?;
        Ok((
            serde_json::to_string(e).expect("serialisable"),
            root.path().to_path_buf(),
        ))
    }

    /// Every sample's key, in order.
    fn keys(&self) -> Vec<String> {
        self.samples
            .parts()
            .1
            .iter()
            .map(|(_, e)| e.key.clone())
            .collect()
    }

    /// A hash of the keys in order (what a sampler state records).
    fn fingerprint(&self) -> String {
        self.samples.fingerprint()
    }

    /// Reads sample `i` for `epoch`; `invalid` (`zero`, `nan`, `inf`) fills pixels without
    /// ground truth. Raises `GoatError` or `OSError` naming the file.
    #[pyo3(signature = (i, epoch=0, invalid="zero"))]
    fn get<'py>(
        &self,
        py: Python<'py>,
        i: usize,
        epoch: u64,
        invalid: &str,
    ) -> PyRes<Bound<'py, PyDict>> {
        // Parsed before the read, so a bad one is refused also for a sample without disparity.
        let fill = no_truth_value(invalid)?;
        let s = py
            .detach(|| self.samples.read(i, epoch, &self.read))
            .map_err(py_err)?;
        self.sample_dict(py, i, epoch, s, fill)
    }

    /// Reads samples `(epoch, i)` in parallel on the dataset's threads; returns for each the
    /// sample or the exception it raised (never raising for one bad sample).
    #[pyo3(signature = (items, invalid="zero"))]
    fn get_many<'py>(
        &self,
        py: Python<'py>,
        items: Vec<(u64, usize)>,
        invalid: &str,
    ) -> PyRes<Vec<Bound<'py, PyAny>>> {
        let fill = no_truth_value(invalid)?;
        let read = |&(epoch, i): &(u64, usize)| self.samples.read(i, epoch, &self.read);
        let results: Vec<_> = if self.options.threads > 1 && items.len() > 1 {
            let pool = self.pool()?;
            py.detach(|| pool.install(|| items.par_iter().map(read).collect()))
        } else {
            py.detach(|| items.iter().map(read).collect())
        };
        items
            .iter()
            .zip(results)
            .map(|(&(epoch, i), r)| match r {
                Ok(s) => Ok(self.sample_dict(py, i, epoch, s, fill)?.into_any()),
                Err(e) => Ok(py_err(e).into_value(py).into_bound(py).into_any()),
            })
            .collect()
    }

    /// The dataset as it is pickled: roots, options and entries (JSON).
    fn state(&self) -> String {
        let (roots, parts) = self.samples.parts();
        serde_json::to_string(&State {
            // Absolute, so that a worker with another working directory finds them.
            roots: roots
                .iter()
                .map(|r| std::path::absolute(r.path()).unwrap_or_else(|_| r.path().to_path_buf()))
                .collect(),
            options: self.options.clone(),
            sources: parts.iter().map(|(r, _)| *r).collect(),
            entries: parts.iter().map(|(_, e)| e.clone()).collect(),
        })
        .expect("serialisable")
    }

    /// The dataset of a [`Dataset::state`] (in another process).
    #[staticmethod]
    fn from_state(state: &str) -> PyRes<Self> {
        let s: State = serde_json::from_str(state)
            .map_err(|e| GoatError::new_err(format!("dataset state: {e}")))?;
        if s.sources.len() != s.entries.len() {
            return Err(GoatError::new_err(
                "dataset state: sources and entries differ",
            ));
        }
        let allow = s.options.allow_outside_root;
        let roots = s
            .roots
            .iter()
            .map(|r| InputRoot::new(r, allow))
            .collect::<goat_data::Result<Vec<_>>>()
            .map_err(py_err)?;
        let samples = Samples::from_parts(roots, s.sources.into_iter().zip(s.entries).collect())
            .map_err(py_err)?;
        Self::build(samples, s.options)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyRes<(Bound<'py, PyAny>, (String,))> {
        let from = slf.get_type().getattr("from_state")?;
        Ok((from, (slf.get().state(),)))
    }
}

/// The samples of `root` (or of `manifest`) as `goat-manifest scan` lists them: JSON Lines,
/// and the files left out because they resolve outside the root.
#[pyfunction]
#[pyo3(signature = (root, manifest=None, split=None, family=None))]
pub(crate) fn scan(
    py: Python<'_>,
    root: PathBuf,
    manifest: Option<PathBuf>,
    split: Option<String>,
    family: Option<String>,
) -> PyRes<(String, Vec<String>)> {
    py.detach(|| {
        let (entries, outside) = entries_of(
            &root,
            manifest.as_deref(),
            split.as_deref(),
            family.as_deref(),
        )?;
        Ok((manifest::render(&entries), outside))
    })
}

/// Rank `rank` of `world_size`'s share of epoch `epoch`'s order over `n` samples
/// ([`order::epoch_order`]) after its first `consumed` positions and the positions `extra`
/// beyond them ([`order::Position`]): (indices, padding). The order stays in Rust: only the
/// rank's share becomes a Python list.
#[pyfunction]
#[pyo3(signature = (n, seed, epoch, shuffle, consumed, rank, world_size, drop_last=false, extra=Vec::new()))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn epoch_share(
    n: usize,
    seed: u64,
    epoch: u64,
    shuffle: bool,
    consumed: usize,
    rank: usize,
    world_size: usize,
    drop_last: bool,
    extra: Vec<usize>,
) -> PyRes<(Vec<usize>, Vec<usize>)> {
    goat_data::Limits::default()
        .check_flag("dataset", "the epoch's length", n as u64, ("indices", 0, 8))
        .map_err(py_err)?;
    let order = order::epoch_order(n, seed, epoch, shuffle);
    let at = order::Position {
        start: consumed,
        beyond: extra,
    };
    let s = order::share_at(&order, &at, rank, world_size, drop_last).map_err(py_err)?;
    Ok((s.indices, s.padding))
}

/// The position reached in an epoch of `n` from (`consumed`, `extra`) when rank `r` of
/// `world_size` has consumed `counts[r]` samples of its share ([`order::Position::after`]):
/// (consumed, extra).
#[pyfunction]
#[pyo3(signature = (n, consumed, extra, counts, world_size, drop_last=false))]
pub(crate) fn epoch_position(
    n: usize,
    consumed: usize,
    extra: Vec<usize>,
    counts: Vec<usize>,
    world_size: usize,
    drop_last: bool,
) -> PyRes<(usize, Vec<usize>)> {
    goat_data::Limits::default()
        .check_flag("dataset", "the epoch's length", n as u64, ("indices", 0, 8))
        .map_err(py_err)?;
    let at = order::Position {
        start: consumed,
        beyond: extra,
    };
    let next = at
        .after(n, &counts, world_size, drop_last)
        .map_err(py_err)?;
    Ok((next.start, next.beyond))
}
