//! goat-validate: report every problem of a dataset, for CI.

use std::ffi::OsString;
use std::path::PathBuf;

use crate::{found, pretty_json, status, FailOnArg};
use crate::{out, outln};
use clap::Parser;
use goat_data::manifest::Entry;
use goat_data::paths::Inputs;
use goat_data::validate::{validate, Severity, ValidateOptions};

/// Check a dataset (a layout root, or a manifest with its root) or a shard directory (one with
/// index.json) and report every problem:
/// missing or unreadable files, truncated PFMs, size mismatches, negative or out-of-range
/// disparities, KITTI encoding mistakes, duplicate keys, unexpected split counts, occlusion masks
/// that disagree with their disparities.
#[derive(Parser, Debug)]
struct Args {
    /// Dataset root (scanned for known layouts, or the root of --manifest's paths).
    root: PathBuf,
    /// Validate this manifest instead of scanning the root.
    #[arg(long, value_name = "FILE")]
    manifest: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// Also write a JUnit XML report here, for CI systems.
    #[arg(long, value_name = "FILE")]
    junit: Option<PathBuf>,
    /// Exit 1 on issues of this severity or worse.
    #[arg(long, value_enum, default_value = "error")]
    fail_on: FailOnArg,
    /// Do not compare sample counts with the public splits'.
    #[arg(long)]
    no_counts: bool,
    /// Read files that resolve (after symlinks) outside ROOT; without it such a file is reported
    /// and its sample is not read.
    #[arg(long)]
    allow_outside_root: bool,
}

fn run(a: Args) -> goat_data::Result<u8> {
    // A shard directory: check its shards against index.json.
    let shard_dir =
        a.manifest.is_none() && a.root.join(goat_data::shard::layout::INDEX_FILE).is_file();
    let (report, entries) = if shard_dir {
        let report = goat_data::validate::validate_shards(&a.root)?;
        // JUnit cases are the shards of the index.
        let index = goat_data::shard::Index::read(&a.root)?;
        let names: Vec<Entry> = index
            .shards
            .into_iter()
            .map(|s| {
                let mut e = Entry::new("shards", s.name.clone().into(), s.name.clone().into());
                e.key = s.name;
                e
            })
            .collect();
        (report, names)
    } else {
        let entries = crate::entries(a.manifest.as_deref(), &a.root)?;
        if entries.is_empty() {
            return Err(goat_data::Error::config(
                "validate",
                "no sample found (no known layout under the root)",
            )
            .at(&a.root));
        }
        let opts = ValidateOptions {
            check_counts: !a.no_counts,
            allow_outside_root: a.allow_outside_root,
            ..Default::default()
        };
        (validate(&a.root, &entries, &opts), entries)
    };
    let fail_on = Severity::from(a.fail_on);
    if let Some(p) = &a.junit {
        // Never over a file the run read: the manifest, a file of the tree (a dataset file, a
        // shard or its sidecars, goat-synth.json), except a JUnit report of an earlier run.
        let mut inputs = Inputs::default();
        if let Some(m) = &a.manifest {
            inputs.add(m);
            for e in &entries {
                for (_, rel) in e.files() {
                    inputs.add(&a.root.join(rel));
                }
            }
        } else {
            inputs.add_tree(&a.root);
        }
        inputs.check_output_unless("--junit", p, goat_data::validate::is_junit_report)?;
        goat_data::io::write_atomic(p, report.render_junit(&entries, fail_on).as_bytes())?;
    }
    let code = found(status(report.issues.iter().any(|i| i.severity >= fail_on)));
    if a.json {
        outln!("{}", pretty_json(&report));
    } else {
        out!("{}", report.render_text());
    }
    Ok(code)
}

/// Runs the tool on `args` (the command line, the program name first) and returns its exit code.
pub fn main(args: Vec<OsString>) -> u8 {
    crate::run_parsed("goat-validate", args, run)
}
