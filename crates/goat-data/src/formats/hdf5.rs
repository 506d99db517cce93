//! HDF5 disparity maps: Spring's `.dsp5` files (`docs/dataset-families.md`, Spring).
//!
//! A `.dsp5` file is an HDF5 file holding one 2-D float dataset named `disparity` (h5py writes
//! it gzip-compressed in chunks); NaN marks a pixel without ground truth. Read with the
//! pure-Rust `hdf5-pure` crate (no libhdf5). The declared shape and chunk shape are checked
//! against the limits before any payload is decompressed, and the decoder runs under a panic
//! guard, so a hostile file is an error, never an abort or an unbounded allocation.

use crate::disparity::DisparityMap;
use crate::error::{Error, Result};
use crate::limits::Limits;

const CTX: &str = "hdf5";

/// The dataset name of Spring's disparity files.
pub const DISPARITY_KEY: &str = "disparity";

#[cfg(feature = "hdf5")]
fn h5err(what: &str, e: impl std::fmt::Display) -> Error {
    Error::decode(CTX, format!("{what}: {e}"))
}

/// Decodes the 2-D `key` dataset (float32 or float64) of an HDF5 file as disparity; NaN and
/// other non-finite values become invalid. `bytes` is the whole file.
#[cfg(feature = "hdf5")]
pub fn decode_disparity(bytes: Vec<u8>, key: &str, limits: &Limits) -> Result<DisparityMap> {
    if !hdf5_pure::is_hdf5_bytes(&bytes) {
        let head: String = bytes.iter().take(8).map(|b| format!("{b:02x}")).collect();
        return Err(Error::decode(
            CTX,
            format!("not an HDF5 file (first bytes {head})"),
        ));
    }
    let limits = *limits;
    let key = key.to_string();
    std::panic::catch_unwind(move || decode_checked(bytes, &key, &limits)).unwrap_or_else(|_| {
        Err(Error::decode(
            CTX,
            "invalid HDF5: the decoder panicked on malformed data",
        ))
    })
}

#[cfg(feature = "hdf5")]
fn decode_checked(bytes: Vec<u8>, key: &str, limits: &Limits) -> Result<DisparityMap> {
    let file = hdf5_pure::File::from_bytes(bytes).map_err(|e| h5err("invalid HDF5", e))?;
    let ds = file
        .dataset(key)
        .map_err(|e| h5err(&format!("no dataset {key:?}"), e))?;
    let shape = ds.shape().map_err(|e| h5err("dataspace", e))?;
    let (h, w) = match shape[..] {
        [h, w] | [h, w, 1] | [1, h, w] => (h, w),
        _ => {
            return Err(Error::decode(
                CTX,
                format!("dataset {key:?} has shape {shape:?}, expected (H, W)"),
            ))
        }
    };
    let dtype = ds.dtype().map_err(|e| h5err("datatype", e))?;
    let elem = match dtype {
        hdf5_pure::DType::F32 => 4,
        hdf5_pure::DType::F64 => 8,
        other => {
            return Err(Error::decode(
                CTX,
                format!("dataset {key:?} holds {other:?}, expected float32 or float64"),
            ))
        }
    };
    if h == 0 || w == 0 {
        return Err(Error::decode(
            CTX,
            format!("dataset {key:?} is empty ({h}x{w})"),
        ));
    }
    limits.check_buffer(CTX, "f32 disparity map", w, h, 1, 4)?;
    // The stored values (converted to f32 as they are read) and one decompressed chunk.
    limits.check_buffer(CTX, "stored values", w, h, 1, elem)?;
    if let Some(chunk) = ds.chunk_shape().map_err(|e| h5err("chunk layout", e))? {
        let n = chunk.iter().try_fold(1u64, |a, &c| a.checked_mul(c));
        let n = n.ok_or_else(|| Error::limit(CTX, format!("chunk shape {chunk:?} overflows")))?;
        if n.saturating_mul(elem) > limits.max_alloc {
            return Err(Error::limit(
                CTX,
                format!(
                    "a decompressed chunk {chunk:?} of {elem}-byte values exceeds the limit of {} bytes",
                    limits.max_alloc
                ),
            ));
        }
    }
    let data = ds.read_f32().map_err(|e| h5err("reading the values", e))?;
    if data.len() as u64 != w * h {
        return Err(Error::decode(
            CTX,
            format!("dataset {key:?} gave {} values for {w}x{h}", data.len()),
        ));
    }
    DisparityMap::new(w as usize, h as usize, data)
}

/// Decodes a Spring `.dsp5` at the image's resolution: the file holds ground truth at twice the
/// image's width and height (`docs/dataset-families.md`, Spring), and pixel `(x, y)` of the image
/// takes stored value `(2x, 2y)`, as OpenStereo's Spring reader (`[::2, ::2]`) does. An odd
/// stored size is an error (it cannot be twice an image's).
///
/// `limits` bound the map returned (the image's size); the stored map, twice as wide and high,
/// may have twice their sides and four times their allocation while it is read.
pub fn decode_spring(bytes: Vec<u8>, limits: &Limits) -> Result<DisparityMap> {
    let stored = Limits {
        max_width: limits.max_width.saturating_mul(2),
        max_height: limits.max_height.saturating_mul(2),
        max_alloc: limits.max_alloc.saturating_mul(4),
    };
    let full = decode_disparity(bytes, DISPARITY_KEY, &stored)?;
    let (w, h) = (full.width(), full.height());
    limits.check_buffer(
        "spring-dsp5",
        "f32 disparity map",
        w as u64 / 2,
        h as u64 / 2,
        1,
        4,
    )?;
    if w % 2 != 0 || h % 2 != 0 {
        return Err(Error::decode(
            "spring-dsp5",
            format!(
                "ground truth is {w}x{h}; Spring stores it at twice the image size (even sides)"
            ),
        ));
    }
    let data: Vec<f32> = (0..h / 2)
        .flat_map(|y| full.row(2 * y).iter().step_by(2).copied())
        .collect();
    DisparityMap::from_canonical(w / 2, h / 2, data)
}

/// `map` at twice its width and height, each pixel a 2x2 block (values unchanged): what
/// [`decode_spring`] reads back as `map`.
pub fn upsample2(map: &DisparityMap) -> DisparityMap {
    let (w, h) = (map.width(), map.height());
    let mut data = Vec::with_capacity(4 * w * h);
    for y in 0..h {
        let row: Vec<f32> = map.row(y).iter().flat_map(|&v| [v, v]).collect();
        data.extend_from_slice(&row);
        data.extend_from_slice(&row);
    }
    DisparityMap::from_canonical(2 * w, 2 * h, data).expect("twice a valid size")
}

/// Encodes a disparity map as Spring writes it: dataset `disparity` of shape (H, W), float32,
/// gzip level 5 in chunks of up to 256 x 256; invalid pixels are NaN.
#[cfg(feature = "hdf5")]
pub fn encode_disparity(map: &DisparityMap) -> Result<Vec<u8>> {
    let (w, h) = (map.width() as u64, map.height() as u64);
    let data: Vec<f32> = map
        .data()
        .iter()
        .map(|&d| if d.is_finite() { d } else { f32::NAN })
        .collect();
    let mut b = hdf5_pure::FileBuilder::new();
    b.create_dataset(DISPARITY_KEY)
        .with_f32_data(&data)
        .with_shape(&[h, w])
        .with_chunks(&[h.min(256), w.min(256)])
        .with_deflate(5);
    b.finish()
        .map_err(|e| Error::encode(CTX, format!("HDF5: {e}")))
}

/// Without the `hdf5` feature: an error naming it.
#[cfg(not(feature = "hdf5"))]
pub fn decode_disparity(_bytes: Vec<u8>, _key: &str, _limits: &Limits) -> Result<DisparityMap> {
    Err(Error::feature_disabled(CTX, "hdf5"))
}

/// Without the `hdf5` feature: an error naming it.
#[cfg(not(feature = "hdf5"))]
pub fn encode_disparity(_map: &DisparityMap) -> Result<Vec<u8>> {
    Err(Error::feature_disabled(CTX, "hdf5"))
}

#[cfg(all(test, feature = "hdf5"))]
mod tests {
    use super::*;

    #[test]
    fn round_trip_with_nan_as_invalid() {
        let m = DisparityMap::new(
            3,
            2,
            vec![1.5, DisparityMap::INVALID, 0.0, 300.25, 7.0, 2.0],
        )
        .unwrap();
        let bytes = encode_disparity(&m).unwrap();
        assert!(bytes.starts_with(b"\x89HDF\r\n\x1a\n"));
        let back = decode_disparity(bytes, DISPARITY_KEY, &Limits::default()).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn spring_reads_even_rows_and_columns_of_twice_the_size() {
        let m = DisparityMap::new(2, 1, vec![3.5, DisparityMap::INVALID]).unwrap();
        let big = upsample2(&m);
        assert_eq!((big.width(), big.height()), (4, 2));
        let back = decode_spring(encode_disparity(&big).unwrap(), &Limits::default()).unwrap();
        assert_eq!(back, m);
        // Only (2x, 2y) counts: a different value at odd positions is not read.
        let mut odd = big.clone();
        odd.set(1, 1, 99.0);
        let back = decode_spring(encode_disparity(&odd).unwrap(), &Limits::default()).unwrap();
        assert_eq!(back, m);
        let three = DisparityMap::filled(3, 2, 1.0);
        let e = decode_spring(encode_disparity(&three).unwrap(), &Limits::default());
        assert!(e.unwrap_err().message().contains("3x2"));
    }

    #[test]
    fn wrong_key_shape_and_garbage_are_errors() {
        let m = DisparityMap::filled(4, 4, 1.0);
        let bytes = encode_disparity(&m).unwrap();
        let e = decode_disparity(bytes.clone(), "flow", &Limits::default()).unwrap_err();
        assert!(e.message().contains("no dataset \"flow\""), "{e}");
        let tight = Limits {
            max_alloc: 32,
            ..Limits::default()
        };
        let e = decode_disparity(bytes.clone(), DISPARITY_KEY, &tight).unwrap_err();
        assert_eq!(e.kind(), crate::ErrorKind::Limit, "{e}");
        let e = decode_disparity(b"\x89PNG....".to_vec(), DISPARITY_KEY, &Limits::default());
        assert!(e.unwrap_err().message().contains("not an HDF5 file"));
        for cut in [16, 100, bytes.len() / 2, bytes.len() - 8] {
            assert!(
                decode_disparity(bytes[..cut].to_vec(), DISPARITY_KEY, &Limits::default()).is_err(),
                "cut at {cut}"
            );
        }
    }
}
