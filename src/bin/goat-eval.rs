//! goat-eval: disparity and occlusion metrics that follow the benchmarks' evaluation code.

use std::process::ExitCode;

use clap::Parser;
use goat_data::cli::eval::{DispArgs, OccArgs, ShippedArgs};
use goat_data::cli::exit_code;

/// Evaluate stereo predictions with the field's metrics: EPE and bad-x, KITTI 2015 D1, KITTI 2012
/// Out-x, Middlebury evaldisp, ETH3D two-view, occlusion precision/recall/IoU.
#[derive(Parser, Debug)]
#[command(version, max_term_width = 100, help_expected = true)]
enum Command {
    /// Disparity metrics of a prediction (file or directory) against ground truth.
    Disp(DispArgs),
    /// Occlusion metrics of a predicted mask against a ground-truth mask.
    Occ(OccArgs),
    /// Occlusion metrics of predicted masks (`goat-occgen flip --out PRED`) against the masks a
    /// dataset ships (MPI Sintel's `occlusions/`), frame by frame and pooled.
    Shipped(ShippedArgs),
}

fn main() -> ExitCode {
    let r = match Command::parse() {
        Command::Disp(a) => a.run(),
        Command::Occ(a) => a.run(),
        Command::Shipped(a) => a.run(),
    };
    exit_code("goat-eval", r)
}
