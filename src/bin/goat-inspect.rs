//! goat-inspect: report on disparity files, render them, convert between formats.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use goat_data::cli::{
    exit_code, positive_f32, positive_f64, print_error, ShareArgs, EXIT_OK, EXIT_PROBLEMS,
};
use goat_data::formats::{self, kitti, pfm, DisparityFormat, ReadOptions, WriteOptions};
use goat_data::inspect::{inspect_file, FileReport};
use goat_data::{colormap, out, outln, Limits};
use rayon::prelude::*;

/// Report format, size, valid fraction and range of disparity files (PFM, KITTI PNG, scaled
/// 8-bit PNG/PGM, Falling Things depth, EXR, NPY), warn about suspicious content, render them in
/// colour and convert between formats.
#[derive(Parser, Debug)]
#[command(version, max_term_width = 100, help_expected = true)]
struct Args {
    /// Disparity files to inspect.
    #[arg(required = true, value_name = "FILE")]
    files: Vec<PathBuf>,
    /// Print one JSON document instead of text.
    #[arg(long)]
    json: bool,
    /// Write a colour rendering (KITTI devkit colour map, invalid black) to this PNG. With
    /// several inputs, include `{stem}` in the path.
    #[arg(long, value_name = "PNG")]
    colorize: Option<String>,
    /// Largest disparity of the colour map (default: each map's maximum).
    #[arg(long, value_name = "PX", value_parser = positive_f32(), allow_negative_numbers = true)]
    color_max: Option<f32>,
    /// Convert to this file; the extension picks the format (.pfm, .png = KITTI 16-bit, .exr,
    /// .npy, .pgm with --out-scale). With several inputs, include `{stem}` in the path.
    #[arg(long, value_name = "OUT")]
    convert: Option<String>,
    /// Read the input as this format instead of detecting it.
    #[arg(long, value_enum, value_name = "FORMAT")]
    format: Option<InFormat>,
    /// Scale of 8-bit disparity inputs (d = v / scale): Middlebury v2 info.txt's first line.
    #[arg(long, value_name = "S", value_parser = positive_f32(), allow_negative_numbers = true)]
    scale: Option<f32>,
    /// Read 16-bit PNGs as Falling Things depth with this focal length in pixels.
    #[arg(long, value_name = "FX", conflicts_with = "camera_settings", value_parser = positive_f64(), allow_negative_numbers = true)]
    fx: Option<f64>,
    /// Read 16-bit PNGs as Falling Things depth, with fx from this `_camera_settings.json`.
    #[arg(long, value_name = "JSON")]
    camera_settings: Option<PathBuf>,
    /// Take channel 0 of a colour (PF) PFM instead of refusing it.
    #[arg(long)]
    pfm_first_channel: bool,
    /// Write scaled 8-bit output (.png or .pgm) with this scale instead of KITTI 16-bit.
    #[arg(long, value_name = "S", value_parser = positive_f32(), allow_negative_numbers = true)]
    out_scale: Option<f32>,
    /// When converting to KITTI PNG, store disparities of 256 px or more as 255.996 instead of
    /// failing.
    #[arg(long)]
    clamp: bool,
    /// Exit 1 when any file has a warning (for CI).
    #[arg(long)]
    fail_on_warning: bool,
    #[command(flatten)]
    share: ShareArgs,
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum InFormat {
    Pfm,
    Kitti,
    Scaled,
    FallingThings,
    Exr,
    Npy,
}

fn target(template: &str, input: &Path, many: bool) -> Result<PathBuf, String> {
    if many && !template.contains("{stem}") {
        return Err(format!(
            "with several inputs the output path must contain {{stem}}, got {template:?}"
        ));
    }
    let stem = input.file_stem().unwrap_or_default().to_string_lossy();
    Ok(PathBuf::from(template.replace("{stem}", &stem)))
}

fn run(mut args: Args) -> Result<u8, String> {
    if let Some(p) = &args.camera_settings {
        let text = goat_data::io::read_text(p).map_err(|e| e.to_string())?;
        let fx =
            formats::falling_things::parse_camera_fx(&text).map_err(|e| e.at(p).to_string())?;
        args.fx = Some(fx);
    }
    let share = args.share.share().map_err(|e| e.to_string())?;
    let format = match args.format {
        None => None,
        Some(InFormat::Pfm) => Some(DisparityFormat::Pfm),
        Some(InFormat::Kitti) => Some(DisparityFormat::KittiPng),
        Some(InFormat::Scaled) => Some(DisparityFormat::ScaledPng {
            scale: args.scale.ok_or("--format scaled needs --scale")?,
        }),
        Some(InFormat::FallingThings) => Some(DisparityFormat::FallingThingsDepth {
            fx: args.fx.ok_or("--format falling-things needs --fx")?,
        }),
        Some(InFormat::Exr) => Some(DisparityFormat::Exr),
        Some(InFormat::Npy) => Some(DisparityFormat::Npy),
    };
    let read = ReadOptions {
        limits: Limits::default(),
        format,
        scale: args.scale,
        fx: args.fx,
        pfm_color: if args.pfm_first_channel {
            pfm::ColorPolicy::FirstChannel
        } else {
            pfm::ColorPolicy::Error
        },
    };
    let write = WriteOptions {
        format: None,
        scale: args.out_scale,
        kitti_overflow: if args.clamp {
            kitti::Overflow::Clamp
        } else {
            kitti::Overflow::Error
        },
    };
    let many = args.files.len() > 1;
    let files: Vec<&PathBuf> = (0u64..)
        .zip(&args.files)
        .filter(|(i, _)| share.includes(*i))
        .map(|(_, f)| f)
        .collect();
    // Files are read in parallel; results come back in input order so the report is stable.
    let outcomes: Vec<Result<FileReport, String>> = files
        .par_iter()
        .map(|file| {
            let (report, map) = inspect_file(file, &read).map_err(|e| e.to_string())?;
            if let Some(t) = &args.colorize {
                let out = target(t, file, many)?;
                let img = colormap::colorize(&map, args.color_max);
                formats::write_image(&out, &image::DynamicImage::ImageRgb8(img))
                    .map_err(|e| e.to_string())?;
            }
            if let Some(t) = &args.convert {
                let out = target(t, file, many)?;
                formats::write_disparity(&out, &map, &write).map_err(|e| e.to_string())?;
            }
            Ok(report)
        })
        .collect();
    let mut reports: Vec<FileReport> = Vec::new();
    let mut errors: Vec<(PathBuf, String)> = Vec::new();
    for (file, outcome) in files.into_iter().zip(outcomes) {
        match outcome {
            Ok(r) => {
                if !args.json {
                    out!("{}", r.render_text());
                }
                reports.push(r);
            }
            Err(e) => {
                print_error("goat-inspect", &e);
                errors.push((file.clone(), e));
            }
        }
    }
    if args.json {
        let doc = serde_json::json!({
            "files": reports,
            "errors": errors.iter().map(|(p, e)| serde_json::json!({"path": p, "error": e})).collect::<Vec<_>>(),
        });
        outln!(
            "{}",
            serde_json::to_string_pretty(&doc).expect("serialisable")
        );
    }
    let warned = reports.iter().any(|r| !r.warnings.is_empty());
    Ok(if !errors.is_empty() || (args.fail_on_warning && warned) {
        EXIT_PROBLEMS
    } else {
        EXIT_OK
    })
}

fn main() -> ExitCode {
    exit_code("goat-inspect", run(Args::parse()))
}
