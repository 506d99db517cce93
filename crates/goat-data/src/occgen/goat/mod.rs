//! `goat-occgen goat`: a dataset as downloaded, turned into what GOAT's own loaders read.
//!
//! GOAT's file lists (`docs/goat.md`, "File lists" and "GOAT-ready datasets") name every file
//! relative to its `--datapath`, in one column layout per dataset. This job writes that tree
//! for one dataset: every file a list names lies at the path GOAT's list has for it, under
//! `--out` (the datapath), and the lists are written beside it.
//!
//! - Sources keep their bytes. A source already at its GOAT path (the datapath is the dataset's
//!   own tree: "in place") is left alone; any other is placed there by a symbolic link, a hard
//!   link or a copy ([`Place`]).
//! - Files GOAT needs and the dataset lacks are computed: occlusion masks (left-right check of
//!   both disparities, or flipped inference for KITTI), KITTI's dense pseudo ground truth,
//!   Middlebury at GOAT's resolutions by GOAT's recipe ([`crate::resample`]) with 8-bit
//!   disparities converted to PFM.
//! - A file is only ever written where nothing is, or where this job wrote before: each file is
//!   claimed in the job's journal directory before it is created (`journal.rs`, claims), and an existing
//!   file nobody claimed (a source, the user's own file) fails its frame instead of being
//!   replaced. Inputs are never opened for writing.
//! - Frames run in parallel and resume from the journal like `lr` and `flip`; the lists and the
//!   summary are functions of the inputs and parameters, so a resumed run ends with the same
//!   bytes.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::flip::Agreement;
use super::{
    check_outputs, params_hash, run_share, share_suffix, CheckRecord, Dirs, FractionStats,
    FrameCounts, GoatList, OutputFormats, Planned, Report,
};
use crate::batch::{Progress, WorkerShare};
use crate::error::{Error, Result};
use crate::journal::{Claims, Family};
use crate::limits::Limits;
use crate::model::StereoModel;
use crate::occlusion::LrCheck;
use crate::paths::{same_file, Place};

mod plan;
mod work;

use plan::Frame;

/// GOAT's datasets, as `goat-occgen goat` prepares them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GoatDataset {
    /// SceneFlow full release (FlyingThings3D, Monkaa, Driving).
    Sceneflow,
    /// KITTI 2015 (`image_2`, `image_3`, `disp_occ_0`).
    Kitti2015,
    /// KITTI 2012 (`colored_0`, `colored_1`, `disp_occ`).
    Kitti2012,
    /// Middlebury 2014 full-size scenes (`Adirondack-perfect/`, ... with `disp0.pfm`,
    /// `disp1.pfm`, `im1E.png`, `im1L.png`); 2021 has the same files.
    Middlebury2014,
    /// Middlebury 2006 (`view1.png`, `view5.png`, `disp1.png`, `disp5.png`).
    Middlebury2006,
    /// Middlebury 2005 (the same files as 2006).
    Middlebury2005,
    /// Middlebury 2003 (`teddy`, `cones`: `im2`, `im6`, `disp2`, `disp6`), GOAT's
    /// `MID_2003/trainingH/teddyH`.
    Middlebury2003,
    /// MiddEval3 training scenes (`trainingF|H|Q/<scene>/`, `disp0GT.pfm`, `disp1GT.pfm`).
    Middeval3,
    /// NVIDIA Falling Things (`mixed/<scene>/NNNNNN.left.jpg`, depth for both views).
    FallingThings,
    /// ETH3D two-view (`two_view_training/`, `two_view_training_gt/`).
    Eth3d,
}

impl GoatDataset {
    /// Every dataset, in the order `goat-occgen goat --help` lists them.
    pub const ALL: [GoatDataset; 10] = [
        GoatDataset::Sceneflow,
        GoatDataset::Kitti2015,
        GoatDataset::Kitti2012,
        GoatDataset::Middlebury2014,
        GoatDataset::Middlebury2006,
        GoatDataset::Middlebury2005,
        GoatDataset::Middlebury2003,
        GoatDataset::Middeval3,
        GoatDataset::FallingThings,
        GoatDataset::Eth3d,
    ];

    /// The dataset `goat-occgen goat` calls `name` ([`GoatDataset::name`]), if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|d| d.name() == name)
    }

    /// The directory GOAT's lists put the dataset in under the datapath (`""`: the datapath
    /// itself, as in GOAT's SceneFlow and Falling Things lists).
    pub fn default_prefix(self) -> &'static str {
        match self {
            GoatDataset::Sceneflow | GoatDataset::FallingThings => "",
            GoatDataset::Kitti2015 => "kitti_2015",
            GoatDataset::Kitti2012 => "kitti_2012",
            GoatDataset::Middlebury2014 => "MID_2014",
            GoatDataset::Middlebury2006 => "MID_2006",
            GoatDataset::Middlebury2005 => "MID_2005",
            GoatDataset::Middlebury2003 => "MID_2003",
            GoatDataset::Middeval3 => "MID_EVAL",
            GoatDataset::Eth3d => "ETH3D",
        }
    }

    /// The list files the job writes, by index (GOAT's names where GOAT has the list).
    pub fn lists(self) -> &'static [&'static str] {
        match self {
            GoatDataset::Sceneflow => &[
                "SceneFlow_With_Occ.list",
                "FlyingThings3D_Test_With_Occ.list",
            ],
            GoatDataset::Kitti2015 => &["kitti2015_occ_all.list"],
            GoatDataset::Kitti2012 => &["KITTI2012_occ_all.list"],
            GoatDataset::Middlebury2014 => &[
                "middleburry2014_train.list",
                "middleburry2014_train_7col.list",
                "middleburry2014_imperfect_train.list",
                "middleburry2014_imperfect_train_7col.list",
            ],
            GoatDataset::Middlebury2006 => &[
                "middleburry2006_train.list",
                "middleburry2006_train_7col.list",
            ],
            GoatDataset::Middlebury2005 => &[
                "middleburry2005_train.list",
                "middleburry2005_train_7col.list",
            ],
            GoatDataset::Middlebury2003 => &[
                "middleburry2003_train.list",
                "middleburry2003_train_7col.list",
            ],
            GoatDataset::Middeval3 => &[
                "middleburry_eval_train.list",
                "middleburry_eval_train_7col.list",
            ],
            GoatDataset::FallingThings => &[
                "FAT_Trainlist_occ.txt",
                "FAT_Testlist_occ.txt",
                "FAT_single_occ.txt",
            ],
            GoatDataset::Eth3d => &["ETH3D.list"],
        }
    }

    /// The name `goat-occgen goat` takes (`kitti2015`, `falling-things`).
    pub fn name(self) -> String {
        serde_json::to_value(self)
            .ok()
            .and_then(|v| v.as_str().map(String::from))
            .unwrap_or_default()
    }

    /// Whether the job runs a stereo model (KITTI's flipped inference).
    pub fn runs_model(self) -> bool {
        matches!(self, GoatDataset::Kitti2015 | GoatDataset::Kitti2012)
    }

    fn is_middlebury(self) -> bool {
        matches!(
            self,
            GoatDataset::Middlebury2014
                | GoatDataset::Middlebury2006
                | GoatDataset::Middlebury2005
                | GoatDataset::Middlebury2003
                | GoatDataset::Middeval3
        )
    }
}

/// A Middlebury resolution as GOAT names it: the full size, half (`trainingH`) or quarter
/// (`trainingQ`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Resolution {
    /// Full size (`trainingF`).
    F,
    /// Half size (`trainingH`, GOAT's choice).
    H,
    /// Quarter size (`trainingQ`).
    Q,
}

impl Resolution {
    /// Full-size pixels per pixel at this resolution.
    pub fn divisor(self) -> usize {
        match self {
            Resolution::F => 1,
            Resolution::H => 2,
            Resolution::Q => 4,
        }
    }

    /// GOAT's directory name (`trainingH`).
    pub fn dir(self) -> &'static str {
        match self {
            Resolution::F => "trainingF",
            Resolution::H => "trainingH",
            Resolution::Q => "trainingQ",
        }
    }
}

/// Options of a `goat` run.
#[derive(Debug, Clone)]
pub struct GoatOptions {
    /// The dataset.
    pub dataset: GoatDataset,
    /// Its directory under the datapath (default [`GoatDataset::default_prefix`]).
    pub prefix: Option<String>,
    /// How sources that are not at their GOAT path get there.
    pub place: Place,
    /// Middlebury: the resolution to write.
    pub resolution: Resolution,
    /// The check's knobs (GOAT's masks follow STTR's rule).
    pub check: LrCheck,
    /// The convention the knobs came from.
    pub convention: String,
    /// KITTI: also write the dense pseudo ground truth GOAT reads with `load_pseudo_gt=True`.
    pub pseudo_gt: bool,
    /// SceneFlow: the image directory to list (GOAT's lists use `frames_cleanpass`).
    pub pass: Option<String>,
    /// This process's share of the frames.
    pub share: WorkerShare,
    /// Recompute frames the journal lists as done.
    pub overwrite: bool,
    /// Limits for decoding.
    pub limits: Limits,
}

/// The summary of a run, written to `goat-occgen-goat-{dataset}[_F|_Q][.I-of-N].json` (a
/// function of the inputs and parameters only, except that KITTI's lists the mixed ones once
/// the other KITTI is prepared too).
#[derive(Debug, Clone, Serialize)]
pub struct GoatSummary {
    /// The dataset.
    pub dataset: GoatDataset,
    /// Its directory under the datapath.
    pub prefix: String,
    /// How sources were placed.
    pub place: Place,
    /// Middlebury: the resolution written.
    pub resolution: Option<Resolution>,
    /// How the frames ended.
    #[serde(flatten)]
    pub counts: FrameCounts,
    /// The check that made the masks.
    #[serde(flatten)]
    pub check: CheckRecord,
    /// Hash of the parameters (names the journal).
    pub params_hash: String,
    /// Occluded fraction of the left masks over done frames.
    pub occluded_left: Option<FractionStats>,
    /// KITTI: bad-3 (%) of the pseudo left disparities against the ground truth, pixel-weighted.
    pub agreement_bad3: Option<f64>,
    /// Middlebury: done scenes with the left disparity only, whose left mask is the left-only
    /// rule's (docs/left-only.md) instead of the check's.
    #[serde(skip_serializing_if = "is_zero")]
    pub left_only_scenes: usize,
    /// The lists written (names under the datapath) and their line counts.
    pub lists: Vec<(PathBuf, usize)>,
    /// Errors, one per bad frame (the first 1000).
    pub errors: Vec<String>,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// What [`run_goat`] returns and `--json` prints: the summary and this invocation's counts.
pub type GoatReport = Report<GoatSummary, ()>;

impl GoatReport {
    /// The lines `goat-occgen goat` prints.
    pub fn render_text(&self) -> String {
        let s = &self.summary;
        let mut out = format!(
            "goat-occgen goat {}: {}\n",
            s.dataset.name(),
            s.counts.render(self.written, self.skipped)
        );
        if let Some(f) = s.occluded_left {
            out += &f.render_line("goat-occgen goat: occluded fraction, left view");
        }
        if let Some(b) = s.agreement_bad3 {
            out += &format!("goat-occgen goat: pseudo disparity vs ground truth: bad-3 {b:.2}%\n");
        }
        if s.left_only_scenes > 0 {
            out += &format!(
                "goat-occgen goat: {} scenes without right-view ground truth: left mask by the left-only rule\n",
                s.left_only_scenes
            );
        }
        for (name, n) in &s.lists {
            out += &format!("goat-occgen goat: list {} ({n} lines)\n", name.display());
        }
        out
    }
}

/// The mask files GOAT reads: the bool `.npy` of each view, nothing else.
pub(super) const NPY_ONLY: OutputFormats = OutputFormats {
    npy: true,
    png: false,
    middlebury: false,
};

/// KITTI 2015's frames in GOAT's mixed validation list (`KITTI_mix_val_occ.txt`, the same as
/// `KITTI_2015_val.txt`; `docs/goat.md`, File lists); its training list has the other 180
/// frames of 2015 and frames 0-179 of 2012.
const KITTI2015_VAL: [u32; 20] = [
    1, 6, 26, 38, 43, 49, 67, 81, 89, 109, 122, 129, 132, 141, 152, 159, 171, 179, 184, 187,
];

/// GOAT's mixed KITTI lists (`KITTI_mix_train_occ.txt`, `KITTI_mix_val_occ.txt`) from the two
/// all-frames lists, once both datasets have been prepared in this datapath (by this job: a
/// list the job did not write is not read). Lines keep GOAT's order: 2015 first, then 2012.
fn kitti_mix(dirs: &Dirs, claims: &Claims) -> Vec<(PathBuf, String)> {
    let read = |name: &str| {
        let p = PathBuf::from(name);
        if !claims.owns(&p) {
            return None;
        }
        std::fs::read_to_string(dirs.out.path().join(&p)).ok()
    };
    let (Some(k15), Some(k12)) = (
        read("kitti2015_occ_all.list"),
        read("KITTI2012_occ_all.list"),
    ) else {
        return Vec::new();
    };
    // The frame number of a line: the first six digits of its left image's name.
    let id = |line: &str| {
        let first = line.split(' ').next().unwrap_or("");
        let name = Path::new(first)
            .file_name()
            .map(|n| n.to_string_lossy().into_owned());
        name.and_then(|n| n.get(..6).and_then(|d| d.parse::<u32>().ok()))
    };
    let (mut train, mut val) = (String::new(), String::new());
    for line in k15.lines() {
        let target = if id(line).is_some_and(|i| KITTI2015_VAL.contains(&i)) {
            &mut val
        } else {
            &mut train
        };
        target.push_str(line);
        target.push('\n');
    }
    for line in k12.lines().filter(|l| id(l).is_some_and(|i| i < 180)) {
        train.push_str(line);
        train.push('\n');
    }
    vec![
        (PathBuf::from("KITTI_mix_train_occ.txt"), train),
        (PathBuf::from("KITTI_mix_val_occ.txt"), val),
    ]
}

/// A stable hash of everything that changes a `goat` run's outputs.
fn goat_params_hash(
    root: &Path,
    opts: &GoatOptions,
    prefix: &Path,
    model: Option<&serde_json::Value>,
    digest: &str,
) -> String {
    // The root is part of it: links made from another root are not this run's.
    let extra = serde_json::to_string(&(
        root,
        opts.dataset,
        prefix,
        opts.place,
        opts.resolution,
        opts.pseudo_gt,
        &opts.pass,
        model.and_then(|m| m.get("spec")),
        digest,
    ))
    .expect("serialisable");
    crate::io::content_hash(&format!(
        "goat{}{extra}",
        params_hash(&opts.check, &NPY_ONLY)
    ))
}

/// Prepares `root` (a dataset as downloaded) for GOAT under the datapath `out`; `model` (with the
/// digest of its bytes) is needed for KITTI only. Bad frames are reported and the others go on.
pub fn run_goat(
    root: &Path,
    out: &Path,
    opts: &GoatOptions,
    model: Option<(&dyn StereoModel, &str)>,
    progress: &dyn Progress,
) -> Result<GoatReport> {
    let share = opts.share;
    let prefix = checked_prefix(opts)?;
    let name = opts.dataset.name();
    let dirs = Dirs::open_shared(root, out, &format!("goat-occgen-goat-{name}"), share)?;
    let (mut frames, discovery) = plan::plan(root, opts, &prefix)?;
    // A datapath inside the dataset holds this job's outputs, never frames of the dataset.
    if let Ok(inside) = dirs.out.path().strip_prefix(dirs.root.canonical()) {
        if !inside.as_os_str().is_empty() {
            frames.retain(|f| f.inputs().iter().all(|i| !i.starts_with(inside)));
        }
    }
    if frames.is_empty() && discovery.is_empty() {
        return Err(Error::config(
            "goat",
            format!("no {name} frame found (is this the dataset's root as downloaded?)"),
        )
        .at(root));
    }
    let checked: Vec<Planned> = frames.iter().map(|f| plan_of(&dirs, f, false)).collect();
    let planned: Vec<Planned> = frames.iter().map(|f| plan_of(&dirs, f, true)).collect();
    let (list_names, summary_name) = goat_file_names(opts);
    let mut run_files = list_names.clone();
    run_files.push(summary_name.clone());
    check_outputs(&dirs, &checked, &run_files)?;
    let described = model.map(|(m, _)| m.describe());
    let hash = goat_params_hash(
        dirs.root.canonical(),
        opts,
        &prefix,
        described.as_ref(),
        model.map_or("", |(_, d)| d),
    );
    let job = format!("goat-{name}");
    let journal = dirs.journal(&job, &hash, share, opts.overwrite)?;
    let family = Family {
        claims: "goat-",
        journals: "goat-",
    };
    let claims = Claims::open(&dirs.out, super::JOURNAL_DIR, (family, &job), share)?;
    super::claim_run_files(&dirs, &claims, &run_files)?;
    let timers = super::flip::Timers::default();
    let frame_model = model.map(|(m, _)| m);
    let mut run = run_share(
        &dirs,
        (&journal, None),
        share,
        (&frames, &planned),
        &discovery,
        progress,
        |f| work::run_frame(&dirs, &claims, f, opts, frame_model, &timers),
    );
    let mut more = Vec::new();
    let mut lists: Vec<GoatList> = list_names.iter().map(|_| GoatList::default()).collect();
    let (mut occ, mut agree, mut left_only_scenes) = (Vec::new(), Vec::new(), 0);
    for (f, s) in run.done() {
        if let plan::Work::Middlebury(r) = &f.work {
            left_only_scenes += usize::from(r.disp.len() == 1);
        }
        occ.extend(s.occluded_left);
        agree.extend(s.agreement.clone());
        for (i, cols) in &f.lines {
            lists[*i].push(cols, &mut more);
        }
    }
    let mut written_lists = write_lists(&dirs, &claims, &lists, &list_names)?;
    let kitti = matches!(
        opts.dataset,
        GoatDataset::Kitti2015 | GoatDataset::Kitti2012
    );
    // The mixed lists read both KITTIs' lists, which one worker of each run writes whole.
    if kitti && share.workers == 1 {
        written_lists.extend(write_kitti_mix(&dirs, &claims, &mut more)?);
    }
    let summary = GoatSummary {
        dataset: opts.dataset,
        prefix: prefix.to_string_lossy().into_owned(),
        place: opts.place,
        resolution: opts.dataset.is_middlebury().then_some(opts.resolution),
        counts: FrameCounts::of(frames.len() + discovery.len(), run.mine.len(), &run.tally),
        check: CheckRecord::of(&opts.convention, opts.check),
        params_hash: hash,
        occluded_left: FractionStats::of(&occ),
        agreement_bad3: Agreement::weighted(&agree, |a| a.bad3),
        left_only_scenes,
        lists: written_lists,
        errors: run.errors(more),
    };
    run.report(&dirs, &summary_name, summary, ())
}

/// `--prefix` (or the dataset's default), refused unless a plain relative directory name
/// without white space (GOAT's lists split on white space).
fn checked_prefix(opts: &GoatOptions) -> Result<PathBuf> {
    let prefix = PathBuf::from(
        opts.prefix
            .as_deref()
            .unwrap_or(opts.dataset.default_prefix()),
    );
    let spaced = prefix.to_string_lossy().chars().any(char::is_whitespace);
    if spaced || (!prefix.as_os_str().is_empty() && !crate::paths::is_plain_relative(&prefix)) {
        return Err(Error::config(
            "goat",
            format!(
                "--prefix {:?} is not a plain relative directory name without white space \
                 (GOAT's lists split on white space)",
                prefix.display()
            ),
        ));
    }
    Ok(prefix)
}

/// What a frame may write: for the check against the inputs (`all` false), the sources already
/// at their GOAT path (in place, or linked by an earlier run) are left out, since they are read
/// there, not written; the fingerprint (resume, `all` true) names every GOAT path.
fn plan_of<'a>(dirs: &Dirs, f: &'a Frame, all: bool) -> Planned<'a> {
    let placed = f.place.iter().filter(|(s, d)| {
        all || !(dirs.root.resolve(s).ok().zip(dirs.out.join(d).ok()))
            .is_some_and(|(s, d)| same_file(&s, &d))
    });
    Planned {
        key: &f.key,
        required: f.inputs(),
        other: Vec::new(),
        outputs: placed.map(|(_, d)| d.clone()).chain(f.computed()).collect(),
    }
}

/// The names of the run's lists (by index, as [`GoatDataset::lists`]; GOAT's own names, the
/// share's suffix after the extension) and of its summary: not `lr`'s and `flip`'s
/// `run_file_names`, since GOAT's loaders open the lists by these names.
fn goat_file_names(opts: &GoatOptions) -> (Vec<PathBuf>, PathBuf) {
    let suffix = share_suffix(opts.share);
    // GOAT's Middlebury lists are of the half size; another resolution's carry its letter.
    let res = match opts.resolution {
        Resolution::H => "",
        Resolution::F => "_F",
        Resolution::Q => "_Q",
    };
    let list_names = opts
        .dataset
        .lists()
        .iter()
        .map(|n| match n.rsplit_once('.') {
            Some((stem, ext)) if opts.dataset.is_middlebury() => {
                PathBuf::from(format!("{stem}{res}.{ext}{suffix}"))
            }
            _ => PathBuf::from(format!("{n}{suffix}")),
        })
        .collect();
    let name = opts.dataset.name();
    let summary = PathBuf::from(format!("goat-occgen-goat-{name}{res}{suffix}.json"));
    (list_names, summary)
}

/// Writes the lists that have lines; returns their names and line counts.
fn write_lists(
    dirs: &Dirs,
    claims: &Claims,
    lists: &[GoatList],
    names: &[PathBuf],
) -> Result<Vec<(PathBuf, usize)>> {
    let mut written = Vec::new();
    for (list, name) in lists.iter().zip(names) {
        if list.lines() == 0 {
            // No line: no list, and none left from an earlier run to name frames that now
            // fail (only a list this job wrote is removed; its claim goes with it).
            let abs = dirs.out.join(name)?;
            if claims.owns(name) {
                if std::fs::symlink_metadata(&abs).is_ok() {
                    std::fs::remove_file(&abs).map_err(|e| Error::io(&abs, e))?;
                }
                claims.release(std::slice::from_ref(name))?;
            }
            continue;
        }
        written.push((list.write(&dirs.out, name)?, list.lines()));
    }
    Ok(written)
}

/// Writes GOAT's mixed KITTI lists ([`kitti_mix`]) where the job may; a list in the way that
/// the job did not write is an error in `errors`. Returns the names and line counts written.
fn write_kitti_mix(
    dirs: &Dirs,
    claims: &Claims,
    errors: &mut Vec<String>,
) -> Result<Vec<(PathBuf, usize)>> {
    let mut written = Vec::new();
    for (name, text) in kitti_mix(dirs, claims) {
        let abs = dirs.out.join(&name)?;
        if std::fs::symlink_metadata(&abs).is_ok() && !claims.owns(&name) {
            errors.push(format!(
                "{}: exists and was not written by goat-occgen goat: the mixed KITTI list is not written",
                abs.display()
            ));
            continue;
        }
        claims.claim(std::slice::from_ref(&name))?;
        dirs.out.write(&name, text.as_bytes())?;
        written.push((name, text.lines().count()));
    }
    Ok(written)
}
