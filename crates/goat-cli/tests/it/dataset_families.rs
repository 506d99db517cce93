//! The dataset families beyond the first seven on real data where `../shared/data` has a sample
//! (DrivingStereo's half-size release, TartanAir), and the scanner and goat-validate on their
//! release trees: each family's files under the names it ships with, the encoding the scanner
//! picks, and the manifest mistakes goat-validate must catch.
//!
//! The shared samples are never copied into the repository: release trees are built of copies
//! of them in a temporary directory. Every test counts the real files it checked.

use crate::common;

use std::path::{Path, PathBuf};

use common::shared_data;
use goat_data::dataset::scan;
use goat_data::formats::{self, depth, ReadOptions};
use goat_data::manifest::{DispEncoding, Entry};
use goat_data::validate::{validate, ValidateOptions};
use goat_data::{DisparityFormat, Limits};

const DS_SEQ: &str = "2018-07-09-16-11-56";
const DS_FRAME: &str = "2018-07-09-16-11-56-702";

/// Copies a shared sample into a temporary release tree (the scanner reads regular files only;
/// the copy lives in a temporary directory, never in the repository).
fn link(from: &Path, root: &Path, rel: &str) {
    let to = root.join(rel);
    std::fs::create_dir_all(to.parent().unwrap()).unwrap();
    std::fs::copy(from, to).unwrap();
}

/// Mean absolute difference between each left pixel with a disparity and the right image at
/// `x - d` (linear interpolation along the row), over pixels whose match lies in the image.
fn photometric_error(
    left: &image::RgbImage,
    right: &image::RgbImage,
    disp: &dyn Fn(u32, u32) -> Option<f32>,
) -> f64 {
    let (w, h) = left.dimensions();
    let (mut sum, mut n) = (0.0, 0u64);
    for y in 0..h {
        for x in 0..w {
            let Some(d) = disp(x, y) else { continue };
            let xr = f64::from(x) - f64::from(d);
            if xr < 0.0 || xr > f64::from(w - 1) {
                continue;
            }
            let (x0, t) = (xr.floor() as u32, xr - xr.floor());
            let x1 = (x0 + 1).min(w - 1);
            for c in 0..3 {
                let r = (1.0 - t) * f64::from(right.get_pixel(x0, y)[c])
                    + t * f64::from(right.get_pixel(x1, y)[c]);
                sum += (f64::from(left.get_pixel(x, y)[c]) - r).abs();
            }
            n += 3;
        }
    }
    sum / n.max(1) as f64
}

#[test]
fn drivingstereo_half_size_frame_reads_at_v_over_256_and_warps_the_right_view() {
    let Some(data) = shared_data() else { return };
    let dir = data.join("drivingstereo").join(DS_FRAME);
    let limits = Limits::default();
    let read = ReadOptions {
        format: Some(DisparityFormat::Png16 { divisor: 256.0 }),
        ..Default::default()
    };
    let (d, _) = formats::read_disparity(&dir.join("disparity.png"), &read).unwrap();
    let left = formats::read_rgb8(&dir.join("left.jpg"), &limits).unwrap();
    let right = formats::read_rgb8(&dir.join("right.jpg"), &limits).unwrap();
    assert_eq!((d.width(), d.height()), (881, 400), "the half-size release");
    assert_eq!(left.dimensions(), (881, 400));
    assert_eq!(right.dimensions(), (881, 400));
    let valid: Vec<f32> = d.data().iter().copied().filter(|v| v.is_finite()).collect();
    let frac = valid.len() as f64 / d.data().len() as f64;
    assert!((0.2..0.3).contains(&frac), "valid fraction {frac}");
    let (lo, hi) = valid
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    assert!(
        (4.0..5.0).contains(&lo) && (68.0..69.0).contains(&hi),
        "{lo}..{hi}"
    );
    // The ground truth explains the right view: warping with it lowers the photometric error
    // far below the same pixels at zero disparity (12.1 -> 3.9 on this frame).
    let with_gt = photometric_error(&left, &right, &|x, y| d.valid(x as usize, y as usize));
    let zero = photometric_error(&left, &right, &|x, y| {
        d.valid(x as usize, y as usize).map(|_| 0.0)
    });
    // Read at the full-size divisor (128), the same file would put every match twice as far.
    let doubled = photometric_error(&left, &right, &|x, y| {
        d.valid(x as usize, y as usize).map(|v| 2.0 * v)
    });
    assert!(with_gt < 5.0 && zero > 10.0, "gt {with_gt}, zero {zero}");
    assert!(doubled > 2.0 * with_gt, "doubled {doubled} vs {with_gt}");
    println!("drivingstereo: 3 real files checked; photometric error {with_gt:.2} (gt) vs {zero:.2} (zero) vs {doubled:.2} (v/128)");
}

/// The DrivingStereo frame under the test release's names, half size.
fn drivingstereo_tree(data: &Path, root: &Path) -> String {
    let dir = data.join("drivingstereo").join(DS_FRAME);
    let name = format!("{DS_SEQ}/{DS_SEQ}_{DS_FRAME}");
    link(
        &dir.join("left.jpg"),
        root,
        &format!("test-left-image/left-image-half-size/{name}.jpg"),
    );
    link(
        &dir.join("right.jpg"),
        root,
        &format!("test-right-image/right-image-half-size/{name}.jpg"),
    );
    link(
        &dir.join("disparity.png"),
        root,
        &format!("test-disparity-map/disparity-map-half-size/{name}.png"),
    );
    name
}

#[test]
fn drivingstereo_release_tree_scans_and_validates_and_a_wrong_divisor_is_caught() {
    let Some(data) = shared_data() else { return };
    let t = tempfile::tempdir().unwrap();
    let name = drivingstereo_tree(&data, t.path());
    let entries = scan(t.path()).unwrap();
    assert_eq!(entries.len(), 1, "{entries:?}");
    let e = &entries[0];
    assert_eq!(e.dataset, "drivingstereo");
    assert_eq!(e.split.as_deref(), Some("test"));
    assert_eq!(
        e.disp_left.as_deref(),
        Some(Path::new(&format!(
            "test-disparity-map/disparity-map-half-size/{name}.png"
        )))
    );
    assert_eq!(
        (e.disp_format, e.disp_scale),
        (Some(DispEncoding::Png16), Some(256.0))
    );
    let opts = ValidateOptions::default();
    let report = validate(t.path(), &entries, &opts);
    assert_eq!(report.errors, 0, "{:?}", report.issues);
    // A manifest that reads the half-size map at the full size's v / 128, and one at KITTI-style
    // detection (no encoding): both named.
    let mut wrong = e.clone();
    wrong.disp_scale = Some(128.0);
    let r = validate(t.path(), &[wrong], &opts);
    let kinds: Vec<&str> = r.issues.iter().map(|i| i.kind).collect();
    assert!(kinds.contains(&"wrong-divisor"), "{:?}", r.issues);
    let mut wrong = e.clone();
    wrong.disp_scale = Some(100.0);
    let r = validate(t.path(), &[wrong], &opts);
    let msg = &r
        .issues
        .iter()
        .find(|i| i.kind == "wrong-divisor")
        .unwrap()
        .message;
    assert!(
        msg.contains("disp_scale 100") && msg.contains("v / 256"),
        "{msg}"
    );
    println!("drivingstereo tree: 3 real files checked");
}

#[test]
fn tartanair_depth_becomes_80_over_z_and_depth_read_as_disparity_is_caught() {
    let Some(data) = shared_data() else { return };
    let dir = data.join("tartanair").join("000000");
    let npy = dir.join("000000_left_depth.npy");
    let read = ReadOptions {
        format: Some(DisparityFormat::DepthNpy {
            bf: depth::TARTANAIR_BF,
        }),
        ..Default::default()
    };
    let (d, _) = formats::read_disparity(&npy, &read).unwrap();
    let (raw, _) = formats::read_disparity(&npy, &ReadOptions::default()).unwrap();
    let img = formats::image_size(&dir.join("000000_left.png"), &Limits::default()).unwrap();
    assert_eq!((d.width() as u32, d.height() as u32), img);
    assert_eq!(img, (640, 480));
    // A plain transcription of TartanAir's rule, value by value.
    let mut checked = 0;
    for (z, v) in raw.data().iter().zip(d.data()) {
        assert!(z.is_finite() && *z > 0.0);
        assert_eq!(*v, (80.0 / f64::from(*z)) as f32);
        checked += 1;
    }
    assert_eq!(checked, 640 * 480);
    let (lo, hi) = d
        .data()
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    assert!(
        (10.0..11.0).contains(&lo) && (480.0..520.0).contains(&hi),
        "{lo}..{hi}"
    );

    // A release tree with the sample as both views (TartanAir's names), scanned and validated;
    // the same entry with its encoding removed is depth read as disparity.
    let t = tempfile::tempdir().unwrap();
    let base = "abandonedfactory/Easy/P000";
    link(
        &dir.join("000000_left.png"),
        t.path(),
        &format!("{base}/image_left/000000_left.png"),
    );
    link(
        &dir.join("000000_left.png"),
        t.path(),
        &format!("{base}/image_right/000000_right.png"),
    );
    link(
        &npy,
        t.path(),
        &format!("{base}/depth_left/000000_left_depth.npy"),
    );
    link(
        &npy,
        t.path(),
        &format!("{base}/depth_right/000000_right_depth.npy"),
    );
    let entries = scan(t.path()).unwrap();
    assert_eq!(entries.len(), 1);
    let e: &Entry = &entries[0];
    assert_eq!(
        (e.dataset.as_str(), e.split.as_deref()),
        ("tartanair", Some("Easy"))
    );
    assert_eq!(e.disp_format, Some(DispEncoding::DepthNpy));
    assert_eq!(
        e.read_options(Limits::default()).format,
        Some(DisparityFormat::DepthNpy { bf: 80.0 })
    );
    let opts = ValidateOptions::default();
    let report = validate(t.path(), &entries, &opts);
    assert_eq!(report.errors, 0, "{:?}", report.issues);
    // The entry without its encoding, or without its baseline: reported.
    let reported = |entry: Entry, kind: &str| {
        let r = validate(t.path(), &[entry], &opts);
        assert!(r.issues.iter().any(|i| i.kind == kind), "{:?}", r.issues);
    };
    let mut bare = e.clone();
    bare.disp_format = None;
    reported(bare, "depth-as-disparity");
    let mut no_baseline = e.clone();
    no_baseline.baseline = None;
    reported(no_baseline, "missing-parameter");
    println!("tartanair: 2 real files checked, {checked} depth values");
}

/// Every later family's release names, as empty files, scan to the right dataset with the
/// right files (a frame missing a right image is not a sample).
#[test]
fn release_names_of_every_family_scan_to_their_dataset() {
    let t = tempfile::tempdir().unwrap();
    let r = t.path();
    let touch = |rel: &str| {
        let p = r.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, b"").unwrap();
    };
    for f in [
        "sintel/training/clean_left/alley_1/frame_0001.png",
        "sintel/training/clean_right/alley_1/frame_0001.png",
        "sintel/training/disparities/alley_1/frame_0001.png",
        "sintel/training/occlusions/alley_1/frame_0001.png",
        "cre/tree/0a1b_left.jpg",
        "cre/tree/0a1b_right.jpg",
        "cre/tree/0a1b_left.disp.png",
        "cre/tree/0a1b_right.disp.png",
        "in2k/train/part3/000012/left.png",
        "in2k/train/part3/000012/right.png",
        "in2k/train/part3/000012/left_disp.png",
        "in2k/train/part3/000012/right_disp.png",
        "vk/Scene01/fog/frames/rgb/Camera_0/rgb_00007.jpg",
        "vk/Scene01/fog/frames/rgb/Camera_1/rgb_00007.jpg",
        "vk/Scene01/fog/frames/depth/Camera_0/depth_00007.png",
        "vk/Scene01/fog/frames/depth/Camera_1/depth_00007.png",
        "spring/train/0004/frame_left/frame_left_0010.png",
        "spring/train/0004/frame_right/frame_right_0010.png",
        "spring/train/0004/disp1_left/disp1_left_0010.dsp5",
        "spring/train/0004/disp1_right/disp1_right_0010.dsp5",
        "ds/train-left-image/2018-07-11-14-48-52/2018-07-11-14-48-52_2018-07-11-14-50-08-769.jpg",
        "ds/train-right-image/2018-07-11-14-48-52/2018-07-11-14-48-52_2018-07-11-14-50-08-769.jpg",
        "ds/train-disparity-map/2018-07-11-14-48-52/2018-07-11-14-48-52_2018-07-11-14-50-08-769.png",
        "ds/test-left-image/left-image-full-size/s/s_1.png",
        "ds/test-right-image/right-image-full-size/s/s_1.png",
        "ds/test-disparity-map/disparity-map-full-size/s/s_1.png",
        "booster/train/balanced/Bathroom/camera_00/im0.png",
        "booster/train/balanced/Bathroom/camera_00/im1.png",
        "booster/train/balanced/Bathroom/camera_02/im0.png",
        "booster/train/balanced/Bathroom/camera_02/im1.png",
        "booster/train/balanced/Bathroom/disp_00.npy",
        "booster/train/balanced/Bathroom/disp_02.npy",
        "u4k/00003/Image0/00042.png",
        "u4k/00003/Image1/00042.png",
        "u4k/00003/Disp0/00042.npy",
        "u4k/00003/Disp1/00042.npy",
        "argo/rectified_stereo_images_v1.1/train/log1/stereo_front_left_rect/stereo_front_left_rect_100.jpg",
        "argo/rectified_stereo_images_v1.1/train/log1/stereo_front_left_rect/stereo_front_left_rect_200.jpg",
        "argo/rectified_stereo_images_v1.1/train/log1/stereo_front_right_rect/stereo_front_right_rect_105.jpg",
        "argo/rectified_stereo_images_v1.1/train/log1/stereo_front_right_rect/stereo_front_right_rect_205.jpg",
        "argo/disparity_maps_v1.1/train/log1/stereo_front_left_rect_disparity/disparity_200.png",
        "mb21/data/artroom1/im0.png",
        "mb21/data/artroom1/im1.png",
        "mb21/data/artroom1/disp0.pfm",
        "mb21/data/artroom1/disp1.pfm",
        "sf/monkaa/frames_cleanpass/a_rain_of_stones_x2/left/0000.png",
        "sf/monkaa/frames_cleanpass/a_rain_of_stones_x2/right/0000.png",
        "sf/monkaa/disparity/a_rain_of_stones_x2/left/0000.pfm",
        "sf/monkaa/disparity/a_rain_of_stones_x2/right/0000.pfm",
        "fsd/kitchen_1/dataset/data/left/rgb/0001.jpg",
        "fsd/kitchen_1/dataset/data/right/rgb/0001.jpg",
        "fsd/kitchen_1/dataset/data/left/disparity/0001.png",
        "holo/train/left/-LXyz_left.jpg",
        "holo/train/right/-LXyz_right.jpg",
        "holo/train/left/-Lnoright_left.jpg",
    ] {
        touch(f);
    }
    std::fs::write(
        r.join("vk/Scene01/fog/intrinsic.txt"),
        "frame cameraID K[0,0] K[1,1] K[0,2] K[1,2]\n0 0 725.0087 725.0087 620.5 187\n0 1 725.0087 725.0087 620.5 187\n",
    )
    .unwrap();
    touch("tart/abandonedfactory/Hard/P001/image_left/000003_left.png");
    touch("tart/abandonedfactory/Hard/P001/image_right/000003_right.png");
    touch("tart/abandonedfactory/Hard/P001/depth_left/000003_left_depth.npy");
    let entries = scan(r).unwrap();
    let got: Vec<(&str, &str)> = entries
        .iter()
        .map(|e| (e.key.as_str(), e.dataset.as_str()))
        .collect();
    let want = [
        ("argo/rectified_stereo_images_v1.1/train/log1/stereo_front_left_rect/stereo_front_left_rect_100", "argoverse"),
        ("argo/rectified_stereo_images_v1.1/train/log1/stereo_front_left_rect/stereo_front_left_rect_200", "argoverse"),
        ("booster/train/balanced/Bathroom/camera_00/im0", "booster"),
        ("booster/train/balanced/Bathroom/camera_00/im1", "booster"),
        ("cre/tree/0a1b_left", "crestereo"),
        ("ds/test-left-image/left-image-full-size/s/s_1", "drivingstereo"),
        ("ds/train-left-image/2018-07-11-14-48-52/2018-07-11-14-48-52_2018-07-11-14-50-08-769", "drivingstereo"),
        ("fsd/kitchen_1/dataset/data/left/rgb/0001", "fsd"),
        ("holo/train/left/-LXyz_left", "holopix50k"),
        ("in2k/train/part3/000012/left", "instereo2k"),
        ("mb21/data/artroom1/im0", "middlebury2021"),
        ("sf/monkaa/frames_cleanpass/a_rain_of_stones_x2/left/0000", "monkaa"),
        ("sintel/training/clean_left/alley_1/frame_0001", "sintel"),
        ("spring/train/0004/frame_left/frame_left_0010", "spring"),
        ("tart/abandonedfactory/Hard/P001/image_left/000003_left", "tartanair"),
        ("u4k/00003/Image0/00042", "unrealstereo4k"),
        ("vk/Scene01/fog/frames/rgb/Camera_0/rgb_00007", "vkitti2"),
    ];
    assert_eq!(got, want);
    let by = |k: &str| entries.iter().find(|e| e.key.starts_with(k)).unwrap();
    let p = |s: &str| Some(PathBuf::from(s));
    // Argoverse pairs by position: the second left image takes the second right one, and only
    // it has a disparity map (named by the left timestamp).
    let argo: Vec<&Entry> = entries
        .iter()
        .filter(|e| e.dataset == "argoverse")
        .collect();
    assert!(argo[1].right.ends_with("stereo_front_right_rect_205.jpg"));
    assert_eq!(argo[0].disp_left, None);
    assert!(argo[1]
        .disp_left
        .as_ref()
        .unwrap()
        .ends_with("disparity_200.png"));
    assert_eq!(
        by("sintel").occ_left,
        p("sintel/training/occlusions/alley_1/frame_0001.png")
    );
    assert_eq!(by("sintel").disp_format, Some(DispEncoding::SintelRgb));
    assert_eq!(by("sintel").disp_right, None);
    assert_eq!(
        (by("cre").disp_scale, by("in2k").disp_scale),
        (Some(32.0), Some(100.0))
    );
    assert_eq!(by("ds/test").disp_scale, Some(128.0), "full size: v / 128");
    assert_eq!(by("ds/train").disp_scale, Some(256.0));
    assert_eq!(by("vk").fx, Some(725.0087));
    assert_eq!(by("vk").split.as_deref(), Some("fog"));
    assert_eq!(
        by("vk").disp_right,
        p("vk/Scene01/fog/frames/depth/Camera_1/depth_00007.png")
    );
    assert_eq!(by("spring").disp_format, Some(DispEncoding::SpringDsp5));
    assert_eq!(
        by("spring").disp_right,
        p("spring/train/0004/disp1_right/disp1_right_0010.dsp5")
    );
    assert_eq!(
        by("booster").disp_right,
        p("booster/train/balanced/Bathroom/disp_02.npy")
    );
    assert_eq!(by("u4k").disp_right, p("u4k/00003/Disp1/00042.npy"));
    assert_eq!(by("tart").disp_right, None, "no right depth here");
    assert_eq!(by("fsd").disp_format, Some(DispEncoding::FsdRgb));
    assert_eq!(by("holo").disp_left, None);
    // Both-view frames for the left-right check, with their mask names.
    let pairs = common::both_view_pairs(r);
    let outs: Vec<String> = pairs
        .iter()
        .map(|p| p.out_left.to_string_lossy().into_owned())
        .collect();
    for want in [
        "cre/tree/0a1b_left_occ",
        "in2k/train/part3/000012/left_occ",
        "vk/Scene01/fog/frames/occlusion/Camera_0/occ_00007",
        "spring/train/0004/occ1_left/occ1_left_0010",
        "booster/train/balanced/Bathroom/occ_00",
        "u4k/00003/Occ0/00042",
        "mb21/data/artroom1/occ0",
        "sf/monkaa/occlusion/a_rain_of_stones_x2/left/0000",
    ] {
        assert!(outs.iter().any(|o| o == want), "{want} not in {outs:?}");
    }
    // Booster's two illuminations share one ground truth: one frame for the check.
    assert_eq!(outs.iter().filter(|o| o.contains("Bathroom")).count(), 1);
    let left_only = goat_data::dataset::left_only_frames(r).unwrap();
    let keys: Vec<&str> = left_only.iter().map(|f| f.key.as_str()).collect();
    assert!(keys.iter().any(|k| k.starts_with("sintel/")), "{keys:?}");
    assert!(keys.iter().any(|k| k.starts_with("fsd/")), "{keys:?}");
    assert_eq!(
        keys.len(),
        5,
        "sintel, fsd, two drivingstereo, one argoverse: {keys:?}"
    );
}

/// Every goat-synth layout (33: the first layouts and the 23 later ones, each in its
/// dataset's real tree) through every tool: scanned under its name, validated with no issue,
/// sharded, given masks (`goat-occgen lr` where both views have ground truth, `flip` for every
/// sample), previewed by goat-augment. Then Sintel's path: flip masks scored against Sintel's own
/// occlusion masks with `goat-eval shipped`.
#[test]
fn every_family_scans_validates_shards_previews_and_gets_masks() {
    use std::collections::{BTreeMap, BTreeSet};
    let (t, root) = common::synth_in_tempdir(2, 96, 64, 24, "all");
    let entries = scan(&root).unwrap();
    let by_dataset: BTreeMap<&str, Vec<&Entry>> =
        entries.iter().fold(BTreeMap::new(), |mut m, e| {
            m.entry(e.dataset.as_str()).or_insert_with(Vec::new).push(e);
            m
        });
    assert_eq!(by_dataset.len(), 33, "{:?}", by_dataset.keys());
    let families: BTreeSet<String> = entries
        .iter()
        .map(|e| format!("{:?}", goat_data::dataset::info(&e.dataset).unwrap().family))
        .collect();
    assert_eq!(families.len(), 23, "{families:?}");

    let o = common::run_ok(common::bin("goat-validate").arg(&root).arg("--json"));
    let report = common::stdout_json(&o);
    assert_eq!(report["samples"].as_u64(), Some(entries.len() as u64));
    assert_eq!(report["errors"].as_u64(), Some(0), "{report}");
    assert_eq!(report["warnings"].as_u64(), Some(0), "{report}");

    // Shards: one sample per entry, each dataset's samples with their ground truth.
    let shards = t.path().join("shards");
    common::run_ok(
        common::bin("goat-shards")
            .arg("write")
            .arg(&root)
            .arg("--out")
            .arg(&shards),
    );
    let index = common::read_json(&shards.join("index.json"));
    assert_eq!(index["samples"].as_u64(), Some(entries.len() as u64));

    // Left-right masks for every frame with both views' ground truth.
    let lr_out = t.path().join("lr");
    let o = common::lr(&root, &lr_out, &["--json", "--quiet"], &[]);
    assert_eq!(o.status.code(), Some(0), "{}", common::stderr(&o));
    let pairs = common::both_view_pairs(&root);
    let mut lr_datasets = BTreeSet::new();
    for p in &pairs {
        for stem in [&p.out_left, &p.out_right] {
            let f = lr_out.join(format!("{}.npy", stem.display()));
            assert!(f.is_file(), "{}", f.display());
        }
        let e = entries
            .iter()
            .find(|e| e.disp_left.as_ref() == Some(&p.left))
            .unwrap();
        lr_datasets.insert(e.dataset.clone());
    }
    // Both views in 21 layouts (the KITTI-style, ETH3D, Sintel, DrivingStereo, Argoverse, FSD,
    // Holopix50k, IRS, ApolloScape and StereoCarla ones have one view or none).
    assert_eq!(lr_datasets.len(), 21, "{lr_datasets:?}");

    // Pseudo occlusion by flipped inference for every sample (the bundled model).
    let flip_out = t.path().join("flip");
    let summary = common::flip_json(&root, &flip_out, &[], &[]);
    assert_eq!(summary["failed"].as_u64(), Some(0), "{summary}");
    for e in &entries {
        let f = flip_out.join(format!("{}.occ.npy", e.key));
        assert!(f.is_file(), "{}", f.display());
    }

    // goat-augment's preview of each dataset's first sample (GOAT's ops, the crop made to fit
    // these small frames).
    let pipeline = t.path().join("pipeline.json");
    std::fs::write(
        &pipeline,
        r#"{"ops": [{"op": "chromatic", "asymmetric_prob": 0.5}, {"op": "random_crop", "size": [48, 80]}]}"#,
    )
    .unwrap();
    let mut previewed = 0;
    for (name, es) in &by_dataset {
        let m = t.path().join(format!("{}.jsonl", name.replace('/', "_")));
        goat_data::manifest::write(&m, &[es[0].clone()]).unwrap();
        let out = t.path().join("preview").join(name.replace('/', "_"));
        let o = common::run(
            common::bin("goat-augment")
                .arg("preview")
                .arg(&root)
                .arg("--manifest")
                .arg(&m)
                .arg("--out")
                .arg(&out)
                .arg("--pipeline")
                .arg(&pipeline)
                .args(["--variants", "1"]),
        );
        assert_eq!(o.status.code(), Some(0), "{name}: {}", common::stderr(&o));
        assert!(out.join("index.html").is_file(), "{name}");
        previewed += 1;
    }
    assert_eq!(previewed, 33);

    // goat-eval through a manifest reads each family's ground truth in its entry's encoding (the
    // plumbing: the decoding itself is checked against the rendered truth in
    // tests/synth_more_layouts.rs): the ground truth as a PFM prediction scores EPE 0 on every
    // frame; read by detection, Sintel's RGB or InStereo2K's v / 100 would not.
    let m = t.path().join("all.jsonl");
    goat_data::manifest::write(&m, &entries).unwrap();
    let pred = t.path().join("pred");
    let mut with_gt = 0;
    for e in entries.iter().filter(|e| e.disp_left.is_some()) {
        let (d, _) = goat_data::read_disparity(
            &root.join(e.disp_left.as_ref().unwrap()),
            &e.read_options(Limits::default()),
        )
        .unwrap();
        let p = pred.join(format!("{}.pfm", e.key));
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, goat_data::formats::pfm::encode_disparity(&d).unwrap()).unwrap();
        with_gt += 1;
    }
    let o = common::run_ok(
        common::bin("goat-eval")
            .args(["disp", "--format", "json", "--manifest"])
            .arg(&m)
            .arg(&pred)
            .arg(&root),
    );
    let table = common::stdout_json(&o);
    let rows = table["rows"].as_array().unwrap();
    assert_eq!(
        rows.len(),
        with_gt + 1,
        "every frame with ground truth, then the pooled row"
    );
    for r in rows {
        assert_eq!(r["epe"].as_f64(), Some(0.0), "{r}");
    }

    // Sintel: flip masks scored against the shipped occlusion masks, and the same scoring of
    // the rendered truth (goat-synth's exact labels written as a prediction) is perfect.
    // `goat-eval shipped --format json EXTRA ROOT PRED`: its table.
    let shipped = |extra: &[&str], pred: &Path| {
        let mut cmd = common::bin("goat-eval");
        cmd.args(["shipped", "--format", "json"])
            .args(extra)
            .arg(&root)
            .arg(pred);
        common::stdout_json(&common::run_ok(&mut cmd))
    };
    let table = shipped(&["--with-out-of-frame"], &flip_out);
    let rows = table["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4 + 1, "4 Sintel samples and the pooled row");
    let pooled = rows.last().unwrap();
    println!("flip vs Sintel's occlusion + out-of-frame masks: {pooled}");
    // The bundled training-free model on 96x64 scenes: 0.71 precision, 0.66 recall, IoU 0.52
    // when measured; an all-visible mask would score 0, a random one about the occluded share.
    let (p, r) = (
        pooled["precision"].as_f64().unwrap(),
        pooled["recall"].as_f64().unwrap(),
    );
    assert!(p > 0.5 && r > 0.5, "{pooled}");
    let exact = t.path().join("exact");
    for e in by_dataset["goat-synth/sintel"].iter() {
        let occ = goat_data::formats::read_occlusion_mask(
            &root.join(e.occ_left.as_ref().unwrap()),
            &Limits::default(),
        )
        .unwrap()
        .occluded;
        let oof = goat_data::dataset::out_of_frame_mask(e).unwrap();
        let oof = goat_data::formats::read_occlusion_mask(&root.join(oof), &Limits::default())
            .unwrap()
            .occluded;
        let both: Vec<bool> = occ
            .data()
            .iter()
            .zip(oof.data())
            .map(|(a, b)| *a || *b)
            .collect();
        let m = goat_data::Mask::new(occ.width(), occ.height(), both).unwrap();
        let p = exact.join(format!("{}.occ.npy", e.key));
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, goat_data::formats::npy::encode_mask(&m).unwrap()).unwrap();
    }
    let perfect = shipped(&["--with-out-of-frame"], &exact);
    assert_eq!(
        perfect["rows"].as_array().unwrap().last().unwrap()["iou-occ"],
        1.0
    );
    // Without the out-of-frame union the exact masks over-predict: precision below 1.
    let occ_only = shipped(&[], &exact);
    let p = occ_only["rows"].as_array().unwrap().last().unwrap()["precision"].as_f64();
    assert!(p.unwrap() < 1.0, "{occ_only}");
    // A missing prediction is reported and the run exits 1.
    std::fs::remove_dir_all(exact.join("sintel/training/final_left")).unwrap();
    let o = common::run(
        common::bin("goat-eval")
            .arg("shipped")
            .arg(&root)
            .arg(&exact),
    );
    assert_eq!(o.status.code(), Some(1), "{}", common::stderr(&o));
    assert!(
        common::stderr(&o).contains("final_left"),
        "{}",
        common::stderr(&o)
    );
}

/// Spring's `.dsp5` as Spring's own tools write it (h5py: dataset `disparity`, gzip level 5 in
/// chunks, NaN = no ground truth; float32 and float64), read by goat-data's pure-Rust HDF5
/// decoder at the stored size and at the image's (`[::2, ::2]`), value for value.
#[test]
fn spring_dsp5_written_by_h5py_reads_exactly() {
    let script = r#"
import sys, h5py, numpy as np
h, w = 6, 10
d = (np.arange(h * w, dtype=np.float64).reshape(h, w) * 0.37 + 1.5)
d[1, 3] = np.nan
for dtype in ("float32", "float64"):
    with h5py.File(f"{sys.argv[1]}/disp1_left_0001_{dtype}.dsp5", "w") as f:
        f.create_dataset("disparity", data=d.astype(dtype), compression="gzip", compression_opts=5, chunks=(3, 4))
"#;
    let Some(t) = common::python_wrote("h5py, numpy", script) else {
        return;
    };
    let mut checked = 0;
    for dtype in ["float32", "float64"] {
        let p = t.path().join(format!("disp1_left_0001_{dtype}.dsp5"));
        let (full, fmt) = formats::read_disparity(
            &p,
            &ReadOptions {
                format: Some(DisparityFormat::Hdf5),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(fmt, DisparityFormat::Hdf5);
        assert_eq!((full.width(), full.height()), (10, 6));
        for y in 0..6 {
            for x in 0..10 {
                let want = ((y * 10 + x) as f64 * 0.37 + 1.5) as f32;
                if (x, y) == (3, 1) {
                    assert_eq!(full.valid(x, y), None, "NaN is no ground truth");
                } else {
                    assert_eq!(full.valid(x, y), Some(want), "{dtype} ({x}, {y})");
                }
            }
        }
        // By its extension, a .dsp5 is Spring's: read at half the stored size.
        let (half, fmt) = formats::read_disparity(&p, &ReadOptions::default()).unwrap();
        assert_eq!(fmt, DisparityFormat::SpringDsp5);
        assert_eq!((half.width(), half.height()), (5, 3));
        assert_eq!(half.get(2, 1), full.get(4, 2));
        checked += 1;
    }
    assert_eq!(checked, 2);
}
