use super::*;
use crate::synth::sparsify_like_lidar;
use crate::{Convention, Label};

fn synth_sample(i: u64) -> StereoSample {
    StereoSample::from(crate::testutil::small_scene(9, i))
}

#[test]
fn identity_parameters_return_the_input() {
    let s = synth_sample(0);
    let p = Pipeline {
        ops: vec![
            Op::Chromatic {
                prob: 1.0,
                brightness: [1.0, 1.0],
                contrast: [1.0, 1.0],
                gamma: [1.0, 1.0],
                asymmetric_prob: 0.5,
            },
            Op::VerticalOffset {
                prob: 1.0,
                range: [0.0, 0.0],
            },
            Op::VerticalFlip { prob: 0.0 },
            Op::AsymmetricMask {
                prob: 0.0,
                min_size: [40, 40],
                max_size: [120, 180],
                max_count: 1,
                update_occlusion: true,
            },
            Op::SwapFlip { prob: 0.0 },
        ],
    };
    let (out, log) = p.apply(&s, 1, "k").unwrap();
    assert_eq!(out, s);
    assert_eq!(log.len(), 5);
}

#[test]
fn flips_twice_are_the_identity() {
    let s = synth_sample(1);
    let mut t = s.clone();
    vertical_flip(&mut t);
    assert_ne!(t, s);
    vertical_flip(&mut t);
    assert_eq!(t, s);
    swap_flip(&mut t);
    assert_ne!(t, s);
    swap_flip(&mut t);
    assert_eq!(t, s);
}

#[test]
fn confidences_move_with_their_views() {
    // Each view's lr_error made equal to its disparity: every geometric op must keep them
    // equal (moved, swapped and mirrored together, never resampled).
    let mut s = synth_sample(2);
    s.truth.lr_error_left = s.truth.disp_left.clone();
    s.truth.lr_error_right = s.truth.disp_right.clone();
    let check = |t: &StereoSample, what: &str| {
        assert_eq!(t.truth.lr_error_left, t.truth.disp_left, "{what}: left");
        assert_eq!(t.truth.lr_error_right, t.truth.disp_right, "{what}: right");
        t.check().unwrap();
    };
    vertical_flip(&mut s);
    check(&s, "vertical flip");
    swap_flip(&mut s);
    check(&s, "swap-flip");
    crop(&mut s, 3, 5, 20, 16);
    check(&s, "crop");
    assert_eq!(s.size(), (20, 16));
    // A different right confidence stays the right view's through the swap.
    let mut t = synth_sample(3);
    t.truth.lr_error_left = t.truth.disp_left.clone();
    t.truth.lr_error_right = None;
    swap_flip(&mut t);
    assert!(t.truth.lr_error_left.is_none() && t.truth.lr_error_right.is_some());
}

#[test]
fn swap_flip_keeps_left_right_consistency() {
    // After the swap-flip the new pair is again a valid stereo pair: the check on the new
    // disparities gives the old right labels, mirrored.
    let s = synth_sample(2);
    let mut t = s.clone();
    swap_flip(&mut t);
    let labels = |s: &StereoSample| {
        let (l, r) = (s.truth.disp_left.as_ref(), s.truth.disp_right.as_ref());
        let check = Convention::Middlebury.check();
        check.run(l.unwrap(), r.unwrap()).unwrap()
    };
    let ((ll, _), (_, old_r)) = (labels(&t), labels(&s));
    let (w, h) = s.size();
    let mut same = 0;
    for y in 0..h {
        for x in 0..w {
            same +=
                usize::from(ll.get(x, y).is_occluded() == old_r.get(w - 1 - x, y).is_occluded());
        }
    }
    assert!(same as f64 > 0.99 * (w * h) as f64, "{same}");
}

#[test]
fn integer_vertical_offsets_shift_rows_exactly() {
    let s = synth_sample(3);
    let (w, h) = (s.right.width(), s.right.height());
    for dy in [-2i32, 1, 2] {
        let o = vertical_offset(&s.right, dy as f32);
        for y in 0..h {
            let src = (y as i32 + dy).clamp(0, h as i32 - 1) as u32;
            for x in 0..w {
                assert_eq!(o.get_pixel(x, y), s.right.get_pixel(x, src));
            }
        }
    }
    // A half-pixel offset averages neighbouring rows.
    let o = vertical_offset(&s.right, 0.5);
    let (a, b) = (s.right.get_pixel(5, 10)[0], s.right.get_pixel(5, 11)[0]);
    assert!((i32::from(o.get_pixel(5, 10)[0]) - (i32::from(a) + i32::from(b)) / 2).abs() <= 1);
}

#[test]
fn lab_round_trip_is_exact_at_8_bits() {
    let mut worst = 0i32;
    for r in (0..=255).step_by(5) {
        for g in (0..=255).step_by(5) {
            for b in (0..=255).step_by(5) {
                let c = [r as u8, g as u8, b as u8];
                let back = lab_to_srgb(srgb_to_lab(c));
                for k in 0..3 {
                    worst = worst.max((i32::from(back[k]) - i32::from(c[k])).abs());
                }
            }
        }
    }
    assert_eq!(worst, 0, "round trip error must stay below 1/255");
    // White is L = 100, a = b = 0.
    let w = srgb_to_lab([255, 255, 255]);
    assert!(
        (w[0] - 100.0).abs() < 1e-3 && w[1].abs() < 1e-2 && w[2].abs() < 1e-2,
        "{w:?}"
    );
}

#[test]
fn transfer_matches_target_statistics_within_one_percent() {
    // A target within the gamut's reach (a real-image target far outside it would clip): the
    // source's statistics moved and narrowed.
    let src = synth_sample(4).left;
    let s = lab_stats([&src]).unwrap();
    let target = LabStats {
        mean: [s.mean[0] + 4.0, s.mean[1] - 3.0, s.mean[2] + 3.0],
        std: s.std.map(|v| v * 0.9),
    };
    let mut img = src.clone();
    transfer_lab(&mut img, &target).unwrap();
    let got = lab_stats([&img]).unwrap();
    for k in 0..3 {
        let scale = target.mean[k].abs().max(target.std[k]);
        assert!(
            (got.mean[k] - target.mean[k]).abs() <= 0.01 * scale,
            "mean {k}: {got:?} vs {target:?}"
        );
        assert!(
            (got.std[k] - target.std[k]).abs() <= 0.01 * target.std[k],
            "std {k}: {got:?} vs {target:?}"
        );
    }
    let mut running = target;
    running.update_running(
        &LabStats {
            mean: [0.0; 3],
            std: [0.0; 3],
        },
        0.95,
    );
    assert!((running.mean[0] - 0.05 * target.mean[0]).abs() < 1e-9);
}

#[test]
fn masking_updates_occlusion_exactly() {
    let s = synth_sample(6);
    let rects = [
        MaskRect {
            x0: 30,
            y0: 20,
            width: 50,
            height: 40,
        },
        MaskRect {
            x0: 120,
            y0: 70,
            width: 40,
            height: 45,
        },
    ];
    let mut t = s.clone();
    let newly = mask_right(&mut t, &rects, true);
    let d = s.truth.disp_left.as_ref().unwrap();
    let (w, h) = s.size();
    let (before, after) = (
        s.truth.occ_left.as_ref().unwrap(),
        t.truth.occ_left.as_ref().unwrap(),
    );
    let mut expected_new = 0;
    for y in 0..h {
        for x in 0..w {
            let target = (x as f64 - f64::from(d.get(x, y))).round() as i64;
            let hidden = rects.iter().any(|r| {
                target >= r.x0 as i64
                    && target < (r.x0 + r.width) as i64
                    && y >= r.y0
                    && y < r.y0 + r.height
            });
            assert_eq!(after.get(x, y), before.get(x, y) || hidden, "({x},{y})");
            expected_new += usize::from(hidden && !before.get(x, y));
        }
    }
    assert_eq!(newly, expected_new);
    assert!(newly > 1000, "{newly}");
    // Masked right pixels hold one colour; others are untouched; the left image is untouched.
    let c = t.right.get_pixel(30, 20);
    assert_eq!(t.right.get_pixel(79, 59), c);
    assert_eq!(t.right.get_pixel(0, 0), s.right.get_pixel(0, 0));
    assert_eq!(t.left, s.left);
    let mut u = s.clone();
    assert_eq!(mask_right(&mut u, &rects, false), 0);
    assert_eq!(u.truth.occ_left, s.truth.occ_left);
    let _ = Label::Visible;
}

#[test]
fn same_seed_same_bytes_other_key_other_draws() {
    let s = synth_sample(7);
    let mut p = goat_pipeline();
    p.ops.pop();
    p.ops.push(Op::RandomCrop { size: [96, 160] });
    let (a, la) = p.apply(&s, 42, "scene/7").unwrap();
    let (b, lb) = p.apply(&s, 42, "scene/7").unwrap();
    assert_eq!(a, b);
    assert_eq!(la, lb);
    let (_, lc) = p.apply(&s, 42, "scene/8").unwrap();
    assert_ne!(la, lc);
    // The crop is recorded and applied.
    let crop = la.iter().find(|v| v["op"] == "random_crop").unwrap();
    assert_eq!(crop["width"], 160);
    assert_eq!(a.size(), (160, 96));
}

#[test]
fn sparse_disparity_is_never_interpolated() {
    let mut s = synth_sample(8);
    let sparse = sparsify_like_lidar(s.truth.disp_left.as_ref().unwrap(), 3);
    let values: std::collections::HashSet<u32> = sparse
        .data()
        .iter()
        .filter(|v| v.is_finite())
        .map(|v| v.to_bits())
        .collect();
    s.truth.disp_left = Some(sparse.clone());
    s.truth.disp_right = None;
    s.truth.occ_right = None;
    let mut p = goat_pipeline();
    p.ops.retain(|o| !matches!(o, Op::RandomCrop { .. }));
    p.ops.push(Op::RandomCrop { size: [100, 160] });
    for k in 0..20 {
        let (out, _) = p.apply(&s, 1, &format!("k{k}")).unwrap();
        let d = out.truth.disp_left.unwrap();
        assert!(d
            .data()
            .iter()
            .filter(|v| v.is_finite())
            .all(|v| values.contains(&v.to_bits())));
    }
}

#[test]
fn pipelines_parse_from_json_with_clear_errors() {
    let p = goat_pipeline();
    let text = serde_json::to_string(&p).unwrap();
    assert_eq!(Pipeline::from_json(&text).unwrap(), p);
    let p = Pipeline::from_json(
        r#"{"ops": [{"op": "vertical_flip"}, {"op": "random_crop", "size": [32, 64]}]}"#,
    )
    .unwrap();
    assert_eq!(p.ops[0], Op::VerticalFlip { prob: 0.5 });
    let e = Pipeline::from_json(r#"{"ops": [{"op": "blur"}]}"#).unwrap_err();
    assert!(e.to_string().contains("unknown variant `blur`"), "{e}");
    let e = Pipeline::from_json(r#"{"ops": [{"op": "vertical_flip", "prob": 2}]}"#).unwrap_err();
    assert!(
        e.to_string().contains("op 0: prob 2 must be in [0, 1]"),
        "{e}"
    );
    let e =
        Pipeline::from_json(r#"{"ops": [{"op": "chromatic", "gamma": [1.2, 0.8]}]}"#).unwrap_err();
    assert!(e.to_string().contains("gamma range"), "{e}");
    let s = synth_sample(0);
    let big =
        Pipeline::from_json(r#"{"ops": [{"op": "random_crop", "size": [500, 64]}]}"#).unwrap();
    assert!(big
        .apply(&s, 0, "k")
        .unwrap_err()
        .to_string()
        .contains("larger than the sample"));
}
