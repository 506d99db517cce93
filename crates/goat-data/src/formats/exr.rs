//! OpenEXR disparity maps: one `f32` (or `f16`) channel, rows top to bottom.
//!
//! A file with several channels is refused with the list of channel names, so an RGB render is
//! never silently taken for a disparity map. Dimensions are checked against [`Limits`] from the
//! header before the pixels are decoded.

#[cfg(feature = "exr")]
use std::io::Cursor;

use crate::disparity::DisparityMap;
use crate::error::{Error as GoatError, Result};
use crate::limits::Limits;

const CTX: &str = "exr";

/// Decodes a single-channel EXR as disparity (non-finite samples become invalid).
#[cfg(feature = "exr")]
pub fn decode(bytes: &[u8], limits: &Limits) -> Result<DisparityMap> {
    use exr::prelude::*;
    if bytes.get(..4) != Some(&[0x76, 0x2f, 0x31, 0x01][..]) {
        return Err(GoatError::decode(CTX, "not an OpenEXR file (bad magic)"));
    }
    let meta = exr::meta::MetaData::read_from_buffered(Cursor::new(bytes), false)
        .map_err(|e| GoatError::decode(CTX, format!("invalid header: {e}")))?;
    let header = meta
        .headers
        .first()
        .ok_or_else(|| GoatError::decode(CTX, "file has no layer"))?;
    let size = header.layer_size;
    limits.check_buffer(CTX, "f32 disparity map", size.0 as u64, size.1 as u64, 1, 4)?;
    // The exr crate sizes a block's buffers by the declared tile, not by its part of the image:
    // a 410-byte file declaring 536870976x64 tiles took 2 GB (found by tests/fuzz.rs).
    for h in &meta.headers {
        if let exr::meta::BlockDescription::Tiles(t) = h.blocks {
            let pixel: u64 = h
                .channels
                .list
                .iter()
                .map(|c| c.sample_type.bytes_per_sample() as u64)
                .sum();
            let (tw, th) = (t.tile_size.0 as u64, t.tile_size.1 as u64);
            let what = format!("a {tw}x{th} tile of {pixel}-byte pixels");
            let bytes = tw
                .checked_mul(th)
                .and_then(|n| n.checked_mul(pixel))
                .unwrap_or(u64::MAX);
            limits.check_bytes(CTX, &what, bytes)?;
        }
    }

    let names: Vec<String> = header
        .channels
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    if names.len() != 1 {
        return Err(GoatError::decode(
            CTX,
            format!(
                "expected one channel, got {}: {}",
                names.len(),
                names.join(", ")
            ),
        ));
    }
    // A subsampled channel is not a per-pixel disparity map (and the exr crate's line indexing
    // fails on hostile sampling values: found by tests/fuzz.rs).
    let sampling = header.channels.list[0].sampling;
    if sampling != exr::math::Vec2(1, 1) {
        return Err(GoatError::decode(
            CTX,
            format!(
                "channel {} is subsampled ({}x{}), expected one sample per pixel",
                names[0], sampling.0, sampling.1
            ),
        ));
    }
    // The exr crate is not hardened against every hostile file; a panic inside it must still
    // come out as an error naming the file, never abort a batch run.
    let read = std::panic::catch_unwind(|| {
        read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(Cursor::new(bytes))
    })
    .map_err(|_| GoatError::decode(CTX, "decoder panicked on malformed data"))?
    .map_err(|e| GoatError::decode(CTX, format!("invalid data: {e}")))?;
    let layer = read.layer_data;
    let (w, h) = (layer.size.0, layer.size.1);
    let channel = layer
        .channel_data
        .list
        .into_iter()
        .next()
        .ok_or_else(|| GoatError::decode(CTX, "layer has no channel"))?;
    // Moved, not copied: the decoded samples become the map (a `f16` channel is converted into
    // one new buffer, at 4 bytes per value, within the limit checked above).
    let data: Vec<f32> = match channel.sample_data {
        FlatSamples::F32(v) => v,
        FlatSamples::F16(v) => v.iter().map(|x| x.to_f32()).collect(),
        FlatSamples::U32(_) => {
            return Err(GoatError::decode(
                CTX,
                format!("channel {} holds u32 samples, expected float", channel.name),
            ))
        }
    };
    DisparityMap::new(w, h, data)
}

/// Encodes a disparity map as a single-channel (`Y`) `f32` EXR, losslessly compressed; invalid
/// pixels are written as `+inf`.
#[cfg(feature = "exr")]
pub fn encode(map: &DisparityMap) -> Result<Vec<u8>> {
    encode_channel(map, "Y")
}

/// [`encode`] with the one channel named `name` (IRS's loader reads its channel `G`).
#[cfg(feature = "exr")]
pub fn encode_channel(map: &DisparityMap, name: &str) -> Result<Vec<u8>> {
    use exr::prelude::*;
    let channel = AnyChannel::new(name, FlatSamples::F32(map.data().to_vec()));
    let layer = Layer::new(
        (map.width(), map.height()),
        LayerAttributes::named("disparity"),
        Encoding::FAST_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(vec![channel])),
    );
    let mut out = Cursor::new(Vec::new());
    // Blocks written in order by one thread: the exr crate's parallel compression writes them
    // in the order they finish, so the bytes varied from run to run (the pixels did not).
    Image::from_layer(layer)
        .write()
        .non_parallel()
        .to_buffered(&mut out)
        .map_err(|e| GoatError::encode(CTX, format!("{e}")))?;
    Ok(out.into_inner())
}

/// Without the `exr` feature: an error naming it.
#[cfg(not(feature = "exr"))]
pub fn decode(_bytes: &[u8], _limits: &Limits) -> Result<DisparityMap> {
    Err(GoatError::feature_disabled(CTX, "exr"))
}

/// Without the `exr` feature: an error naming it.
#[cfg(not(feature = "exr"))]
pub fn encode(_map: &DisparityMap) -> Result<Vec<u8>> {
    Err(GoatError::feature_disabled(CTX, "exr"))
}

/// Without the `exr` feature: an error naming it.
#[cfg(not(feature = "exr"))]
pub fn encode_channel(_map: &DisparityMap, _name: &str) -> Result<Vec<u8>> {
    Err(GoatError::feature_disabled(CTX, "exr"))
}

#[cfg(all(test, feature = "exr"))]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn encoding_is_deterministic() {
        let data: Vec<f32> = (0..640 * 360).map(|i| (i % 977) as f32 / 7.0).collect();
        let map = DisparityMap::new(640, 360, data).unwrap();
        let first = encode(&map).unwrap();
        for _ in 0..4 {
            assert_eq!(encode(&map).unwrap(), first);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn round_trip(w in 1usize..24, h in 1usize..24, seed in any::<u64>()) {
            let data = crate::rng::test_values(seed, w * h, |s| {
                if s % 11 == 0 { f32::INFINITY } else { (s >> 40) as f32 / 1024.0 - 300.0 }
            });
            let m = DisparityMap::new(w, h, data).unwrap();
            prop_assert_eq!(decode(&encode(&m).unwrap(), &Limits::default()).unwrap(), m);
        }
    }

    #[test]
    fn round_trip_keeps_values_and_invalid() {
        let data: Vec<f32> = (0..35).map(|i| i as f32 * 0.37).collect();
        let mut m = DisparityMap::new(7, 5, data).unwrap();
        m.set(3, 2, f32::INFINITY);
        let back = decode(&encode(&m).unwrap(), &Limits::default()).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn subsampled_channels_are_refused() {
        let bytes = encode(&DisparityMap::filled(8, 8, 1.0)).unwrap();
        // The chlist value: "Y\0", pixel type (4 bytes), pLinear and 3 reserved bytes, then
        // the x and y sampling (i32 each).
        let key = b"channels\0chlist\0";
        let at = bytes.windows(key.len()).position(|w| w == key).unwrap() + key.len() + 4;
        assert_eq!(&bytes[at..at + 2], b"Y\0");
        let mut sub = bytes.clone();
        sub[at + 10..at + 14].copy_from_slice(&2i32.to_le_bytes());
        let e = decode(&sub, &Limits::default()).unwrap_err();
        assert!(
            e.message()
                .contains("channel Y is subsampled (2x1), expected one sample per pixel"),
            "{e}"
        );
    }

    #[test]
    fn huge_tiles_are_refused_before_decoding() {
        // A 3x2 image declaring 536870976x64 tiles (found by tests/fuzz.rs; 2 GB before).
        let bytes = include_bytes!("../../tests/bad/fuzz-crash-exr-536870976x64-tiles.bin");
        let e = decode(bytes, &Limits::with_max_alloc(64 << 20)).unwrap_err();
        assert_eq!(e.kind(), crate::ErrorKind::Limit, "{e}");
        assert_eq!(
            e.message(),
            "a 536870976x64 tile of 4-byte pixels needs 137438969856 bytes, above the limit of 67108864 bytes"
        );
    }

    #[test]
    fn bad_magic_and_truncation() {
        let e = decode(b"nope", &Limits::default()).unwrap_err();
        assert!(e.message().contains("bad magic"), "{e}");
        let m = DisparityMap::filled(16, 16, 1.0);
        let bytes = encode(&m).unwrap();
        for cut in [8, 40, bytes.len() / 2, bytes.len() - 1] {
            assert!(
                decode(&bytes[..cut], &Limits::default()).is_err(),
                "cut {cut}"
            );
        }
    }
}
