//! Helpers for the unit tests.

use std::path::Path;

/// Creates `root/rel` (and its directories) holding a placeholder byte.
pub(crate) fn touch(root: &Path, rel: &str) {
    let p = root.join(rel);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, b"x").unwrap();
}

/// A temporary tree holding a placeholder file at each of `files` (relative paths).
pub(crate) fn tree(files: &[&str]) -> tempfile::TempDir {
    let t = tempfile::tempdir().unwrap();
    for f in files {
        touch(t.path(), f);
    }
    t
}

/// A rendered goat-synth scene `i` of a small configuration (200x120, disparities up to 40 px)
/// with `seed`: exact both-view ground truth for unit tests.
pub(crate) fn small_scene(seed: u64, i: u64) -> crate::synth::Rendered {
    let cfg = crate::synth::SynthConfig {
        width: 200,
        height: 120,
        seed,
        max_disparity: 40.0,
        ..Default::default()
    };
    crate::synth::Scene::random(&cfg, i).render()
}
