//! GOAT's full augmentation chain on 960x540 pairs (chromatic with 20% asymmetric draws,
//! right-image y-offset p=0.5, vertical flip p=0.09, asymmetric masking p=0.5 with the occlusion
//! update, crop 320x640) on one thread, in pairs per second. The baseline is
//! `tools/bench/augment_opencv_baseline.py` (the same chain in the numpy + OpenCV + PIL style of
//! the augmentors GOAT borrowed from), run on the same machine.

use std::time::Instant;

use goat_data::augment::{goat_pipeline, StereoSample};
use goat_data::synth::Scene;

mod common;
use common::sceneflow_config;

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let (distinct, rounds) = if full { (8, 25) } else { (1, 1) };
    let cfg = sceneflow_config();
    let samples: Vec<StereoSample> = (0..distinct)
        .map(|i| StereoSample::from(Scene::random(&cfg, i).render()))
        .collect();
    let p = goat_pipeline();
    // Samples arrive owned (freshly decoded) in a loader; copying them is not augmentation work.
    let mut secs = 0.0;
    let mut n = 0;
    for round in 0..rounds {
        for (i, s) in samples.iter().enumerate() {
            let owned = s.clone();
            let t = Instant::now();
            let (out, _) = p.apply_owned(owned, 0, &format!("{round}/{i}")).unwrap();
            secs += t.elapsed().as_secs_f64();
            std::hint::black_box(out);
            n += 1;
        }
    }
    println!(
        "goat-augment GOAT chain, 960x540, 1 thread: {n} pairs, {:.1} pairs/s ({:.2} ms/pair)",
        n as f64 / secs,
        1000.0 * secs / n as f64
    );
}
