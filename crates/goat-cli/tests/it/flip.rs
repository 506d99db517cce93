//! goat-occgen flip: the pipeline's geometry with an exact stand-in model, and the command end to
//! end with the bundled model (determinism, resume, bad frames, clear errors).

use crate::common;

use common::{
    files, flip, flip_json, lr, manifest_scan, stderr, sum_of, synth_in_tempdir, write_text,
    ALL_LAYOUTS,
};
use tempfile::TempDir;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use goat_data::batch::NoProgress;
use goat_data::model::{Prediction, StereoModel};
use goat_data::occgen::flip::{flip_image, flip_map, run_flip, Fill, FlipOptions, ImagePair};
use goat_data::occgen::OutputFormats;
use goat_data::{formats, Convention, DisparityMap, ReadOptions};

/// A temporary directory with `count` goat-synth scenes of `width` x `height` (all three
/// layouts) in `ds`.
fn dataset(count: u32, width: u32, height: u32) -> (TempDir, PathBuf) {
    synth_in_tempdir(count, width, height, 40, ALL_LAYOUTS)
}

/// Knows the exact answer for the images it was built with.
struct Oracle {
    answers: Vec<(image::RgbImage, DisparityMap)>,
}

impl StereoModel for Oracle {
    fn predict(
        &self,
        left: &image::RgbImage,
        _: &image::RgbImage,
    ) -> goat_data::Result<Prediction> {
        let d = self
            .answers
            .iter()
            .find(|(i, _)| i == left)
            .map(|(_, d)| d.clone())
            .expect("an input the oracle knows");
        Ok(Prediction {
            disparity: d,
            occlusion: None,
        })
    }
    fn has_occlusion(&self) -> bool {
        false
    }
    fn describe(&self) -> serde_json::Value {
        serde_json::json!({"spec": "oracle"})
    }
}

fn read_mask(p: &Path) -> goat_data::Mask {
    formats::npy::decode_mask(&std::fs::read(p).unwrap(), &Default::default()).unwrap()
}

/// Feeding the exact disparities of goat-synth scenes through the whole pipeline (files in,
/// files out) yields exactly the masks of `goat-occgen lr` on the same scenes.
#[test]
fn exact_disparities_through_the_pipeline_give_the_lr_masks() {
    let (tmp, ds) = dataset(3, 200, 120);
    let root = ds.join("middlebury");
    let entries = goat_data::dataset::scan(&root).unwrap();
    assert_eq!(entries.len(), 3);
    let mut answers = Vec::new();
    for e in &entries {
        let img = |p: &PathBuf| {
            formats::read_image(&root.join(p), &Default::default())
                .unwrap()
                .to_rgb8()
        };
        let disp = |p: &Option<PathBuf>| {
            formats::read_disparity(&root.join(p.as_ref().unwrap()), &ReadOptions::default())
                .unwrap()
                .0
        };
        answers.push((img(&e.left), disp(&e.disp_left)));
        answers.push((flip_image(&img(&e.right)), flip_map(&disp(&e.disp_right))));
    }
    let oracle = Oracle { answers };
    let pairs = ImagePair::from_manifest(&entries);
    for conv in [Convention::Middlebury, Convention::Sttr] {
        let out = tmp.path().join(format!("flip-{}", conv.name()));
        let opts = FlipOptions {
            check: conv.check(),
            convention: conv.name().into(),
            outputs: OutputFormats::default(),
            disparity: goat_data::DisparityFormat::Pfm,
            fill: Fill::None,
            max_lr_error: None,
            share: Default::default(),
            overwrite: false,
            allow_outside_root: false,
            limits: Default::default(),
        };
        let report = run_flip(&oracle, "oracle", &root, &out, &pairs, &opts, &NoProgress).unwrap();
        assert_eq!(
            (report.written, report.counts.failed),
            (3, 0),
            "{:?}",
            report.errors
        );
        // The same frames through goat-occgen lr.
        let lr_out = tmp.path().join(format!("lr-{}", conv.name()));
        let o = lr(&root, &lr_out, &["--convention", conv.name(), "-q"], &[]);
        assert_eq!(o.status.code(), Some(0));
        let lr_pairs = common::both_view_pairs(&root);
        let mut occluded = 0;
        for (p, q) in pairs.iter().zip(&lr_pairs) {
            let (sl, sr) = p.out_stems();
            for (flip_stem, lr_stem) in [(sl, &q.out_left), (sr, &q.out_right)] {
                let a = read_mask(&out.join(format!("{}.occ.npy", flip_stem.display())));
                let b = read_mask(&lr_out.join(format!("{}.npy", lr_stem.display())));
                assert_eq!(a, b, "{}", flip_stem.display());
                occluded += a.count();
            }
            // With no fill the pseudo disparity is the exact disparity.
            let (d, _) = formats::read_disparity(
                &out.join(format!("{}.disp.pfm", p.out_stems().0.display())),
                &ReadOptions::default(),
            )
            .unwrap();
            let (g, _) = formats::read_disparity(
                &root.join(p.gt.as_ref().unwrap()),
                &ReadOptions::default(),
            )
            .unwrap();
            assert_eq!(d, g);
        }
        assert!(occluded > 1000, "{occluded} occluded pixels compared");
        // Ground truth is present: agreement is perfect.
        assert_eq!(report.agreement.len(), 3);
        assert!(report
            .agreement
            .iter()
            .all(|a| a.bad3 == 0.0 && a.epe == 0.0));
    }
}

/// The outputs below `dir`: files with an extension, but no journal, summary or list.
fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    files(dir, |p| {
        !p.to_string_lossy().contains(".goat-occgen")
            && p.extension().is_some_and(|x| x != "json" && x != "list")
    })
}

/// The bundled model end to end: outputs for both views, agreement with KITTI-style ground
/// truth, byte-identical outputs at 1 and 2 threads, and a rerun that resumes.
#[test]
fn bundled_model_end_to_end_is_deterministic_and_resumes() {
    let (tmp, ds) = dataset(2, 256, 128);
    let kitti = ds.join("kitti");
    let out1 = tmp.path().join("a/out");
    let report = flip_json(&kitti, &out1, &[], &[("RAYON_NUM_THREADS", "1")]);
    assert_eq!(report["written"], 2);
    assert_eq!(report["model"]["spec_source"], "metadata");
    assert_eq!(report["agreement"].as_array().unwrap().len(), 2);
    let bad3 = report["agreement_bad3"].as_f64().unwrap();
    // goat-synth scenes are richly textured: the matcher must get almost everything right.
    assert!(bad3 < 10.0, "bad-3 {bad3}");
    for f in [
        "training/image_2/000000_10.disp.pfm",
        "training/image_3/000000_10.disp.pfm",
        "training/image_2/000000_10.occ.npy",
        "training/image_3/000000_10.occ.png",
        "training/image_2/000001_10.model_occ.npy",
        "training/image_2/000000_10.lr_error.npy",
        "training/image_3/000000_10.lr_error.npy",
        "goat-occgen-flip.list",
    ] {
        assert!(out1.join(f).is_file(), "{f}");
    }
    // Each pseudo label's confidence: below the check's 1 px exactly where the mask says
    // visible (Middlebury preset: an undefined disagreement is occluded or out of view).
    let err = formats::npy::decode_disparity(
        &std::fs::read(out1.join("training/image_2/000000_10.lr_error.npy")).unwrap(),
        &Default::default(),
    )
    .unwrap();
    let occ = read_mask(&out1.join("training/image_2/000000_10.occ.npy"));
    assert_eq!(err.data().len(), occ.data().len());
    let mut defined = 0;
    for (e, o) in err.data().iter().zip(occ.data()) {
        if e.is_finite() {
            defined += 1;
            assert_eq!(*o, *e >= 1.0, "lr_error {e} vs occluded {o}");
        } else {
            assert!(*o, "an undefined disagreement is never visible");
        }
    }
    assert!(defined > err.data().len() / 2, "{defined} defined");
    let list = std::fs::read_to_string(out1.join("goat-occgen-flip.list")).unwrap();
    assert_eq!(list.lines().count(), 2);
    assert!(
        list.starts_with("training/image_2/000000_10.png training/image_3/000000_10.png "),
        "{list}"
    );

    let out2 = tmp.path().join("b/out");
    flip_json(&kitti, &out2, &[], &[("RAYON_NUM_THREADS", "2")]);
    let (a, b) = (tree(&out1), tree(&out2));
    assert!(a.len() >= 12, "{} files", a.len());
    let names = |t: &BTreeMap<PathBuf, Vec<u8>>| t.keys().cloned().collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b));
    for ((p, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x == y,
            "{}: 1 and 2 threads give different bytes",
            p.display()
        );
    }

    let list2 = std::fs::read_to_string(out2.join("goat-occgen-flip.list")).unwrap();
    assert_eq!(list.replace("/a/out/", "/b/out/"), list2);

    // Rerun: everything is already done.
    let again = flip_json(&kitti, &out1, &[], &[]);
    assert_eq!(
        (again["written"].as_u64(), again["skipped"].as_u64()),
        (Some(0), Some(2))
    );
    assert!(tree(&out1) == a, "a rerun changed no file");

    // --max-lr-error: a pseudo-disparity pixel is kept exactly where its lr_error is at most
    // the bound; the masks are those of the run without it.
    let out3 = tmp.path().join("c/out");
    let r3 = flip_json(&kitti, &out3, &["--max-lr-error", "0.5"], &[]);
    assert_eq!(r3["max_lr_error"].as_f64(), Some(0.5));
    assert_ne!(r3["params_hash"], report["params_hash"]);
    let (kept, _) = formats::read_disparity(
        &out3.join("training/image_2/000000_10.disp.pfm"),
        &ReadOptions::default(),
    )
    .unwrap();
    let (full, _) = formats::read_disparity(
        &out1.join("training/image_2/000000_10.disp.pfm"),
        &ReadOptions::default(),
    )
    .unwrap();
    let (mut dropped, mut same) = (0, 0);
    for ((k, f), e) in kept.data().iter().zip(full.data()).zip(err.data()) {
        if *e <= 0.5 {
            assert_eq!(k.to_bits(), f.to_bits(), "kept pixel changed");
            same += 1;
        } else {
            assert!(!k.is_finite(), "lr_error {e}: pixel {k} should be dropped");
            dropped += 1;
        }
    }
    assert!(same > 0 && dropped > 0, "{same} kept, {dropped} dropped");
    assert_eq!(
        std::fs::read(out3.join("training/image_2/000000_10.occ.npy")).unwrap(),
        std::fs::read(out1.join("training/image_2/000000_10.occ.npy")).unwrap()
    );
    assert!(!report.as_object().unwrap().contains_key("max_lr_error"));

    // goat-eval stratifies the pseudo disparity's error by its lr_error: deciles of the
    // ground-truth pixels of both frames (flip's output directory matched to the ground truth's
    // as it is), their counts adding up to the frames' scored pixels.
    let o = common::bin("goat-eval")
        .args(["disp", "--by-lr-error", "--format", "json"])
        .arg(out1.join("training/image_2"))
        .arg(kitti.join("training/disp_occ_0"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", common::stderr(&o));
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let pixels = sum_of(&rows["rows"], "pixels");
    let rows = rows["rows"].as_array().unwrap();
    assert!(rows.len() >= 3, "{rows:?}");
    let scored = sum_of(&report["agreement"], "pixels");
    assert_eq!(report["agreement"].as_array().unwrap().len(), 2);
    assert_eq!(pixels, scored, "{rows:?}");
    let first = &rows[0];
    // Rows tile the lr_error axis: each starts where the one before it ended.
    for pair in rows.windows(2).filter(|p| p[1]["name"] != "undefined") {
        assert_eq!(pair[0]["lr_error_to"], pair[1]["lr_error_from"], "{rows:?}");
    }
    // The most confident tenth is more accurate than the least confident defined one.
    let last_defined = rows
        .iter()
        .rev()
        .find(|r| r["name"] != "undefined")
        .unwrap();
    assert!(
        first["epe"].as_f64().unwrap() < last_defined["epe"].as_f64().unwrap(),
        "{rows:?}"
    );
    // A prediction not named as flip names it is refused for what it is.
    let plain = tmp.path().join("plain.pfm");
    std::fs::copy(out1.join("training/image_2/000000_10.disp.pfm"), &plain).unwrap();
    let o = common::bin("goat-eval")
        .args(["disp", "--by-lr-error"])
        .arg(&plain)
        .arg(kitti.join("training/disp_occ_0/000000_10.png"))
        .output()
        .unwrap();
    assert_ne!(o.status.code(), Some(0));
    assert!(
        common::stderr(&o).contains("STEM.lr_error.npy"),
        "{}",
        common::stderr(&o)
    );
    // And it takes no region: its rows are not the benchmark's.
    let o = common::bin("goat-eval")
        .args([
            "disp",
            "--by-lr-error",
            "--region",
            "x.png",
            "a.pfm",
            "b.pfm",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", common::stderr(&o));

    // --model NAME: a bare name that is also a file here is ambiguous, and refused.
    let here = tmp.path().join("here");
    std::fs::create_dir_all(&here).unwrap();
    std::fs::write(here.join("goat-matcher"), b"not a model").unwrap();
    let o = common::bin("goat-occgen")
        .current_dir(&here)
        .args(["flip", "--model", "goat-matcher", "--out", "o"])
        .arg(&kitti)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", common::stderr(&o));
    common::assert_contains(&common::stderr(&o), "both a model name and a file");
    assert!(!here.join("o").exists(), "nothing written");
}

#[test]
fn a_bad_frame_is_reported_and_the_others_go_on() {
    let (tmp, ds) = dataset(1, 128, 96);
    let root = ds.join("kitti/training");
    let bad = root.join("image_2/broken.png");
    let good = std::fs::read(root.join("image_2/000000_10.png")).unwrap();
    std::fs::write(&bad, &good[..good.len() / 2]).unwrap();
    // Its own right image: two frames sharing one would write the same outputs, which is
    // refused before anything runs.
    std::fs::copy(
        root.join("image_3/000000_10.png"),
        root.join("image_3/broken.png"),
    )
    .unwrap();
    let list = write_text(tmp.path(), "pairs.txt", "image_2/broken.png image_3/broken.png\nimage_2/000000_10.png image_3/000000_10.png disp_occ_0/000000_10.png\n");
    let out = tmp.path().join("out");
    let o = flip(&root, &out, &["--pairs", list.to_str().unwrap()], &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("broken.png"), "{}", stderr(&o));
    assert!(out.join("image_2/000000_10.occ.npy").is_file());
    assert!(!out.join("image_2/broken.occ.npy").exists());
}

#[test]
fn mismatched_specs_and_missing_runtimes_are_clear_errors() {
    let (tmp, ds) = dataset(1, 128, 96);
    let kitti = ds.join("kitti");
    let out = tmp.path().join("out");
    // HITNet's spec feeds one 6-channel input; the bundled model has two.
    let o = flip(&kitti, &out, &["--spec", "hitnet"], &[]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("the spec feeds 1 input(s) but the model has 2: #0 `left`"),
        "{e}"
    );
    // An output the model does not have.
    let spec = tmp.path().join("spec.json");
    std::fs::write(
        &spec,
        r#"{"inputs":{"kind":"pair","left":"left","right":"right"},"disparity":{"output":"flow"}}"#,
    )
    .unwrap();
    let o = flip(&kitti, &out, &["--spec", spec.to_str().unwrap()], &[]);
    let e = stderr(&o);
    assert!(
        e.contains("the spec's output `flow` is not in the model; the model has #0 `disparity`"),
        "{e}"
    );
    // No runtime library where the user pointed.
    let o = flip(
        &kitti,
        &out,
        &["--ort-lib", "/nonexistent/libonnxruntime.so"],
        &[],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("tools/setup_ort.sh"), "{}", stderr(&o));
    // The CPU wheel has no CUDA provider: an error, never a silent fall-back.
    let o = flip(&kitti, &out, &["--provider", "cuda"], &[]);
    if o.status.code() != Some(0) {
        assert!(stderr(&o).contains("onnxruntime-gpu"), "{}", stderr(&o));
    }
}

/// The bundled model fed through a resizing spec: the image is halved for the model and the
/// disparity rescaled by the width ratio on the way back, so agreement with the ground truth
/// stays good (without the rescale every disparity would be half its value). The metadata spec
/// is the built-in `goat-matcher` spec.
#[test]
fn resizing_specs_rescale_disparity_and_metadata_matches_the_builtin_spec() {
    let (tmp, ds) = dataset(1, 320, 192);
    let kitti = ds.join("kitti");
    let spec = tmp.path().join("half.json");
    std::fs::write(
        &spec,
        r#"{"inputs":{"kind":"pair","left":"left","right":"right"},"range":"0-255",
            "size":{"policy":"resize","fixed":[96,160]},"disparity":{"output":"disparity"}}"#,
    )
    .unwrap();
    let full = flip_json(&kitti, &tmp.path().join("full"), &[], &[]);
    let half = flip_json(
        &kitti,
        &tmp.path().join("half"),
        &["--spec", spec.to_str().unwrap()],
        &[],
    );
    let builtin = goat_data::model::ModelSpec::builtin("goat-matcher").unwrap();
    assert_eq!(
        full["model"]["spec"],
        serde_json::to_value(&builtin).unwrap()
    );
    assert_eq!(half["model"]["spec_source"], "given");
    let (f, h) = (
        full["agreement_bad3"].as_f64().unwrap(),
        half["agreement_bad3"].as_f64().unwrap(),
    );
    let epe = half["agreement_epe"].as_f64().unwrap();
    eprintln!("bad-3 full size {f:.2} %, half size {h:.2} % (EPE {epe:.2} px)");
    assert!(
        h < 30.0 && epe < 4.0,
        "half-size run: bad-3 {h:.2} %, EPE {epe:.2}"
    );
    // The half-size spec has no occlusion output: no model_occ file.
    assert!(!tmp
        .path()
        .join("half/training/image_2/000000_10.model_occ.npy")
        .exists());
    assert!(tmp
        .path()
        .join("full/training/image_2/000000_10.model_occ.npy")
        .exists());
}

/// KITTI 2012's layout (`colored_0`, `colored_1`, `disp_occ`) is found by scanning, and a
/// goat-manifest manifest drives the same run.
#[test]
fn kitti2012_layout_and_manifest_inputs() {
    let (tmp, ds) = dataset(1, 160, 96);
    let k15 = ds.join("kitti/training");
    let k12 = tmp.path().join("kitti2012/training");
    for (from, to) in [
        ("image_2", "colored_0"),
        ("image_3", "colored_1"),
        ("disp_occ_0", "disp_occ"),
    ] {
        std::fs::create_dir_all(k12.join(to)).unwrap();
        std::fs::copy(
            k15.join(from).join("000000_10.png"),
            k12.join(to).join("000000_10.png"),
        )
        .unwrap();
    }
    let root = tmp.path().join("kitti2012");
    let out = tmp.path().join("out12");
    let r = flip_json(&root, &out, &[], &[]);
    assert_eq!(r["written"], 1);
    assert_eq!(
        r["agreement"].as_array().unwrap().len(),
        1,
        "disp_occ is scored"
    );
    assert!(out.join("training/colored_1/000000_10.occ.npy").is_file());

    let manifest = tmp.path().join("m.jsonl");
    let m = manifest_scan(&root, &manifest, &[]);
    assert_eq!(m.status.code(), Some(0));
    let out_m = tmp.path().join("outm");
    flip_json(
        &root,
        &out_m,
        &["--manifest", manifest.to_str().unwrap()],
        &[],
    );
    let a = std::fs::read(out.join("training/colored_0/000000_10.occ.npy")).unwrap();
    let b = std::fs::read(out_m.join("training/colored_0/000000_10.occ.npy")).unwrap();
    assert!(a == b, "scan and manifest give the same mask");
}

/// A PNG that declares `width` x `height` RGB and holds almost nothing.
fn huge_png(width: u32, height: u32) -> Vec<u8> {
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = width.to_be_bytes().to_vec();
    ihdr.extend(height.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]);
    common::png_chunk(&mut png, b"IHDR", &ihdr);
    common::png_chunk(&mut png, b"IDAT", &[0x78, 0x9c, 0x03, 0, 0, 0, 0, 1]);
    common::png_chunk(&mut png, b"IEND", &[]);
    png
}

/// Issue "Hardening, round 2", 5 and 7: what flip allocates is bounded before it allocates (a
/// pair declaring 18000x18000 is refused from its headers, not decoded into 15 GB of tensors;
/// --sessions and --threads beyond the memory limits are refused at the start), and a spec
/// that contradicts the model's own metadata (`--spec raft-stereo` on the bundled model, which
/// would negate every disparity) is refused at the start instead of writing garbage.
#[test]
fn flip_bounds_what_it_allocates_and_refuses_contradicting_specs() {
    let (tmp, ds) = dataset(1, 128, 96);
    let root = ds.join("kitti/training");
    for side in ["image_2", "image_3"] {
        std::fs::write(root.join(side).join("huge.png"), huge_png(18000, 18000)).unwrap();
    }
    let pairs = "image_2/huge.png image_3/huge.png\nimage_2/000000_10.png image_3/000000_10.png\n";
    let list = write_text(tmp.path(), "pairs.txt", pairs);
    let out = tmp.path().join("out");
    let o = flip(&root, &out, &["--pairs", list.to_str().unwrap()], &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("huge.png") && e.contains("18000x18000x12 f32 model inputs"),
        "{e}"
    );
    assert!(out.join("image_2/000000_10.occ.npy").is_file());
    for (flag, value, bound) in [
        ("--sessions", "100000", "at most"),
        ("--threads", "1000000", "at most"),
    ] {
        let o = flip(&root, &tmp.path().join("o2"), &[flag, value], &[]);
        assert_eq!(o.status.code(), Some(2), "{flag}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(e.contains(&format!("{flag} ")) && e.contains(bound), "{e}");
    }
    let o = flip(
        &ds.join("kitti"),
        &tmp.path().join("o3"),
        &["--spec", "raft-stereo"],
        &[],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("--spec raft-stereo contradicts the model's own metadata spec goat-matcher in disparity"), "{e}");
    assert!(!tmp
        .path()
        .join("o3/training/image_2/000000_10.occ.npy")
        .exists());
}
