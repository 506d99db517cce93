//! The integration tests of the tools and the library, one test binary (a module per file):
//! each runs the `goat-*` binaries or the library on generated data and on the shared real
//! samples (`../shared/data`, `GOAT_SHARED_DATA`). Run one module with
//! `cargo test -p goat-cli --test it MODULE::`. Apart, in their own process because they bound
//! its peak memory: `tests/fuzz.rs` and `tests/bad_files.rs`.

#[path = "../common/mod.rs"]
mod common;

mod augment_cli;
mod cli;
mod cli_hardening;
mod conformance;
mod dataset_families;
mod decode_traps;
mod default_model;
mod deploy;
mod discovery;
mod eval_cli;
mod eval_conformance;
// Loads an ONNX model: without the `onnx` feature there is no session to configure.
#[cfg(feature = "onnx")]
mod export_spec;
mod flip;
mod goat_ready;
mod golden;
mod hardening;
mod manifest;
mod occgen;
mod occlusion_conformance;
mod psmnet;
mod readme;
mod shards;
mod shards_hardening;
mod slurm;
mod synth_layouts;
mod synth_more_layouts;
mod validate;
mod validate_html;
