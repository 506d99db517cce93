//! The whole per-frame job of `goat-occgen lr` on 960x540 SceneFlow-size frames: read both
//! PFMs, run the check, write both views as `.npy` and PNG. Reports frames/s on one and two
//! threads, the split between decode, check and encode, and the peak memory over 1,000 frames.
//!
//! Run with `cargo bench --bench occgen`. The frames come from goat-synth (40 distinct scenes,
//! cycled to 1,000 frames with distinct outputs).

mod common;
use common::{peak_rss_mb, timed, write_sceneflow_frames};

use std::path::{Path, PathBuf};

use goat_data::batch::{NoProgress, WorkerShare};
use goat_data::dataset::{both_view_frames, PairLayout};
use goat_data::occgen::{run_lr, LrOptions, OutputFormats};
use goat_data::pairs::DisparityPair;
use goat_data::Convention;

fn frames(root: &Path, distinct: usize, total: usize) -> Vec<DisparityPair> {
    write_sceneflow_frames(root, distinct as u64);
    let (pairs, errors) = both_view_frames(root, PairLayout::Sceneflow, None, None).unwrap();
    assert!(errors.is_empty() && pairs.len() == distinct);
    (0..total)
        .map(|i| {
            let mut p = pairs[i % distinct].clone();
            p.key = format!("frame{i:05}");
            p.out_left = PathBuf::from(format!("bench/{i:05}/left"));
            p.out_right = PathBuf::from(format!("bench/{i:05}/right"));
            p
        })
        .collect()
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --benches` passes nothing: keep that quick.
    let full = std::env::args().any(|a| a == "--bench");
    let (distinct, total) = if full { (40, 1000) } else { (2, 4) };
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("data");
    let pairs = frames(&root, distinct, total);
    println!("goat-occgen lr: {total} frames of 960x540 ({distinct} distinct), writing .npy + 1-bit PNG per view");
    println!(
        "{:>8} {:>10} {:>12} {:>12} {:>12} {:>10}",
        "threads", "frames/s", "decode ms", "check ms", "encode ms", "peak MB"
    );
    // A first, unreported pass: on a disk-backed filesystem the first tree of new files in a
    // process paid ~2 ms per frame for the inode tables it had to read (measured); later runs
    // reuse the inodes freed before them, as the numpy baseline's runs do.
    for (threads, measured) in [(1, false), (1, true), (2, true)] {
        let out = tmp.path().join(format!("out{threads}-{measured}"));
        let opts = LrOptions {
            check: Convention::Sttr.check(),
            convention: "sttr".into(),
            outputs: OutputFormats {
                npy: true,
                png: true,
                middlebury: false,
            },
            read: Default::default(),
            share: WorkerShare::default(),
            vertical: false,
            overwrite: true,
            allow_outside_root: false,
        };
        let (report, secs) = timed(threads, || {
            run_lr(&root, &out, &pairs, Vec::new(), &opts, &NoProgress).unwrap()
        });
        assert_eq!(report.written, total);
        let per = |s: f64| 1000.0 * s / total as f64;
        if !measured {
            std::fs::remove_dir_all(&out).unwrap();
            continue;
        }
        println!(
            "{threads:>8} {:>10.1} {:>12.2} {:>12.2} {:>12.2} {:>10.1}",
            total as f64 / secs,
            per(report.seconds.decode),
            per(report.seconds.check),
            per(report.seconds.encode),
            peak_rss_mb()
        );
        std::fs::remove_dir_all(&out).unwrap();
    }
}
