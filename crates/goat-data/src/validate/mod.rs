//! `goat-validate`: every problem of a dataset, not just the first, for CI.
//!
//! [`validate`] checks each manifest [`Entry`] in parallel (files present and readable, view
//! sizes, disparity decoding and size, values, KITTI encoding, occlusion masks against their
//! disparities) and then the dataset as a whole (duplicate keys, counts of known splits). Each
//! finding is an [`Issue`] with a severity, a stable kind, the sample's key and file, and a
//! message naming the offending value. [`Report`] renders as text, JSON or JUnit XML.
//!
//! [`Entry`]: crate::manifest::Entry

mod checks;
mod report;
mod shards;

pub use checks::{validate, ValidateOptions};
pub use report::{is_junit_report, Issue, Report, Severity};
pub use shards::validate_shards;

/// Expected sample counts of public splits: (dataset, split, count).
pub use crate::dataset::KNOWN_COUNTS;
