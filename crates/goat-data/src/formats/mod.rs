//! Codecs for every disparity, mask and image format of the field, and format detection.
//!
//! Each submodule converts between bytes and the canonical in-memory types
//! ([`crate::DisparityMap`], [`crate::Mask`], [`crate::LabelMap`]); a format's own sentinel for
//! "no ground truth" never leaves its module. The file-level functions here pick the codec (by
//! magic bytes, then extension, unless the caller names the format) and attach the path to every
//! error.
//!
//! | format | module | read | write |
//! |---|---|---|---|
//! | PFM `Pf`/`PF` (SceneFlow, Middlebury, ETH3D) | [`pfm`] | yes | yes |
//! | KITTI 16-bit PNG (v/256, 0 = invalid) | [`kitti`] | yes | yes |
//! | scaled 8-bit PNG/PGM (Middlebury 2001-2006) | [`scaled`] | yes | yes |
//! | Middlebury masks and `calib.txt` | [`middlebury`] | yes | yes |
//! | Falling Things depth PNG | [`falling_things`] | yes | yes |
//! | OpenEXR single channel | [`exr`] | yes | yes |
//! | NumPy `.npy` (float maps, bool masks) | [`npy`] | yes | yes |
//! | 16-bit PNG `v / N` (CREStereo 32, InStereo2K 100, DrivingStereo 256 at half size and 128 at full size, Argoverse 256) | [`png16`] | yes | yes |
//! | RGB-packed disparity PNG (MPI Sintel, FoundationStereo FSD) | [`rgb_disparity`] | yes | yes |
//! | depth to disparity (TartanAir `.npy`, Virtual KITTI 2 PNG) | [`depth`] | yes | yes |
//! | HDF5 (Spring `.dsp5`) | [`hdf5`] | yes | yes |
//! | PNG 8/16-bit, JPEG, PPM images | [`image`] | yes | yes |

pub mod depth;
pub mod exr;
pub mod falling_things;
pub mod hdf5;
pub mod image;
pub mod kitti;
pub mod mask;
pub use mask::{read_occlusion_mask, OcclusionMask};
pub mod middlebury;
pub mod npy;
pub mod pfm;
pub mod png16;
mod png_io;
mod png_rows;
pub mod rgb_disparity;
pub mod scaled;

use std::path::Path;

use serde::Serialize;

use crate::disparity::DisparityMap;
use crate::error::{Error, Result};
use crate::io;
use crate::limits::Limits;

/// What a file's first bytes say it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FileKind {
    /// Portable Float Map.
    Pfm,
    /// PNG, with its stored bit depth and colour type (0 grey, 2 RGB, 3 palette, 4 grey+alpha,
    /// 6 RGBA).
    Png {
        /// Bits per sample.
        bit_depth: u8,
        /// PNG colour type code.
        color_type: u8,
    },
    /// Binary PGM (`P5`).
    Pgm,
    /// Binary PPM (`P6`).
    Ppm,
    /// JPEG.
    Jpeg,
    /// OpenEXR.
    Exr,
    /// NumPy `.npy`.
    Npy,
    /// HDF5 (Spring's `.dsp5`).
    Hdf5,
}

/// Detects a file's kind from its magic bytes.
pub fn detect(bytes: &[u8]) -> Option<FileKind> {
    let b = bytes;
    if (b.starts_with(b"Pf") || b.starts_with(b"PF"))
        && b.get(2).is_some_and(u8::is_ascii_whitespace)
    {
        return Some(FileKind::Pfm);
    }
    if let Some((_, _, bit_depth, color_type)) = png_io::peek(b) {
        return Some(FileKind::Png {
            bit_depth,
            color_type,
        });
    }
    if b.starts_with(b"\x89PNG") {
        return Some(FileKind::Png {
            bit_depth: 0,
            color_type: 0,
        });
    }
    if b.starts_with(b"P5") {
        return Some(FileKind::Pgm);
    }
    if b.starts_with(b"P6") {
        return Some(FileKind::Ppm);
    }
    if b.starts_with(&[0xff, 0xd8, 0xff]) {
        return Some(FileKind::Jpeg);
    }
    if b.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        return Some(FileKind::Exr);
    }
    if b.starts_with(b"\x93NUMPY") {
        return Some(FileKind::Npy);
    }
    if b.starts_with(b"\x89HDF\r\n\x1a\n") {
        return Some(FileKind::Hdf5);
    }
    None
}

/// A disparity encoding, with the parameters the file itself does not carry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "format")]
pub enum DisparityFormat {
    /// PFM (invalid = `+inf`).
    Pfm,
    /// KITTI 16-bit PNG.
    KittiPng,
    /// 8-bit PNG with `d = v / scale`.
    ScaledPng {
        /// Levels per pixel of disparity.
        scale: f32,
    },
    /// 8-bit binary PGM with `d = v / scale`.
    ScaledPgm {
        /// Levels per pixel of disparity.
        scale: f32,
    },
    /// Falling Things depth PNG.
    FallingThingsDepth {
        /// Focal length in pixels.
        fx: f64,
    },
    /// OpenEXR, one float channel.
    Exr,
    /// NumPy float32 `.npy`.
    Npy,
    /// NumPy float `.npy` where 0 means no ground truth (Booster's `disp_00.npy`).
    NpyZeroInvalid,
    /// 16-bit grey PNG with `d = v / divisor`, 0 = no ground truth (CREStereo 32, InStereo2K
    /// 100, DrivingStereo and Argoverse 256).
    Png16 {
        /// Stored levels per pixel of disparity.
        divisor: f32,
    },
    /// MPI Sintel's RGB PNG: `d = 4R + G/2^6 + B/2^14`.
    SintelRgb,
    /// FoundationStereo FSD's RGB PNG: `d = (R·255² + G·255 + B) / 1000`.
    FsdRgb,
    /// Float `.npy` depth in metres, `d = bf / z` (TartanAir: `bf` = 80).
    DepthNpy {
        /// Baseline (m) times focal length (px).
        bf: f64,
    },
    /// float32 depth in metres packed into an 8-bit RGBA PNG, `d = bf / z` (TartanAir V2:
    /// `bf` = 80; [`depth::decode_png_f32`]).
    DepthPngF32 {
        /// Baseline (m) times focal length (px).
        bf: f64,
    },
    /// 24-bit depth in an RGB PNG (CARLA's encoding: `z = (R + 256 G + 65536 B) / (2^24 - 1)
    /// · 1000` m), `d = bf / z` (SYNTHIA-SF; [`depth::decode_rgb24`]).
    DepthRgb24 {
        /// Baseline (m) times focal length (px).
        bf: f64,
    },
    /// 16-bit grey PNG depth in centimetres, `d = bf / z` (StereoCarla; [`depth::decode_png_cm`]).
    DepthPngCm {
        /// Baseline (m) times focal length (px).
        bf: f64,
    },
    /// float16 depth bits in a 16-bit grey PNG, `d = bf / z` (Dynamic Replica;
    /// [`depth::decode_png_f16`]).
    DepthPngF16 {
        /// Baseline times focal length (px).
        bf: f64,
    },
    /// Virtual KITTI 2 depth PNG in centimetres, `d = 0.532725 · fx / z`.
    Vkitti2Depth {
        /// Focal length in pixels.
        fx: f64,
    },
    /// HDF5 dataset `disparity`, NaN = no ground truth, at its stored size.
    Hdf5,
    /// Spring's `.dsp5`: [`DisparityFormat::Hdf5`] stored at twice the image resolution, read at
    /// the image's (every second row and column from the first, as OpenStereo's Spring reader
    /// takes `[::2, ::2]`); the values are in image pixels and stay as stored.
    SpringDsp5,
}

impl DisparityFormat {
    /// A short name for reports.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Pfm => "pfm",
            Self::KittiPng => "kitti-png",
            Self::ScaledPng { .. } => "scaled-png",
            Self::ScaledPgm { .. } => "scaled-pgm",
            Self::FallingThingsDepth { .. } => "falling-things-depth",
            Self::Exr => "exr",
            Self::Npy => "npy",
            Self::NpyZeroInvalid => "npy-zero-invalid",
            Self::Png16 { .. } => "png16",
            Self::SintelRgb => "sintel-rgb",
            Self::FsdRgb => "fsd-rgb",
            Self::DepthNpy { .. } => "depth-npy",
            Self::DepthPngF32 { .. } => "depth-png-f32",
            Self::DepthRgb24 { .. } => "depth-rgb24",
            Self::DepthPngCm { .. } => "depth-png-cm",
            Self::DepthPngF16 { .. } => "depth-png-f16",
            Self::Vkitti2Depth { .. } => "vkitti2-depth",
            Self::Hdf5 => "hdf5",
            Self::SpringDsp5 => "spring-dsp5",
        }
    }
}

/// How to read a disparity file.
#[derive(Debug, Clone, Copy, Default)]
pub struct ReadOptions {
    /// Limits for every allocation.
    pub limits: Limits,
    /// Force this format instead of detecting it.
    pub format: Option<DisparityFormat>,
    /// Scale factor for 8-bit maps (needed when such a file is detected).
    pub scale: Option<f32>,
    /// Treat 16-bit PNGs as Falling Things depth with this focal length.
    pub fx: Option<f64>,
    /// What to do with a colour `PF` file.
    pub pfm_color: pfm::ColorPolicy,
}

fn by_extension(path: &Path) -> Option<&'static str> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    Some(match ext.as_str() {
        "pfm" => "pfm",
        "png" => "png",
        "pgm" => "pgm",
        "exr" => "exr",
        "npy" => "npy",
        "dsp5" => "dsp5",
        "h5" | "hdf5" => "hdf5",
        _ => return None,
    })
}

/// Chooses the disparity format of `bytes` (magic first, then the extension of `path`).
pub fn resolve_format(bytes: &[u8], path: &Path, opts: &ReadOptions) -> Result<DisparityFormat> {
    if let Some(f) = opts.format {
        return Ok(f);
    }
    let need_scale = |what: &str| {
        opts.scale
            .ok_or_else(|| {
                Error::config(
                    "disparity",
                    format!("{what} holds scaled 8-bit disparity and needs a scale factor (Middlebury v2: the first line of info.txt; 2003: 4; 2005/2006: 3)"),
                )
            })
    };
    Ok(match detect(bytes) {
        Some(FileKind::Pfm) => DisparityFormat::Pfm,
        Some(FileKind::Exr) => DisparityFormat::Exr,
        Some(FileKind::Npy) => DisparityFormat::Npy,
        Some(FileKind::Hdf5) if by_extension(path) == Some("dsp5") => DisparityFormat::SpringDsp5,
        Some(FileKind::Hdf5) => DisparityFormat::Hdf5,
        Some(FileKind::Png { bit_depth: 16, .. }) => match opts.fx {
            Some(fx) => DisparityFormat::FallingThingsDepth { fx },
            None => DisparityFormat::KittiPng,
        },
        Some(FileKind::Png { .. }) => DisparityFormat::ScaledPng {
            scale: need_scale("an 8-bit PNG")?,
        },
        Some(FileKind::Pgm) => DisparityFormat::ScaledPgm {
            scale: need_scale("a PGM")?,
        },
        Some(k @ (FileKind::Jpeg | FileKind::Ppm)) => {
            return Err(Error::decode(
                "disparity",
                format!("file is a {k:?} image, not a disparity map"),
            ))
        }
        None => match by_extension(path) {
            Some("pfm") => DisparityFormat::Pfm,
            Some("png") => DisparityFormat::KittiPng,
            Some("pgm") => DisparityFormat::ScaledPgm {
                scale: opts.scale.unwrap_or(1.0),
            },
            Some("exr") => DisparityFormat::Exr,
            Some("npy") => DisparityFormat::Npy,
            Some("hdf5") => DisparityFormat::Hdf5,
            Some("dsp5") => DisparityFormat::SpringDsp5,
            _ => {
                let head: String = bytes.iter().take(8).map(|b| format!("{b:02x}")).collect();
                return Err(Error::decode(
                    "disparity",
                    format!("unrecognised format (first bytes {head})"),
                ));
            }
        },
    })
}

/// Decodes disparity bytes in a known format.
pub fn decode_disparity(
    bytes: &[u8],
    format: DisparityFormat,
    opts: &ReadOptions,
) -> Result<DisparityMap> {
    let l = &opts.limits;
    match format {
        DisparityFormat::Pfm => pfm::decode_disparity(bytes, l, opts.pfm_color),
        DisparityFormat::KittiPng => kitti::decode(bytes, l),
        DisparityFormat::ScaledPng { scale } | DisparityFormat::ScaledPgm { scale } => {
            scaled::decode(bytes, scale, l)
        }
        DisparityFormat::FallingThingsDepth { fx } => falling_things::decode(bytes, fx, l),
        DisparityFormat::Exr => exr::decode(bytes, l),
        DisparityFormat::Npy => npy::decode_disparity(bytes, l),
        DisparityFormat::NpyZeroInvalid => Ok(zero_invalid(npy::decode_disparity(bytes, l)?)),
        DisparityFormat::Png16 { divisor } => png16::decode(bytes, divisor, l),
        DisparityFormat::SintelRgb => {
            rgb_disparity::decode(bytes, rgb_disparity::Packing::Sintel, l)
        }
        DisparityFormat::FsdRgb => rgb_disparity::decode(bytes, rgb_disparity::Packing::Fsd, l),
        DisparityFormat::DepthNpy { bf } => depth::decode_npy(bytes, bf, l),
        DisparityFormat::Vkitti2Depth { fx } => depth::decode_vkitti2(bytes, fx, l),
        DisparityFormat::DepthPngF32 { bf } => depth::decode_png_f32(bytes, bf, l),
        DisparityFormat::DepthRgb24 { bf } => depth::decode_rgb24(bytes, bf, l),
        DisparityFormat::DepthPngCm { bf } => depth::decode_png_cm(bytes, bf, l),
        DisparityFormat::DepthPngF16 { bf } => depth::decode_png_f16(bytes, bf, l),
        DisparityFormat::Hdf5 => hdf5::decode_disparity(bytes.to_vec(), hdf5::DISPARITY_KEY, l),
        DisparityFormat::SpringDsp5 => hdf5::decode_spring(bytes.to_vec(), l),
    }
}

/// `map` with its zeros made invalid (formats where 0 means no ground truth).
fn zero_invalid(map: DisparityMap) -> DisparityMap {
    map.map_values(|v| if v == 0.0 { DisparityMap::INVALID } else { v })
}

/// Whether `path` is a `.pfm` that nothing forces to another format: batch jobs may open such
/// files with [`pfm::StoredRows::open`] (which hands anything else back).
pub(crate) fn reads_as_pfm(path: &Path, opts: &ReadOptions) -> bool {
    matches!(opts.format, None | Some(DisparityFormat::Pfm)) && by_extension(path) == Some("pfm")
}

/// Reads a disparity file of any supported format; returns the map and the format used.
///
/// Only regular files are read ([`io::InputFile::open`]). The first bytes pick the format; a
/// PFM or `.npy` file then has its header checked against `opts.limits` and against the file's
/// length from its metadata before its payload is read, straight into the map. A file of any
/// other format (compressed: its header does not give its length) is refused when it is longer
/// than `opts.limits.max_alloc`, before it is read.
pub fn read_disparity(path: &Path, opts: &ReadOptions) -> Result<(DisparityMap, DisparityFormat)> {
    let limits = &opts.limits;
    io::with_read_buffer(|head| {
        let mut input = io::InputFile::open(path)?;
        input.fill_to(head, pfm::MAX_HEADER)?;
        let format = resolve_format(head, path, opts)?;
        let map = match format {
            DisparityFormat::Pfm => pfm::read_disparity_input(input, head, limits, opts.pfm_color)?,
            DisparityFormat::Npy => npy::read_disparity_input(&mut input, head, limits)?,
            DisparityFormat::NpyZeroInvalid => {
                zero_invalid(npy::read_disparity_input(&mut input, head, limits)?)
            }
            DisparityFormat::DepthNpy { bf } => {
                depth::depth_to_disparity(npy::read_disparity_input(&mut input, head, limits)?, bf)?
            }
            _ => {
                if let DisparityFormat::ScaledPgm { .. } = format {
                    precheck_pgm(&input, head, limits, "scaled-8bit", "f32 disparity map", 4)?;
                }
                read_whole(&mut input, head, limits, format.name())?;
                decode_disparity(head, format, opts)?
            }
        };
        Ok((map, format))
    })
    .map_err(|e| e.at(path))
}

/// Reads the rest of `input` into `buf` (which holds its first bytes), after refusing a file
/// longer than `limits.max_alloc` from its length.
fn read_whole(
    input: &mut io::InputFile,
    buf: &mut Vec<u8>,
    limits: &Limits,
    context: &'static str,
) -> Result<()> {
    limits.check_file_len(context, input.len())?;
    input.read_rest(buf)
}

/// When `head` (the first bytes of `input`) is a binary PGM header, checks the file's length
/// against the size it declares (and that size against `limits`, for an output of
/// `value_size`-byte values named `what`) before the file is read. A header longer than `head`
/// is left to the decoder.
fn precheck_pgm(
    input: &io::InputFile,
    head: &[u8],
    limits: &Limits,
    context: &'static str,
    what: &str,
    value_size: u64,
) -> Result<()> {
    if !head.starts_with(b"P5") {
        return Ok(());
    }
    if (head.len() as u64) < input.len() && scaled::parse_pgm_header(head, context).is_err() {
        return Ok(()); // possibly a header cut by the window: the decoder reads it whole
    }
    scaled::pgm_header(head, input.len(), limits, context, what, value_size).map(|_| ())
}

/// Opens `path` (regular files only) and runs `f` on its whole content, read into this thread's
/// reusable buffer after the length checks of [`precheck_pgm`] (when `grey`: for 8-bit grey
/// outputs) and [`read_whole`]; errors name the path.
fn with_limited_bytes<T>(
    path: &Path,
    limits: &Limits,
    context: &'static str,
    grey: bool,
    f: impl FnOnce(&[u8]) -> Result<T>,
) -> Result<T> {
    io::with_read_buffer(|buf| {
        let mut input = io::InputFile::open(path)?;
        input.fill_to(buf, pfm::MAX_HEADER)?;
        if grey {
            precheck_pgm(&input, buf, limits, context, "8-bit grey image", 1)?;
        }
        read_whole(&mut input, buf, limits, context)?;
        f(buf)
    })
    .map_err(|e| e.at(path))
}

/// How to write a disparity file.
#[derive(Debug, Clone, Copy, Default)]
pub struct WriteOptions {
    /// Force this format instead of choosing it from the extension.
    pub format: Option<DisparityFormat>,
    /// Scale for `.pgm` or 8-bit `.png` output (a `.png` with a scale is written as scaled 8-bit).
    pub scale: Option<f32>,
    /// What KITTI PNG does with a disparity of 256 or more.
    pub kitti_overflow: kitti::Overflow,
}

/// Chooses the output format for `path` (by extension unless forced).
pub fn output_format(path: &Path, opts: &WriteOptions) -> Result<DisparityFormat> {
    if let Some(f) = opts.format {
        return Ok(f);
    }
    Ok(match (by_extension(path), opts.scale) {
        (Some("pfm"), _) => DisparityFormat::Pfm,
        (Some("png"), None) => DisparityFormat::KittiPng,
        (Some("png"), Some(scale)) => DisparityFormat::ScaledPng { scale },
        (Some("pgm"), Some(scale)) => DisparityFormat::ScaledPgm { scale },
        (Some("pgm"), None) => {
            return Err(
                Error::config("disparity", "writing a .pgm disparity needs a scale factor")
                    .at(path),
            )
        }
        (Some("exr"), _) => DisparityFormat::Exr,
        (Some("npy"), _) => DisparityFormat::Npy,
        (Some("hdf5"), _) => DisparityFormat::Hdf5,
        // Spring's own files hold ground truth at twice the image size.
        (Some("dsp5"), _) => DisparityFormat::SpringDsp5,
        _ => {
            return Err(Error::config(
                "disparity",
                "unknown output extension; use .pfm, .png (KITTI), .pgm, .exr, .npy or .dsp5",
            )
            .at(path))
        }
    })
}

/// Encodes a disparity map in `format`.
pub fn encode_disparity(
    map: &DisparityMap,
    format: DisparityFormat,
    opts: &WriteOptions,
) -> Result<Vec<u8>> {
    match format {
        DisparityFormat::Pfm => pfm::encode_disparity(map),
        DisparityFormat::KittiPng => kitti::encode(map, opts.kitti_overflow),
        DisparityFormat::ScaledPng { scale } => scaled::encode_png(map, scale),
        DisparityFormat::ScaledPgm { scale } => scaled::encode_pgm(map, scale),
        DisparityFormat::FallingThingsDepth { fx } => falling_things::encode(map, fx),
        DisparityFormat::Exr => exr::encode(map),
        DisparityFormat::Npy => npy::encode_disparity(map),
        DisparityFormat::NpyZeroInvalid => {
            npy::encode_disparity(
                &map.clone()
                    .map_values(|v| if v.is_finite() { v } else { 0.0 }),
            )
        }
        DisparityFormat::Png16 { divisor } => png16::encode(map, divisor, opts.kitti_overflow),
        DisparityFormat::SintelRgb => rgb_disparity::encode(map, rgb_disparity::Packing::Sintel),
        DisparityFormat::FsdRgb => rgb_disparity::encode(map, rgb_disparity::Packing::Fsd),
        DisparityFormat::DepthNpy { bf } => depth::encode_npy(map, bf),
        DisparityFormat::Vkitti2Depth { fx } => depth::encode_vkitti2(map, fx),
        DisparityFormat::DepthPngF32 { bf } => depth::encode_png_f32(map, bf),
        DisparityFormat::DepthRgb24 { bf } => depth::encode_rgb24(map, bf),
        DisparityFormat::DepthPngCm { bf } => depth::encode_png_cm(map, bf),
        DisparityFormat::DepthPngF16 { bf } => depth::encode_png_f16(map, bf),
        DisparityFormat::Hdf5 => hdf5::encode_disparity(map),
        DisparityFormat::SpringDsp5 => hdf5::encode_disparity(&hdf5::upsample2(map)),
    }
}

/// Writes a disparity map atomically; returns the format used.
pub fn write_disparity(
    path: &Path,
    map: &DisparityMap,
    opts: &WriteOptions,
) -> Result<DisparityFormat> {
    let format = output_format(path, opts)?;
    let bytes = encode_disparity(map, format, opts).map_err(|e| e.at(path))?;
    io::write_atomic(path, &bytes)?;
    Ok(format)
}

/// Reads an image file (PNG, JPEG, PPM/PGM): a regular file no longer than `limits.max_alloc`
/// (refused from its metadata before reading), decoded within `limits`.
pub fn read_image(path: &Path, limits: &Limits) -> Result<image::DynamicImage> {
    with_limited_bytes(path, limits, "image", false, |bytes| {
        image::decode(bytes, limits)
    })
}

/// [`read_image`] as 8-bit RGB, the conversion's buffer checked against `limits` too.
pub fn read_rgb8(path: &Path, limits: &Limits) -> Result<::image::RgbImage> {
    with_limited_bytes(path, limits, "image", false, |bytes| {
        image::decode_rgb8(bytes, limits)
    })
}

/// The width and height an image file's header declares, read without decoding any pixel
/// (so a pair whose sizes disagree is refused before a large decode), checked against
/// `limits`' dimensions.
pub fn image_size(path: &Path, limits: &Limits) -> Result<(u32, u32)> {
    // A regular file only (a FIFO would block the open, a device never end).
    let file = io::InputFile::open(path)?.into_file();
    let (w, h) = image::header_size_of(std::io::BufReader::new(file)).map_err(|e| e.at(path))?;
    limits
        .check("image", u64::from(w), u64::from(h), 1, 1)
        .map_err(|e| e.at(path))?;
    Ok((w, h))
}

/// Writes an image atomically, choosing the encoding from the extension.
pub fn write_image(path: &Path, img: &image::DynamicImage) -> Result<()> {
    let enc = match by_extension(path) {
        Some("png") => image::ImageEncoding::Png,
        Some("pgm") => image::ImageEncoding::Pnm,
        _ => match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("jpg" | "jpeg") => image::ImageEncoding::Jpeg,
            Some("ppm") => image::ImageEncoding::Pnm,
            _ => {
                return Err(Error::config(
                    "image",
                    "unknown image extension; use .png, .jpg or .ppm",
                )
                .at(path))
            }
        },
    };
    let bytes = image::encode(img, enc).map_err(|e| e.at(path))?;
    io::write_atomic(path, &bytes)
}

/// Reads a Middlebury-style mask PNG (255 visible, 128 occluded, 0 unknown); the file is read
/// as by [`read_grey8`].
pub fn read_middlebury_mask(path: &Path, limits: &Limits) -> Result<crate::LabelMap> {
    with_limited_bytes(path, limits, "middlebury-mask", true, |bytes| {
        grey_input_check(bytes, path, "middlebury-mask")?;
        middlebury::decode_mask(bytes, limits)
    })
}

/// Reads a binary mask: a `bool` or `uint8` `.npy` (non-zero = true; detected by its magic
/// bytes, or by the `.npy` extension) read as [`read_disparity`] reads one, or any 8-bit grey
/// PNG/PGM whose non-zero pixels are true, read as by [`read_grey8`]. For an occlusion mask in
/// any of its encodings (Middlebury's 128 = occluded, a model's float output, ...) use
/// [`read_occlusion_mask`]; for Middlebury's three levels as labels, [`read_middlebury_mask`].
pub fn read_binary_mask(path: &Path, limits: &Limits) -> Result<crate::Mask> {
    io::with_read_buffer(|head| {
        let mut input = io::InputFile::open(path)?;
        input.fill_to(head, pfm::MAX_HEADER)?;
        if detect(head) == Some(FileKind::Npy)
            || (detect(head).is_none() && by_extension(path) == Some("npy"))
        {
            return npy::read_mask_input(&mut input, head, limits);
        }
        precheck_pgm(&input, head, limits, "mask", "mask", 1)?;
        read_whole(&mut input, head, limits, "mask")?;
        grey_input_check(head, path, "mask")?;
        let g = scaled::decode_grey_with(head, limits, "mask", "mask", |v| v != 0)?;
        crate::Mask::new(g.width, g.height, g.data)
    })
    .map_err(|e| e.at(path))
}

/// The error for a file that cannot hold an 8-bit grey image, when its content or name says
/// what it is instead: empty, or a `.npy` (the PNG decoder would only say "not a PNG file").
fn grey_input_check(bytes: &[u8], path: &Path, context: &'static str) -> Result<()> {
    let npy_name = by_extension(path) == Some("npy");
    if bytes.is_empty() {
        let (ctx, what) = if npy_name {
            ("npy", "a .npy array")
        } else {
            (context, "an 8-bit grey PNG or PGM")
        };
        return Err(Error::decode(
            ctx,
            format!("the file is empty (0 bytes), expected {what}"),
        ));
    }
    match detect(bytes) {
        Some(FileKind::Npy) => Err(Error::decode(
            context,
            "file is a .npy array, not an 8-bit grey PNG or PGM",
        )),
        None if npy_name => npy::check_magic(bytes),
        _ => Ok(()),
    }
}

/// Encodes a binary mask as a 1-bit PNG (true = white), like STTR's occlusion PNGs.
pub fn encode_mask_png(mask: &crate::Mask) -> Result<Vec<u8>> {
    let bits = bytemuck::cast_slice(mask.data()); // bool is one byte, 0 or 1
    png_io::encode_bits(mask.width(), mask.height(), bits, "mask-png")
}

/// Encodes the occlusion mask of `labels` (occluded or out of view) as a `|b1` `.npy` and, when
/// `png`, as a 1-bit PNG too; also returns the number of occluded pixels. One pass over the
/// labels, eight at a time, writes the `.npy` payload, the PNG's packed rows and the count (no
/// `Mask` in between, no second pass over the payload: profiled, a tenth of the check's time
/// where the three passes it replaced took over a quarter).
pub fn encode_occlusion(
    labels: &crate::LabelMap,
    png: bool,
) -> Result<(Vec<u8>, Option<Vec<u8>>, usize)> {
    let (w, h) = (labels.width(), labels.height());
    let preamble = npy::mask_preamble(h, w);
    let start = preamble.len();
    // Both buffers are overwritten whole, so they can come from this thread's pool; callers
    // may give `bytes` back with `io::recycle` once written.
    let buffer = |len| {
        io::reused_buffer(len, 0u8)
            .ok_or_else(|| Error::limit("mask", format!("cannot allocate {len} bytes")))
    };
    let mut bytes = buffer(start + w * h)?;
    bytes[..start].copy_from_slice(&preamble);
    let stride = w.div_ceil(8);
    // Packed even without a PNG to write: one loop shape for the compiler to vectorise.
    let mut packed = buffer(stride * h)?;
    let mut count = 0;
    for ((row, out), bits) in labels
        .data()
        .chunks_exact(w)
        .zip(bytes[start..].chunks_exact_mut(w))
        .zip(packed.chunks_exact_mut(stride))
    {
        count += occlusion_row(row, out, bits);
    }
    let png = png
        .then(|| png_io::encode_packed(w, h, &packed, "mask-png"))
        .transpose()?;
    io::recycle(packed);
    Ok((bytes, png, count))
}

/// One row of [`encode_occlusion`]: 0/1 bytes into `out`, MSB-first bits into `bits`; returns
/// the occluded count. A label's bit 1 is [`crate::Label::is_occluded`] (see its values), so
/// eight labels read as one word become eight 0/1 bytes with a shift and a mask; a multiply
/// sums them, another packs them. Compiled for AVX-512 and AVX2 too, where the loop runs on
/// vector lanes.
#[multiversion::multiversion(targets(
    "x86_64+avx512f+avx512bw+avx512vl+avx512dq",
    "x86_64+avx2+fma"
))]
fn occlusion_row(row: &[crate::Label], out: &mut [u8], bits: &mut [u8]) -> usize {
    const ONES: u64 = 0x0101_0101_0101_0101;
    let occluded = |l8: &[crate::Label]| {
        let word = u64::from_le_bytes(std::array::from_fn(|i| l8.get(i).map_or(0, |&l| l as u8)));
        (word >> 1) & ONES
    };
    let whole = row.len() / 8 * 8;
    let ((row, tail), (out, tail_out)) = (row.split_at(whole), out.split_at_mut(whole));
    let mut count = 0;
    for ((l8, o8), b) in row
        .chunks_exact(8)
        .zip(out.chunks_exact_mut(8))
        .zip(bits.iter_mut())
    {
        let occ = occluded(l8);
        o8.copy_from_slice(&occ.to_le_bytes());
        // The bytes are 0 or 1: one multiply sums them into the top byte (`count_ones` is a
        // dozen instructions on the baseline x86-64 target, which has no POPCNT).
        count += (occ.wrapping_mul(ONES) >> 56) as usize;
        *b = png_io::pack8(occ.to_le_bytes());
    }
    if !tail.is_empty() {
        let occ = occluded(tail).to_le_bytes();
        tail_out.copy_from_slice(&occ[..tail.len()]);
        count += occ.iter().map(|&b| b as usize).sum::<usize>();
        bits[whole / 8] = png_io::pack8(occ);
    }
    count
}

/// Reads any 8-bit grey PNG or PGM (palette PNGs decode to their grey levels) as raw levels:
/// width, height, row-major values.
///
/// Only a regular file is read, and only when it is no longer than `limits.max_alloc` (refused
/// from its metadata before reading). An empty file, or one named `.npy` that is not an image,
/// is reported as what it is.
pub fn read_grey8(path: &Path, limits: &Limits) -> Result<(usize, usize, Vec<u8>)> {
    with_limited_bytes(path, limits, "grey8", true, |bytes| {
        grey_input_check(bytes, path, "grey8")?;
        let g = scaled::decode_grey(bytes, limits, "grey8")?;
        Ok((g.width, g.height, g.data))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn occlusion_encoding_equals_the_mask_encoders() {
        use crate::Label::*;
        let labels = [
            Unknown, Visible, Occluded, OutOfView, Visible, Occluded, Visible,
        ];
        for w in [1usize, 7, 8, 9, 17] {
            let data: Vec<_> = (0..w * 3).map(|i| labels[(i * 5 + i / 3) % 7]).collect();
            let l = crate::LabelMap::new(w, 3, data).unwrap();
            let mask = l.occlusion_mask();
            let (npy_bytes, png, count) = encode_occlusion(&l, true).unwrap();
            assert_eq!(npy_bytes, npy::encode_mask(&mask).unwrap());
            assert_eq!(png.unwrap(), encode_mask_png(&mask).unwrap());
            assert_eq!(count, mask.count());
            assert!(encode_occlusion(&l, false).unwrap().1.is_none());
        }
    }

    #[test]
    fn detection_by_magic_and_extension() {
        let map = DisparityMap::filled(3, 2, 4.25);
        let dir = tempfile::tempdir().unwrap();
        for (name, fmt) in [
            ("a.pfm", "pfm"),
            ("a.png", "kitti-png"),
            ("a.exr", "exr"),
            ("a.npy", "npy"),
        ] {
            if name == "a.exr" && !cfg!(feature = "exr") {
                continue;
            }
            let p = dir.path().join(name);
            write_disparity(&p, &map, &WriteOptions::default()).unwrap();
            // Renamed to a misleading extension: magic bytes still win.
            let q = dir.path().join(format!("{name}.bin"));
            std::fs::rename(&p, &q).unwrap();
            let (back, f) = read_disparity(&q, &ReadOptions::default()).unwrap();
            assert_eq!(f.name(), fmt);
            assert_eq!(back, map);
        }
    }

    /// Without the `exr` or `hdf5` feature their files are still recognised, and reading or
    /// writing one is an error naming the feature.
    #[test]
    fn a_format_whose_feature_is_off_is_an_error_naming_it() {
        let map = DisparityMap::filled(3, 2, 4.25);
        let dir = tempfile::tempdir().unwrap();
        // Each file starts with its format's magic bytes, under a name that does not say it.
        let exr_magic: &[u8] = &[0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0];
        let hdf5_magic: &[u8] = b"\x89HDF\r\n\x1a\n\0\0\0\0";
        for (name, feature, on, magic) in [
            ("a.exr", "exr", cfg!(feature = "exr"), exr_magic),
            ("a.dsp5", "hdf5", cfg!(feature = "hdf5"), hdf5_magic),
        ] {
            let p = dir.path().join(name);
            let written = write_disparity(&p, &map, &WriteOptions::default());
            if on {
                written.unwrap();
                continue;
            }
            let e = written.unwrap_err();
            assert_eq!(
                e.problem(),
                Some(crate::Problem::FeatureDisabled { feature }),
                "{e}"
            );
            assert!(
                e.to_string()
                    .contains(&format!("`{feature}` Cargo feature")),
                "{e}"
            );
            let q = dir.path().join(format!("{feature}-content.bin"));
            std::fs::write(&q, magic).unwrap();
            let e = read_disparity(&q, &ReadOptions::default()).unwrap_err();
            assert_eq!(
                e.problem(),
                Some(crate::Problem::FeatureDisabled { feature }),
                "{e}"
            );
        }
    }

    #[test]
    fn eight_bit_png_needs_a_scale() {
        let map = DisparityMap::filled(2, 2, 4.0);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("gt.png");
        let w = WriteOptions {
            scale: Some(8.0),
            ..Default::default()
        };
        write_disparity(&p, &map, &w).unwrap();
        let e = read_disparity(&p, &ReadOptions::default()).unwrap_err();
        assert!(e.to_string().contains("gt.png"), "{e}");
        assert!(e.to_string().contains("needs a scale factor"), "{e}");
        let r = ReadOptions {
            scale: Some(8.0),
            ..Default::default()
        };
        assert_eq!(read_disparity(&p, &r).unwrap().0, map);
    }

    #[test]
    fn unknown_bytes_with_pfm_extension_get_the_pfm_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.pfm");
        std::fs::write(&p, b"hello world").unwrap();
        let e = read_disparity(&p, &ReadOptions::default()).unwrap_err();
        assert!(e.to_string().contains("x.pfm: pfm: bad magic"), "{e}");
    }
}
