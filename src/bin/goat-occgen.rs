//! goat-occgen: occlusion ground truth for stereo datasets.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args as ClapArgs, Parser, Subcommand, ValueEnum};
use goat_data::cli::{
    exit_code, finite_non_negative_f32, positive_f32, positive_usize, print_error, progress,
    ShareArgs, EXIT_OK, EXIT_PROBLEMS,
};
use goat_data::model::{LoadOptions, ModelSpec, OnnxModel, Provider};
use goat_data::occgen::flip::{run_flip, DispFormat, Fill, FlipOptions, ImagePair};
use goat_data::occgen::{run_lr, LrOptions, OutputFormats};
use goat_data::pairs::{discover, from_list, PairLayout};
use goat_data::{outln, Convention, LrCheck, ReadOptions, Rounding};

/// Build occlusion masks for stereo datasets.
#[derive(Parser, Debug)]
#[command(version, max_term_width = 100, help_expected = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Dense occlusion masks from a left-right consistency check, for datasets with disparity
    /// for both views (SceneFlow, Middlebury, goat-synth output, or a list of pairs).
    Lr(LrArgs),
    /// Pseudo occlusion masks by flipped inference through a stereo ONNX model, for datasets
    /// with ground truth for the left view only (KITTI, Middlebury, ETH3D) or none.
    Flip(FlipArgs),
}

#[derive(ClapArgs, Debug)]
struct FlipArgs {
    /// Dataset root (never written to).
    #[arg(value_name = "ROOT")]
    root: PathBuf,
    /// Output directory; outputs mirror the images' relative paths below it.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// The stereo model (default: the bundled models/goat-matcher.onnx).
    #[arg(long, value_name = "FILE")]
    model: Option<PathBuf>,
    /// How to feed the model: a built-in spec (goat-matcher, goat, raft-stereo, igev,
    /// crestereo, hitnet) or a JSON file; default: the spec in the model's metadata.
    #[arg(long, value_name = "NAME|FILE")]
    spec: Option<String>,
    /// Execution provider; cuda needs the onnxruntime-gpu wheel and never falls back silently.
    #[arg(long, value_enum, default_value = "cpu")]
    provider: ProviderArg,
    /// The ONNX Runtime library (default: ORT_DYLIB_PATH, .ort/, python3's onnxruntime).
    #[arg(long, value_name = "FILE")]
    ort_lib: Option<PathBuf>,
    /// ONNX Runtime intra-op threads per session (default: the spec's, else 1).
    #[arg(long, value_name = "N", value_parser = positive_usize(), allow_negative_numbers = true)]
    threads: Option<usize>,
    /// Model sessions run at once (2 lets both passes of a pair run concurrently).
    #[arg(long, value_name = "N", default_value_t = 2, value_parser = positive_usize(), allow_negative_numbers = true)]
    sessions: usize,
    /// Read frames from this list (`LEFT RIGHT [LEFT_GT]` per line, relative to ROOT).
    #[arg(long, value_name = "FILE", conflicts_with = "manifest")]
    pairs: Option<PathBuf>,
    /// Read frames from a goat-manifest manifest (default: scan ROOT's layout).
    #[arg(long, value_name = "FILE")]
    manifest: Option<PathBuf>,
    #[command(flatten)]
    check: CheckArgs,
    /// Pseudo-disparity file format.
    #[arg(long, value_enum, default_value = "pfm")]
    disp_format: DispFormatArg,
    /// Occluded pixels of the pseudo disparities: background fill or as predicted.
    #[arg(long, value_enum, default_value = "background")]
    fill: FillArg,
    /// Recompute frames that an earlier run with the same parameters finished.
    #[arg(long)]
    overwrite: bool,
    /// Let paths in --pairs or --manifest resolve outside ROOT (after symlinks); by default
    /// they must lie inside it. Outputs stay under --out either way.
    #[arg(long)]
    allow_outside_root: bool,
    #[command(flatten)]
    share: ShareArgs,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum ProviderArg {
    Cpu,
    Cuda,
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum DispFormatArg {
    Pfm,
    KittiPng,
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum FillArg {
    Background,
    None,
}

#[derive(ClapArgs, Debug)]
struct LrArgs {
    /// Dataset root (never written to).
    #[arg(value_name = "ROOT")]
    root: PathBuf,
    /// Output directory; masks mirror the dataset's relative paths below it.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Which layouts to look for under ROOT.
    #[arg(long, value_enum, default_value = "auto")]
    layout: LayoutArg,
    /// Read frames from this list instead (`LEFT_DISP RIGHT_DISP [LEFT_IMG RIGHT_IMG]` per line,
    /// relative to ROOT).
    #[arg(long, value_name = "FILE", conflicts_with = "manifest")]
    pairs: Option<PathBuf>,
    /// Read frames from a goat-manifest manifest (entries with both disparities).
    #[arg(long, value_name = "FILE")]
    manifest: Option<PathBuf>,
    #[command(flatten)]
    check: CheckArgs,
    /// SceneFlow image directory to prefer in the GOAT list (e.g. frames_finalpass).
    #[arg(long, value_name = "DIR")]
    pass: Option<String>,
    /// Scale of 8-bit Middlebury 2003-2006 maps (default: 4 for .pgm, 3 for .png).
    #[arg(long, value_name = "S", value_parser = positive_f32(), allow_negative_numbers = true)]
    scale: Option<f32>,
    /// Recompute frames that an earlier run with the same parameters finished.
    #[arg(long)]
    overwrite: bool,
    /// Let paths in --pairs or --manifest resolve outside ROOT (after symlinks); by default
    /// they must lie inside it. Outputs stay under --out either way.
    #[arg(long)]
    allow_outside_root: bool,
    #[command(flatten)]
    share: ShareArgs,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

/// The left-right check and the mask files, shared by `lr` and `flip`.
#[derive(ClapArgs, Debug)]
struct CheckArgs {
    /// Named preset: `middlebury` reproduces Middlebury 2014's mask0nocc/mask1nocc; `sttr`
    /// reproduces the SceneFlow masks GOAT and STTR trained with.
    #[arg(long, value_enum, default_value = "middlebury")]
    convention: ConventionArg,
    /// Override the preset's consistency threshold in pixels.
    #[arg(long, value_name = "PX", value_parser = finite_non_negative_f32(), allow_negative_numbers = true)]
    threshold: Option<f32>,
    /// Override the preset's sampling of the target column.
    #[arg(long, value_enum)]
    rounding: Option<RoundingArg>,
    /// Mask formats (comma-separated): npy (bool, GOAT), png (1-bit, STTR), middlebury
    /// (255 visible / 128 occluded / 0 unknown).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [FormatArg::Npy, FormatArg::Png])]
    format: Vec<FormatArg>,
}

impl CheckArgs {
    fn resolve(&self) -> (Convention, LrCheck, OutputFormats) {
        let convention = match self.convention {
            ConventionArg::Middlebury => Convention::Middlebury,
            ConventionArg::Sttr => Convention::Sttr,
        };
        let mut check = convention.check();
        if let Some(t) = self.threshold {
            check.threshold = t;
        }
        if let Some(r) = self.rounding {
            check.rounding = match r {
                RoundingArg::Round => Rounding::Round,
                RoundingArg::Floor => Rounding::Floor,
                RoundingArg::Bilinear => Rounding::Bilinear,
            };
        }
        let outputs = OutputFormats {
            npy: self.format.contains(&FormatArg::Npy),
            png: self.format.contains(&FormatArg::Png),
            middlebury: self.format.contains(&FormatArg::Middlebury),
        };
        (convention, check, outputs)
    }
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum LayoutArg {
    Auto,
    Sceneflow,
    Middlebury,
    MiddleburyScaled,
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum ConventionArg {
    Middlebury,
    Sttr,
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum RoundingArg {
    Round,
    Floor,
    Bilinear,
}

#[derive(Copy, Clone, Debug, PartialEq, ValueEnum)]
enum FormatArg {
    Npy,
    Png,
    Middlebury,
}

fn lr(a: LrArgs) -> goat_data::Result<u8> {
    let (convention, check, outputs) = a.check.resolve();
    let (pairs, errors) = match (&a.pairs, &a.manifest) {
        (_, Some(m)) => (
            goat_data::pairs::from_manifest(&goat_data::manifest::read(m)?),
            Vec::new(),
        ),
        (Some(list), None) => {
            let text = goat_data::io::read_text(list)?;
            (from_list(&a.root, list, &text)?, Vec::new())
        }
        (None, None) => {
            let layout = match a.layout {
                LayoutArg::Auto => PairLayout::Auto,
                LayoutArg::Sceneflow => PairLayout::Sceneflow,
                LayoutArg::Middlebury => PairLayout::Middlebury,
                LayoutArg::MiddleburyScaled => PairLayout::MiddleburyScaled,
            };
            discover(&a.root, layout, a.pass.as_deref(), a.scale)?
        }
    };
    if pairs.is_empty() && errors.is_empty() {
        return Err(goat_data::Error::config(
            "occgen",
            "no frame with disparity for both views found (try --layout or --pairs)",
        )
        .at(&a.root));
    }
    let opts = LrOptions {
        check,
        convention: convention.name().to_string(),
        outputs,
        read: ReadOptions {
            scale: a.scale,
            ..Default::default()
        },
        share: a.share.share()?,
        overwrite: a.overwrite,
        allow_outside_root: a.allow_outside_root,
    };
    let bar = progress(pairs.len() as u64, a.quiet);
    let report = run_lr(&a.root, &a.out, &pairs, errors, &opts, &bar)?;
    Ok(finish(
        &report,
        &report.errors,
        report.failed + report.list_refused,
        a.json,
        || {
            outln!(
            "goat-occgen lr: {} frames ({} of this share): {} written, {} already done, {} failed; convention {} (threshold {}, {:?})",
            report.frames, report.assigned, report.written, report.skipped, report.failed,
            report.convention, report.check.threshold, report.check.rounding
        );
            if let Some(s) = report.occluded_left {
                outln!("goat-occgen lr: occluded fraction, left view: mean {:.2}% (min {:.2}%, max {:.2}%)", 100.0 * s.mean, 100.0 * s.min, 100.0 * s.max);
            }
            if let Some(p) = &report.goat_list {
                outln!("goat-occgen lr: GOAT file list {}", p.display());
            }
        },
    ))
}

/// Prints a batch run's errors (stderr) and its summary (stdout: JSON, or `text`), and returns
/// the exit code: 0, or 1 when any frame failed.
fn finish<R: serde::Serialize>(
    report: &R,
    errors: &[String],
    failed: usize,
    json: bool,
    text: impl FnOnce(),
) -> u8 {
    for e in errors {
        print_error("goat-occgen", e);
    }
    if json {
        outln!(
            "{}",
            serde_json::to_string_pretty(report).expect("serialisable")
        );
    } else {
        text();
    }
    if failed == 0 {
        EXIT_OK
    } else {
        EXIT_PROBLEMS
    }
}

fn flip(a: FlipArgs) -> goat_data::Result<u8> {
    let (convention, check, outputs) = a.check.resolve();
    let pairs = match (&a.pairs, &a.manifest) {
        (_, Some(m)) => ImagePair::from_manifest(&goat_data::manifest::read(m)?),
        (Some(list), None) => ImagePair::from_list(list, &goat_data::io::read_text(list)?)?,
        (None, None) => ImagePair::from_manifest(&goat_data::layout::scan(&a.root)?),
    };
    if pairs.is_empty() {
        return Err(goat_data::Error::config(
            "occgen",
            "no stereo pair found (try --pairs or --manifest)",
        )
        .at(&a.root));
    }
    let model_path = match &a.model {
        Some(p) => p.clone(),
        None => goat_data::model::default_model_path()?,
    };
    let load = LoadOptions {
        spec: a.spec.as_deref().map(ModelSpec::load).transpose()?,
        provider: match a.provider {
            ProviderArg::Cpu => Provider::Cpu,
            ProviderArg::Cuda => Provider::Cuda,
        },
        ort_lib: a.ort_lib.clone(),
        sessions: a.sessions,
        threads: a.threads,
    };
    let model = OnnxModel::load(&model_path, &load)?;
    let digest = goat_data::model::file_digest(&model_path)?;
    let opts = FlipOptions {
        check,
        convention: convention.name().to_string(),
        outputs,
        disparity: match a.disp_format {
            DispFormatArg::Pfm => DispFormat::Pfm,
            DispFormatArg::KittiPng => DispFormat::KittiPng,
        },
        fill: match a.fill {
            FillArg::Background => Fill::Background,
            FillArg::None => Fill::None,
        },
        share: a.share.share()?,
        overwrite: a.overwrite,
        limits: Default::default(),
        allow_outside_root: a.allow_outside_root,
    };
    let bar = progress(pairs.len() as u64, a.quiet);
    let report = run_flip(&model, &digest, &a.root, &a.out, &pairs, &opts, &bar)?;
    Ok(finish(
        &report,
        &report.errors,
        report.failed + report.list_refused,
        a.json,
        || {
            outln!(
            "goat-occgen flip: {} frames ({} of this share): {} written, {} already done, {} failed; model {}; convention {}",
            report.frames, report.assigned, report.written, report.skipped, report.failed,
            model_path.display(), report.convention
        );
            if let Some(s) = report.occluded_left {
                outln!("goat-occgen flip: pseudo-occluded fraction, left view: mean {:.2}% (min {:.2}%, max {:.2}%)", 100.0 * s.mean, 100.0 * s.min, 100.0 * s.max);
            }
            for g in &report.agreement {
                outln!("goat-occgen flip: {}: pseudo left disparity vs ground truth: bad-3 {:.2}%, EPE {:.3} px over {} pixels", g.key, g.bad3, g.epe, g.pixels);
            }
            let t = report.seconds;
            if report.written > 0 {
                outln!(
                    "goat-occgen flip: {:.2} s per frame ({:.2} s in the model, overhead {:.1}%)",
                    t.frames / report.written as f64,
                    t.model / report.written as f64,
                    t.overhead_percent
                );
            }
            if let Some(p) = &report.goat_list {
                outln!("goat-occgen flip: GOAT file list {}", p.display());
            }
        },
    ))
}

fn main() -> ExitCode {
    let r = match Cli::parse().command {
        Command::Lr(a) => lr(a),
        Command::Flip(a) => flip(a),
    };
    exit_code("goat-occgen", r)
}
