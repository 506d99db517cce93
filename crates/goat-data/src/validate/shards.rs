//! The check of a shard directory: goat-shards' verification as a validation report.

use std::collections::BTreeMap;
use std::path::Path;

use super::{Issue, Report, Severity};

/// Validates a shard directory (one with `index.json`): see [`crate::shard::verify`]. Each
/// problem is an error of kind `shard`; the "samples" are the shards.
pub fn validate_shards(dir: &Path) -> crate::Result<Report> {
    let (index, problems) = crate::shard::verify(dir)?;
    let issues: Vec<Issue> = problems
        .into_iter()
        .map(|p| Issue {
            severity: Severity::Error,
            kind: "shard",
            message: p.problem.to_string(),
            key: Some(p.shard),
            path: None,
        })
        .collect();
    Ok(Report {
        samples: index.samples,
        files: index.shards.len() + 1,
        errors: issues.len(),
        warnings: 0,
        issues,
        counts: BTreeMap::new(),
    })
}
