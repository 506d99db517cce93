//! NVIDIA Falling Things (FAT) depth PNGs: uint16 depth in units of 0.1 mm, converted to
//! disparity with the camera's focal length and the 6 cm baseline.
//!
//! `d = fx · 0.06 m / (v / 10000)` = `fx · 600 / v`; `v = 0` (no depth) means no ground truth
//! (GOAT `file_io.py depth2disp`, RAFT-Stereo `readDispFallingThings`; `docs/datasets.md`,
//! Falling Things). `fx` comes from `_camera_settings.json` (768.16 for the 960x540 renders).

use serde::Deserialize;

use super::png_io;
use crate::disparity::{check_factor, DisparityMap};
use crate::error::{Error, Result};
use crate::limits::Limits;

const CTX: &str = "falling-things";

/// The stereo baseline of the Falling Things cameras, in metres.
pub const BASELINE_M: f64 = 0.06;
/// Depth units per metre in the depth PNGs.
pub const UNITS_PER_M: f64 = 10_000.0;

#[derive(Deserialize)]
struct Settings {
    camera_settings: Vec<Camera>,
}

#[derive(Deserialize)]
struct Camera {
    #[serde(default)]
    name: String,
    intrinsic_settings: Intrinsics,
}

#[derive(Deserialize)]
struct Intrinsics {
    fx: f64,
}

/// Reads `fx` of the first camera (the left one, as RAFT-Stereo does) from
/// `_camera_settings.json`.
pub fn parse_camera_fx(json: &str) -> Result<f64> {
    let s: Settings = serde_json::from_str(json)
        .map_err(|e| Error::decode(CTX, format!("camera settings: {e}")))?;
    let cam = s
        .camera_settings
        .first()
        .ok_or_else(|| Error::decode(CTX, "camera settings list no camera"))?;
    let fx = cam.intrinsic_settings.fx;
    if !(fx.is_finite() && fx > 0.0) {
        return Err(Error::decode(
            CTX,
            format!(
                "camera {:?} has fx {fx}, expected a positive number",
                cam.name
            ),
        ));
    }
    Ok(fx)
}

fn check_fx(fx: f64) -> Result<()> {
    check_factor(CTX, fx, "fx must be positive")
}

/// Decodes a depth PNG into disparity with focal length `fx` (pixels).
pub fn decode(bytes: &[u8], fx: f64, limits: &Limits) -> Result<DisparityMap> {
    check_fx(fx)?;
    let k = fx * BASELINE_M * UNITS_PER_M;
    png_io::decode_map(bytes, limits, CTX, move |v: u16| {
        // The quotient for every value and a select (no branch per pixel; see `png16`).
        let d = DisparityMap::canonical((k / f64::from(v)) as f32);
        if v == 0 {
            DisparityMap::INVALID
        } else {
            d
        }
    })
}

/// Encodes disparity as a depth PNG (`v = round(fx · 600 / d)`); a depth beyond 6.5535 m or a
/// non-positive disparity is an error naming the pixel.
pub fn encode(map: &DisparityMap, fx: f64) -> Result<Vec<u8>> {
    check_fx(fx)?;
    let k = fx * BASELINE_M * UNITS_PER_M;
    let raw = map.encode_values(0u16, |x, y, d| {
        let v = (k / f64::from(d)).round();
        if !(d > 0.0 && (1.0..=65535.0).contains(&v)) {
            return Err(Error::encode(
                CTX,
                format!("disparity {d} at ({x}, {y}) is outside the depth PNG's range at fx {fx}"),
            ));
        }
        Ok(v as u16)
    })?;
    png_io::encode_grey16(map.width(), map.height(), &raw, CTX)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn raw_depth_round_trip(raw in prop::collection::vec(any::<u16>(), 12)) {
            // Depth -> disparity -> depth gives back the stored units exactly.
            let png = png_io::encode_grey16(4, 3, &raw, "t").unwrap();
            let fx = 768.1605834960938;
            let d = decode(&png, fx, &Limits::default()).unwrap();
            let again = png_io::decode_grey16(&encode(&d, fx).unwrap(), &Limits::default(), "t").unwrap();
            prop_assert_eq!(again.data, raw);
        }
    }

    const SETTINGS: &str = r#"{"camera_settings": [{"name": "Left", "horizontal_fov": 64,
        "intrinsic_settings": {"resX": 960, "resY": 540, "fx": 768.1605834960938,
        "fy": 768.1605834960938, "cx": 480, "cy": 270, "s": 0},
        "captured_image_size": {"width": 960, "height": 540}}]}"#;

    #[test]
    fn converts_depth_to_disparity_like_goat() {
        let fx = parse_camera_fx(SETTINGS).unwrap();
        assert_eq!(fx, 768.1605834960938);
        // 1 m depth = 10000 units -> 768.16 * 0.06 / 1 = 46.09 px.
        let png = png_io::encode_grey16(2, 1, &[10_000, 0], "t").unwrap();
        let d = decode(&png, fx, &Limits::default()).unwrap();
        assert!((d.get(0, 0) - 46.089_634).abs() < 1e-4, "{}", d.get(0, 0));
        assert_eq!(d.valid(1, 0), None);
        let back = decode(&encode(&d, fx).unwrap(), fx, &Limits::default()).unwrap();
        assert_eq!(back, d);
    }

    #[test]
    fn errors() {
        let e = parse_camera_fx(r#"{"camera_settings": []}"#).unwrap_err();
        assert!(e.message().contains("no camera"), "{e}");
        let m = DisparityMap::new(1, 1, vec![0.0]).unwrap();
        assert!(encode(&m, 768.0)
            .unwrap_err()
            .message()
            .contains("disparity 0 at (0, 0)"));
    }
}
