//! Helpers shared by the benches.
// Each bench compiles this module on its own and uses a subset of it.
#![allow(dead_code)]

use std::path::Path;

use goat_data::batch::{NoProgress, WorkerShare};
use goat_data::synth::{write_dataset, Layout, SynthConfig};

/// The goat-synth scenes of the SceneFlow-size benches (960x540, seed 3, disparities up to
/// 160 px); the Python baselines are run on the same frames (`goat-synth --width 960 --height
/// 540 --max-disparity 160 --seed 3`).
pub fn sceneflow_config() -> SynthConfig {
    SynthConfig {
        width: 960,
        height: 540,
        seed: 3,
        max_disparity: 160.0,
        ..Default::default()
    }
}

/// Writes `count` of those scenes under `root` in the SceneFlow layout.
pub fn write_sceneflow_frames(root: &Path, count: u64) {
    write_dataset(
        root,
        &sceneflow_config(),
        count,
        &[Layout::Sceneflow],
        WorkerShare::default(),
        false,
        &NoProgress,
    )
    .unwrap();
}

/// Peak resident memory of this process so far (Linux `VmHWM`), in MB; NaN elsewhere.
pub fn peak_rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// Waits for the write-back of everything written so far (`sync`), so that a timed run does
/// not pay for the disk writes of the frames generated before it, or of the previous run: on a
/// disk-backed filesystem that write-back slowed the first run's writes 3-4x (measured). A
/// no-op where there is no `sync` command.
pub fn settle() {
    let _ = std::process::Command::new("sync").status();
}

/// Runs `job` on a pool of `threads` threads after [`settle`]; returns its result and its wall
/// time in seconds.
pub fn timed<T: Send>(threads: usize, job: impl FnOnce() -> T + Send) -> (T, f64) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    settle();
    let t = std::time::Instant::now();
    let r = pool.install(job);
    (r, t.elapsed().as_secs_f64())
}
