//! Depth maps converted to disparity with a camera's baseline and focal length: `d = B·f / z`.
//!
//! - TartanAir (`docs/dataset-families.md`): float32 `.npy` depth in metres,
//!   `B·f = 0.25 m × 320 px = 80`; a depth that is not positive and finite has no disparity.
//! - Virtual KITTI 2: 16-bit grey PNG depth in centimetres, `z = v / 100`; the baseline is
//!   0.532725 m and `f` comes from the scene's `intrinsic.txt` (`K[0,0]`, 725.0087 in the
//!   release); `v = 0` and the far plane `v = 65535` (655.35 m, the sky) have no disparity.
//!
//! - TartanAir V2 (`docs/dataset-families.md`, TartanAir V2): float32 depth in metres packed
//!   into an 8-bit RGBA PNG, read by tartanairpy as `cv2.imread(..., IMREAD_UNCHANGED)
//!   .view("<f4")`: cv2 hands the channels over as B, G, R, A, so the little-endian bytes of
//!   the float are `[B, G, R, A]` of the file's pixel; `B·f = 80` as in V1.
//!
//! - SYNTHIA-SF (`docs/dataset-families.md`, SYNTHIA-SF; third-party readers only): depth as
//!   a 24-bit integer in an 8-bit RGB PNG, CARLA's convention, `z = (R + 256 G + 65536 B) /
//!   (2^24 - 1) · 1000` metres with R the first channel of an RGB read; `B·f = 0.6 m ×
//!   847.630211643 px`. A zero depth has no disparity (the third-party reader clamps it to
//!   0.1 m, a disparity of 5086 px that no training keeps), nor has the far plane, the largest
//!   code (1000 m, the sky: 0.51 px if read as a depth; one of the third-party readers drops
//!   depths from 1000 m, as Virtual KITTI 2's far plane is no depth).
//! - StereoCarla (`docs/dataset-families.md`, StereoCarla; OpenStereo's reader): a 16-bit grey
//!   PNG of the left view's depth in centimetres, `d = B_cm · 1385.64 / z_cm`, the baseline
//!   named by the right camera's folder (`baseline_054` = 54 cm); `v = 0` has no disparity.
//!
//! - Dynamic Replica (`docs/dataset-families.md`, Dynamic Replica; its `dynamic_stereo_datasets.py`
//!   `_load_16big_png_depth`): a 16-bit grey PNG whose values are the bits of a float16 depth;
//!   `d = fx · baseline / z` with the per-frame camera of the annotation file, and a depth below
//!   `1e-5` (its `depth_eps`) has no disparity.
//!
//! Falling Things' depth PNG (0.1 mm units) has its own module, [`super::falling_things`].

use super::{npy, png_io};
use crate::disparity::{check_factor, DisparityMap};
use crate::error::{Error, Result};
use crate::limits::Limits;

/// TartanAir's focal length in pixels (640x480 images).
pub const TARTANAIR_FX: f64 = 320.0;
/// TartanAir's stereo baseline in metres.
pub const TARTANAIR_BASELINE_M: f64 = 0.25;
/// TartanAir's `B·f` (metres · pixels): 0.25 m baseline, 320 px focal length.
pub const TARTANAIR_BF: f64 = TARTANAIR_FX * TARTANAIR_BASELINE_M;
/// Virtual KITTI 2's stereo baseline in metres.
pub const VKITTI2_BASELINE_M: f64 = 0.532_725;
/// Virtual KITTI 2's depth PNG units per metre (centimetres).
pub const VKITTI2_UNITS_PER_M: f64 = 100.0;
/// Virtual KITTI 2's focal length in pixels (`K[0,0]` of every camera in the release's
/// `intrinsic.txt`; OpenStereo hard-codes it): the value used where a scene's `intrinsic.txt`
/// is missing.
pub const VKITTI2_FX: f64 = 725.0087;
/// Virtual KITTI 2's far-plane value (no depth).
pub const VKITTI2_FAR: u16 = 65535;
/// SYNTHIA-SF's focal length in pixels (third-party readers, "from the paper").
pub const SYNTHIA_SF_FX: f64 = 847.630_211_643;
/// SYNTHIA-SF's stereo baseline in metres (third-party readers).
pub const SYNTHIA_SF_BASELINE_M: f64 = 0.6;
/// The far plane of CARLA's 24-bit depth encoding, in metres (the largest code, `2^24 - 1`).
pub const RGB24_FAR_M: f64 = 1000.0;
/// StereoCarla's focal length in pixels (OpenStereo's `f_pix`).
pub const STEREOCARLA_FX: f64 = 1385.64;
/// Dynamic Replica's smallest depth (its `depth_eps`): below it a pixel has no disparity.
pub const DYNAMIC_REPLICA_DEPTH_EPS: f64 = 1e-5;
/// Centimetres per metre: StereoCarla's depth PNG unit.
pub const CM_PER_M: f64 = 100.0;

const CTX: &str = "depth";

fn check_bf(bf: f64) -> Result<()> {
    check_factor(CTX, bf, "baseline x focal length must be positive")
}

/// The disparity of depth `z` (metres) with `bf`; none (invalid) where `z` is not positive and
/// finite.
#[inline]
pub fn disparity_of(z: f64, bf: f64) -> f32 {
    if z.is_finite() && z > 0.0 {
        DisparityMap::canonical((bf / z) as f32)
    } else {
        DisparityMap::INVALID
    }
}

/// Converts a depth map in metres (as [`npy::decode_disparity`] reads a float32 array: non-finite
/// values already invalid) to disparity.
pub fn depth_to_disparity(depth: DisparityMap, bf: f64) -> Result<DisparityMap> {
    check_bf(bf)?;
    let (w, h) = (depth.width(), depth.height());
    let mut data = depth.into_data();
    for v in &mut data {
        *v = disparity_of(f64::from(*v), bf);
    }
    DisparityMap::from_canonical(w, h, data)
}

/// Decodes a float32/float64 `.npy` depth map in metres (TartanAir) to disparity with `bf`.
pub fn decode_npy(bytes: &[u8], bf: f64, limits: &Limits) -> Result<DisparityMap> {
    depth_to_disparity(npy::decode_disparity(bytes, limits)?, bf)
}

/// Encodes disparity as a float32 `.npy` depth map in metres, `z = bf / d` (an invalid or
/// non-positive disparity is stored as depth `+inf`, which reads back as no disparity).
pub fn encode_npy(map: &DisparityMap, bf: f64) -> Result<Vec<u8>> {
    check_bf(bf)?;
    Ok(npy::encode_f32_with(
        map.width(),
        map.height(),
        map.data(),
        |d| {
            if d.is_finite() && d > 0.0 {
                (bf / f64::from(d)) as f32
            } else {
                f32::INFINITY
            }
        },
    ))
}

/// Decodes a TartanAir V2 depth PNG (float32 metres in RGBA, [module docs](self)) to disparity
/// with `bf`.
pub fn decode_png_f32(bytes: &[u8], bf: f64, limits: &Limits) -> Result<DisparityMap> {
    check_bf(bf)?;
    png_io::decode_map(bytes, limits, "depth-png-f32", |[r, g, b, a]: [u8; 4]| {
        disparity_of(f64::from(f32::from_le_bytes([b, g, r, a])), bf)
    })
}

/// Encodes disparity as a TartanAir V2 depth PNG, `z = bf / d` as float32 in RGBA ([module
/// docs](self)); an invalid or non-positive disparity is stored as depth `+inf`, which reads
/// back as no disparity.
pub fn encode_png_f32(map: &DisparityMap, bf: f64) -> Result<Vec<u8>> {
    check_bf(bf)?;
    let px: Vec<[u8; 4]> = map
        .data()
        .iter()
        .map(|&d| {
            let z = if d.is_finite() && d > 0.0 {
                (bf / f64::from(d)) as f32
            } else {
                f32::INFINITY
            };
            let [b, g, r, a] = z.to_le_bytes();
            [r, g, b, a]
        })
        .collect();
    png_io::encode8(map.width(), map.height(), &px, "depth-png-f32")
}

/// Decodes a Dynamic Replica depth PNG (float16 bits in 16-bit grey, [module docs](self)) to
/// disparity with `bf`; a depth below [`DYNAMIC_REPLICA_DEPTH_EPS`] (or not finite) has none.
pub fn decode_png_f16(bytes: &[u8], bf: f64, limits: &Limits) -> Result<DisparityMap> {
    check_bf(bf)?;
    png_io::decode_map(bytes, limits, "depth-png-f16", |v: u16| {
        let z = f64::from(half::f16::from_bits(v).to_f32());
        if z < DYNAMIC_REPLICA_DEPTH_EPS {
            DisparityMap::INVALID
        } else {
            disparity_of(z, bf)
        }
    })
}

/// Encodes disparity as a Dynamic Replica depth PNG: the float16 (nearest) of `z = bf / d` as
/// 16-bit grey; an invalid or non-positive disparity is depth 0, which reads back as none.
pub fn encode_png_f16(map: &DisparityMap, bf: f64) -> Result<Vec<u8>> {
    encode_grey16_depth(map, bf, 0, "depth-png-f16", |d| {
        half::f16::from_f64(bf / d).to_bits()
    })
}

/// Encodes disparity as 16-bit grey depth: `code(d)` where the disparity `d` is positive and
/// finite, `none` elsewhere.
fn encode_grey16_depth(
    map: &DisparityMap,
    bf: f64,
    none: u16,
    ctx: &'static str,
    code: impl Fn(f64) -> u16,
) -> Result<Vec<u8>> {
    check_bf(bf)?;
    let raw: Vec<u16> = map
        .data()
        .iter()
        .map(|&d| {
            if d.is_finite() && d > 0.0 {
                code(f64::from(d))
            } else {
                none
            }
        })
        .collect();
    png_io::encode_grey16(map.width(), map.height(), &raw, ctx)
}

/// The depth (metres) of a CARLA 24-bit code `[r, g, b]` (R the first channel of an RGB read).
#[inline]
pub fn rgb24_depth([r, g, b]: [u8; 3]) -> f64 {
    let code = u32::from(r) | u32::from(g) << 8 | u32::from(b) << 16;
    f64::from(code) / f64::from((1u32 << 24) - 1) * RGB24_FAR_M
}

/// Decodes a 24-bit RGB depth PNG (SYNTHIA-SF, CARLA's encoding; [module docs](self)) to
/// disparity with `bf`; a zero depth has none.
pub fn decode_rgb24(bytes: &[u8], bf: f64, limits: &Limits) -> Result<DisparityMap> {
    check_bf(bf)?;
    png_io::decode_map(bytes, limits, "depth-rgb24", |p: [u8; 3]| {
        if p == [255, 255, 255] {
            DisparityMap::INVALID
        } else {
            disparity_of(rgb24_depth(p), bf)
        }
    })
}

/// Encodes disparity as a 24-bit RGB depth PNG, the code of `z = bf / d` rounded and clamped to
/// `1..=2^24 - 2` (the largest code is the far plane, no depth); an invalid or non-positive
/// disparity is code 0, which reads back as no disparity.
pub fn encode_rgb24(map: &DisparityMap, bf: f64) -> Result<Vec<u8>> {
    check_bf(bf)?;
    let max = f64::from((1u32 << 24) - 1);
    let px: Vec<[u8; 3]> = map
        .data()
        .iter()
        .map(|&d| {
            let code = if d.is_finite() && d > 0.0 {
                (bf / f64::from(d) / RGB24_FAR_M * max)
                    .round()
                    .clamp(1.0, max - 1.0) as u32
            } else {
                0
            };
            [code as u8, (code >> 8) as u8, (code >> 16) as u8]
        })
        .collect();
    png_io::encode8(map.width(), map.height(), &px, "depth-rgb24")
}

/// Decodes a 16-bit grey PNG of depth in centimetres to disparity with `bf`; `v = 0`, and `far`
/// where the release has a far-plane code, have none.
fn decode_cm(
    bytes: &[u8],
    bf: f64,
    far: Option<u16>,
    limits: &Limits,
    ctx: &'static str,
) -> Result<DisparityMap> {
    check_bf(bf)?;
    png_io::decode_map(bytes, limits, ctx, |v: u16| {
        if v == 0 || Some(v) == far {
            DisparityMap::INVALID
        } else {
            disparity_of(f64::from(v) / CM_PER_M, bf)
        }
    })
}

/// Encodes disparity as a 16-bit centimetre depth PNG: `v = round(100 · bf / d)` clamped to
/// `1..=max`; an invalid or non-positive disparity is `none`.
fn encode_cm(
    map: &DisparityMap,
    bf: f64,
    max: u16,
    none: u16,
    ctx: &'static str,
) -> Result<Vec<u8>> {
    encode_grey16_depth(map, bf, none, ctx, |d| {
        (CM_PER_M * bf / d).round().clamp(1.0, f64::from(max)) as u16
    })
}

/// Decodes a 16-bit depth PNG in centimetres (StereoCarla; [module docs](self)) to disparity
/// with `bf` (baseline in metres times focal length in pixels); `v = 0` has none.
pub fn decode_png_cm(bytes: &[u8], bf: f64, limits: &Limits) -> Result<DisparityMap> {
    decode_cm(bytes, bf, None, limits, "depth-png-cm")
}

/// Encodes disparity as a 16-bit centimetre depth PNG: `v = round(100 · bf / d)` clamped to
/// `1..=65535`; an invalid or non-positive disparity is 0 (no depth).
pub fn encode_png_cm(map: &DisparityMap, bf: f64) -> Result<Vec<u8>> {
    encode_cm(map, bf, u16::MAX, 0, "depth-png-cm")
}

/// Decodes a Virtual KITTI 2 depth PNG (centimetres) to disparity with focal length `fx`.
pub fn decode_vkitti2(bytes: &[u8], fx: f64, limits: &Limits) -> Result<DisparityMap> {
    let bf = fx * VKITTI2_BASELINE_M;
    decode_cm(bytes, bf, Some(VKITTI2_FAR), limits, "vkitti2-depth")
}

/// Encodes disparity as a Virtual KITTI 2 depth PNG: `v = round(100 · B·fx / d)`, clamped to
/// `1..=65534`; an invalid or non-positive disparity is the far plane (65535).
pub fn encode_vkitti2(map: &DisparityMap, fx: f64) -> Result<Vec<u8>> {
    let bf = fx * VKITTI2_BASELINE_M;
    encode_cm(map, bf, VKITTI2_FAR - 1, VKITTI2_FAR, "vkitti2-depth")
}

/// Reads `K[0,0]` of camera `camera` (its first line) from Virtual KITTI 2's `intrinsic.txt`
/// (`frame cameraID K[0,0] K[1,1] K[0,2] K[1,2]`, one header line, space separated).
pub fn parse_vkitti2_fx(text: &str, camera: u32) -> Result<f64> {
    let ctx = "vkitti2-intrinsics";
    let mut lines = text.lines();
    let header = lines.next().unwrap_or("");
    if !header.starts_with("frame") {
        return Err(Error::decode(
            ctx,
            format!("expected the header 'frame cameraID K[0,0] ...', got {header:?}"),
        ));
    }
    for (n, line) in lines.enumerate() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.is_empty() {
            continue;
        }
        let num = |i: usize| f.get(i).and_then(|s| s.parse::<f64>().ok());
        let (Some(_), Some(cam), Some(fx)) = (num(0), num(1), num(2)) else {
            return Err(Error::decode(
                ctx,
                format!("line {}: expected numbers, got {line:?}", n + 2),
            ));
        };
        if cam == f64::from(camera) {
            if !(fx.is_finite() && fx > 0.0) {
                return Err(Error::decode(
                    ctx,
                    format!("line {}: fx {fx} is not positive", n + 2),
                ));
            }
            return Ok(fx);
        }
    }
    Err(Error::decode(ctx, format!("no line for camera {camera}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tartanair_v2_depth_png_holds_the_float_in_bgra_byte_order() {
        // 10 m: f32 0x41200000, little-endian [00, 00, 20, 41] = cv2's [B, G, R, A], so the
        // file's pixel is R = 0x20, G = 0x00, B = 0x00, A = 0x41.
        let d = DisparityMap::new(2, 1, vec![8.0, DisparityMap::INVALID]).unwrap();
        let png = encode_png_f32(&d, TARTANAIR_BF).unwrap();
        let raw = image::load_from_memory(&png).unwrap().to_rgba8();
        assert_eq!(raw.get_pixel(0, 0).0, [0x20, 0x00, 0x00, 0x41]);
        let back = decode_png_f32(&png, TARTANAIR_BF, &Limits::default()).unwrap();
        assert_eq!(back.get(0, 0), 8.0);
        assert!(!back.get(1, 0).is_finite());
        // Read in the file's own RGBA order instead, 10 m would be another number entirely.
        let wrong = f32::from_le_bytes([0x20, 0x00, 0x00, 0x41]);
        assert!((f64::from(wrong) - 10.0).abs() > 1.0, "{wrong}");
    }

    #[test]
    fn tartanair_depth_is_80_over_z() {
        let depth = npy::encode_f32_with(4, 1, &[2.0, 0.0, f32::INFINITY, -1.0], |v| v);
        let d = decode_npy(&depth, TARTANAIR_BF, &Limits::default()).unwrap();
        assert_eq!(d.valid(0, 0), Some(40.0));
        assert_eq!((1..4).filter_map(|x| d.valid(x, 0)).count(), 0);
        let back = decode_npy(
            &encode_npy(&d, TARTANAIR_BF).unwrap(),
            80.0,
            &Limits::default(),
        );
        assert_eq!(back.unwrap(), d);
    }

    #[test]
    fn vkitti2_depth_in_centimetres_with_a_far_plane() {
        let fx = 725.0087;
        // 1000 cm = 10 m: d = 725.0087 · 0.532725 / 10.
        let bytes = png_io::encode_grey16(3, 1, &[1000, 65535, 0], "t").unwrap();
        let d = decode_vkitti2(&bytes, fx, &Limits::default()).unwrap();
        assert_eq!(d.valid(0, 0), Some((fx * 0.532725 / 10.0) as f32));
        assert_eq!((d.valid(1, 0), d.valid(2, 0)), (None, None));
        let again = decode_vkitti2(&encode_vkitti2(&d, fx).unwrap(), fx, &Limits::default());
        assert_eq!(again.unwrap(), d);
    }

    #[test]
    fn vkitti2_intrinsics_are_parsed_per_camera() {
        let t = "frame cameraID K[0,0] K[1,1] K[0,2] K[1,2]\n0 0 725.0087 725.0087 620.5 187\n0 1 725.5 725.0087 620.5 187\n";
        assert_eq!(parse_vkitti2_fx(t, 0).unwrap(), 725.0087);
        assert_eq!(parse_vkitti2_fx(t, 1).unwrap(), 725.5);
        assert!(parse_vkitti2_fx(t, 2)
            .unwrap_err()
            .message()
            .contains("camera 2"));
        assert!(parse_vkitti2_fx("x\n", 0).is_err());
        assert!(parse_vkitti2_fx("frame\n0 zero 1\n", 0)
            .unwrap_err()
            .message()
            .contains("line 2"));
    }

    #[test]
    fn rgb24_depth_is_little_endian_over_r_g_b_to_1000_m() {
        // Code 0x030201 = 197121 of 16777215 codes of 1000 m.
        assert_eq!(rgb24_depth([1, 2, 3]), 197_121.0 / 16_777_215.0 * 1000.0);
        assert_eq!(rgb24_depth([255, 255, 255]), 1000.0);
        let sky = png_io::encode8(1, 1, &[[255, 255, 255]], "t").unwrap();
        let bf0 = SYNTHIA_SF_FX * SYNTHIA_SF_BASELINE_M;
        let m = decode_rgb24(&sky, bf0, &Limits::default()).unwrap();
        assert_eq!(m.valid(0, 0), None, "the far plane (sky) has no disparity");
        let bytes = png_io::encode8(2, 1, &[[1, 2, 3], [0, 0, 0]], "t").unwrap();
        let bf = SYNTHIA_SF_FX * SYNTHIA_SF_BASELINE_M;
        let m = decode_rgb24(&bytes, bf, &Limits::default()).unwrap();
        assert_eq!(m.get(0, 0), (bf / rgb24_depth([1, 2, 3])) as f32);
        assert_eq!(m.valid(1, 0), None, "depth 0 has no disparity");
        // The other channel order (a BGR read) is a different depth: 0x010203 = 66051.
        assert!((rgb24_depth([3, 2, 1]) - rgb24_depth([1, 2, 3])).abs() > 1.0);
        let back = decode_rgb24(&encode_rgb24(&m, bf).unwrap(), bf, &Limits::default()).unwrap();
        assert_eq!(back.valid(1, 0), None);
        assert!((back.get(0, 0) - m.get(0, 0)).abs() < 1e-3);
    }

    #[test]
    fn centimetre_depth_png_round_trips_to_the_centimetre() {
        let bf = STEREOCARLA_FX * 0.54;
        let m = DisparityMap::new(3, 1, vec![10.0, 0.5, f32::NAN]).unwrap();
        let bytes = encode_png_cm(&m, bf).unwrap();
        let back = decode_png_cm(&bytes, bf, &Limits::default()).unwrap();
        let v = (CM_PER_M * bf / 10.0).round();
        assert_eq!(back.get(0, 0), (bf / (v / CM_PER_M)) as f32);
        assert_eq!(back.valid(2, 0), None, "no disparity is depth 0");
        // 0.5 px is 1496 m: beyond 65535 cm, clamped to the deepest code.
        assert_eq!(back.get(1, 0), (bf / 655.35) as f32);
    }
}
