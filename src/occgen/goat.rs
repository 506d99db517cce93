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
    write_view, Dirs, FractionStats, GoatList, Journal, OutputFormats, Planned, Tally,
};
use crate::batch::{Progress, WorkerShare};
use crate::error::{Error, Result};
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
    /// SceneFlow (FlyingThings3D, Monkaa, Driving; full release or the FlyingThings3D subset).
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
            GoatDataset::FallingThings => &["FAT_Trainlist_occ.txt"],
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
    /// Nothing: GOAT reads the sources as they are (ETH3D).
    None,
    /// Masks from the left-right check of both disparities.
    Lr {
        disp: [PathBuf; 2],
        read: ReadOptions,
        occ: [PathBuf; 2],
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
            Work::None => {}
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
            Work::None => Vec::new(),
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

/// The summary of a run, written to `goat-occgen-goat.json` (a function of the inputs and
/// parameters only).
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
    /// Frames found (all workers).
    pub frames: usize,
    /// Frames of this worker's share.
    pub assigned: usize,
    /// Frames of this share that are done (now or by an earlier run).
    pub done: usize,
    /// Frames that failed.
    pub failed: usize,
    /// The convention name.
    pub convention: String,
    /// The knobs of the check.
    pub check: LrCheck,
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
            "goat-occgen goat {}: {} frames ({} of this share): {} written, {} already done, {} failed\n",
            s.dataset.name(),
            s.frames, s.assigned, self.written, self.skipped, s.failed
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
                let goat = |r: &Path, top| {
                    sceneflow_path(r, top).ok_or_else(|| {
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
                let test = p.left.components().any(|c| c.as_os_str() == "TEST");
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
                        disp: [p.left.clone(), p.right.clone()],
                        read: read_of(&p),
                        occ,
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
            let (pairs, errs) =
                dataset::both_view_frames(root, dataset::PairLayout::Auto, None, None)?;
            errors.extend(errs);
            let names: &[&str] = match d {
                GoatDataset::Middlebury2014 => &["disp0.pfm"],
                GoatDataset::Middeval3 => &["disp0GT.pfm"],
                _ => &["disp1.png"],
            };
            for p in pairs {
                if !names.iter().any(|n| file_name(&p.left) == *n) {
                    continue;
                }
                let dir = p.left.parent().unwrap_or(Path::new("")).to_path_buf();
                // MiddEval3 ships ETH3D-like names: keep only its training scenes.
                let grand = dir
                    .parent()
                    .map(file_name)
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned();
                if d == GoatDataset::Middeval3 && !grand.starts_with("training") {
                    continue;
                }
                match middlebury_frame(root, d, &p, &dir, &grand, opts, prefix) {
                    Ok(f) => frames.push(f),
                    Err(e) => errors.push(e),
                }
            }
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
                frames.push(Frame {
                    key: p.key.clone(),
                    place: vec![
                        (li.clone(), gl.clone()),
                        (ri.clone(), gr.clone()),
                        (p.left.clone(), gdl.clone()),
                        (p.right.clone(), gdr.clone()),
                    ],
                    lines: vec![(0, vec![gl, gr, gdl, gdr, occ[0].clone(), occ[1].clone()])],
                    work: Work::Lr {
                        disp: [p.left.clone(), p.right.clone()],
                        read: read_of(&p),
                        occ,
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
                    place: vec![
                        (e.left, gl.clone()),
                        (e.right, gr.clone()),
                        (gt, gd.clone()),
                    ],
                    lines: vec![(0, vec![gl, gr, gd])],
                    work: Work::None,
                });
            }
        }
    }
    frames.sort_by(|a, b| a.key.cmp(&b.key));
    Ok((frames, errors))
}

/// A Middlebury frame at the requested resolution.
fn middlebury_frame(
    root: &Path,
    d: GoatDataset,
    p: &DisparityPair,
    dir: &Path,
    grand: &str,
    opts: &GoatOptions,
    prefix: &Path,
) -> Result<Frame> {
    // Full-size pixels per source pixel: 2014 scenes are full size; MiddEval3 says it in its
    // directory; 2005/2006 in the scale of their 8-bit maps (Full 1, Half 2, Third 3).
    let source = match d {
        GoatDataset::Middlebury2014 => 1,
        GoatDataset::Middeval3 => match grand {
            "trainingH" => 2,
            "trainingQ" => 4,
            _ => 1,
        },
        _ => p.scale.map_or(3, |s| s.round() as usize),
    };
    let target = opts.resolution.divisor();
    if !target.is_multiple_of(source) {
        return Err(Error::config(
            "goat",
            format!(
                "this scene is at 1/{source} of full size, which cannot be brought to {} (1/{target}) by GOAT's recipe; download a larger size",
                opts.resolution.dir()
            ),
        )
        .at(&root.join(&p.left)));
    }
    let k = target / source;
    let scene = file_name(dir);
    let out_dir = prefix.join(opts.resolution.dir()).join(scene);
    let (im0, im1) = match (&p.left_image, &p.right_image) {
        (Some(l), Some(r)) => (l.clone(), r.clone()),
        _ => {
            return Err(Error::config("goat", "no images for this scene").at(&root.join(dir)));
        }
    };
    let mut images = vec![
        (im0, out_dir.join("im0.png")),
        (im1, out_dir.join("im1.png")),
    ];
    let extra: Vec<&str> = ["im1E.png", "im1L.png"]
        .into_iter()
        .filter(|n| root.join(dir).join(n).is_file())
        .collect();
    for n in &extra {
        images.push((dir.join(n), out_dir.join(n)));
    }
    let disp = [
        (p.left.clone(), out_dir.join("disp0.pfm")),
        (p.right.clone(), out_dir.join("disp1.pfm")),
    ];
    let occ = [out_dir.join("occ0.npy"), out_dir.join("occ1.npy")];
    let col = |i: usize| images[i].1.clone();
    let mut lines = vec![(0, vec![col(0), col(1), disp[0].1.clone(), occ[0].clone()])];
    // GOAT's 7-column loader (`MD_dataloder_with_occ.py`) reads im0, im1, disp0 and occ0 only;
    // where a scene has no im1E/im1L (all but 2014), im1 stands in those columns.
    let (e, l) = if extra.len() == 2 {
        (col(2), col(3))
    } else {
        (col(1), col(1))
    };
    lines.push((
        1,
        vec![
            col(0),
            col(1),
            e,
            l,
            disp[0].1.clone(),
            disp[1].1.clone(),
            occ[0].clone(),
        ],
    ));
    // At the source's own size the images are GOAT's as they are.
    let (place, images) = if k == 1
        && images
            .iter()
            .all(|(s, _)| s.extension().is_some_and(|e| e == "png"))
    {
        (images, Vec::new())
    } else {
        (Vec::new(), images)
    };
    Ok(Frame {
        key: p.key.clone(),
        place,
        lines,
        work: Work::Middlebury {
            k,
            images,
            disp,
            read: ReadOptions {
                limits: opts.limits,
                format: p.format,
                scale: p.scale,
                ..Default::default()
            },
            occ,
        },
    })
}

/// The left and right masks of `labels` as GOAT's `.npy` bool files.
const NPY_ONLY: OutputFormats = OutputFormats {
    npy: true,
    png: false,
    middlebury: false,
};

/// Runs one frame: places its sources, computes its files; returns its statistics and files.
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
    let mut files = Vec::new();
    for (s, dst) in &todo_place {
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
        Work::None => {}
        Work::Lr { disp, read, occ } => {
            let l = formats::read_disparity(&root.resolve(&disp[0])?, read)?.0;
            let r = formats::read_disparity(&root.resolve(&disp[1])?, read)?.0;
            let (ll, lr) = opts
                .check
                .run(&l, &r)
                .map_err(|e| e.at(&root.path().join(&disp[0])))?;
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
        } => {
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
            for (src, dst) in disp {
                let full = formats::read_disparity(&root.resolve(src)?, read)?.0;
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
            let (ll, lr) = opts.check.run(&maps[0], &maps[1])?;
            masks([ll, lr], occ, &mut files)?;
        }
    }
    Ok((stats, files))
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
    opts: &GoatOptions,
    prefix: &Path,
    model: Option<&serde_json::Value>,
    digest: &str,
) -> String {
    let extra = serde_json::to_string(&(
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
    if !prefix.as_os_str().is_empty() && !crate::paths::is_plain_relative(&prefix) {
        return Err(Error::config(
            "goat",
            format!(
                "--prefix {} is not a plain relative directory name",
                prefix.display()
            ),
        ));
    }
    let name = opts.dataset.name();
    let dirs = Dirs::open_shared(root, out, &format!("goat-occgen-goat-{name}"), share)?;
    let (frames, discovery) = plan(root, opts, &prefix)?;
    if frames.is_empty() && discovery.is_empty() {
        return Err(Error::config(
            "goat",
            format!(
                "no {} frame found (is this the dataset's root as downloaded?)",
                serde_json::to_value(opts.dataset)
                    .ok()
                    .and_then(|v| v.as_str().map(String::from))
                    .unwrap_or_default()
            ),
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
    let t = Tally::of(&outcomes, discovery.iter().map(|e| e.to_string()).collect());
    let mut errors = t.errors;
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
        if list.lines() == 0 && opts.dataset.lists().len() > 1 {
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
            if abs.exists() && !claims.owns(&name) {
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
        frames: frames.len(),
        assigned: mine.len(),
        done: t.written + t.skipped,
        failed: t.failed,
        convention: opts.convention.clone(),
        check: opts.check,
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
