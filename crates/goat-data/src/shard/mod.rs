//! `goat-shards`: WebDataset tar shards that PyTorch's `webdataset` reads unchanged.
//!
//! A sample becomes adjacent members `KEY.left.png`, `KEY.right.png`, `KEY.disp.npy` (float32
//! left disparity, **0.0 where there is no ground truth**), `KEY.valid.npy` (bool, written when
//! any pixel lacks ground truth), `KEY.disp_right.npy`, `KEY.occ.npy` (bool, true = occluded)
//! when known, and `KEY.json` (dataset, sources, size, convention, augmentation and seed). Keys
//! have no dots (webdataset splits a member name at the first dot of its file name).
//!
//! The [`Plan`] (which sample goes in which shard) is a pure function of the manifest, the file
//! sizes it names and the options, so `--worker I --workers N` processes write disjoint shards
//! with no coordination. A shard is written under a temporary name, hashed while written, and
//! renamed; its `.stats.json` is written after it and marks it complete, so a rerun skips
//! complete shards and a killed run resumes. [`merge`] builds `index.json` from the stats files.
//! Tar headers are fixed (mode 0644, mtime 0, no owner), so output bytes depend only on inputs,
//! options and seed, at any thread count.
//!
//! The code, by role (every public item is re-exported here):
//!
//! - [`layout`]: the one table of a sample's members and the names of the files beside the
//!   shards, which every other part (and the Python package) takes its names from;
//! - `plan.rs`: [`ShardOptions`], the [`Plan`], shard, stats file and sample names, refused keys;
//! - `sample.rs`: a sample's members built from its manifest entry (images, disparity,
//!   validity, occlusion, metadata);
//! - `write.rs`: [`write_shards`]: tar and tar.gz shards, resume, sample records and stats files;
//! - `index.rs`: [`Index`] (`index.json`), [`merge`], the listing of `goat-shards ls`;
//! - `verify.rs`: [`verify()`] and its [`ShardProblem`]s;
//! - [`hash`], [`mixture`], [`parquet`] (Parquet shards, with the `parquet` feature) and [`set`]
//!   (one set per directory).

pub mod hash;
mod index;
pub mod layout;
pub mod mixture;
pub mod parquet;
mod plan;
mod sample;
pub mod set;
mod verify;
mod write;

pub use hash::HashAlgorithm;
pub use index::{merge, Index, IndexEntry, StatsProblem};
pub use plan::{
    check_plan_size, key_problems, max_planned_samples, plan, sample_key, shard_name, stats_name,
    KeyProblem, Plan, Planned, ShardFormat, ShardOptions,
};
pub use verify::{verify, ShardIssue, ShardProblem};
pub use write::{write_shards, SampleListing, SampleRecord, ShardReport, ShardStats};
