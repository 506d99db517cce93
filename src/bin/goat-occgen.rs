//! goat-occgen: occlusion ground truth for stereo datasets.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args as ClapArgs, Parser};
use goat_data::cli::{
    exit_code, finish, positive_f32, progress, CheckArgs, DispFormatArg, FillArg, ModelArgs,
    PairLayoutArg, ResumeArgs,
};
use goat_data::occgen::flip::{run_flip, FlipOptions, ImagePair};
use goat_data::occgen::{lr_frames, run_lr, FrameSource, LrOptions};
use goat_data::ReadOptions;

/// Build occlusion masks for stereo datasets.
#[derive(Parser, Debug)]
#[command(version, max_term_width = 100, help_expected = true)]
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
    #[command(flatten)]
    model: ModelArgs,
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
    #[command(flatten)]
    job: ResumeArgs,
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
    layout: PairLayoutArg,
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
    #[command(flatten)]
    job: ResumeArgs,
}

fn lr(a: LrArgs) -> goat_data::Result<u8> {
    let (convention, check, outputs) = a.check.resolve();
    let source = FrameSource::new(a.pairs.as_deref(), a.manifest.as_deref());
    let (layout, pass) = (a.layout.into(), a.pass.as_deref());
    let (pairs, errors) = lr_frames(&a.root, source, layout, pass, a.scale)?;
    let opts = LrOptions {
        check,
        convention: convention.name().to_string(),
        outputs,
        read: ReadOptions {
            scale: a.scale,
            ..Default::default()
        },
        share: a.job.batch.share.share()?,
        overwrite: a.job.overwrite,
        allow_outside_root: a.job.allow_outside_root,
    };
    let bar = progress(a.job.batch.quiet);
    let r = run_lr(&a.root, &a.out, &pairs, errors, &opts, &bar)?;
    Ok(finish("goat-occgen", &r, a.job.batch.json, || {
        r.render_text()
    }))
}

fn flip(a: FlipArgs) -> goat_data::Result<u8> {
    let (convention, check, outputs) = a.check.resolve();
    let source = FrameSource::new(a.pairs.as_deref(), a.manifest.as_deref());
    let pairs = ImagePair::find(&a.root, source)?;
    let model_path = a.model.path()?;
    let model = a.model.load(&model_path)?;
    let digest = goat_data::model::file_digest(&model_path)?;
    let opts = FlipOptions {
        check,
        convention: convention.name().to_string(),
        outputs,
        disparity: a.disp_format.into(),
        fill: a.fill.into(),
        share: a.job.batch.share.share()?,
        overwrite: a.job.overwrite,
        limits: Default::default(),
        allow_outside_root: a.job.allow_outside_root,
    };
    let bar = progress(a.job.batch.quiet);
    let r = run_flip(&model, &digest, &a.root, &a.out, &pairs, &opts, &bar)?;
    Ok(finish("goat-occgen", &r, a.job.batch.json, || {
        r.render_text(&model_path)
    }))
}

fn main() -> ExitCode {
    let r = match Command::parse() {
        Command::Lr(a) => lr(a),
        Command::Flip(a) => flip(a),
    };
    exit_code("goat-occgen", r)
}
