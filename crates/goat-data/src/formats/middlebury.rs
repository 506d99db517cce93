//! Middlebury occlusion masks (`mask0nocc.png`) and camera calibration (`calib.txt`).
//!
//! Masks hold 255 for pixels visible in the other view, 128 for occluded ones and 0 where there is
//! no ground truth (exactly the `inf` pixels of `disp0GT.pfm`). Any other level is an error that
//! names the pixel, so a mask of another convention (a 0/1 mask) is never misread.

use super::png_io;
use crate::error::{Error, Result};
use crate::labels::{Label, LabelMap};
use crate::limits::Limits;
use serde::Serialize;

const MASK: &str = "middlebury-mask";
const CALIB: &str = "calib";

/// Decodes a Middlebury mask PNG into labels (128 becomes [`Label::Occluded`]).
pub fn decode_mask(bytes: &[u8], limits: &Limits) -> Result<LabelMap> {
    let g = super::scaled::decode_grey(bytes, limits, MASK)?;
    let mut labels = Vec::with_capacity(g.data.len());
    for (i, &v) in g.data.iter().enumerate() {
        labels.push(match v {
            255 => Label::Visible,
            128 => Label::Occluded,
            0 => Label::Unknown,
            _ => {
                return Err(Error::decode(
                    MASK,
                    format!(
                        "pixel ({}, {}) has level {v}; a Middlebury mask holds only 0, 128 and 255",
                        i % g.width,
                        i / g.width
                    ),
                ))
            }
        });
    }
    LabelMap::new(g.width, g.height, labels)
}

/// Encodes labels as a Middlebury mask PNG (occluded and out of view both become 128).
pub fn encode_mask(labels: &LabelMap) -> Result<Vec<u8>> {
    png_io::encode8(
        labels.width(),
        labels.height(),
        &labels.middlebury_levels(),
        MASK,
    )
}

/// The fields of a Middlebury 2014 / MiddEval3 / ETH3D `calib.txt`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Calib {
    /// Left camera matrix, row-major 3x3.
    pub cam0: [f64; 9],
    /// Right camera matrix, row-major 3x3.
    pub cam1: [f64; 9],
    /// Difference of the principal points' x (cx1 − cx0).
    pub doffs: f64,
    /// Baseline in millimetres.
    pub baseline: f64,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Conservative upper bound of the disparity range.
    pub ndisp: u32,
    /// Whether disparities are integers (1) or not (0).
    pub isint: Option<u32>,
    /// Tight lower bound of the disparities.
    pub vmin: Option<f64>,
    /// Tight upper bound of the disparities.
    pub vmax: Option<f64>,
    /// Average vertical disparity error (2014 only).
    pub dyavg: Option<f64>,
    /// Maximum vertical disparity error (2014 only).
    pub dymax: Option<f64>,
}

impl Calib {
    /// Focal length in pixels (`cam0[0]`).
    pub fn focal(&self) -> f64 {
        self.cam0[0]
    }
}

fn parse_matrix(v: &str, key: &str) -> Result<[f64; 9]> {
    let inner = v.trim().trim_start_matches('[').trim_end_matches(']');
    let nums: Vec<f64> = inner
        .split(|c: char| c == ';' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<f64>()
                .map_err(|_| Error::decode(CALIB, format!("{key}: {s:?} is not a number")))
        })
        .collect::<Result<_>>()?;
    nums.try_into().map_err(|n: Vec<f64>| {
        Error::decode(CALIB, format!("{key} must have 9 numbers, got {}", n.len()))
    })
}

/// Parses `calib.txt` (`key=value` lines; `cam0`/`cam1` as `[a b c; d e f; g h i]`).
pub fn parse_calib(text: &str) -> Result<Calib> {
    let mut map = std::collections::BTreeMap::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let (k, v) = line.split_once('=').ok_or_else(|| {
            Error::decode(
                CALIB,
                format!("line {}: expected key=value, got {line:?}", n + 1),
            )
        })?;
        map.insert(k.trim().to_string(), v.trim().to_string());
    }
    let get = |k: &str| -> Result<&String> {
        map.get(k)
            .ok_or_else(|| Error::decode(CALIB, format!("missing key {k:?}")))
    };
    let num = |k: &str| -> Result<f64> {
        let v = get(k)?;
        v.parse::<f64>()
            .map_err(|_| Error::decode(CALIB, format!("{k}: {v:?} is not a number")))
    };
    let int = |k: &str| -> Result<u32> {
        let v = get(k)?;
        v.parse::<u32>()
            .map_err(|_| Error::decode(CALIB, format!("{k}: {v:?} is not a non-negative integer")))
    };
    let opt_num = |k: &str| map.contains_key(k).then(|| num(k)).transpose();
    Ok(Calib {
        cam0: parse_matrix(get("cam0")?, "cam0")?,
        cam1: parse_matrix(get("cam1")?, "cam1")?,
        doffs: num("doffs")?,
        baseline: num("baseline")?,
        width: int("width")?,
        height: int("height")?,
        ndisp: int("ndisp")?,
        isint: map
            .contains_key("isint")
            .then(|| int("isint"))
            .transpose()?,
        vmin: opt_num("vmin")?,
        vmax: opt_num("vmax")?,
        dyavg: opt_num("dyavg")?,
        dymax: opt_num("dymax")?,
    })
}

/// Writes `calib.txt` in Middlebury's layout.
pub fn format_calib(c: &Calib) -> String {
    let m = |a: &[f64; 9]| {
        format!(
            "[{} {} {}; {} {} {}; {} {} {}]",
            a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8]
        )
    };
    let mut s = format!(
        "cam0={}\ncam1={}\ndoffs={}\nbaseline={}\nwidth={}\nheight={}\nndisp={}\n",
        m(&c.cam0),
        m(&c.cam1),
        c.doffs,
        c.baseline,
        c.width,
        c.height,
        c.ndisp
    );
    if let Some(v) = c.isint {
        s += &format!("isint={v}\n");
    }
    for (k, v) in [
        ("vmin", c.vmin),
        ("vmax", c.vmax),
        ("dyavg", c.dyavg),
        ("dymax", c.dymax),
    ] {
        if let Some(v) = v {
            s += &format!("{k}={v}\n");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn mask_round_trip(w in 1usize..20, h in 1usize..20, seed in any::<u64>()) {
            let labels = crate::rng::test_values(seed, w * h, |s| {
                [Label::Visible, Label::Occluded, Label::Unknown][(s % 3) as usize]
            });
            let l = LabelMap::new(w, h, labels).unwrap();
            prop_assert_eq!(decode_mask(&encode_mask(&l).unwrap(), &Limits::default()).unwrap(), l);
        }
    }

    const MOTORCYCLE_Q: &str = "cam0=[995.819 0 294.182; 0 995.819 254.006; 0 0 1]\ncam1=[995.819 0 326.96; 0 995.819 254.006; 0 0 1]\ndoffs=32.778\nbaseline=193.001\nwidth=741\nheight=497\nndisp=70\nisint=0\nvmin=8\nvmax=63\ndyavg=0\ndymax=0\n";

    #[test]
    fn calib_round_trip() {
        let c = parse_calib(MOTORCYCLE_Q).unwrap();
        assert_eq!(
            (c.width, c.height, c.ndisp, c.isint),
            (741, 497, 70, Some(0))
        );
        assert_eq!(c.vmax, Some(63.0));
        assert!((c.cam1[2] - c.cam0[2] - c.doffs).abs() < 1e-9);
        assert_eq!(parse_calib(&format_calib(&c)).unwrap(), c);
    }

    #[test]
    fn calib_errors_name_the_key_and_value() {
        let e = parse_calib(&MOTORCYCLE_Q.replace("ndisp=70", "ndisp=seventy")).unwrap_err();
        assert!(e.message().contains("ndisp: \"seventy\""), "{e}");
        let e = parse_calib(&MOTORCYCLE_Q.replace("doffs=32.778\n", "")).unwrap_err();
        assert!(e.message().contains("missing key \"doffs\""), "{e}");
        let e = parse_calib("cam0=[1 2 3]\n").unwrap_err();
        assert!(e.message().contains("9 numbers, got 3"), "{e}");
    }

    #[test]
    fn mask_round_trip_and_foreign_levels() {
        let l = LabelMap::new(3, 1, vec![Label::Visible, Label::Occluded, Label::Unknown]).unwrap();
        assert_eq!(
            decode_mask(&encode_mask(&l).unwrap(), &Limits::default()).unwrap(),
            l
        );
        let bad = png_io::encode8(2, 1, &[255, 1], "t").unwrap();
        let e = decode_mask(&bad, &Limits::default()).unwrap_err();
        assert!(e.message().contains("pixel (1, 0) has level 1"), "{e}");
    }
}
