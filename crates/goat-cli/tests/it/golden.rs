//! Every tool's outputs, byte for byte, against those recorded at the commit a refactoring
//! started from: `tools/golden_outputs.sh` runs the tools on goat-synth's layouts and on named
//! real samples and prints the SHA-256 of each output; `tests/golden/outputs.sha256` is its
//! output at 5ebd5be, before the workspace move (docs/architecture.md). A change of any output
//! byte fails here; one that is meant must re-record the file and say why in its commit. The
//! one exception: the bundled model's occlusion probabilities (`*.model_occ.npy`), whose last
//! bits depend on the CPU ONNX Runtime runs on, are compared by their `.npy` headers, lengths
//! and the sums of their rows and columns (`tests/golden/model_occ_prints.json`, within 1e-3).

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

/// What the golden test keeps of a float32 `.npy` map whose last bits may vary: its header
/// (exactly), its length in bytes, and the sums of its rows and of its columns (in `f64`;
/// a mirrored or shifted map changes the columns' sums).
#[derive(serde::Deserialize, serde::Serialize, PartialEq, Debug)]
struct MapPrint {
    header: String,
    len: usize,
    rows: Vec<f64>,
    cols: Vec<f64>,
}

fn map_print(p: &Path) -> MapPrint {
    let bytes = std::fs::read(p).unwrap();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00", "{}", p.display());
    let end = 10 + usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
    let m = goat_data::formats::npy::decode_disparity(&bytes, &Default::default()).unwrap();
    let w = m.width();
    let mut cols = vec![0f64; w];
    for row in m.data().chunks_exact(w) {
        for (c, &v) in cols.iter_mut().zip(row) {
            *c += f64::from(v);
        }
    }
    MapPrint {
        header: String::from_utf8(bytes[10..end].to_vec()).unwrap(),
        len: bytes.len(),
        rows: m
            .data()
            .chunks_exact(w)
            .map(|r| r.iter().map(|&v| f64::from(v)).sum())
            .collect(),
        cols,
    }
}

/// Whether two lists of sums agree within 1e-3 each.
fn sums_agree(got: &[f64], want: &[f64]) -> bool {
    got.len() == want.len() && got.iter().zip(want).all(|(g, w)| (g - w).abs() <= 1e-3)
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
    // The model's occlusion probabilities are float32 results whose last bits depend on the
    // CPU kernels ONNX Runtime picks (its AVX-512 and AVX2 ones differ by an ulp): compared by
    // their headers, lengths and the sums of their rows and columns. The model's disparities
    // and every mask were byte-identical on the two hosts seen (AVX2, AVX-512), so they stay
    // in the byte comparison.
    let mut model_maps = 0;
    if have_ort {
        let prints: BTreeMap<String, MapPrint> = serde_json::from_str(
            &std::fs::read_to_string(
                Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/model_occ_prints.json"),
            )
            .unwrap(),
        )
        .unwrap();
        for (p, want_print) in &prints {
            assert!(want.remove(p).is_some(), "{p} is not a recorded output");
            assert!(got.remove(p).is_some(), "{p} was not written");
            let got_print = map_print(&work.path().join(p));
            if std::env::var_os("GOAT_PRINT_MAPS").is_some() {
                println!("{p} {}", serde_json::to_string(&got_print).unwrap());
            }
            assert_eq!(
                (&got_print.header, got_print.len),
                (&want_print.header, want_print.len),
                "{p}"
            );
            assert!(
                sums_agree(&got_print.rows, &want_print.rows),
                "{p}: rows' sums"
            );
            assert!(
                sums_agree(&got_print.cols, &want_print.cols),
                "{p}: columns' sums"
            );
            model_maps += 1;
        }
        assert_eq!(model_maps, 4, "model occlusion maps compared by their sums");
    }
    let differ: Vec<_> = want
        .iter()
        .filter(|(p, h)| got.get(*p) != Some(h))
        .map(|(p, _)| p.as_str())
        .collect();
    let extra: Vec<_> = got.keys().filter(|p| !want.contains_key(*p)).collect();
    println!(
        "compared {} output files byte for byte, {model_maps} model maps by their sums",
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
