//! Conformance against the real dataset samples in `../shared/data`, whatever folders it holds:
//! expectations come from the data itself (the image beside a disparity, `calib.txt`), so a new
//! folder is checked, not a panic.
//!
//! The samples are never copied into the repository. When the folder is absent the tests say so
//! and pass, except under CI (`CI=true`), where its absence is a failure. Every test counts the
//! real files it checked and asserts the count.

use crate::common;

use common::{check_shared_data, shared_data};
use std::path::{Path, PathBuf};

use goat_data::formats::{self, middlebury, ReadOptions};
use goat_data::{read_disparity, DisparityMap, Label, Limits};

fn files_with(dir: &Path, pred: &dyn Fn(&Path) -> bool) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if pred(&p) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Whether `rel` (a path below a sample folder) names ground truth or a mask rather than a
/// camera image: the datasets put those under names with these words (`disp_occ_0/`,
/// `occlusion/`, `mask0nocc.png`, `groundtruth.png`, `nonocc.png`, `all.png`, `disc.png`,
/// `*_depth.*`).
fn is_ground_truth(rel: &Path) -> bool {
    let s = rel.to_string_lossy().to_ascii_lowercase();
    ["disp", "occ", "mask", "groundtruth", "depth"]
        .iter()
        .any(|w| s.contains(w))
        || matches!(
            rel.file_stem().and_then(|s| s.to_str()),
            Some("all" | "disc")
        )
}

fn is_image(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
}

/// The left camera image that goes with the ground-truth file `p`, found the way the datasets
/// name it, so that a new folder in the shared data needs no entry here: walking up from `p`
/// towards the dataset folder (`root/<dataset>`), the first folder holding (at any depth) a camera
/// image with `p`'s own stem (SceneFlow `disparity/left/X.pfm` -> `RGB_cleanpass/left/X.png`,
/// KITTI `disp_occ_0/X.png` -> `image_2/X.png`), or else a left-view image (`im0`, `imL`,
/// `image`, `left`, a `left` folder or name: Middlebury, MiddEval3, ETH3D, DrivingStereo,
/// Argoverse, the KITTI devkit demo).
fn image_beside(root: &Path, p: &Path) -> PathBuf {
    let rel = p.strip_prefix(root).unwrap();
    let dataset = root.join(rel.components().next().unwrap());
    let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
    let mut dir = p.parent().unwrap();
    loop {
        let images = files_with(dir, &|q| {
            is_image(q) && !is_ground_truth(q.strip_prefix(dir).unwrap())
        });
        let same_stem = images
            .iter()
            .find(|q| q.file_stem().is_some_and(|s| s.to_string_lossy() == stem));
        let left = || {
            images.iter().find(|q| {
                let r = q
                    .strip_prefix(dir)
                    .unwrap()
                    .to_string_lossy()
                    .to_ascii_lowercase();
                let s = q.file_stem().unwrap().to_string_lossy();
                matches!(&*s, "im0" | "imL" | "image")
                    || r.contains("left")
                    || r.contains("image_2")
            })
        };
        if let Some(found) = same_stem.or_else(left) {
            return found.clone();
        }
        assert!(
            dir != dataset,
            "no camera image beside {}: name its left image as the datasets do",
            rel.display()
        );
        dir = dir.parent().unwrap();
    }
}

/// The size of `p`'s image beside it ([`image_beside`]), as the image's own header states it.
fn expected_size(root: &Path, p: &Path) -> (usize, usize) {
    let img = image_beside(root, p);
    let (w, h) = image::image_dimensions(&img).unwrap_or_else(|e| panic!("{}: {e}", img.display()));
    (w as usize, h as usize)
}

/// Every PFM, and every 16-bit disparity PNG (KITTI's encoding, which KITTI, DrivingStereo and
/// Argoverse use) in the shared data, whatever folders it holds.
#[test]
fn every_pfm_and_kitti_png_parses_with_the_expected_size() {
    let Some(root) = shared_data() else { return };
    let pfms = files_with(&root, &|p| p.extension().is_some_and(|e| e == "pfm"));
    let kitti = files_with(&root, &|p| {
        p.extension().is_some_and(|e| e == "png")
            && p.strip_prefix(&root)
                .unwrap()
                .to_string_lossy()
                .contains("disp")
            && png_bit_depth(p) == 16
    });
    // The shared data has had at least these since it was first laid out (9 PFMs, 3 KITTI PNGs);
    // more may come, none may go unread.
    assert!(
        pfms.len() >= 9 && kitti.len() >= 3,
        "{} PFMs, {} 16-bit PNGs",
        pfms.len(),
        kitti.len()
    );
    check_shared_data(
        pfms.len() + kitti.len(),
        "PFM and KITTI PNG files",
        |root, checked| {
            for p in pfms.iter().chain(&kitti) {
                let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                let (map, fmt) =
                    read_disparity(p, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
                let want = if p.extension().unwrap() == "pfm" {
                    "pfm"
                } else {
                    "kitti-png"
                };
                assert_eq!(fmt.name(), want, "{rel}");
                // The image beside it has the same size.
                assert_eq!((map.width(), map.height()), expected_size(root, p), "{rel}");
                assert!(map.valid_count() > 0, "{rel}");
                *checked += 1;
            }
            println!(
                "checked {} PFM and {} KITTI PNG files",
                pfms.len(),
                kitti.len()
            );
        },
    );
}

/// The bit depth an PNG's IHDR declares (byte 24 of the file).
fn png_bit_depth(p: &Path) -> u8 {
    let bytes = std::fs::read(p).unwrap();
    assert_eq!(&bytes[1..4], b"PNG", "{}", p.display());
    bytes[24]
}

/// Every Middlebury-style `mask{v}nocc.png` in the shared data (Middlebury 2014, MiddEval3): its
/// "no ground truth" pixels (0) are exactly the unknown (+inf) pixels of `disp{v}GT.pfm` beside it.
#[test]
fn middlebury_unknown_pixels_are_exactly_the_mask_zeros() {
    let Some(root) = shared_data() else { return };
    let masks = files_with(&root, &|p| {
        p.file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with("mask") && n.ends_with("nocc.png"))
    });
    assert!(masks.len() >= 5, "{} masks", masks.len());
    check_shared_data(2 * masks.len(), "Middlebury files", |root, checked| {
        for mask in &masks {
            let name = mask.file_name().unwrap().to_str().unwrap();
            let view = &name["mask".len()..name.len() - "nocc.png".len()];
            let disp = mask.with_file_name(format!("disp{view}GT.pfm"));
            let rel = mask.strip_prefix(root).unwrap().display().to_string();
            let (d, _) = read_disparity(&disp, &ReadOptions::default()).unwrap();
            let m = formats::read_middlebury_mask(mask, &Limits::default()).unwrap();
            let unknown = d.data().len() - d.valid_count();
            assert_eq!(unknown, m.count(Label::Unknown), "{rel}");
            for (v, l) in d.data().iter().zip(m.data()) {
                assert_eq!(!v.is_finite(), *l == Label::Unknown, "{rel}");
            }
            if rel == "middlebury2014/Motorcycle-Q/mask0nocc.png" {
                assert_eq!(unknown, 7684);
            }
            println!(
                "{rel}: {unknown} unknown pixels, {} occluded",
                m.count(Label::Occluded)
            );
            *checked += 2;
        }
    });
}

#[test]
fn kitti_000046_density_and_range() {
    let Some(root) = shared_data() else { return };
    let p = root.join("kitti2015/000046_10/disp_occ_0/000046_10.png");
    let (d, _) = read_disparity(&p, &ReadOptions::default()).unwrap();
    let s = goat_data::inspect::Stats::of(&d);
    assert_eq!((100.0 * s.valid_fraction * 10.0).round() / 10.0, 11.8);
    assert_eq!((s.min.unwrap() * 100.0).round() / 100.0, 4.87);
    assert_eq!((s.max.unwrap() * 100.0).round() / 100.0, 65.74);
    // Every value is a multiple of 1/256: the codec divides, nothing else.
    assert!(d
        .data()
        .iter()
        .filter(|v| v.is_finite())
        .all(|v| (v * 256.0).fract() == 0.0));
    println!(
        "checked 1 KITTI file: {:.2}% valid in {:.2}..{:.2}",
        100.0 * s.valid_fraction,
        s.min.unwrap(),
        s.max.unwrap()
    );
}

fn grey(path: &Path) -> (usize, usize, Vec<f32>) {
    let img = formats::read_image(path, &Limits::default())
        .unwrap()
        .to_rgb8();
    let v = img
        .pixels()
        .map(|p| (p[0] as f32 + p[1] as f32 + p[2] as f32) / 3.0)
        .collect();
    (img.width() as usize, img.height() as usize, v)
}

/// Mean |L(x, y) − R(x − d(x, y'), y) − bias| over valid pixels whose target is inside the
/// image, with y' = y, or the rows of `d` flipped. The mean difference (bias) is removed first
/// because some datasets (ETH3D) expose the two views differently.
fn photometric_error(l: &[f32], r: &[f32], w: usize, d: &DisparityMap, flip_rows: bool) -> f64 {
    let h = d.height();
    let mut diffs = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let Some(v) = d.valid(x, if flip_rows { h - 1 - y } else { y }) else {
                continue;
            };
            let xr = x as f32 - v;
            if xr < 0.0 || xr > (w - 1) as f32 {
                continue;
            }
            let x0 = xr.floor() as usize;
            let x1 = (x0 + 1).min(w - 1);
            let t = xr - x0 as f32;
            let rv = r[y * w + x0] * (1.0 - t) + r[y * w + x1] * t;
            diffs.push(f64::from(l[y * w + x] - rv));
        }
    }
    let bias = diffs.iter().sum::<f64>() / diffs.len() as f64;
    diffs.iter().map(|d| (d - bias).abs()).sum::<f64>() / diffs.len() as f64
}

#[test]
fn warping_the_right_image_proves_row_order_and_sign() {
    check_shared_data(15, "files", |root, checked| {
        let scenes = [
            (
                "middlebury2014/Motorcycle-Q/im0.png",
                "middlebury2014/Motorcycle-Q/im1.png",
                "middlebury2014/Motorcycle-Q/disp0GT.pfm",
            ),
            (
                "eth3d/playground/im0.png",
                "eth3d/playground/im1.png",
                "eth3d/playground/disp0.pfm",
            ),
            (
                "sceneflow/A-0032-0006/RGB_cleanpass/left/A-0032-0006.png",
                "sceneflow/A-0032-0006/RGB_cleanpass/right/A-0032-0006.png",
                "sceneflow/A-0032-0006/disparity/left/A-0032-0006.pfm",
            ),
            (
                "sceneflow/dmb-demo-0/images/left/0.png",
                "sceneflow/dmb-demo-0/images/right/0.png",
                "sceneflow/dmb-demo-0/disparity/left/0.pfm",
            ),
            (
                "kitti2015/000046_10/image_2/000046_10.png",
                "kitti2015/000046_10/image_3/000046_10.png",
                "kitti2015/000046_10/disp_occ_0/000046_10.png",
            ),
        ];
        for (l, r, d) in scenes {
            let (w, h, lg) = grey(&root.join(l));
            let (_, _, rg) = grey(&root.join(r));
            let (disp, _) = read_disparity(&root.join(d), &ReadOptions::default()).unwrap();
            assert_eq!((disp.width(), disp.height()), (w, h), "{d}");
            let right = photometric_error(&lg, &rg, w, &disp, false);
            let flipped = photometric_error(&lg, &rg, w, &disp, true);
            let negated =
                DisparityMap::new(w, h, disp.data().iter().map(|v| -v).collect()).unwrap();
            let wrong_sign = photometric_error(&lg, &rg, w, &negated, false);
            println!(
                "{d}: error {right:.2} (rows flipped {flipped:.2}, sign flipped {wrong_sign:.2})"
            );
            assert!(
                right * 2.0 < flipped,
                "{d}: {right} vs rows flipped {flipped}"
            );
            assert!(
                right * 2.0 < wrong_sign,
                "{d}: {right} vs sign flipped {wrong_sign}"
            );
            *checked += 3;
        }
    });
}

#[test]
fn middlebury_v2_scaled_ground_truth_and_palette_masks() {
    check_shared_data(8, "Middlebury v2 files", |root, checked| {
        for (scene, w, h, max) in [("tsukuba", 384, 288, 15.0), ("venus", 434, 383, 19.0)] {
            let dir = root.join("middlebury-v2").join(scene);
            let info = std::fs::read_to_string(dir.join("info.txt")).unwrap();
            let mut lines = info.lines();
            let scale: f32 = lines.next().unwrap().trim().parse().unwrap();
            let max_disp: f32 = lines.next().unwrap().trim().parse().unwrap();
            assert_eq!(max_disp, max);
            let opts = ReadOptions {
                scale: Some(scale),
                ..Default::default()
            };
            let (d, f) = read_disparity(&dir.join("groundtruth.png"), &opts).unwrap();
            assert_eq!(f.name(), "scaled-png");
            assert_eq!((d.width(), d.height()), (w, h));
            let s = goat_data::inspect::Stats::of(&d);
            // info.txt's second line bounds the search range, not the ground truth exactly.
            assert!(
                s.max.unwrap() <= max_disp + 1.0 && s.min.unwrap() > 0.0,
                "{scene}: {s:?}"
            );
            // Without a scale it is a clear error, not a guess.
            let e =
                read_disparity(&dir.join("groundtruth.png"), &ReadOptions::default()).unwrap_err();
            assert!(e.to_string().contains("needs a scale factor"), "{e}");
            *checked += 1;
            for mask in ["nonocc.png", "all.png", "disc.png"] {
                let (mw, mh, levels) =
                    formats::read_grey8(&dir.join(mask), &Limits::default()).unwrap();
                assert_eq!((mw, mh), (w, h));
                let mut seen: Vec<u8> = levels.clone();
                seen.sort_unstable();
                seen.dedup();
                // Grey levels, not palette indices 0/1/2.
                assert!(
                    seen.contains(&255) && seen.iter().all(|v| [0u8, 128, 255].contains(v)),
                    "{scene}/{mask}: {seen:?}"
                );
                *checked += 1;
            }
        }
    });
}

/// Every `calib.txt` in the shared data (Middlebury 2014, MiddEval3, ETH3D) against the files
/// beside it: the size it states is the left image's, `doffs` is the principal points' offset,
/// and the left ground truth's finite disparities lie below `ndisp` and within `vmin..vmax` where
/// the file states them (the Middlebury 2014 page: "a tight bound on minimum and maximum
/// disparities", rounded to whole pixels in these files).
#[test]
fn calibration_files_parse_and_match_the_images() {
    let Some(root) = shared_data() else { return };
    let calibs = files_with(&root, &|p| p.file_name().is_some_and(|n| n == "calib.txt"));
    assert!(calibs.len() >= 2, "{} calib.txt files", calibs.len());
    check_shared_data(calibs.len(), "calibration files", |root, checked| {
        for path in &calibs {
            let dir = path.parent().unwrap();
            let rel = dir.strip_prefix(root).unwrap().display().to_string();
            let text = std::fs::read_to_string(path).unwrap();
            let c = middlebury::parse_calib(&text).unwrap();
            let (w, h) = image::image_dimensions(dir.join("im0.png")).unwrap();
            assert_eq!((c.width, c.height), (w, h), "{rel}");
            assert!(
                (c.cam1[2] - c.cam0[2] - c.doffs).abs() < 1e-3,
                "{rel}: doffs"
            );
            let gt = ["disp0GT.pfm", "disp0.pfm"]
                .iter()
                .map(|n| dir.join(n))
                .find(|p| p.is_file())
                .unwrap_or_else(|| panic!("{rel}: no left ground truth beside calib.txt"));
            let (d, _) = read_disparity(&gt, &ReadOptions::default()).unwrap();
            let finite = || d.data().iter().copied().filter(|v| v.is_finite());
            let (lo, hi) = (
                finite().fold(f32::MAX, f32::min),
                finite().fold(f32::MIN, f32::max),
            );
            assert!(
                f64::from(hi) < f64::from(c.ndisp),
                "{rel}: max {hi} vs ndisp {}",
                c.ndisp
            );
            if let (Some(vmin), Some(vmax)) = (c.vmin, c.vmax) {
                assert!(
                    f64::from(lo) >= vmin - 1.0 && f64::from(hi) <= vmax + 1.0,
                    "{rel}: {lo}..{hi} outside vmin..vmax {vmin}..{vmax}"
                );
            }
            println!(
                "{rel}: {w}x{h}, disparities {lo:.2}..{hi:.2}, ndisp {}",
                c.ndisp
            );
            *checked += 1;
        }
    });
}

#[test]
fn sttr_one_bit_occlusion_pngs_decode_to_grey_levels() {
    check_shared_data(2, "STTR occlusion PNGs", |root, checked| {
        for side in ["left", "right"] {
            let p = root.join(format!(
                "sceneflow/A-0032-0006/occlusion/{side}/A-0032-0006.png"
            ));
            let (w, h, levels) = formats::read_grey8(&p, &Limits::default()).unwrap();
            assert_eq!((w, h), (960, 540));
            let occ = levels.iter().filter(|&&v| v == 255).count();
            assert!(levels.iter().all(|&v| v == 0 || v == 255));
            let frac = occ as f64 / levels.len() as f64;
            assert!((0.10..0.20).contains(&frac), "{side}: {frac}");
            *checked += 1;
        }
    });
}
