//! goat-validate: report every problem of a dataset, for CI.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use goat_data::cli::{print_error, EXIT_ERROR, EXIT_OK, EXIT_PROBLEMS};
use goat_data::validate::{validate, Severity, ValidateOptions};
use goat_data::{layout, manifest};

/// Check a dataset (a layout root, or a manifest with its root) or a shard directory (one with
/// index.json) and report every problem:
/// missing or unreadable files, truncated PFMs, size mismatches, negative or out-of-range
/// disparities, KITTI encoding mistakes, duplicate keys, unexpected split counts, occlusion masks
/// that disagree with their disparities.
#[derive(Parser, Debug)]
#[command(version, max_term_width = 100)]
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
    fail_on: FailOn,
    /// Do not compare sample counts with the public splits'.
    #[arg(long)]
    no_counts: bool,
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum FailOn {
    Error,
    Warning,
}

fn run(a: Args) -> goat_data::Result<u8> {
    // A shard directory: check its shards against index.json.
    if a.manifest.is_none() && a.root.join("index.json").is_file() {
        let (index, problems) = goat_data::shard::verify(&a.root)?;
        for p in &problems {
            println!("error[shard]: {p}");
        }
        println!(
            "goat-validate: {} shards, {} samples: {} errors, 0 warnings",
            index.shards.len(),
            index.samples,
            problems.len()
        );
        return Ok(if problems.is_empty() {
            EXIT_OK
        } else {
            EXIT_PROBLEMS
        });
    }
    let entries = match &a.manifest {
        Some(m) => manifest::read(m)?,
        None => layout::scan(&a.root)?,
    };
    if entries.is_empty() {
        return Err(goat_data::Error::config(
            "validate",
            "no sample found (no known layout under the root)",
        )
        .at(&a.root));
    }
    let opts = ValidateOptions {
        check_counts: !a.no_counts,
        ..Default::default()
    };
    let report = validate(&a.root, &entries, &opts);
    let fail_on = match a.fail_on {
        FailOn::Error => Severity::Error,
        FailOn::Warning => Severity::Warning,
    };
    if let Some(p) = &a.junit {
        goat_data::io::write_atomic(p, report.render_junit(&entries, fail_on).as_bytes())?;
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).expect("serialisable")
        );
    } else {
        print!("{}", report.render_text());
    }
    let failed = report.issues.iter().any(|i| i.severity >= fail_on);
    Ok(if failed { EXIT_PROBLEMS } else { EXIT_OK })
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            print_error("goat-validate", &e);
            ExitCode::from(EXIT_ERROR)
        }
    }
}
