//! End to end from a SceneFlow-layout dataset on disk to shards: read the PNG pair, decode both
//! PFMs, compute both occlusion masks (STTR rule), encode `.npy`, write the tar. Samples/s and
//! MB/s of shard output on one and two threads. The baseline is
//! `tools/bench/shards_python_baseline.py` (numpy PFM reader, the STTR rule in numpy,
//! `webdataset.ShardWriter`) on the same frames.

mod common;
use common::{peak_rss_mb, timed, write_sceneflow_frames};

use goat_data::batch::NoProgress;
use goat_data::shard::{write_shards, ShardOptions};

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let count = if full { 40 } else { 2 };
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("data");
    write_sceneflow_frames(&root, count);
    let entries = goat_data::dataset::scan(&root).unwrap();
    println!(
        "goat-shards: {} SceneFlow-layout samples of 960x540 -> shards of 10",
        entries.len()
    );
    for threads in [1, 2] {
        let out = tmp.path().join(format!("out{threads}"));
        let opts = ShardOptions {
            max_samples: 10,
            hash: goat_data::shard::HashAlgorithm::Blake3,
            overwrite: true,
            ..Default::default()
        };
        let (r, secs) = timed(threads, || {
            write_shards(&root, &out, &entries, &opts, &NoProgress).unwrap()
        });
        let bytes: u64 = std::fs::read_dir(&out)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().ends_with(".tar"))
            .map(|e| e.metadata().unwrap().len())
            .sum();
        println!(
            "{threads} thread(s): {:.1} samples/s, {:.0} MB/s of shards ({} samples, {:.1} MB), peak {:.0} MB",
            r.samples as f64 / secs,
            bytes as f64 / 1e6 / secs,
            r.samples,
            bytes as f64 / 1e6,
            peak_rss_mb()
        );
        std::fs::remove_dir_all(&out).unwrap();
    }
    // The frames are ~200 MB: kept (for the Python baseline) only when asked, since on tmpfs
    // every kept copy is memory. The same frames come from
    // `goat-synth --count 40 --width 960 --height 540 --max-disparity 160 --layout sceneflow
    // --seed 3 --out DIR`.
    if full && std::env::var_os("GOAT_BENCH_KEEP_FRAMES").is_some() {
        println!("frames kept for the baseline: {}", root.display());
        let _ = tmp.keep();
    }
}
