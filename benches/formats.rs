//! Codec throughput: PFM decode and encode at 960x540 (SceneFlow), KITTI PNG decode at 1242x375,
//! next to a plain copy of the same bytes as the memory-speed baseline PFM decode should approach.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use goat_data::formats::{kitti, pfm};
use goat_data::synth::{sparsify_like_lidar, Scene, SynthConfig};
use goat_data::{DisparityMap, Limits};
use std::hint::black_box;

fn scene_map(w: usize, h: usize) -> DisparityMap {
    let cfg = SynthConfig {
        width: w,
        height: h,
        seed: 1,
        max_disparity: 120.0,
        ..Default::default()
    };
    Scene::random(&cfg, 0).render().disp_left
}

fn bench(c: &mut Criterion) {
    let map = scene_map(960, 540);
    let bytes = pfm::encode_disparity(&map).unwrap();
    let mut g = c.benchmark_group("pfm-960x540");
    g.throughput(Throughput::Bytes(bytes.len() as u64));
    g.bench_function("baseline-copy", |b| b.iter(|| black_box(bytes.to_vec())));
    g.bench_function("decode", |b| {
        b.iter(|| {
            pfm::decode_disparity(black_box(&bytes), &Limits::default(), Default::default())
                .unwrap()
        })
    });
    g.bench_function("encode", |b| {
        b.iter(|| pfm::encode_disparity(black_box(&map)).unwrap())
    });
    g.finish();

    let dense = scene_map(1242, 375);
    let sparse = sparsify_like_lidar(&dense, 3);
    let png = kitti::encode(&sparse, kitti::Overflow::Error).unwrap();
    let mut g = c.benchmark_group("kitti-png-1242x375");
    // Throughput in decoded bytes (2 per pixel), the figure comparable across files.
    g.throughput(Throughput::Bytes((1242 * 375 * 2) as u64));
    g.bench_function("decode", |b| {
        b.iter(|| kitti::decode(black_box(&png), &Limits::default()).unwrap())
    });
    g.bench_function("encode", |b| {
        b.iter(|| kitti::encode(black_box(&sparse), kitti::Overflow::Error).unwrap())
    });
    g.finish();

    // Metrics of a dense prediction (with 0.5% holes to interpolate) against the sparse ground
    // truth, next to decoding the two PNGs they would come from.
    let mut pred = dense.clone();
    for i in (0..1242 * 375).step_by(200) {
        pred.set(i % 1242, i / 1242, f32::INFINITY);
    }
    let pred_png = kitti::encode(&pred, kitti::Overflow::Error).unwrap();
    let mut g = c.benchmark_group("metrics-1242x375");
    g.bench_function("baseline-decode-two-pngs", |b| {
        b.iter(|| {
            kitti::decode(black_box(&png), &Limits::default()).unwrap();
            kitti::decode(black_box(&pred_png), &Limits::default()).unwrap()
        })
    });
    g.bench_function("kitti2015-d1", |b| {
        b.iter(|| goat_data::metrics::kitti2015_d1(black_box(&pred), &sparse, None).unwrap())
    });
    g.bench_function("epe-bad1-bad3", |b| {
        b.iter(|| {
            let mut e = goat_data::metrics::DisparityErrors::new(&[1.0, 3.0]);
            e.add(black_box(&pred), &sparse, None).unwrap();
            e
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
