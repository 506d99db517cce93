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
    /// Also write a self-contained HTML report, DIR/index.html: per split counts and problems,
    /// per family histograms, the worst frames of each problem class as thumbnails, every
    /// problem linked to its frame. Opened from disk; no server, no external URL. DIR may not be
    /// inside ROOT (see --html-inside-root), and an existing index.html there is replaced only
    /// when it is an earlier goat-validate report.
    #[arg(long, value_name = "DIR")]
    html: Option<PathBuf>,
    /// Allow --html's directory inside the dataset root.
    #[arg(long, requires = "html")]
    html_inside_root: bool,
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
    if shard_dir && a.html.is_some() {
        return Err(goat_data::Error::config(
            "validate",
            "--html reports a dataset's frames; a shard directory has none to show: run it on \
             the dataset (or manifest) the shards were written from",
        )
        .at(&a.root));
    }
    // Checked before the run, so a refused directory costs no validation.
    let page = a
        .html
        .as_deref()
        .map(|d| goat_data::validate::html_report_path(d, &a.root, a.html_inside_root))
        .transpose()?;
    if let (Some(page), Some(junit)) = (&page, &a.junit) {
        goat_data::paths::check_distinct_outputs(&[
            ("--html".to_string(), page.clone()),
            ("--junit".to_string(), junit.clone()),
        ])?;
    }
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
    // Never over a file the run read: the manifest, a file of the tree (a dataset file, a shard
    // or its sidecars, goat-synth.json), except a report of an earlier run.
    let inputs = (page.is_some() || a.junit.is_some()).then(|| {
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
        inputs
    });
    let inputs = inputs.unwrap_or_default();
    if let (Some(page), Some(dir)) = (&page, &a.html) {
        inputs.check_output_unless("--html", page, goat_data::validate::is_html_report)?;
        let opts = goat_data::validate::HtmlOptions {
            allow_outside_root: a.allow_outside_root,
            ..Default::default()
        };
        let html = goat_data::validate::render_html(&a.root, &entries, &report, &opts);
        std::fs::create_dir_all(dir).map_err(|e| goat_data::Error::io(dir, e))?;
        goat_data::io::write_atomic(page, html.as_bytes())?;
    }
    if let Some(p) = &a.junit {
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
