//! The checks of a dataset: each manifest entry's files, sizes, values, encodings and masks,
//! then the dataset as a whole (keys, counts of known splits).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::{Issue, Report, Severity};
use crate::dataset::KNOWN_COUNTS;
use crate::disparity::DisparityMap;
use crate::error::{Error, Problem};
use crate::formats::{self, ReadOptions};
use crate::inspect::Stats;
use crate::manifest::Entry;
use crate::Limits;

/// Options of a validation.
#[derive(Debug, Clone, Copy)]
pub struct ValidateOptions {
    /// Compare counts of known splits.
    pub check_counts: bool,
    /// Allocation limits.
    pub limits: Limits,
    /// Read files that resolve outside the root (`--allow-outside-root`); by default such a
    /// file is reported (`outside-root`) and its sample is not read at all.
    pub allow_outside_root: bool,
}

impl Default for ValidateOptions {
    fn default() -> Self {
        Self {
            check_counts: true,
            limits: Limits::default(),
            allow_outside_root: false,
        }
    }
}

struct Ctx<'a> {
    key: &'a str,
    out: Vec<Issue>,
}

impl Ctx<'_> {
    fn push(
        &mut self,
        severity: Severity,
        kind: &'static str,
        path: Option<&Path>,
        message: String,
    ) {
        self.out.push(Issue {
            severity,
            kind,
            key: Some(self.key.to_string()),
            path: path.map(Path::to_path_buf),
            message,
        });
    }
}

/// The stable kind of a disparity read error, by what is wrong (the error's [`Problem`]).
fn error_kind(e: &Error) -> &'static str {
    match e.problem() {
        Some(Problem::PayloadLength { .. }) => "pfm-length",
        Some(Problem::PngType { .. }) => "kitti-bit-depth",
        Some(Problem::SizeMismatch { .. }) => "disparity-size",
        _ => "unreadable",
    }
}

fn check_values(c: &mut Ctx, e: &Entry, path: &Path, d: &DisparityMap) {
    let s = Stats::of(d);
    let n = s.width * s.height;
    // The warnings goat-inspect gives, in its words; no ground truth at all is an error here.
    for w in s.content_warnings() {
        let severity = if w == crate::inspect::ContentWarning::NoGroundTruth {
            Severity::Error
        } else {
            Severity::Warning
        };
        c.push(severity, w.kind(), Some(path), w.to_string());
    }
    if s.valid == 0 {
        return;
    }
    let info = crate::dataset::info(&e.dataset);
    if info.is_some_and(|d| d.dense) && s.valid < n {
        c.push(
            Severity::Warning,
            "non-finite",
            Some(path),
            format!(
                "{} of {n} pixels have no finite disparity in a dense dataset",
                n - s.valid
            ),
        );
    }
    use crate::dataset::Family;
    let family = info.map(|d| d.family);
    if family == Some(Family::Kitti) && !(0.03..=0.6).contains(&s.valid_fraction) {
        c.push(
            Severity::Warning,
            "kitti-density",
            Some(path),
            format!(
                "{:.1}% of pixels valid; KITTI's LiDAR ground truth has about 10-40%",
                100.0 * s.valid_fraction
            ),
        );
    }
    // LiDAR maps stored as v / 256 (KITTI, DrivingStereo, Argoverse) whose largest disparity is
    // below a pixel were divided once too often.
    let lidar = [Family::Kitti, Family::DrivingStereo, Family::Argoverse];
    if family.is_some_and(|f| lidar.contains(&f)) && s.max.is_some_and(|m| m < 1.0) {
        c.push(
            Severity::Warning,
            if family == Some(Family::Kitti) {
                "kitti-scale"
            } else {
                "disparity-scale"
            },
            Some(path),
            format!(
                "largest disparity is {} px: values look divided by 256 once too often",
                s.max.unwrap_or(0.0)
            ),
        );
    }
}

fn check_entry(
    root: &Path,
    inside: Option<&crate::paths::InputRoot>,
    e: &Entry,
    opts: &ValidateOptions,
) -> Vec<Issue> {
    let mut c = Ctx {
        key: &e.key,
        out: Vec::new(),
    };
    // Files a manifest names must lie inside the root (symlinks resolved), as every tool that
    // reads them requires. A sample with a file outside is not read at all: no byte of a file
    // the run had no right to read reaches the report (`docs/safety.md`).
    // Each file is resolved once: a file reached through a symbolic link is then read at the
    // path it resolved to, so a link swapped for one to elsewhere after this check is not
    // followed (issues about such a file name the path it resolved to).
    let mut real: HashMap<&'static str, PathBuf> = HashMap::new();
    if let Some(r) = inside {
        for (field, rel) in e.files() {
            match r.resolve(rel) {
                Err(err) if err.kind() == crate::ErrorKind::Config => c.push(
                    Severity::Error,
                    "outside-root",
                    Some(rel),
                    format!("{field} file {}", err.message()),
                ),
                Ok(abs) if !r.allow_outside() && abs != r.canonical().join(rel) => {
                    real.insert(field, abs);
                }
                _ => {}
            }
        }
    }
    if !c.out.is_empty() {
        return c.out;
    }
    let pinned;
    let e = if real.is_empty() {
        e
    } else {
        pinned = e.map_files(|field, rel| real.remove(field).unwrap_or_else(|| rel.to_path_buf()));
        &pinned
    };
    for (field, rel) in e.files() {
        if !root.join(rel).is_file() {
            c.push(
                Severity::Error,
                "missing-file",
                Some(rel),
                format!("{field} file does not exist"),
            );
        }
    }
    let ls = check_image_sizes(&mut c, root, e);
    check_encoding(&mut c, root, e, ls);
    let disps = check_disparities(&mut c, root, e, opts, ls);
    check_occlusion(&mut c, root, e, opts, &disps);
    check_confidence(&mut c, root, e, opts, ls);
    c.out
}

/// The confidences of pseudo masks (`lr_error_left`/`lr_error_right`): each decodes as a float
/// map of its image's size, with no negative value (a left-right disagreement is >= 0 px, or
/// NaN where undefined), as the loader and the shard writer require.
fn check_confidence(
    c: &mut Ctx,
    root: &Path,
    e: &Entry,
    opts: &ValidateOptions,
    image: Option<(u32, u32)>,
) {
    for (rel, mask) in [
        (&e.lr_error_left, &e.occ_left),
        (&e.lr_error_right, &e.occ_right),
    ] {
        let Some(rel) = rel else { continue };
        if !root.join(rel).is_file() {
            continue;
        }
        if mask.is_none() {
            c.push(
                Severity::Warning,
                "lr-error-without-mask",
                Some(rel),
                "lr_error names no mask of its view (it is read only with one)".to_string(),
            );
        }
        let read = formats::ReadOptions {
            limits: opts.limits,
            format: Some(formats::DisparityFormat::Npy),
            ..Default::default()
        };
        match formats::read_disparity(&root.join(rel), &read) {
            Err(err) => c.push(
                Severity::Error,
                "unreadable",
                Some(rel),
                err.message().to_string(),
            ),
            Ok((d, _)) => {
                if let Some((w, h)) = image {
                    let (w, h) = (w as usize, h as usize);
                    if (d.width(), d.height()) != (w, h) {
                        c.push(
                            Severity::Error,
                            "lr-error-size",
                            Some(rel),
                            format!(
                                "lr_error is {}x{} but its image is {w}x{h}",
                                d.width(),
                                d.height()
                            ),
                        );
                        continue;
                    }
                }
                let (count, least) = crate::loader::negatives(d.data());
                if count > 0 {
                    c.push(
                        Severity::Error,
                        "lr-error-values",
                        Some(rel),
                        format!(
                            "{count} negative values (the least {least}); a left-right \
                             disagreement is >= 0 px, or NaN where undefined"
                        ),
                    );
                }
            }
        }
    }
}

/// The entry's encoding fields against its dataset's release ([`crate::dataset::release_encoding`]):
/// the mistakes hand-made manifests make (a wrong divisor, depth read as disparity, a full-size
/// DrivingStereo map at the half-size divisor), and an encoding missing the number it needs.
fn check_encoding(c: &mut Ctx, root: &Path, e: &Entry, image: Option<(u32, u32)>) {
    use crate::manifest::DispEncoding as E;
    // KITTI 2015's `disp_occ_1` / `disp_noc_1` belong to the next frame (`_11`) of the left
    // camera, not to the right view (`docs/dataset-families.md`, "Decode traps").
    let next_frame = |p: &Path| {
        p.components()
            .any(|c| matches!(c.as_os_str().to_str(), Some("disp_occ_1" | "disp_noc_1")))
    };
    if let Some(right) = e.disp_right.as_deref().filter(|p| next_frame(p)) {
        c.push(
            Severity::Warning,
            "kitti-next-frame",
            Some(right),
            "disp_occ_1 is the disparity of the next frame (_11) of the left camera in KITTI \
             2015's scene-flow ground truth, not the right view's: as disp_right it is wrong \
             (torchvision's Kitti2015Stereo makes this mistake)"
                .to_string(),
        );
    }
    let Some(disp) = e.disp_left.as_deref().or(e.disp_right.as_deref()) else {
        return;
    };
    if let Some(need) = e.missing_parameter() {
        // Where the number comes from a calibration file beside the frame, say what is wrong
        // with that file, naming it and the value.
        let calib_error = e.calib.as_deref().and_then(|cal| {
            let full = root.join(cal);
            let text = crate::io::read_text(&full).err().map(|err| err.to_string());
            text.or_else(|| match e.disp_format {
                Some(E::FallingThingsDepth) => crate::io::read_text(&full)
                    .ok()
                    .and_then(|t| crate::formats::falling_things::parse_camera_fx(&t).err())
                    .map(|err| err.at(&full).to_string()),
                _ => None,
            })
        });
        let because = calib_error.map_or(String::new(), |err| format!(" ({err})"));
        c.push(
            Severity::Error,
            "missing-parameter",
            Some(disp),
            format!(
                "disp_format {:?} needs {need}, which the entry lacks{because}",
                e.disp_format.map(|f| format!("{f:?}")).unwrap_or_default()
            ),
        );
        return;
    }
    // A release that fixes its camera (SYNTHIA-SF, TartanAir; StereoCarla's baseline by the
    // right camera's folder): depth converted with another fx or baseline is wrong everywhere.
    if let (Some((fx, b)), Some(efx), Some(eb)) =
        (crate::dataset::entry_camera(e), e.fx, e.baseline)
    {
        let off = |a: f64, b: f64| (a - b).abs() > 1e-9 * b.abs().max(1.0);
        if off(efx, fx) || off(eb, b) {
            c.push(
                Severity::Error,
                "camera-mismatch",
                Some(disp),
                format!(
                    "{} converts depth with fx {fx} px and baseline {b} m, but the entry says fx \
                     {efx} px, baseline {eb} m",
                    e.dataset
                ),
            );
        }
    }
    let Some((want, divisors)) = crate::dataset::release_encoding(&e.dataset) else {
        return;
    };
    let depth = matches!(
        want,
        E::DepthNpy
            | E::DepthPngF32
            | E::DepthRgb24
            | E::DepthPngCm
            | E::DepthPngF16
            | E::Vkitti2Depth
            | E::FallingThingsDepth
    );
    // KITTI's PNGs are detected from their bytes (no encoding needed), and KITTI's codec is the
    // 16-bit one at 256: the same reading of a DrivingStereo or Argoverse map.
    let same = e.disp_format == Some(want)
        || (want == E::KittiPng && e.disp_format.is_none())
        || (e.disp_format == Some(E::KittiPng) && want == E::Png16 && divisors.contains(&256.0));
    if !same {
        let (kind, what) = if depth {
            ("depth-as-disparity", "depth, which must be converted with the camera's baseline and focal length; read as disparity it is wrong everywhere")
        } else {
            ("encoding-mismatch", "in its own encoding")
        };
        c.push(
            Severity::Error,
            kind,
            Some(disp),
            format!(
                "{} ships its ground truth as {want:?} ({what}), but the entry says {}",
                e.dataset,
                e.disp_format
                    .map_or("nothing (detected from the file)".to_string(), |f| format!(
                        "{f:?}"
                    ))
            ),
        );
        return;
    }
    if let Some(scale) = e
        .disp_scale
        .filter(|_| !divisors.is_empty() && e.disp_format == Some(E::Png16))
    {
        if !divisors.contains(&scale) {
            c.push(
                Severity::Error,
                "wrong-divisor",
                Some(disp),
                format!(
                    "disp_scale {scale}: {} stores disparity as v / {}",
                    e.dataset,
                    divisors
                        .iter()
                        .map(ToString::to_string)
                        .collect::<Vec<_>>()
                        .join(" or v / ")
                ),
            );
        }
    }
    // DrivingStereo: half-size frames (about 881x400) at v / 256, full-size ones (twice that) at
    // v / 128.
    let plain = e.dataset.strip_prefix("goat-synth/").unwrap_or(&e.dataset);
    if let (Some((w, _)), Some(scale), "drivingstereo") = (image, e.disp_scale, plain) {
        let full = w >= 1300;
        if full != (scale == 128.0) {
            c.push(
                Severity::Error,
                "wrong-divisor",
                Some(disp),
                format!(
                    "a {w} px wide DrivingStereo frame is its {} release, whose maps are v / {}, not v / {scale}",
                    if full { "full-size" } else { "half-size" },
                    if full { 128 } else { 256 }
                ),
            );
        }
    }
}

/// The images' sizes from their headers (the left one's, the frame's size, returned), with an
/// issue when they differ or cannot be read.
fn check_image_sizes(c: &mut Ctx, root: &Path, e: &Entry) -> Option<(u32, u32)> {
    let limits = Limits::default();
    // From the header only, of a regular file only (a FIFO named as an image would block).
    let size = |c: &mut Ctx, rel: &Path| match formats::image_size(&root.join(rel), &limits) {
        Ok(s) => Some(s),
        Err(err) => {
            if root.join(rel).is_file() {
                c.push(
                    Severity::Error,
                    "unreadable",
                    Some(rel),
                    err.message().to_string(),
                );
            }
            None
        }
    };
    let ls = size(c, &e.left);
    let rs = size(c, &e.right);
    if let (Some(a), Some(b)) = (ls, rs) {
        if a != b {
            c.push(
                Severity::Error,
                "image-size-mismatch",
                Some(&e.right),
                format!(
                    "right image is {}x{} but the left is {}x{}",
                    b.0, b.1, a.0, a.1
                ),
            );
        }
    }
    ls
}

/// Both disparities, read with the frame's size as their limit and checked for their values.
fn check_disparities(
    c: &mut Ctx,
    root: &Path,
    e: &Entry,
    opts: &ValidateOptions,
    ls: Option<(u32, u32)>,
) -> [Option<DisparityMap>; 2] {
    let read = e.read_options(opts.limits);
    let mut disps: [Option<DisparityMap>; 2] = [None, None];
    // Without the number its encoding needs (reported by `check_encoding`, with the calibration
    // file's own error) a map cannot be read: no second, vaguer issue about it.
    if e.missing_parameter().is_some() {
        return disps;
    }
    // Both disparities are compared with the left image: the frame's size. (A wrong-size right
    // image is its own issue, not a second one about its disparity.)
    for (i, (rel, img)) in [(&e.disp_left, ls), (&e.disp_right, ls)]
        .into_iter()
        .enumerate()
    {
        let Some(rel) = rel else { continue };
        if !root.join(rel).is_file() {
            continue;
        }
        // A disparity map larger than its image is refused from its header, before its
        // pixels are decoded (a 2 MB PNG can declare 32768x32768).
        let read = match img {
            Some((w, h)) => ReadOptions {
                limits: read.limits.within(w, h),
                ..read
            },
            None => read,
        };
        match formats::read_disparity(&root.join(rel), &read) {
            Err(err) if err.kind() == crate::ErrorKind::Limit && img.is_some() => c.push(
                Severity::Error,
                "disparity-size",
                Some(rel),
                format!(
                    "{} (its image is {}x{})",
                    err.message(),
                    img.map_or(0, |s| s.0),
                    img.map_or(0, |s| s.1)
                ),
            ),
            Err(err) => {
                // A PNG of the wrong type is KITTI's `kitti-bit-depth` only for KITTI data.
                let kitti = crate::dataset::info(&e.dataset)
                    .is_some_and(|d| d.family == crate::dataset::Family::Kitti);
                let kind = match error_kind(&err) {
                    "kitti-bit-depth" if !kitti => "png-type",
                    k => k,
                };
                c.push(Severity::Error, kind, Some(rel), err.message().to_string())
            }
            Ok((d, _)) => {
                if let Some((w, h)) = img {
                    if (d.width(), d.height()) != (w as usize, h as usize) {
                        let (dw, dh) = (d.width() as u32, d.height() as u32);
                        let hint = if (dw, dh) == (2 * w, 2 * h) {
                            " (twice the image: full-resolution ground truth with half-resolution images, or Spring read without its 2x rule)"
                        } else if (2 * dw, 2 * dh) == (w, h) {
                            " (half the image: half-resolution ground truth with full-resolution images)"
                        } else {
                            ""
                        };
                        c.push(
                            Severity::Error,
                            "disparity-size",
                            Some(rel),
                            format!("disparity is {dw}x{dh} but its image is {w}x{h}{hint}"),
                        );
                        continue;
                    }
                }
                check_values(c, e, rel, &d);
                disps[i] = Some(d);
            }
        }
    }
    disps
}

/// Occlusion masks recomputed with the convention they were made with.
fn check_occlusion(
    c: &mut Ctx,
    root: &Path,
    e: &Entry,
    opts: &ValidateOptions,
    disps: &[Option<DisparityMap>; 2],
) {
    let convention = e.occ_convention;
    if let (Some(conv), [Some(dl), Some(dr)]) = (convention, disps) {
        if let Ok((ll, lr)) = conv.check().run(dl, dr) {
            for (rel, labels) in [(&e.occ_left, ll), (&e.occ_right, lr)] {
                let Some(rel) = rel else { continue };
                if !root.join(rel).is_file() {
                    continue;
                }
                match formats::read_occlusion_mask(&root.join(rel), &opts.limits)
                    .map(|m| m.occluded)
                {
                    Err(err) => c.push(
                        Severity::Error,
                        "unreadable",
                        Some(rel),
                        err.message().to_string(),
                    ),
                    Ok(m) if (m.width(), m.height()) != (labels.width(), labels.height()) => c
                        .push(
                            Severity::Error,
                            "occlusion-size",
                            Some(rel),
                            format!(
                                "mask is {}x{} but the disparity is {}x{}",
                                m.width(),
                                m.height(),
                                labels.width(),
                                labels.height()
                            ),
                        ),
                    Ok(m) => {
                        let want = labels.occlusion_mask();
                        let diff = m
                            .data()
                            .iter()
                            .zip(want.data())
                            .filter(|(a, b)| a != b)
                            .count();
                        if diff > 0 {
                            c.push(
                                Severity::Error,
                                "occlusion-mismatch",
                                Some(rel),
                                format!(
                                    "{diff} pixels disagree with the {} check of the disparities",
                                    conv.name()
                                ),
                            );
                        }
                    }
                }
            }
        }
    }
}

/// Validates `entries` (paths relative to `root`).
pub fn validate(root: &Path, entries: &[Entry], opts: &ValidateOptions) -> Report {
    let inside = crate::paths::InputRoot::new(root, opts.allow_outside_root).ok();
    let per: Vec<Vec<Issue>> = entries
        .par_iter()
        .map(|e| check_entry(root, inside.as_ref(), e, opts))
        .collect();
    let mut issues: Vec<Issue> = per.into_iter().flatten().collect();
    let mut seen: HashMap<&str, usize> = HashMap::new();
    for e in entries {
        *seen.entry(e.key.as_str()).or_default() += 1;
    }
    let mut dups: Vec<(&str, usize)> = seen.into_iter().filter(|(_, n)| *n > 1).collect();
    dups.sort();
    for (k, n) in dups {
        issues.push(Issue {
            severity: Severity::Error,
            kind: "duplicate-key",
            key: Some(k.to_string()),
            path: None,
            message: format!("key appears {n} times"),
        });
    }
    // Keys that differ but collide once sanitised for shards (`x.y` and `x_y`), and keys that
    // cannot name shard members at all: goat-shards refuses those samples.
    for (_, p) in crate::shard::key_problems(entries, 1) {
        let (kind, key) = match &p {
            crate::shard::KeyProblem::Collides { key, first, .. } if key == first => continue,
            crate::shard::KeyProblem::Collides { key, .. } => ("duplicate-key", key),
            crate::shard::KeyProblem::Invalid { key, .. } => ("invalid-key", key),
        };
        issues.push(Issue {
            severity: Severity::Error,
            kind,
            key: Some(key.escape_debug().to_string()),
            path: None,
            message: p.to_string(),
        });
    }
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    for e in entries {
        *counts
            .entry(format!(
                "{}/{}",
                e.dataset,
                e.split.as_deref().unwrap_or("-")
            ))
            .or_default() += 1;
    }
    if opts.check_counts {
        for (ds, split, want) in KNOWN_COUNTS {
            if let Some(&got) = counts.get(&format!("{ds}/{split}")) {
                if got != want {
                    issues.push(Issue {
                        severity: Severity::Warning,
                        kind: "count",
                        key: None,
                        path: None,
                        message: format!(
                            "{ds} {split} has {got} samples; the public split has {want}"
                        ),
                    });
                }
            }
        }
    }
    let files = entries.iter().map(|e| e.files().len()).sum();
    Report {
        samples: entries.len(),
        files,
        errors: issues
            .iter()
            .filter(|i| i.severity == Severity::Error)
            .count(),
        warnings: issues
            .iter()
            .filter(|i| i.severity == Severity::Warning)
            .count(),
        issues,
        counts,
    }
}
