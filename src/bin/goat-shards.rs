//! goat-shards: WebDataset tar shards for training, resumable and partitionable.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args as ClapArgs, Parser};
use goat_data::cli::shards::WriteArgs;
use goat_data::cli::{exit_code, print_error, status, EXIT_OK};
use goat_data::shard::{merge, verify, Index};
use goat_data::{out, outln};

/// Pack stereo samples (images, disparities, occlusion masks, metadata) into WebDataset tar
/// shards that PyTorch's `webdataset` reads with no custom code.
#[derive(Parser, Debug)]
#[command(version, max_term_width = 100, help_expected = true)]
enum Command {
    /// Write shards (this worker's share of them); a rerun skips complete shards.
    Write(WriteArgs),
    /// Write index.json from the stats files of all workers.
    Merge(DirArgs),
    /// List the shards of index.json.
    Ls(DirArgs),
    /// Check every shard: size, hash (the index's algorithm), sample records, complete
    /// samples, decodable members.
    Verify(DirArgs),
}

#[derive(ClapArgs, Debug)]
struct DirArgs {
    /// Shard directory.
    dir: PathBuf,
    /// Shard name prefix.
    #[arg(long, default_value = "shard")]
    prefix: String,
}

fn main() -> ExitCode {
    let r = match Command::parse() {
        Command::Write(a) => a.run(),
        Command::Merge(a) => merge(&a.dir, &a.prefix).map(|i| {
            outln!(
                "goat-shards: index.json lists {} shards, {} samples",
                i.shards.len(),
                i.samples
            );
            EXIT_OK
        }),
        Command::Ls(a) => Index::read(&a.dir).map(|index| {
            out!("{}", index.render_text());
            EXIT_OK
        }),
        Command::Verify(a) => verify_dir(&a),
    };
    exit_code("goat-shards", r)
}

fn verify_dir(a: &DirArgs) -> goat_data::Result<u8> {
    let (index, problems) = verify(&a.dir)?;
    for p in &problems {
        print_error("goat-shards", p);
    }
    outln!(
        "goat-shards verify: {} shards, {} samples: {} problems",
        index.shards.len(),
        index.samples,
        problems.len()
    );
    Ok(status(!problems.is_empty()))
}
