//! `goat-shards write`: its flags, and its run (the samples, the options of the library's
//! job, the job, and the printed summary).

use std::path::PathBuf;

use crate::{
    finish, non_negative, positive, progress, ConventionArg, HashArg, ShardFormatArg, ShareArgs,
};
use crate::{out, outln};
use crate::{print_error, status, EXIT_OK};
use clap::{Args as ClapArgs, Parser};
use goat_data::augment::Pipeline;
use goat_data::shard::{merge, verify, Index};
use goat_data::shard::{mixture, write_shards, ShardOptions};
use goat_data::{Error, Result};
use std::ffi::OsString;

/// Pack stereo samples (images, disparities, occlusion masks, metadata) into WebDataset tar
/// shards that PyTorch's `webdataset` reads with no custom code.
#[derive(Parser, Debug)]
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

/// Runs the tool on `args` (the command line, the program name first) and returns its exit code.
pub fn main(args: Vec<OsString>) -> u8 {
    crate::run_parsed("goat-shards", args, |command| match command {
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
    })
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

/// `goat-shards write`'s flags.
#[derive(clap::Args, Debug)]
pub struct WriteArgs {
    /// Dataset root (scanned for known layouts, or the root of --manifest's paths).
    pub root: PathBuf,
    /// A weighted mixture of manifests (paths relative to ROOT) instead: `FILE:WEIGHT`, repeated
    /// (e.g. `--mix sceneflow.jsonl:0.5 --mix kitti.jsonl:0.2`); sources are interleaved by their
    /// weights, a source that runs out starts over (keys `_rN`).
    #[arg(long = "mix", value_name = "FILE:WEIGHT", conflicts_with = "manifest")]
    pub mix: Vec<String>,
    /// Samples in the mixture (default: the manifests' total).
    #[arg(long, value_name = "N", requires = "mix", value_parser = positive::<usize>(), allow_negative_numbers = true)]
    pub mix_samples: Option<usize>,
    /// Take the samples from this manifest instead of scanning.
    #[arg(long, value_name = "FILE")]
    pub manifest: Option<PathBuf>,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Shard name prefix.
    #[arg(long, default_value = "shard")]
    pub prefix: String,
    /// Most samples per shard.
    #[arg(long, default_value_t = 1000, value_name = "N", value_parser = positive::<usize>(), allow_negative_numbers = true)]
    pub max_samples: usize,
    /// Most bytes per shard (estimated from the source files' sizes).
    #[arg(long, value_name = "BYTES", value_parser = positive::<u64>(), allow_negative_numbers = true)]
    pub max_bytes: Option<u64>,
    /// Augmentation pipeline JSON applied to every copy.
    #[arg(long, value_name = "JSON")]
    pub augment: Option<PathBuf>,
    /// Copies per sample.
    #[arg(long, default_value_t = 1, value_name = "K", value_parser = positive::<usize>(), allow_negative_numbers = true)]
    pub copies: usize,
    /// Run seed of the augmentation.
    #[arg(long, default_value_t = 0, value_parser = non_negative::<u64>(), allow_negative_numbers = true)]
    pub seed: u64,
    /// Convention of occlusion masks computed from both-view disparity.
    #[arg(long, value_parser = ConventionArg::sttr_first(), default_value = "sttr")]
    pub convention: ConventionArg,
    /// Shard files: WebDataset tars, or Parquet for Hugging Face `datasets` (pyarrow, polars and
    /// DuckDB read them too).
    #[arg(long, value_enum, default_value = "webdataset")]
    pub format: ShardFormatArg,
    /// Write gzip-compressed `.tar.gz` shards (webdataset reads them too).
    #[arg(long)]
    pub gzip: bool,
    /// Integrity hash of every shard and sample, recorded by name in index.json.
    #[arg(long, value_enum, default_value = "blake3")]
    pub hash: HashArg,
    /// Rewrite complete shards.
    #[arg(long)]
    pub overwrite: bool,
    /// Let the manifest's paths resolve outside ROOT (after symlinks); by default they must lie
    /// inside it.
    #[arg(long)]
    pub allow_outside_root: bool,
    /// Testing: hold each finished shard this long before renaming it into place, so a test can
    /// kill the run mid-shard at a known point.
    #[arg(long, hide = true, value_name = "MS")]
    pub hold_before_rename_ms: Option<u64>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub share: ShareArgs,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

impl WriteArgs {
    /// Runs `goat-shards write`; returns the exit code.
    pub fn run(self) -> Result<u8> {
        let entries = if self.mix.is_empty() {
            crate::entries(self.manifest.as_deref(), &self.root)?
        } else {
            mixture::read_specs(&self.mix, self.mix_samples)?
        };
        if entries.is_empty() {
            return Err(Error::config("shard", "no sample found").at(&self.root));
        }
        let pipeline = self
            .augment
            .as_ref()
            .map(|p| Pipeline::from_json(&goat_data::io::read_text(p)?).map_err(|e| e.at(p)))
            .transpose()?;
        let opts = ShardOptions {
            prefix: self.prefix,
            max_samples: self.max_samples,
            max_bytes: self.max_bytes,
            pipeline,
            copies: self.copies,
            seed: self.seed,
            convention: self.convention.into(),
            gzip: self.gzip,
            format: self.format.into(),
            hash: self.hash.into(),
            share: self.share.share()?,
            overwrite: self.overwrite,
            allow_outside_root: self.allow_outside_root,
            hold_before_rename: self
                .hold_before_rename_ms
                .map(std::time::Duration::from_millis),
        };
        let bar = progress(self.quiet);
        let r = write_shards(&self.root, &self.out, &entries, &opts, &bar)?;
        Ok(finish("goat-shards", &r, false, || r.render_text()))
    }
}
