//! goat-validate on a corpus of deliberately broken datasets: exactly the planted problems are
//! reported, and nothing else; clean goat-synth data and the real samples pass.

use crate::common;

use std::collections::BTreeSet;
use std::path::Path;

use common::{bin, lr, run, shared_data, stdout_json, synth, ALL_LAYOUTS};
use goat_data::formats::{kitti, pfm};
use goat_data::manifest::{self, Entry};
use goat_data::validate::{validate, Severity, ValidateOptions};
use goat_data::{read_disparity, write_disparity, DisparityMap, ReadOptions};

fn dataset(dir: &Path) {
    synth(dir, 6, 160, 96, 40, ALL_LAYOUTS);
}

fn disp(p: &Path) -> DisparityMap {
    read_disparity(p, &ReadOptions::default()).unwrap().0
}

fn found(report: &goat_data::validate::Report) -> BTreeSet<(String, String)> {
    report
        .issues
        .iter()
        .map(|i| {
            (
                i.kind.to_string(),
                i.key.clone().unwrap_or_else(|| "-".into()),
            )
        })
        .collect()
}

fn set(v: &[(&str, &str)]) -> BTreeSet<(String, String)> {
    v.iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}

#[test]
fn clean_synthetic_data_passes() {
    let tmp = tempfile::tempdir().unwrap();
    dataset(tmp.path());
    let entries = goat_data::dataset::scan(tmp.path()).unwrap();
    assert_eq!(entries.len(), 18, "6 scenes in 3 layouts");
    let r = validate(tmp.path(), &entries, &ValidateOptions::default());
    assert!(r.issues.is_empty(), "{:#?}", r.issues);
    assert_eq!(r.files, 6 * 4 + 6 * 3 + 6 * 6);
}

#[test]
fn reports_exactly_the_planted_problems() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    dataset(root);
    let sf = |i: usize, side: &str| {
        root.join(format!(
            "sceneflow/disparity/TRAIN/A/0000/{side}/{i:04}.pfm"
        ))
    };
    let sf_key = |i: usize| format!("sceneflow/frames_cleanpass/TRAIN/A/0000/left/{i:04}");
    let mb = |i: usize, f: &str| root.join(format!("middlebury/training/Synth{i:04}/{f}"));
    let mb_key = |i: usize| format!("middlebury/training/Synth{i:04}/im0");
    let kt = |i: usize| root.join(format!("kitti/training/disp_occ_0/{i:06}_10.png"));
    let kt_key = |i: usize| format!("kitti/training/image_2/{i:06}_10");

    // 1. A missing file.
    std::fs::remove_file(sf(0, "right")).unwrap();
    // 2. A truncated PFM.
    let b = std::fs::read(sf(1, "left")).unwrap();
    std::fs::write(sf(1, "left"), &b[..b.len() - 1000]).unwrap();
    // 3. All disparities negative (the SceneFlow "subset" convention).
    let d = disp(&sf(2, "left"));
    let neg =
        DisparityMap::new(d.width(), d.height(), d.data().iter().map(|v| -v).collect()).unwrap();
    std::fs::write(sf(2, "left"), pfm::encode_disparity(&neg).unwrap()).unwrap();
    // 4. A disparity beyond the image width.
    let mut d = disp(&sf(3, "left"));
    d.set(10, 10, 500.0);
    std::fs::write(sf(3, "left"), pfm::encode_disparity(&d).unwrap()).unwrap();
    // 5. A pixel without ground truth in a dense dataset.
    let mut d = disp(&sf(4, "right"));
    d.set(3, 3, f32::INFINITY);
    std::fs::write(sf(4, "right"), pfm::encode_disparity(&d).unwrap()).unwrap();
    // 6. Left and right images of different sizes.
    let small = image::RgbImage::new(80, 96);
    small.save(mb(0, "im1.png")).unwrap();
    // 7. A disparity map of another size than its image.
    write_disparity(
        &mb(1, "disp0GT.pfm"),
        &DisparityMap::filled(160, 48, 5.0),
        &Default::default(),
    )
    .unwrap();
    // 8. An unreadable image.
    std::fs::write(mb(2, "im0.png"), b"not a png at all").unwrap();
    // 9. KITTI ground truth as an 8-bit PNG.
    image::GrayImage::new(160, 96).save(kt(0)).unwrap();
    // 10. KITTI ground truth dense (implausible for LiDAR).
    std::fs::write(
        kt(1),
        kitti::encode(&DisparityMap::filled(160, 96, 12.0), kitti::Overflow::Error).unwrap(),
    )
    .unwrap();
    // 11. KITTI ground truth without the ×256 (values stored as pixels).
    let d = disp(&kt(2));
    let raw: Vec<f32> = d
        .data()
        .iter()
        .map(|v| {
            if v.is_finite() {
                (v.round().max(1.0)) / 256.0
            } else {
                *v
            }
        })
        .collect();
    let shrunk = DisparityMap::new(d.width(), d.height(), raw).unwrap();
    std::fs::write(
        kt(2),
        kitti::encode(&shrunk, kitti::Overflow::Error).unwrap(),
    )
    .unwrap();

    let entries = goat_data::dataset::scan(root).unwrap();
    let r = validate(root, &entries, &ValidateOptions::default());
    println!("{}", r.render_text());
    let want = set(&[
        ("missing-file", &sf_key(0)),
        ("pfm-length", &sf_key(1)),
        ("all-negative", &sf_key(2)),
        ("beyond-width", &sf_key(3)),
        ("non-finite", &sf_key(4)),
        ("image-size-mismatch", &mb_key(0)),
        ("disparity-size", &mb_key(1)),
        ("unreadable", &mb_key(2)),
        ("kitti-bit-depth", &kt_key(0)),
        ("kitti-density", &kt_key(1)),
        ("kitti-scale", &kt_key(2)),
    ]);
    assert_eq!(found(&r), want);
    assert_eq!(
        r.issues.len(),
        want.len(),
        "one issue per planted problem: {:#?}",
        r.issues
    );
    let trunc = r.issues.iter().find(|i| i.kind == "pfm-length").unwrap();
    assert!(
        trunc.message.contains("must be 61440 bytes, got 60440"),
        "{}",
        trunc.message
    );
    assert_eq!(r.errors, 6);
    assert_eq!(r.warnings, 5);

    // Manifest-level problems: a duplicated line, a public split's count, and occlusion masks
    // that disagree with their disparities (recomputed with the recorded convention).
    let occ = root.join("occ");
    let out = lr(
        root,
        &occ,
        &[
            "--layout",
            "middlebury",
            "--convention",
            "sttr",
            "--format",
            "npy",
        ],
        &[],
    );
    // Synth0001's planted size mismatch fails that frame (exit 1); the others are written.
    assert_eq!(out.status.code(), Some(1));
    assert!(occ.join("middlebury/training/Synth0005/occ1.npy").is_file());
    let mut m: Vec<Entry> = entries
        .iter()
        .filter(|e| e.key.contains("Synth0004") || e.key.contains("Synth0005"))
        .cloned()
        .collect();
    for e in &mut m {
        let dir = Path::new(&e.key).parent().unwrap().to_path_buf();
        e.occ_left = Some(Path::new("occ").join(&dir).join("occ0.npy"));
        e.occ_right = Some(Path::new("occ").join(&dir).join("occ1.npy"));
        e.occ_convention = Some(goat_data::Convention::Sttr);
        e.dataset = "middeval3".into();
        e.split = Some("trainingQ".into());
    }
    // Corrupt one mask: flip its first pixel.
    let p = root.join(m[1].occ_left.as_ref().unwrap());
    let mut mask =
        goat_data::formats::npy::decode_mask(&std::fs::read(&p).unwrap(), &Default::default())
            .unwrap()
            .data()
            .to_vec();
    mask[0] = !mask[0];
    let mask = goat_data::Mask::new(160, 96, mask).unwrap();
    std::fs::write(&p, goat_data::formats::npy::encode_mask(&mask).unwrap()).unwrap();
    m.push(m[0].clone());
    let path = root.join("m.jsonl");
    manifest::write(&path, &m).unwrap();
    let r = validate(
        root,
        &manifest::read(&path).unwrap(),
        &ValidateOptions::default(),
    );
    println!("{}", r.render_text());
    let key4 = "middlebury/training/Synth0004/im0".to_string();
    let key5 = "middlebury/training/Synth0005/im0".to_string();
    assert_eq!(
        found(&r),
        set(&[
            ("occlusion-mismatch", &key5),
            ("duplicate-key", &key4),
            ("count", "-")
        ])
    );
    let mis = r
        .issues
        .iter()
        .find(|i| i.kind == "occlusion-mismatch")
        .unwrap();
    assert!(
        mis.message
            .starts_with("1 pixels disagree with the sttr check"),
        "{}",
        mis.message
    );
    assert!(r
        .issues
        .iter()
        .any(|i| i.message == "middeval3 trainingQ has 3 samples; the public split has 15"));

    // The CLI: exit codes follow --fail-on; JSON and JUnit reports.
    let v = |extra: &[&str]| {
        run(bin("goat-validate")
            .arg(root)
            .args(["--manifest", path.to_str().unwrap()])
            .args(extra))
    };
    let junit = root.join("junit.xml");
    let out = v(&["--json", "--junit", junit.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let doc = stdout_json(&out);
    assert_eq!(doc["errors"], 2);
    assert_eq!(doc["warnings"], 1);
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert_eq!(xml.matches("<testcase ").count(), 3 + 1);
    // Both copies of the duplicated key fail, and the sample with the bad mask; the count
    // warning stays in the dataset case's output.
    assert_eq!(xml.matches("<failure ").count(), 3, "{xml}");
    assert!(xml.contains("tests=\"4\" failures=\"3\""), "{xml}");
    assert!(xml.contains("<system-out>[count]"), "{xml}");
    // Warnings alone pass unless --fail-on warning.
    let only_count: Vec<Entry> = m[..1].to_vec();
    manifest::write(&path, &only_count).unwrap();
    assert_eq!(v(&[]).status.code(), Some(0));
    assert_eq!(v(&["--fail-on", "warning"]).status.code(), Some(1));
    assert_eq!(
        v(&["--no-counts", "--fail-on", "warning"]).status.code(),
        Some(0)
    );
    let _ = Severity::Error;
}

/// Every sample the scanner finds in the shared data validates clean, whatever folders it holds
/// (counts against the public splits aside: these are samples of them). Expectations from the
/// data: every dataset found is a known one, and at least the datasets and files the shared data
/// has always had are there.
#[test]
fn real_samples_pass() {
    let Some(root) = shared_data() else { return };
    let entries = goat_data::dataset::scan(&root).unwrap();
    let datasets: BTreeSet<&str> = entries.iter().map(|e| e.dataset.as_str()).collect();
    for d in &datasets {
        assert!(goat_data::dataset::info(d).is_some(), "unknown dataset {d}");
    }
    for d in [
        "eth3d",
        "kitti2015",
        "middlebury2001",
        "middlebury2014",
        "sceneflow",
    ] {
        assert!(datasets.contains(d), "{d} missing from {datasets:?}");
    }
    let opts = ValidateOptions {
        check_counts: false,
        ..Default::default()
    };
    let r = validate(&root, &entries, &opts);
    println!("{}", r.render_text());
    assert!(r.issues.is_empty(), "{:#?}", r.issues);
    println!(
        "checked {} samples, {} files of {datasets:?}",
        r.samples, r.files
    );
    assert_eq!(r.samples, entries.len());
    assert!(
        r.samples >= 7 && r.files >= 27,
        "{} samples, {} files",
        r.samples,
        r.files
    );
}
