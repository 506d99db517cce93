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
//! ## Features
//!
//! `onnx` (ONNX Runtime, loaded at run time), `parquet` (Parquet shards), `hdf5` (Spring
//! `.dsp5`, `.h5`) and `exr` (OpenEXR), all on by default. Without one, the formats it brings
//! are still recognised and give an error naming the feature ([`Problem::FeatureDisabled`]);
//! everything else works the same.
//!
//! ## Example
//!
//! A stereo pair's ground truth in both views, its occlusion masks by the left-right check as
//! GOAT's training code computes them, written as GOAT reads them, and the ground truth stored
//! the way KITTI and Middlebury store theirs.
//!
//! ```
//! use goat_data::{formats, Convention, DisparityMap, Label, Limits};
//!
//! // One row of a scene: a background at disparity 2 and, in left columns 6 and 7, a nearer
//! // object at disparity 4 (right columns 2 and 3) that hides left columns 4 and 5 from the
//! // right camera.
//! let mut l = vec![2.0; 12];
//! l[6..8].fill(4.0);
//! let mut r = vec![2.0; 12];
//! r[2..4].fill(4.0);
//! let (left, right) = (DisparityMap::new(12, 1, l).unwrap(), DisparityMap::new(12, 1, r).unwrap());
//!
//! // STTR's and GOAT's `find_occ_mask` rule, bit for bit (docs/conventions.md).
//! let (labels_left, _labels_right) = Convention::Sttr.check().run(&left, &right).unwrap();
//! assert_eq!(labels_left.get(0, 0), Label::OutOfView); // x - d < 0: not in the right image
//! assert_eq!(labels_left.get(4, 0), Label::Occluded); // behind the object, seen from the right
//! assert_eq!(labels_left.get(6, 0), Label::Visible); // the object, seen by both cameras
//! let occluded = labels_left.occlusion_mask(); // true = occluded or out of view
//!
//! // The mask as GOAT's loaders read it (`.npy`, bool) and as STTR's (1-bit PNG).
//! let npy = formats::npy::encode_mask(&occluded).unwrap();
//! assert_eq!(formats::npy::decode_mask(&npy, &Limits::default()).unwrap(), occluded);
//! let png = formats::encode_mask_png(&occluded).unwrap();
//! assert!(png.starts_with(b"\x89PNG"));
//!
//! // KITTI's 16-bit PNG: 0 on disk means "no ground truth".
//! let sparse = DisparityMap::new(3, 1, vec![12.5, DisparityMap::INVALID, 0.75]).unwrap();
//! let kitti = formats::kitti::encode(&sparse, formats::kitti::Overflow::Error).unwrap();
//! assert_eq!(formats::kitti::decode(&kitti, &Limits::default()).unwrap(), sparse);
//!
//! // Middlebury's PFM: invalid pixels become +inf; rows are stored bottom to top.
//! let pfm = formats::pfm::encode_disparity(&sparse).unwrap();
//! assert!(pfm.starts_with(b"Pf\n3 1\n-1\n"));
//! let back = formats::pfm::decode_disparity(&pfm, &Limits::default(), Default::default());
//! assert_eq!(back.unwrap(), sparse);
//! ```
//!
//! The same in a file-based job: [`occgen::run_lr`] over a dataset (`goat-occgen lr`), with every
//! output written under a temporary name and renamed, resumable, and split over workers.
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
pub mod loader;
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
