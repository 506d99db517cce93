//! goat-occgen: occlusion ground truth for stereo datasets.

use std::process::ExitCode;

use clap::Parser;
use goat_data::cli::exit_code;
use goat_data::cli::occgen::{FlipArgs, GoatArgs, LeftOnlyArgs, LrArgs};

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
    /// Prepare one of GOAT's datasets, as downloaded, for GOAT's own loaders: occlusion masks
    /// (and KITTI pseudo ground truth, Middlebury at GOAT's resolution) at the paths GOAT's
    /// lists name, the sources placed beside them, and the lists (docs/goat.md).
    Goat(GoatArgs),
    /// Occlusion masks of the left view from its disparity alone (a z-buffer over each row's
    /// forward warp), for datasets with dense left ground truth and none for the right view
    /// (MiddEval3); sparse (LiDAR) ground truth is refused (docs/left-only.md).
    LeftOnly(LeftOnlyArgs),
}

fn main() -> ExitCode {
    let r = match Command::parse() {
        Command::Lr(a) => a.run(),
        Command::Flip(a) => a.run(),
        Command::Goat(a) => a.run(),
        Command::LeftOnly(a) => a.run(),
    };
    exit_code("goat-occgen", r)
}
