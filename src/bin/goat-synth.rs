//! goat-synth: write procedural stereo scenes with exact ground truth in dataset layouts.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use goat_data::cli::{
    exit_code, positive_f64, positive_u64, positive_usize, print_error, progress, whole_u64,
    whole_usize, ShareArgs, EXIT_OK, EXIT_PROBLEMS,
};
use goat_data::outln;
use goat_data::synth::{write_dataset, Layout, SynthConfig};

/// Render synthetic rectified stereo scenes (textured background and slanted or fronto-parallel
/// objects) with exact left and right disparity and exact occlusion labels, and write them in
/// SceneFlow, KITTI and Middlebury layouts. Deterministic per seed; reruns keep finished scenes.
#[derive(Parser, Debug)]
#[command(version, max_term_width = 100, help_expected = true)]
struct Args {
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Number of scenes.
    #[arg(long, default_value_t = 8, value_name = "N", value_parser = positive_u64(), allow_negative_numbers = true)]
    count: u64,
    /// Run seed: scene i depends only on the seed and i.
    #[arg(long, default_value_t = 0, value_parser = whole_u64(), allow_negative_numbers = true)]
    seed: u64,
    /// Image width in pixels.
    #[arg(long, default_value_t = 640, value_name = "PX", value_parser = positive_usize(), allow_negative_numbers = true)]
    width: usize,
    /// Image height in pixels.
    #[arg(long, default_value_t = 360, value_name = "PX", value_parser = positive_usize(), allow_negative_numbers = true)]
    height: usize,
    /// Largest disparity in pixels (below 250 so KITTI PNG can store it).
    #[arg(long, default_value_t = 96.0, value_name = "PX", value_parser = positive_f64(), allow_negative_numbers = true)]
    max_disparity: f64,
    /// Fewest objects per scene.
    #[arg(long, default_value_t = 3, value_parser = whole_usize(), allow_negative_numbers = true)]
    min_objects: usize,
    /// Most objects per scene.
    #[arg(long, default_value_t = 7, value_parser = whole_usize(), allow_negative_numbers = true)]
    max_objects: usize,
    /// Layouts to write (comma-separated).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [LayoutArg::Sceneflow, LayoutArg::Kitti, LayoutArg::Middlebury])]
    layout: Vec<LayoutArg>,
    /// Rewrite scenes whose files already exist (default: keep them, so a rerun resumes).
    #[arg(long)]
    overwrite: bool,
    #[command(flatten)]
    share: ShareArgs,
    /// Print the run summary as JSON.
    #[arg(long)]
    json: bool,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum LayoutArg {
    Sceneflow,
    Kitti,
    Middlebury,
}

fn run(args: Args) -> goat_data::Result<u8> {
    let cfg = SynthConfig {
        width: args.width,
        height: args.height,
        seed: args.seed,
        min_objects: args.min_objects,
        max_objects: args.max_objects,
        max_disparity: args.max_disparity,
    };
    let layouts: Vec<Layout> = args
        .layout
        .iter()
        .map(|l| match l {
            LayoutArg::Sceneflow => Layout::Sceneflow,
            LayoutArg::Kitti => Layout::Kitti,
            LayoutArg::Middlebury => Layout::Middlebury,
        })
        .collect();
    let share = args.share.share()?;
    let bar = progress(args.count, args.quiet);
    let report = write_dataset(
        &args.out,
        &cfg,
        args.count,
        &layouts,
        share,
        args.overwrite,
        &bar,
    )?;
    for (i, e) in &report.failures {
        print_error("goat-synth", &format!("scene {i}: {e}"));
    }
    if args.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&report).expect("serialisable")
        );
    } else {
        let kept = report.scenes.iter().filter(|s| s.skipped).count();
        let occ: f64 = report.scenes.iter().map(|s| s.occluded_left).sum::<f64>()
            / report.scenes.len().max(1) as f64;
        outln!(
            "goat-synth: {} scenes ({} written, {} already complete, {} failed) of {}x{} in {} -> {}",
            report.scenes.len() + report.failures.len(),
            report.scenes.len() - kept,
            kept,
            report.failures.len(),
            cfg.width,
            cfg.height,
            layouts.iter().map(|l| format!("{l:?}").to_lowercase()).collect::<Vec<_>>().join(", "),
            args.out.display()
        );
        outln!(
            "goat-synth: mean occluded fraction (left view) {:.2}%",
            100.0 * occ
        );
    }
    Ok(if report.failures.is_empty() {
        EXIT_OK
    } else {
        EXIT_PROBLEMS
    })
}

fn main() -> ExitCode {
    exit_code("goat-synth", run(Args::parse()))
}
