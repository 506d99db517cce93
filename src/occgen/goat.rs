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

use std::path::{Component, Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::flip::{encode_disp, infer_frame, Agreement, Fill, ImagePair, Inferred, Timers};
use super::{
    check_outputs, keys_of, params_hash, run_frames, share_of, share_suffix, with_suffix,
    write_view, CheckRecord, Dirs, FractionStats, FrameCounts, GoatList, Journal, OutputFormats,
    Planned, Tally,
};
use crate::batch::{Progress, WorkerShare};
use crate::error::{Error, Result};
use crate::formats::image::check_size;
use crate::formats::{self, pfm, ReadOptions};
use crate::journal::Claims;
use crate::limits::Limits;
use crate::model::StereoModel;
use crate::occlusion::LrCheck;
use crate::pairs::DisparityPair;
use crate::paths::{same_file, Place};
use crate::{dataset, resample};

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
    /// MiddEval3 training scenes (`trainingF|H|Q/<scene>/`, `disp0GT.pfm`, `disp1GT.pfm`).
    Middeval3,
    /// NVIDIA Falling Things (`mixed/<scene>/NNNNNN.left.jpg`, depth for both views).
    FallingThings,
    /// ETH3D two-view (`two_view_training/`, `two_view_training_gt/`).
    Eth3d,
}

impl GoatDataset {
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

    fn is_middlebury(self) -> bool {
        matches!(
            self,
            GoatDataset::Middlebury2014
                | GoatDataset::Middlebury2006
                | GoatDataset::Middlebury2005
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

/// What a frame computes.
#[derive(Debug, Clone)]
enum Work {
    /// Nothing computed: GOAT reads the sources as they are (ETH3D), once their sizes agree.
    Check { images: [PathBuf; 2], disp: PathBuf },
    /// Masks from the left-right check of both disparities.
    Lr {
        images: [PathBuf; 2],
        disp: [PathBuf; 2],
        read: ReadOptions,
        occ: [PathBuf; 2],
        /// The FlyingThings3D subset, whose disparities may be stored negated
        /// (`docs/datasets.md`, SceneFlow): a map with no positive value is checked negated.
        signed: bool,
    },
    /// KITTI: the left mask, and on request the dense left pseudo ground truth, by flipped
    /// inference.
    Flip {
        pair: ImagePair,
        occ: PathBuf,
        pseudo: Option<PathBuf>,
    },
    /// Middlebury at a GOAT resolution: images downsampled by `k` (placed when `k` is 1),
    /// disparities downsampled (or converted) to PFM, masks from the check of those.
    Middlebury {
        k: usize,
        /// Every image source (im0, im1, im1E, im1L), placed or downsampled.
        sources: Vec<PathBuf>,
        images: Vec<(PathBuf, PathBuf)>,
        disp: [(PathBuf, PathBuf); 2],
        read: ReadOptions,
        occ: [PathBuf; 2],
    },
}

/// One frame: the sources it places, what it computes, its list lines.
#[derive(Debug, Clone)]
struct Frame {
    key: String,
    /// (source relative to the root, GOAT path relative to the datapath).
    place: Vec<(PathBuf, PathBuf)>,
    work: Work,
    /// (list index, columns).
    lines: Vec<(usize, Vec<PathBuf>)>,
}

impl Frame {
    /// Sources the frame reads (relative to the root).
    fn inputs(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = self.place.iter().map(|(s, _)| s.clone()).collect();
        match &self.work {
            Work::Check { .. } => {}
            Work::Lr { disp, .. } => v.extend(disp.iter().cloned()),
            Work::Flip { pair, .. } => {
                v.extend([pair.left.clone(), pair.right.clone()]);
                v.extend(pair.gt.clone());
            }
            Work::Middlebury { images, disp, .. } => {
                v.extend(images.iter().map(|(s, _)| s.clone()));
                v.extend(disp.iter().map(|(s, _)| s.clone()));
            }
        }
        v
    }

    /// Files the frame computes (relative to the datapath).
    fn computed(&self) -> Vec<PathBuf> {
        match &self.work {
            Work::Check { .. } => Vec::new(),
            Work::Lr { occ, .. } => occ.to_vec(),
            Work::Flip { occ, pseudo, .. } => {
                std::iter::once(occ.clone()).chain(pseudo.clone()).collect()
            }
            Work::Middlebury {
                images, disp, occ, ..
            } => images
                .iter()
                .map(|(_, d)| d.clone())
                .chain(disp.iter().map(|(_, d)| d.clone()))
                .chain(occ.iter().cloned())
                .collect(),
        }
    }
}

/// Per-frame statistics (journaled, summed in the summary).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct FrameStats {
    /// Occluded fraction of the left view's mask, if the frame makes one.
    occluded_left: Option<f64>,
    /// KITTI: the pseudo left disparity against the sparse ground truth.
    agreement: Option<Agreement>,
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
    /// The lists written (names under the datapath) and their line counts.
    pub lists: Vec<(PathBuf, usize)>,
    /// Errors, one per bad frame (the first 1000).
    pub errors: Vec<String>,
}

/// What [`run_goat`] returns: the summary and this invocation's counts.
#[derive(Debug, Clone, Serialize)]
pub struct GoatReport {
    /// The summary (also written to the datapath).
    #[serde(flatten)]
    pub summary: GoatSummary,
    /// Frames computed in this run.
    pub written: usize,
    /// Frames an earlier run finished.
    pub skipped: usize,
}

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
        for (name, n) in &s.lists {
            out += &format!("goat-occgen goat: list {} ({n} lines)\n", name.display());
        }
        out
    }
}

impl crate::batch::BatchReport for GoatReport {
    fn errors(&self) -> Vec<String> {
        self.summary.errors.clone()
    }
}

/// `rel` from its first component named one of `names` on (`None` when there is none).
fn from_component(rel: &Path, names: &[&str]) -> Option<PathBuf> {
    let comps: Vec<Component> = rel.components().collect();
    let i = comps
        .iter()
        .position(|c| names.iter().any(|n| c.as_os_str() == *n))?;
    Some(comps[i..].iter().collect())
}

fn file_name(p: &Path) -> &std::ffi::OsStr {
    p.file_name().unwrap_or_default()
}

/// The SceneFlow part a path belongs to, as GOAT's tree names it (`flythings3d`, `driving`,
/// `monkaa`), from the release's own directory names.
fn sceneflow_part(rel: &Path) -> &'static str {
    let has = |n: &str| rel.components().any(|c| c.as_os_str() == n);
    if has("TRAIN") || has("TEST") {
        "flythings3d"
    } else if has("15mm_focallength") || has("35mm_focallength") {
        "driving"
    } else {
        "monkaa"
    }
}

/// GOAT's SceneFlow path of `rel`: from its pass or `disparity` directory on, with the part's
/// directory after it (`frames_cleanpass/TRAIN/A/...` → `frames_cleanpass/flythings3d/TRAIN/A/...`)
/// unless the tree has it already; `top` replaces the first component (`occlusion` for masks).
fn sceneflow_path(rel: &Path, top: Option<&str>) -> Option<PathBuf> {
    const TOPS: [&str; 6] = [
        "frames_cleanpass",
        "frames_finalpass",
        "RGB_cleanpass",
        "RGB_finalpass",
        "images",
        "disparity",
    ];
    let tail = from_component(rel, &TOPS)?;
    let mut comps = tail.components();
    let first = comps.next()?.as_os_str().to_owned();
    let rest: PathBuf = comps.collect();
    let has_part = rest.components().next().is_some_and(|c| {
        ["flythings3d", "driving", "monkaa"]
            .iter()
            .any(|p| c.as_os_str() == *p)
    });
    let mut out = PathBuf::from(top.map(std::ffi::OsString::from).unwrap_or(first));
    if !has_part {
        out.push(sceneflow_part(rel));
    }
    out.push(rest);
    Some(out)
}

/// The frames of `root` for `opts.dataset`, with the errors of frames that cannot be listed.
fn plan(root: &Path, opts: &GoatOptions, prefix: &Path) -> Result<(Vec<Frame>, Vec<Error>)> {
    let at = |p: PathBuf| prefix.join(p);
    let mut frames = Vec::new();
    let mut errors = Vec::new();
    let read_of = |p: &DisparityPair| ReadOptions {
        limits: opts.limits,
        format: p.format,
        scale: p.scale,
        ..Default::default()
    };
    match opts.dataset {
        GoatDataset::Sceneflow => {
            let (pairs, errs) = dataset::both_view_frames(
                root,
                dataset::PairLayout::Sceneflow,
                opts.pass.as_deref(),
                None,
            )?;
            errors.extend(errs);
            for p in pairs {
                let (Some(li), Some(ri)) = (&p.left_image, &p.right_image) else {
                    errors.push(
                        Error::config("goat", "no images for this frame").at(&root.join(&p.left)),
                    );
                    continue;
                };
                // The FlyingThings3D subset (`train/image_clean/left/...`, no GOAT list names
                // it) keeps its own names; masks go to `occlusion/` beside `disparity/`.
                let subset = ["image_clean", "image_final"]
                    .iter()
                    .any(|d| li.components().any(|c| c.as_os_str() == *d));
                let goat = |r: &Path, top: Option<&str>| {
                    let mapped = if subset {
                        match top {
                            Some(t) => crate::pairs::replace_component(r, "disparity", t),
                            None => Some(r.to_path_buf()),
                        }
                    } else {
                        sceneflow_path(r, top)
                    };
                    mapped.ok_or_else(|| {
                        Error::config("goat", "not in a SceneFlow tree").at(&root.join(r))
                    })
                };
                let mapped = (|| {
                    Ok::<_, Error>((
                        [
                            goat(li, None)?,
                            goat(ri, None)?,
                            goat(&p.left, None)?,
                            goat(&p.right, None)?,
                        ],
                        [
                            goat(&p.left, Some("occlusion"))?.with_extension("npy"),
                            goat(&p.right, Some("occlusion"))?.with_extension("npy"),
                        ],
                    ))
                })();
                let (g, occ) = match mapped {
                    Ok(m) => m,
                    Err(e) => {
                        errors.push(e);
                        continue;
                    }
                };
                let g = g.map(at);
                let occ = occ.map(at);
                let test = p
                    .left
                    .components()
                    .any(|c| c.as_os_str() == "TEST" || (subset && c.as_os_str() == "val"));
                frames.push(Frame {
                    key: p.key.clone(),
                    place: vec![
                        (li.clone(), g[0].clone()),
                        (ri.clone(), g[1].clone()),
                        (p.left.clone(), g[2].clone()),
                        (p.right.clone(), g[3].clone()),
                    ],
                    lines: vec![(
                        usize::from(test),
                        vec![
                            g[0].clone(),
                            g[1].clone(),
                            g[2].clone(),
                            g[3].clone(),
                            occ[0].clone(),
                            occ[1].clone(),
                        ],
                    )],
                    work: Work::Lr {
                        images: [li.clone(), ri.clone()],
                        disp: [p.left.clone(), p.right.clone()],
                        read: read_of(&p),
                        occ,
                        signed: subset,
                    },
                });
            }
        }
        GoatDataset::Kitti2015 | GoatDataset::Kitti2012 => {
            let (dirs, pseudo_dir) = if opts.dataset == GoatDataset::Kitti2015 {
                (["image_2", "image_3", "disp_occ_0"], "disp_occ_0_pseudo_gt")
            } else {
                (["colored_0", "colored_1", "disp_occ"], "disp_occ_pseudo_gt")
            };
            for f in dataset::left_only_frames(root)? {
                let parent = |p: &Path| p.parent().map(file_name).unwrap_or_default().to_owned();
                if parent(&f.left_image) != dirs[0] {
                    continue;
                }
                let name = PathBuf::from(file_name(&f.left_image));
                let g = |d: &str| at(Path::new("training").join(d).join(&name));
                let (gl, gr, gd) = (g(dirs[0]), g(dirs[1]), g(dirs[2]));
                let occ = g("occ").with_extension("npy");
                frames.push(Frame {
                    key: f.key.clone(),
                    place: vec![
                        (f.left_image.clone(), gl.clone()),
                        (f.right_image.clone(), gr.clone()),
                        (f.disp.clone(), gd.clone()),
                    ],
                    lines: vec![(0, vec![gl, gr, gd, occ.clone()])],
                    work: Work::Flip {
                        pair: ImagePair {
                            key: f.key,
                            left: f.left_image,
                            right: f.right_image,
                            gt: Some(f.disp),
                            gt_read: ReadOptions {
                                limits: opts.limits,
                                ..Default::default()
                            },
                        },
                        occ,
                        pseudo: opts.pseudo_gt.then(|| g(pseudo_dir)),
                    },
                });
            }
        }
        d if d.is_middlebury() => {
            frames.extend(middlebury_frames(root, opts, prefix, &mut errors)?)
        }
        GoatDataset::FallingThings => {
            let (pairs, errs) =
                dataset::both_view_frames(root, dataset::PairLayout::FallingThings, None, None)?;
            errors.extend(errs);
            for p in pairs {
                let (Some(li), Some(ri)) = (&p.left_image, &p.right_image) else {
                    continue;
                };
                let goat = |r: &Path| {
                    at(from_component(r, &["mixed", "single"]).unwrap_or_else(|| r.to_path_buf()))
                };
                let (gl, gr, gdl, gdr) = (goat(li), goat(ri), goat(&p.left), goat(&p.right));
                let occ = [
                    with_suffix(&goat(&p.out_left), ".npy"),
                    with_suffix(&goat(&p.out_right), ".npy"),
                ];
                // GOAT's split (`docs/goat.md`): scenes `*_4` are its test list, `*_0` to `*_3`
                // its training list; the single-object scenes are in no GOAT list.
                let scene = li
                    .parent()
                    .map(file_name)
                    .unwrap_or_default()
                    .to_string_lossy();
                let list = if li.components().any(|c| c.as_os_str() == "single") {
                    2
                } else if scene.ends_with("_4") {
                    1
                } else {
                    0
                };
                frames.push(Frame {
                    key: p.key.clone(),
                    place: vec![
                        (li.clone(), gl.clone()),
                        (ri.clone(), gr.clone()),
                        (p.left.clone(), gdl.clone()),
                        (p.right.clone(), gdr.clone()),
                    ],
                    lines: vec![(list, vec![gl, gr, gdl, gdr, occ[0].clone(), occ[1].clone()])],
                    work: Work::Lr {
                        images: [li.clone(), ri.clone()],
                        disp: [p.left.clone(), p.right.clone()],
                        read: read_of(&p),
                        occ,
                        signed: false,
                    },
                });
            }
        }
        _ => {
            // ETH3D: images and ground truth re-homed, nothing computed.
            for e in dataset::scan(root)? {
                if dataset::info(&e.dataset).map(|i| i.family) != Some(dataset::Family::Eth3d) {
                    continue;
                }
                let Some(gt) = e.disp_left.clone() else {
                    continue;
                };
                let scene = e.left.parent().map(file_name).unwrap_or_default();
                let g = |d: &str, f: &Path| at(Path::new(d).join(scene).join(file_name(f)));
                let (gl, gr, gd) = (
                    g("training", &e.left),
                    g("training", &e.right),
                    g("disp", &gt),
                );
                frames.push(Frame {
                    key: e.key.clone(),
                    work: Work::Check {
                        images: [e.left.clone(), e.right.clone()],
                        disp: gt.clone(),
                    },
                    place: vec![
                        (e.left, gl.clone()),
                        (e.right, gr.clone()),
                        (gt, gd.clone()),
                    ],
                    lines: vec![(0, vec![gl, gr, gd])],
                });
            }
        }
    }
    frames.sort_by(|a, b| a.key.cmp(&b.key));
    Ok((frames, errors))
}

/// Full-size pixels per pixel of a Middlebury 2005/2006 scene (1 `FullSize`, 2 `HalfSize`, 3
/// `ThirdSize`), which is also the factor of its 8-bit disparities: from a size directory in
/// its path (the root's own path included), else from the width of `view1.png` (full size is
/// 1240-1396 pixels wide, half 620-698, third 413-465: `docs/datasets.md`).
fn middlebury_2005_size(root: &Path, rel: &Path, limits: &Limits) -> Option<usize> {
    let abs = root.join(rel);
    for c in abs.components().rev() {
        let lower = c.as_os_str().to_string_lossy().to_ascii_lowercase();
        for (name, k) in [("full", 1), ("half", 2), ("third", 3)] {
            if lower.starts_with(name) {
                return Some(k);
            }
        }
    }
    let (w, _) = formats::image_size(&abs, limits).ok()?;
    Some(match w {
        1000.. => 1,
        550..=999 => 2,
        _ => 3,
    })
}

/// The Middlebury frames of `root` at the requested resolution: one per scene, from the source
/// that needs no resampling where the release has one (MiddEval3's `trainingH`, a 2005
/// `HalfSize` scene), else from the largest. Scenes with left ground truth but no right one are
/// reported (the check needs both).
fn middlebury_frames(
    root: &Path,
    opts: &GoatOptions,
    prefix: &Path,
    errors: &mut Vec<Error>,
) -> Result<Vec<Frame>> {
    let d = opts.dataset;
    let target = opts.resolution.divisor();
    // Per output scene directory: (source size, frame), and the error of a source too small.
    let mut best: std::collections::BTreeMap<PathBuf, (usize, Frame)> = Default::default();
    let mut too_small: std::collections::BTreeMap<PathBuf, Error> = Default::default();
    for e in dataset::scan(root)? {
        if dataset::info(&e.dataset).map(|i| i.family) != Some(dataset::Family::Middlebury) {
            continue;
        }
        let Some(disp0) = e.disp_left.clone() else {
            continue;
        };
        let dir = e.left.parent().unwrap_or(Path::new("")).to_path_buf();
        let grand = dir
            .parent()
            .map(file_name)
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        let (wanted, source) = match d {
            GoatDataset::Middlebury2014 => (file_name(&disp0) == "disp0.pfm", Some(1)),
            GoatDataset::Middeval3 => (
                file_name(&disp0) == "disp0GT.pfm" && grand.starts_with("training"),
                Some(match grand.as_str() {
                    "trainingH" => 2,
                    "trainingQ" => 4,
                    _ => 1,
                }),
            ),
            _ => (
                file_name(&e.left) == "view1.png",
                middlebury_2005_size(root, &e.left, &opts.limits),
            ),
        };
        if !wanted {
            continue;
        }
        let Some(disp1) = e.disp_right.clone() else {
            errors.push(
                Error::config(
                    "goat",
                    "no right-view ground truth beside this left one: the occlusion check needs \
                     both (MiddEval3: download the GT1 archive too)",
                )
                .at(&root.join(&disp0)),
            );
            continue;
        };
        let source = source.unwrap_or(3);
        let scene = file_name(&dir);
        let out_dir = prefix.join(opts.resolution.dir()).join(scene);
        if !target.is_multiple_of(source) {
            too_small.entry(out_dir).or_insert_with(|| {
                Error::config(
                    "goat",
                    format!(
                        "this scene is at 1/{source} of full size, which cannot be brought to \
                         {} (1/{target}) by GOAT's recipe; use a larger download of it",
                        opts.resolution.dir()
                    ),
                )
                .at(&root.join(&e.left))
            });
            continue;
        }
        let k = target / source;
        // The release's own size first (k = 1), else the largest source.
        let better = best
            .get(&out_dir)
            .is_none_or(|(have, _)| (k == 1) || (*have != target && source < *have));
        if !better {
            continue;
        }
        let imperfect = scene.to_string_lossy().ends_with("-imperfect");
        // 2005/2006 8-bit maps hold the full-size disparity: their factor is the size's.
        let scale = (!matches!(d, GoatDataset::Middlebury2014 | GoatDataset::Middeval3))
            .then_some(source as f32);
        let frame = middlebury_frame(
            (root, &e),
            [disp0, disp1],
            (&dir, &out_dir),
            (k, scale),
            imperfect,
            opts,
        );
        best.insert(out_dir, (source, frame));
    }
    for (dir, e) in too_small {
        if !best.contains_key(&dir) {
            errors.push(e);
        }
    }
    Ok(best.into_values().map(|(_, f)| f).collect())
}

/// A Middlebury scene downsampled by `k` into `out_dir`: its 4-column line and its 7-column
/// one (lists 0 and 1; 2 and 3 for 2014's `-imperfect` scenes, which GOAT's lists do not hold).
fn middlebury_frame(
    (root, e): (&Path, &crate::manifest::Entry),
    [disp0, disp1]: [PathBuf; 2],
    (dir, out_dir): (&Path, &Path),
    (k, scale): (usize, Option<f32>),
    imperfect: bool,
    opts: &GoatOptions,
) -> Frame {
    let mut images = vec![
        (e.left.clone(), out_dir.join("im0.png")),
        (e.right.clone(), out_dir.join("im1.png")),
    ];
    for n in ["im1E.png", "im1L.png"] {
        if root.join(dir).join(n).is_file() {
            images.push((dir.join(n), out_dir.join(n)));
        }
    }
    let disp = [
        (disp0, out_dir.join("disp0.pfm")),
        (disp1, out_dir.join("disp1.pfm")),
    ];
    let occ = [out_dir.join("occ0.npy"), out_dir.join("occ1.npy")];
    let col = |i: usize| images[i].1.clone();
    let base = if imperfect { 2 } else { 0 };
    let mut lines = vec![(
        base,
        vec![col(0), col(1), disp[0].1.clone(), occ[0].clone()],
    )];
    // GOAT's 7-column loader (`MD_dataloder_with_occ.py`) reads im0, im1, disp0 and occ0 only;
    // where a scene has no im1E/im1L (all but 2014), im1 stands in those columns.
    let (el, ll) = if images.len() == 4 {
        (col(2), col(3))
    } else {
        (col(1), col(1))
    };
    lines.push((
        base + 1,
        vec![
            col(0),
            col(1),
            el,
            ll,
            disp[0].1.clone(),
            disp[1].1.clone(),
            occ[0].clone(),
        ],
    ));
    let sources: Vec<PathBuf> = images.iter().map(|(s, _)| s.clone()).collect();
    // At the source's own size PNG images are GOAT's as they are (2005's `view1.png` becomes
    // `im0.png` by a link or copy).
    let (place, images) = if k == 1
        && images
            .iter()
            .all(|(s, _)| s.extension().is_some_and(|x| x == "png"))
    {
        (images, Vec::new())
    } else {
        (Vec::new(), images)
    };
    Frame {
        key: e.key.clone(),
        place,
        lines,
        work: Work::Middlebury {
            k,
            sources,
            images,
            disp,
            read: ReadOptions {
                limits: opts.limits,
                scale,
                ..Default::default()
            },
            occ,
        },
    }
}

/// The left and right masks of `labels` as GOAT's `.npy` bool files.
const NPY_ONLY: OutputFormats = OutputFormats {
    npy: true,
    png: false,
    middlebury: false,
};

/// Runs one frame: checks and claims every file it would create, then places its sources and
/// computes its files ([`frame_work`]); a failed frame releases the claims of the files it never
/// created. Returns its statistics and files.
fn run_frame(
    dirs: &Dirs,
    claims: &Claims,
    frame: &Frame,
    opts: &GoatOptions,
    model: Option<&dyn StereoModel>,
    timers: &Timers,
) -> Result<(FrameStats, Vec<PathBuf>)> {
    let (root, out) = (&dirs.root, &dirs.out);
    // Every file this frame would create or replace must be free or the job's own.
    let mut todo_place = Vec::new();
    for (src, dst) in &frame.place {
        let s = root.resolve(src)?;
        let d = out.join(dst)?;
        if same_file(&s, &d) {
            continue;
        }
        todo_place.push((s, dst.clone()));
    }
    let mut claim = Vec::new();
    for dst in todo_place
        .iter()
        .map(|(_, d)| d)
        .chain(frame.computed().iter())
    {
        let abs = out.join(dst)?;
        if std::fs::symlink_metadata(&abs).is_ok() {
            if !claims.owns(dst) {
                return Err(Error::config(
                    "goat",
                    "exists and was not written by goat-occgen goat: it is left as it is and the \
                     frame is skipped (move it away, or choose another --out)",
                )
                .at(&abs));
            }
        } else {
            claim.push(dst.clone());
        }
    }
    claims.claim(&claim)?;
    let r = frame_work(dirs, frame, &todo_place, opts, model, timers);
    if r.is_err() {
        let never: Vec<PathBuf> = claim
            .into_iter()
            .filter(|d| {
                out.join(d)
                    .is_ok_and(|a| std::fs::symlink_metadata(a).is_err())
            })
            .collect();
        claims.release(&never)?;
    }
    r
}

/// Checks a frame's inputs, places its sources and computes its files.
fn frame_work(
    dirs: &Dirs,
    frame: &Frame,
    todo_place: &[(PathBuf, PathBuf)],
    opts: &GoatOptions,
    model: Option<&dyn StereoModel>,
    timers: &Timers,
) -> Result<(FrameStats, Vec<PathBuf>)> {
    let (root, out) = (&dirs.root, &dirs.out);
    let size_of = |rel: &Path| {
        let p = root.resolve(rel)?;
        let (w, h) = formats::image_size(&p, &opts.limits)?;
        Ok::<_, Error>(((w as usize, h as usize), p))
    };
    // The sources' sizes agree before anything is placed or computed; the images' size is kept
    // for the checks of the disparities below.
    let size = match &frame.work {
        Work::Check { images, disp }
        | Work::Lr {
            images,
            disp: [disp, _],
            ..
        } => {
            let (a, pa) = size_of(&images[0])?;
            let (b, pb) = size_of(&images[1])?;
            let left = format!("the left image {}", pa.display());
            check_size("goat", (&pb, b), &left, a)?;
            if let Work::Check { .. } = frame.work {
                let p = root.resolve(disp)?;
                let limits = opts.limits.within(a.0 as u32, a.1 as u32);
                let read = ReadOptions {
                    limits,
                    ..Default::default()
                };
                let d = formats::read_disparity(&p, &read)?.0;
                check_size("goat", (&p, (d.width(), d.height())), "the images", a)?;
            }
            a
        }
        Work::Middlebury { sources, .. } => {
            let (a, pa) = size_of(&sources[0])?;
            let im0 = format!("im0 {}", pa.display());
            for s in &sources[1..] {
                let (b, pb) = size_of(s)?;
                check_size("goat", (&pb, b), &im0, a)?;
            }
            a
        }
        // Flipped inference checks its images itself.
        Work::Flip { .. } => (0, 0),
    };
    let mut files = Vec::new();
    for (s, dst) in todo_place {
        out.place(dst, s, opts.place)?;
        files.push(dst.clone());
    }
    let mut stats = FrameStats {
        occluded_left: None,
        agreement: None,
    };
    let mut masks = |labels: [crate::LabelMap; 2], occ: &[PathBuf], files: &mut Vec<PathBuf>| {
        for (i, (l, o)) in labels.iter().zip(occ).enumerate() {
            let f = write_view(out, &o.with_extension(""), l, &NPY_ONLY, files)?;
            if i == 0 {
                stats.occluded_left = Some(f);
            }
        }
        Ok::<(), Error>(())
    };
    match &frame.work {
        Work::Check { .. } => {}
        Work::Lr {
            disp,
            read,
            occ,
            signed,
            ..
        } => {
            let read_map = |p: &Path| {
                let d = formats::read_disparity(&root.resolve(p)?, read)?.0;
                Ok::<_, Error>(if *signed { positive(d)? } else { d })
            };
            let (l, r) = (read_map(&disp[0])?, read_map(&disp[1])?);
            let dl = root.path().join(&disp[0]);
            check_size("goat", (&dl, (l.width(), l.height())), "the images", size)?;
            let (ll, lr) = opts
                .check
                .run(&l, &r)
                .map_err(|e| e.at(&root.path().join(&disp[1])))?;
            masks([ll, lr], occ, &mut files)?;
        }
        Work::Flip { pair, occ, pseudo } => {
            let model = model.ok_or_else(|| Error::config("goat", "KITTI needs a stereo model"))?;
            let Inferred {
                disparity: [dl, _],
                labels: [ll, lr],
                agreement,
                ..
            } = infer_frame(
                model,
                root,
                pair,
                (&opts.check, Fill::Background, &opts.limits),
                timers,
            )?;
            masks([ll, lr], std::slice::from_ref(occ), &mut files)?;
            if let Some(p) = pseudo {
                let bytes = encode_disp(formats::DisparityFormat::KittiPng, &dl)
                    .map_err(|e| e.at(&out.path().join(p)))?;
                out.write(p, &bytes)?;
                files.push(p.clone());
            }
            stats.agreement = agreement;
        }
        Work::Middlebury {
            k,
            images,
            disp,
            read,
            occ,
            ..
        } => {
            // Both disparities are read and checked against the images before anything is
            // written.
            let mut full = Vec::new();
            for (src, _) in disp {
                let p = root.resolve(src)?;
                let d = formats::read_disparity(&p, read)?.0;
                check_size("goat", (&p, (d.width(), d.height())), "the images", size)?;
                full.push(d);
            }
            for (src, dst) in images {
                let img = formats::read_rgb8(&root.resolve(src)?, &opts.limits)?;
                let small =
                    resample::bilinear_rgb8(&img, *k).map_err(|e| e.at(&root.path().join(src)))?;
                let png = formats::image::encode(
                    &::image::DynamicImage::ImageRgb8(small),
                    formats::image::ImageEncoding::Png,
                )?;
                out.write(dst, &png)?;
                files.push(dst.clone());
            }
            let mut maps = Vec::new();
            for ((src, dst), full) in disp.iter().zip(full) {
                let m = if *k == 1 {
                    resample::zero_invalid(&full)?
                } else {
                    resample::nearest_disparity(&full, *k)
                        .map_err(|e| e.at(&root.path().join(src)))?
                };
                out.write(dst, &pfm::encode_disparity(&m)?)?;
                files.push(dst.clone());
                maps.push(m);
            }
            let (ll, lr) = opts
                .check
                .run(&maps[0], &maps[1])
                .map_err(|e| e.at(&root.path().join(&disp[1].0)))?;
            masks([ll, lr], occ, &mut files)?;
        }
    }
    Ok((stats, files))
}

/// `d` with positive disparities: negated when it has a negative value and no positive one (the
/// FlyingThings3D subset's sign, which reports disagree on: `docs/datasets.md`).
fn positive(d: crate::DisparityMap) -> Result<crate::DisparityMap> {
    let finite = || d.data().iter().filter(|v| v.is_finite());
    if finite().any(|&v| v > 0.0) || !finite().any(|&v| v < 0.0) {
        return Ok(d);
    }
    let v = d.data().iter().map(|&v| -v).collect();
    crate::DisparityMap::new(d.width(), d.height(), v)
}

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
    let name = opts.dataset.name();
    let dirs = Dirs::open_shared(root, out, &format!("goat-occgen-goat-{name}"), share)?;
    let (mut frames, discovery) = plan(root, opts, &prefix)?;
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
    // What each frame may write: for the check against the inputs, the sources already at
    // their GOAT path (in place, or linked by an earlier run) are left out, since they are
    // read there, not written; the fingerprint (resume) names every GOAT path.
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
    let checked: Vec<Planned> = frames.iter().map(|f| plan_of(&dirs, f, false)).collect();
    let planned: Vec<Planned> = frames.iter().map(|f| plan_of(&dirs, f, true)).collect();
    let suffix = share_suffix(share);
    // GOAT's Middlebury lists are of the half size; another resolution's carry its letter.
    let res = match opts.resolution {
        Resolution::H => "",
        Resolution::F => "_F",
        Resolution::Q => "_Q",
    };
    let list_names: Vec<PathBuf> = opts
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
    let summary_name = PathBuf::from(format!("goat-occgen-goat-{name}{res}{suffix}.json"));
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
    let mine = share_of(&frames, &planned, share);
    let job = format!("goat-{name}");
    let journal = Journal::open(
        &dirs.out,
        super::JOURNAL_DIR,
        &job,
        &hash,
        share,
        opts.overwrite,
    )?;
    let claims = Claims::open(&dirs.out, super::JOURNAL_DIR, ("goat-", &job), share)?;
    // The run's own files are replaced only where this job wrote them before.
    let mut new_run_files = Vec::new();
    for f in &run_files {
        let abs = dirs.out.join(f)?;
        if std::fs::symlink_metadata(&abs).is_ok() && !claims.owns(f) {
            return Err(Error::config(
                "goat",
                "exists and was not written by goat-occgen goat; nothing was written (move it away, or choose another --out)",
            )
            .at(&abs));
        }
        if !abs.exists() {
            new_run_files.push(f.clone());
        }
    }
    claims.claim(&new_run_files)?;
    let timers = Timers::default();
    let keys = keys_of(&mine);
    let outcomes = run_frames(&dirs.out, &journal, &keys, progress, |i| {
        run_frame(
            &dirs,
            &claims,
            mine[i].0,
            opts,
            model.map(|(m, _)| m),
            &timers,
        )
    });
    let mut t = Tally::of(&outcomes, discovery.iter().map(|e| e.to_string()).collect());
    let mut errors = std::mem::take(&mut t.errors);
    let mut lists: Vec<GoatList> = list_names.iter().map(|_| GoatList::default()).collect();
    let (mut occ, mut agree) = (Vec::new(), Vec::new());
    for ((f, _), o) in mine.iter().zip(&outcomes) {
        let Some(s) = o.stats() else {
            continue;
        };
        occ.extend(s.occluded_left);
        agree.extend(s.agreement.clone());
        for (i, cols) in &f.lines {
            lists[*i].push(cols, &mut errors);
        }
    }
    let mut written_lists = Vec::new();
    for (list, name) in lists.iter().zip(&list_names) {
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
        written_lists.push((
            list.write(&dirs.out, name.to_string_lossy().into_owned())?,
            list.lines(),
        ));
    }
    let kitti = matches!(
        opts.dataset,
        GoatDataset::Kitti2015 | GoatDataset::Kitti2012
    );
    if kitti && share.workers == 1 {
        for (name, text) in kitti_mix(&dirs, &claims) {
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
            written_lists.push((name, text.lines().count()));
        }
    }
    errors.truncate(1000);
    let pixels: u64 = agree.iter().map(|a: &Agreement| a.pixels).sum();
    let summary = GoatSummary {
        dataset: opts.dataset,
        prefix: prefix.to_string_lossy().into_owned(),
        place: opts.place,
        resolution: opts.dataset.is_middlebury().then_some(opts.resolution),
        counts: FrameCounts::of(frames.len() + discovery.len(), mine.len(), &t),
        check: CheckRecord::of(&opts.convention, opts.check),
        params_hash: hash,
        occluded_left: FractionStats::of(&occ),
        agreement_bad3: (pixels > 0)
            .then(|| agree.iter().map(|a| a.bad3 * a.pixels as f64).sum::<f64>() / pixels as f64),
        lists: written_lists,
        errors,
    };
    let json = serde_json::to_vec_pretty(&summary).expect("serialisable");
    dirs.out.write(&summary_name, &json)?;
    Ok(GoatReport {
        summary,
        written: t.written,
        skipped: t.skipped,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sceneflow_paths_take_goats_part_directories() {
        let p = |s: &str, top| {
            sceneflow_path(Path::new(s), top).map(|p| p.to_string_lossy().into_owned())
        };
        assert_eq!(
            p(
                "FlyingThings3D/frames_cleanpass/TEST/A/0000/left/0006.png",
                None
            )
            .unwrap(),
            "frames_cleanpass/flythings3d/TEST/A/0000/left/0006.png"
        );
        assert_eq!(
            p("disparity/TEST/A/0000/left/0006.pfm", Some("occlusion")).unwrap(),
            "occlusion/flythings3d/TEST/A/0000/left/0006.pfm"
        );
        assert_eq!(
            p(
                "frames_cleanpass/driving/35mm_focallength/scene_forwards/fast/left/0067.png",
                None
            )
            .unwrap(),
            "frames_cleanpass/driving/35mm_focallength/scene_forwards/fast/left/0067.png"
        );
        assert_eq!(
            p("frames_finalpass/a_rain_of_stones_x2/left/0001.png", None).unwrap(),
            "frames_finalpass/monkaa/a_rain_of_stones_x2/left/0001.png"
        );
        assert!(p("elsewhere/left/0001.png", None).is_none());
    }
}
