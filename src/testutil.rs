//! Helpers for the unit tests.

use std::path::Path;

/// Creates `root/rel` (and its directories) holding a placeholder byte.
pub(crate) fn touch(root: &Path, rel: &str) {
    let p = root.join(rel);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, b"x").unwrap();
}
