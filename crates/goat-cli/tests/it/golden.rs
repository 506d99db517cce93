//! Every tool's outputs, byte for byte, against those recorded at the commit a refactoring
//! started from: `tools/golden_outputs.sh` runs the tools on goat-synth's layouts and on named
//! real samples and prints the SHA-256 of each output; `tests/golden/outputs.sha256` is its
//! output at 5ebd5be, before the workspace move (docs/architecture.md). A change of any output
//! byte fails here; one that is meant must re-record the file and say why in its commit.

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
    let got = listing(&String::from_utf8(o.stdout).unwrap());
    let recorded = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/outputs.sha256"),
    )
    .unwrap();
    let mut want = listing(&recorded);
    if !have_ort {
        want.retain(|p, _| !p.starts_with("./flip/") && p != "./stdout/flip.txt");
    }
    let differ: Vec<_> = want
        .iter()
        .filter(|(p, h)| got.get(*p) != Some(h))
        .map(|(p, _)| p.as_str())
        .collect();
    let extra: Vec<_> = got.keys().filter(|p| !want.contains_key(*p)).collect();
    println!("compared {} output files", want.len());
    assert!(want.len() > 500, "{} recorded outputs", want.len());
    assert!(
        differ.is_empty() && extra.is_empty(),
        "{} outputs differ or are missing: {differ:?}; {} not recorded: {extra:?}",
        differ.len(),
        extra.len()
    );
}
