//! Codec throughput: PFM decode and encode at 960x540 (SceneFlow), KITTI PNG decode at 1242x375,
//! next to a plain copy of the same bytes as the memory-speed baseline PFM decode should approach;
//! the left-right check and the encoders of its masks at 960x540.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use goat_data::formats::{kitti, npy, pfm};
use goat_data::synth::{sparsify_like_lidar, Scene, SynthConfig};
use goat_data::{Convention, DisparityMap, Limits};
use std::hint::black_box;

fn scene(w: usize, h: usize) -> (DisparityMap, DisparityMap) {
    let cfg = SynthConfig {
        width: w,
        height: h,
        seed: 1,
        max_disparity: 120.0,
        ..Default::default()
    };
    let r = Scene::random(&cfg, 0).render();
    (r.disp_left, r.disp_right)
}

fn scene_map(w: usize, h: usize) -> DisparityMap {
    scene(w, h).0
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

    // The left-right check of both views (the core of goat-occgen lr), and the encoders of its
    // outputs; throughput in pixels of one view.
    let (left, right) = scene(960, 540);
    let mut g = c.benchmark_group("lr-check-960x540");
    g.throughput(Throughput::Elements((960 * 540) as u64));
    for conv in [Convention::Sttr, Convention::Middlebury] {
        let check = conv.check();
        g.bench_function(format!("{}-both-views", conv.name()), |b| {
            b.iter(|| check.run(black_box(&left), black_box(&right)).unwrap())
        });
    }
    let labels = Convention::Sttr.check().run_left(&left, &right).unwrap();
    g.bench_function("mask-npy", |b| {
        b.iter(|| npy::encode_mask(&black_box(&labels).occlusion_mask()).unwrap())
    });
    g.bench_function("mask-png", |b| {
        b.iter(|| goat_data::formats::encode_mask_png(&black_box(&labels).occlusion_mask()))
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
