//! `goat-validate`: every problem of a dataset, not just the first, for CI.
//!
//! [`validate`] checks each manifest [`Entry`] in parallel (files present and readable, view
//! sizes, disparity decoding and size, values, KITTI encoding, occlusion masks against their
//! disparities) and then the dataset as a whole (duplicate keys, counts of known splits). Each
//! finding is an [`Issue`] with a severity, a stable kind, the sample's key and file, and a
//! message naming the offending value. [`Report`] renders as text, JSON or JUnit XML, and
//! [`render_html`] makes a self-contained HTML page of it with histograms and thumbnails.
//!
//! [`Entry`]: crate::manifest::Entry

mod checks;
mod html;
mod report;
mod shards;

pub use checks::{validate, ValidateOptions};
pub use html::{
    html_report_path, is_html_report, render_html, HtmlOptions, HTML_FILE, HTML_GENERATOR,
};
pub use report::{is_junit_report, Issue, Report, Severity};
pub use shards::validate_shards;

/// Expected sample counts of public splits: (dataset, split, count).
pub use crate::dataset::KNOWN_COUNTS;
