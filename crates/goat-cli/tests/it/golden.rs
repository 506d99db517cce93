//! Every tool's outputs, byte for byte, against those recorded at the commit a refactoring
//! started from: `tools/golden_outputs.sh` runs the tools on goat-synth's layouts and on named
//! real samples and prints the SHA-256 of each output; `tests/golden/outputs.sha256` is its
//! output at 5ebd5be, before the workspace move (docs/architecture.md). A change of any output
//! byte fails here; one that is meant must re-record the file and say why in its commit. The
//! one exception: the bundled model's occlusion probabilities (`*.model_occ.npy`), whose last
//! bits depend on the CPU ONNX Runtime runs on, are compared by the sums of their rows
//! (`tests/golden/model_occ_rows.json`, within 1e-3).

use std::collections::BTreeMap;
use std::path::Path;

use crate::common;

/// `path -> sha256` of a listing.
fn listing(text: &str) -> BTreeMap<String, String> {
    text.lines()
        .filter_map(|l| l.split_once("  "))
        .map(|(h, p)| (p.to_string(), h.to_string()))
        .collect()
}

/// The sum of each row of a float32 `.npy` map, in `f64`.
fn row_sums(p: &Path) -> Vec<f64> {
    let bytes = std::fs::read(p).unwrap();
    let m = goat_data::formats::npy::decode_disparity(&bytes, &Default::default()).unwrap();
    m.data()
        .chunks_exact(m.width())
        .map(|r| r.iter().map(|&v| f64::from(v)).sum())
        .collect()
}

#[test]
fn every_tool_writes_the_bytes_recorded_before_the_move() {
    let Some(shared) = common::shared_data() else {
        return;
    };
    let ort = goat_data::model::runtime::find_library(None).ok();
    let have_ort = common::available(
        ort.is_some(),
        "ONNX Runtime is not installed (flip's outputs cannot be compared)",
        "no ONNX Runtime (bash tools/setup_ort.sh): flip's outputs not compared",
    );
    let bin = Path::new(env!("CARGO_BIN_EXE_goat-synth"))
        .parent()
        .unwrap();
    let work = tempfile::tempdir().unwrap();
    let mut cmd = std::process::Command::new("bash");
    cmd.arg(common::repo().join("tools/golden_outputs.sh"))
        .arg(bin)
        .arg(work.path())
        .arg(&shared)
        .env_remove("ORT_DYLIB_PATH");
    if let Some(lib) = &ort {
        cmd.env("ORT_DYLIB_PATH", lib);
    }
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut got = listing(&String::from_utf8(o.stdout).unwrap());
    let recorded = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/outputs.sha256"),
    )
    .unwrap();
    let mut want = listing(&recorded);
    if !have_ort {
        want.retain(|p, _| !p.starts_with("./flip/") && p != "./stdout/flip.txt");
    }
    // The model's occlusion probabilities are float32 sums of products whose last bits depend
    // on the CPU's kernels in ONNX Runtime (its AVX-512 and AVX2 ones differ by an ulp; its
    // disparities, rounded, and every mask do not): they are compared by their rows' sums.
    let mut model_maps = 0;
    if have_ort {
        let sums: BTreeMap<String, Vec<f64>> = serde_json::from_str(
            &std::fs::read_to_string(
                Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/model_occ_rows.json"),
            )
            .unwrap(),
        )
        .unwrap();
        for (p, want_rows) in &sums {
            assert!(want.remove(p).is_some(), "{p} is not a recorded output");
            assert!(got.remove(p).is_some(), "{p} was not written");
            let got_rows = row_sums(&work.path().join(p));
            assert_eq!(got_rows.len(), want_rows.len(), "{p}");
            for (y, (g, w)) in got_rows.iter().zip(want_rows).enumerate() {
                assert!((g - w).abs() <= 1e-3, "{p} row {y}: sum {g}, recorded {w}");
            }
            model_maps += 1;
        }
        assert_eq!(model_maps, 4, "model occlusion maps compared by their rows");
    }
    let differ: Vec<_> = want
        .iter()
        .filter(|(p, h)| got.get(*p) != Some(h))
        .map(|(p, _)| p.as_str())
        .collect();
    let extra: Vec<_> = got.keys().filter(|p| !want.contains_key(*p)).collect();
    println!(
        "compared {} output files byte for byte, {model_maps} model maps by their rows",
        want.len()
    );
    assert!(want.len() > 500, "{} recorded outputs", want.len());
    assert!(
        differ.is_empty() && extra.is_empty(),
        "{} outputs differ or are missing: {differ:?}; {} not recorded: {extra:?}",
        differ.len(),
        extra.len()
    );
}
