//! goat-augment: GOAT's stereo augmentations, previewed; target LAB statistics of real images.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args as ClapArgs, Parser, Subcommand};
use goat_data::augment::preview::{write_preview, PreviewSample};
use goat_data::augment::{goat_pipeline, LabSums, Pipeline, StereoSample};
use goat_data::cli::{
    exit_code, positive_usize, print_error, whole_u64, whole_usize, EXIT_OK, EXIT_PROBLEMS,
};
use goat_data::dataset::{both_view_frames, left_only_frames, PairLayout};
use goat_data::{formats, outln, Convention, Limits, ReadOptions};
use rayon::prelude::*;

/// Apply GOAT's training augmentations reproducibly: preview a pipeline on samples, or measure
/// the LAB statistics of real images as a colour-transfer target.
#[derive(Parser, Debug)]
#[command(version, max_term_width = 100, help_expected = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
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
    /// Explicit left image (instead of ROOT).
    #[arg(long, requires = "right")]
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
    #[arg(long, default_value_t = 4, value_name = "N", value_parser = whole_usize(), allow_negative_numbers = true)]
    variants: usize,
    /// Run seed.
    #[arg(long, default_value_t = 0, value_parser = whole_u64(), allow_negative_numbers = true)]
    seed: u64,
    /// Most samples taken from ROOT.
    #[arg(long, default_value_t = 6, value_name = "K", value_parser = positive_usize(), allow_negative_numbers = true)]
    limit: usize,
}

#[derive(ClapArgs, Debug)]
struct StatsArgs {
    /// Directories of real images (PNG, JPEG, PPM), searched recursively.
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
}

fn load(
    left: &Path,
    right: &Path,
    disp: Option<&Path>,
    disp_right: Option<&Path>,
    opts: &ReadOptions,
) -> goat_data::Result<StereoSample> {
    let l = Limits::default();
    let mut s = StereoSample::new(
        formats::read_image(left, &l)?.to_rgb8(),
        formats::read_image(right, &l)?.to_rgb8(),
    )?;
    let read = |p: &Path| goat_data::read_disparity(p, opts).map(|(d, _)| d);
    s.disp_left = disp.map(read).transpose()?;
    s.disp_right = disp_right.map(read).transpose()?;
    // Occlusion for the overlay: the left-right check where both views have disparity.
    if let (Some(dl), Some(dr)) = (&s.disp_left, &s.disp_right) {
        let (ll, lr) = Convention::Middlebury.check().run(dl, dr)?;
        s.occ_left = Some(ll.occlusion_mask());
        s.occ_right = Some(lr.occlusion_mask());
    }
    s.check().map_err(|e| e.at(left))?;
    Ok(s)
}

fn preview(a: PreviewArgs) -> goat_data::Result<u8> {
    let pipeline = match &a.pipeline {
        Some(p) => Pipeline::from_json(&goat_data::io::read_text(p)?).map_err(|e| e.at(p))?,
        None => goat_pipeline(),
    };
    let mut samples = Vec::new();
    let mut failures = 0;
    if let (Some(l), Some(r)) = (&a.left, &a.right) {
        let key = l
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        samples.push(PreviewSample {
            key,
            sample: load(
                l,
                r,
                a.disp.as_deref(),
                a.disp_right.as_deref(),
                &ReadOptions::default(),
            )?,
        });
    } else if let (Some(root), Some(m)) = (&a.root, &a.manifest) {
        for e in goat_data::manifest::read(m)?.iter().take(a.limit) {
            let j = |q: &Path| root.join(q);
            let (dl, dr) = (
                e.disp_left.as_ref().map(|p| j(p)),
                e.disp_right.as_ref().map(|p| j(p)),
            );
            let opts = e.read_options(Limits::default());
            match load(
                &j(&e.left),
                &j(&e.right),
                dl.as_deref(),
                dr.as_deref(),
                &opts,
            ) {
                Ok(s) => samples.push(PreviewSample {
                    key: e.key.clone(),
                    sample: s,
                }),
                Err(err) => {
                    print_error("goat-augment", &err);
                    failures += 1;
                }
            }
        }
    } else if let Some(root) = &a.root {
        // Left-only ground truth (KITTI) first, then both-view layouts.
        for f in left_only_frames(root)?.iter().take(a.limit) {
            let j = |q: &Path| root.join(q);
            match load(
                &j(&f.left_image),
                &j(&f.right_image),
                Some(&j(&f.disp)),
                None,
                &ReadOptions::default(),
            ) {
                Ok(s) => samples.push(PreviewSample {
                    key: f.key.clone(),
                    sample: s,
                }),
                Err(e) => {
                    print_error("goat-augment", &e);
                    failures += 1;
                }
            }
        }
        let (pairs, _) = both_view_frames(root, PairLayout::Auto, None, None)?;
        for p in pairs
            .iter()
            .filter(|p| p.left_image.is_some() && p.right_image.is_some())
            .take(a.limit.saturating_sub(samples.len()))
        {
            let j = |q: &Path| root.join(q);
            match load(
                &j(p.left_image.as_ref().expect("filtered")),
                &j(p.right_image.as_ref().expect("filtered")),
                Some(&j(&p.left)),
                Some(&j(&p.right)),
                &ReadOptions {
                    scale: p.scale,
                    ..Default::default()
                },
            ) {
                Ok(s) => samples.push(PreviewSample {
                    key: p.key.clone(),
                    sample: s,
                }),
                Err(e) => {
                    print_error("goat-augment", &e);
                    failures += 1;
                }
            }
        }
    }
    if samples.is_empty() {
        return Err(goat_data::Error::config(
            "augment",
            "no sample with both images found",
        ));
    }
    let index = write_preview(&a.out, &samples, &pipeline, a.seed, a.variants)?;
    outln!(
        "goat-augment: preview of {} samples x {} variants: {}",
        samples.len(),
        a.variants,
        index.display()
    );
    Ok(if failures == 0 {
        EXIT_OK
    } else {
        EXIT_PROBLEMS
    })
}

fn stats(a: StatsArgs) -> goat_data::Result<u8> {
    let mut files = Vec::new();
    for d in &a.dirs {
        for e in walkdir::WalkDir::new(d).sort_by_file_name() {
            let e = e.map_err(|e| {
                goat_data::Error::config("augment", format!("cannot walk: {e}")).at(d)
            })?;
            let ext = e
                .path()
                .extension()
                .and_then(|x| x.to_str())
                .map(str::to_ascii_lowercase);
            if e.file_type().is_file()
                && matches!(ext.as_deref(), Some("png" | "jpg" | "jpeg" | "ppm"))
            {
                files.push(e.into_path());
            }
        }
    }
    let results: Vec<goat_data::Result<LabSums>> = files
        .par_iter()
        .map(|f| {
            let img = formats::read_image(f, &Limits::default())?.to_rgb8();
            let mut s = LabSums::default();
            s.add(&img);
            Ok(s)
        })
        .collect();
    let mut total = LabSums::default();
    let mut failures = 0;
    for r in results {
        match r {
            Ok(s) => total = total.merge(s),
            Err(e) => {
                print_error("goat-augment", &e);
                failures += 1;
            }
        }
    }
    let stats = total
        .stats()
        .ok_or_else(|| goat_data::Error::config("augment", "no image pixels found"))?;
    outln!(
        "{}",
        serde_json::to_string_pretty(&stats).expect("serialisable")
    );
    eprintln!(
        "goat-augment: LAB statistics of {} images",
        files.len() - failures
    );
    Ok(if failures == 0 {
        EXIT_OK
    } else {
        EXIT_PROBLEMS
    })
}

fn main() -> ExitCode {
    let r = match Cli::parse().command {
        Command::Preview(a) => preview(a),
        Command::Stats(a) => stats(a),
    };
    exit_code("goat-augment", r)
}
