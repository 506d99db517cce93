//! # goat-data
//!
//! Training-ready ground truth for occlusion-aware stereo networks (GOAT, STTR, RAFT-Stereo ...):
//! exact codecs for the field's disparity formats, synthetic stereo scenes with exact occlusion
//! labels, and the building blocks of the `goat-*` command-line tools.
//!
//! ## Overview
//! - [`DisparityMap`] is the one in-memory disparity type; a pixel without ground truth holds
//!   [`DisparityMap::INVALID`] whatever format it came from. [`Mask`] and [`LabelMap`] hold
//!   binary masks and per-pixel occlusion [`Label`]s.
//! - [`formats`] reads and writes PFM, KITTI 16-bit PNG, scaled 8-bit PNG/PGM, Middlebury masks
//!   and `calib.txt`, Falling Things depth, EXR, NPY and RGB images. [`read_disparity`] detects
//!   the format by magic bytes, then extension.
//! - [`synth`] renders procedural stereo scenes with exact left/right disparity and occlusion.
//! - [`LrCheck`] is the left-right consistency check, with named [`Convention`]s that reproduce
//!   published masks bit for bit; [`dataset`] is the one place that knows dataset layouts (every
//!   tool's frames come from its scan), [`pairs`] holds the both-view frames the check takes, and
//!   [`occgen`] runs the check over a dataset (`goat-occgen lr`).
//! - [`model`] runs stereo networks exported to ONNX (through ONNX Runtime, with specs for the
//!   field's exports) behind the [`model::StereoModel`] trait; [`occgen::flip`] builds pseudo occlusion
//!   by flipped inference where only one view has ground truth (`goat-occgen flip`).
//! - [`manifest`] is the JSON Lines sample list every tool shares, [`dataset::scan`] builds it
//!   from a dataset tree, and [`validate`] reports every problem of a dataset or shard directory.
//! - [`augment`] applies GOAT's augmentations to whole samples; [`shard`] writes WebDataset tar
//!   shards.
//! - [`metrics`] implements the benchmarks' metrics (KITTI devkit, MiddEval3 `evaldisp`,
//!   occlusion IoU) and [`eval`] applies them to files (`goat-eval`); [`report`] renders tables.
//! - [`inspect`] summarises a disparity file and warns about suspicious content; [`colormap`]
//!   renders a map for viewing.
//! - [`rng`] derives seeds and draws reproducible numbers; [`srgb`] is the sRGB transfer function.
//!
//! Every decoder checks the declared size against [`Limits`] before allocating, and every error
//! names the file and the offending value.
//!
//! ## Example
//! ```
//! use goat_data::{formats, DisparityMap, Limits};
//!
//! // A KITTI-style map: 0 on disk means "no ground truth".
//! let map = DisparityMap::new(3, 1, vec![12.5, DisparityMap::INVALID, 0.75]).unwrap();
//! let png = formats::kitti::encode(&map, formats::kitti::Overflow::Error).unwrap();
//! let back = formats::kitti::decode(&png, &Limits::default()).unwrap();
//! assert_eq!(back, map);
//!
//! // The same map as PFM: invalid pixels become +inf, as in Middlebury ground truth.
//! let pfm = formats::pfm::encode_disparity(&map).unwrap();
//! assert!(pfm.starts_with(b"Pf\n3 1\n-1\n"));
//! assert_eq!(formats::pfm::decode_disparity(&pfm, &Limits::default(), Default::default()).unwrap(), map);
//! ```
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod augment;
pub mod batch;
pub mod colormap;
pub mod dataset;
mod disparity;
mod error;
pub mod eval;
pub mod formats;
pub mod inspect;
pub mod io;
mod journal;
mod labels;
mod limits;
pub mod manifest;
pub mod metrics;
pub mod model;
pub mod occgen;
mod occlusion;
pub mod pairs;
pub mod paths;
pub mod report;
pub mod resample;
pub mod rng;
pub mod shard;
pub mod srgb;
pub mod synth;
#[cfg(test)]
mod testutil;
pub mod validate;

pub use disparity::{DisparityMap, Mask};
pub use error::{Error, ErrorKind, Problem, Result};
pub use formats::{read_disparity, write_disparity, DisparityFormat, ReadOptions, WriteOptions};
pub use labels::{Label, LabelMap};
pub use limits::Limits;
pub use occlusion::{Boundary, Convention, LeftOnly, LrCheck, Rounding, UnknownTarget};
