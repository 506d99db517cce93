//! goat-augment: GOAT's stereo augmentations, previewed; target LAB statistics of real images.

use std::ffi::OsString;
use std::path::PathBuf;

use crate::outln;
use crate::{non_negative, positive, pretty_json, print_error, status};
use clap::{Args as ClapArgs, Parser};
use goat_data::augment::preview::{load_samples, write_preview, PreviewSource};
use goat_data::augment::{goat_pipeline, lab_stats_of_dirs, Pipeline};

/// Apply GOAT's training augmentations reproducibly: preview a pipeline on samples, or measure
/// the LAB statistics of real images as a colour-transfer target.
#[derive(Parser, Debug)]
enum Command {
    /// Write an offline HTML page (and PNGs, and a contact sheet) of samples and their variants.
    Preview(PreviewArgs),
    /// Print the LAB mean and std of all images under the given directories as JSON (the
    /// `target` of a `lab_transfer` op).
    Stats(StatsArgs),
}

#[derive(ClapArgs, Debug)]
struct PreviewArgs {
    /// Dataset root: KITTI 2012/2015, or a layout with both-view disparity (SceneFlow,
    /// Middlebury, goat-synth).
    #[arg(value_name = "ROOT", required_unless_present = "left")]
    root: Option<PathBuf>,
    /// Take the samples from this manifest (paths relative to ROOT).
    #[arg(long, value_name = "FILE", requires = "root")]
    manifest: Option<PathBuf>,
    /// Explicit left image (instead of a scan of ROOT; with ROOT, named relative to it and
    /// confined to it like a manifest's files).
    #[arg(long, requires = "right", conflicts_with = "manifest")]
    left: Option<PathBuf>,
    /// Explicit right image.
    #[arg(long)]
    right: Option<PathBuf>,
    /// Left disparity for the explicit sample.
    #[arg(long)]
    disp: Option<PathBuf>,
    /// Right disparity for the explicit sample.
    #[arg(long)]
    disp_right: Option<PathBuf>,
    /// Pipeline JSON (default: GOAT's chain: chromatic, y-offset, vertical flip, masking, crop
    /// 320x640).
    #[arg(long, value_name = "JSON")]
    pipeline: Option<PathBuf>,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Augmented variants per sample.
    #[arg(long, default_value_t = 4, value_name = "N", value_parser = non_negative::<usize>(), allow_negative_numbers = true)]
    variants: usize,
    /// Run seed.
    #[arg(long, default_value_t = 0, value_parser = non_negative::<u64>(), allow_negative_numbers = true)]
    seed: u64,
    /// Most samples taken from ROOT.
    #[arg(long, default_value_t = 6, value_name = "K", value_parser = positive::<usize>(), allow_negative_numbers = true)]
    limit: usize,
    /// Read files that resolve (after symlinks) outside ROOT; without it such a sample is
    /// reported and not read.
    #[arg(long)]
    allow_outside_root: bool,
}

#[derive(ClapArgs, Debug)]
struct StatsArgs {
    /// Directories of real images (PNG, JPEG, PPM), searched recursively.
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
}

fn preview(a: PreviewArgs) -> goat_data::Result<u8> {
    let pipeline = match &a.pipeline {
        Some(p) => Pipeline::from_json(&goat_data::io::read_text(p)?).map_err(|e| e.at(p))?,
        None => goat_pipeline(),
    };
    let source = match (&a.left, &a.right, &a.root, &a.manifest) {
        (Some(left), Some(right), root, _) => PreviewSource::Files {
            root: root.as_deref(),
            left,
            right,
            disp: a.disp.as_deref(),
            disp_right: a.disp_right.as_deref(),
        },
        (_, _, Some(root), Some(manifest)) => PreviewSource::Manifest { root, manifest },
        (_, _, Some(root), None) => {
            crate::warn_outside("goat-augment", root)?;
            PreviewSource::Root(root)
        }
        // clap asks for ROOT unless --left (which needs --right) is given.
        _ => unreachable!("ROOT or --left and --right"),
    };
    let mut failures = 0;
    let samples = load_samples(source, a.limit, a.allow_outside_root, |e| {
        print_error("goat-augment", &e);
        failures += 1;
    })?;
    // The manifest and the pipeline are inputs too: no preview file may be one of them.
    let others: Vec<&std::path::Path> = [&a.manifest, &a.pipeline]
        .into_iter()
        .flatten()
        .map(PathBuf::as_path)
        .collect();
    let index = write_preview(&a.out, &others, &samples, &pipeline, a.seed, a.variants)?;
    outln!(
        "goat-augment: preview of {} samples x {} variants: {}",
        samples.len(),
        a.variants,
        index.display()
    );
    Ok(status(failures > 0))
}

fn stats(a: StatsArgs) -> goat_data::Result<u8> {
    let mut failures = 0;
    let (stats, measured) = lab_stats_of_dirs(&a.dirs, |e| {
        print_error("goat-augment", &e);
        failures += 1;
    })?;
    outln!("{}", pretty_json(&stats));
    eprintln!("goat-augment: LAB statistics of {measured} images");
    Ok(status(failures > 0))
}

/// Runs the tool on `args` (the command line, the program name first) and returns its exit code.
pub fn main(args: Vec<OsString>) -> u8 {
    crate::run_parsed("goat-augment", args, |command| match command {
        Command::Preview(a) => preview(a),
        Command::Stats(a) => stats(a),
    })
}
