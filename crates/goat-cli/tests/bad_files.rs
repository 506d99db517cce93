//! The hostile-file corpus in `tests/bad/` and truncations of valid files: every one must fail
//! with a clear error naming the file, never panic.

mod common;

use std::fs::File;
use std::path::{Path, PathBuf};

use common::{peak_rss, png_chunk};
use goat_data::formats::{self, kitti, ReadOptions};
use goat_data::{read_disparity, DisparityMap, ErrorKind, Limits};

/// Every file in `tests/bad/` with a piece of the message it must produce.
const EXPECTED: &[(&str, &str)] = &[
    (
        "pfm-truncated.pfm",
        "truncated: header says 4x4x1 so the payload must be 64 bytes, got 40",
    ),
    ("pfm-trailing-bytes.pfm", "trailing bytes"),
    ("pfm-bad-magic.pfm", "bad magic \"PX\""),
    (
        "pfm-zero-scale.pfm",
        "scale must be finite and non-zero, got 0",
    ),
    (
        "pfm-nonnumeric-scale.pfm",
        "scale must be a number, got \"abc\"",
    ),
    ("pfm-huge-dimensions.pfm", "exceed the limit"),
    ("pfm-overflow-dimensions.pfm", "width is too large"),
    (
        "pfm-negative-width.pfm",
        "width must be a positive integer, got \"-2\"",
    ),
    ("pfm-empty.pfm", "file too short for a header (0 bytes)"),
    ("pfm-header-only.pfm", "header ends before the scale"),
    ("pfm-color-as-disparity.pfm", "colour PFM"),
    (
        "kitti-8bit.png",
        "expected a 16-bit grey PNG, got 8-bit Grayscale",
    ),
    ("kitti-truncated.png", "invalid PNG"),
    ("kitti-bad-crc.png", "invalid PNG"),
    // A fixed-Huffman block using length symbol 286, which RFC 1951 says never occurs: zlib and
    // the png crate refuse the stream; libdeflate reads it as a length of 258 (the reason the
    // png crate's inflater stays: docs/python.md, "A faster PNG path, tried").
    (
        "kitti-deflate-length-symbol-286.png",
        "invalid PNG: IDAT or fDAT chunk does not have enough data for image",
    ),
    // APNG frame controls the png crate checks against the image: out of bounds, and 7 bytes.
    ("kitti-fctl-out-of-bounds.png", "Sub frame is out-of-bounds"),
    ("kitti-fctl-7-bytes.png", "invalid PNG"),
    (
        "kitti-rgb16.png",
        "expected a 16-bit grey PNG, got 16-bit Rgb",
    ),
    ("kitti-huge-dimensions.png", "exceed the limit"),
    ("exr-truncated.exr", "exr: invalid header"),
    ("npy-bad-header.npy", "header has no descr"),
    ("npy-huge-shape.npy", "exceed the limit"),
    ("npy-truncated.npy", "npy:"),
    (
        "pgm-truncated.pgm",
        "PGM payload for 4x4 must be 16 bytes, got 2",
    ),
    ("unknown-format.dat", "unrecognised format"),
    ("jpeg-not-disparity.pfm", "not a disparity map"),
    // A 68-byte 16-bit grey PNG declaring 32768x32768: the decoded map is 4 bytes a pixel
    // (it used to be checked at 1 byte a pixel, and a 2 GiB row buffer allocated).
    (
        "kitti-16bit-32768-square-header.png",
        "32768x32768x1 f32 disparity map at 4 bytes per value needs 4294967296 bytes, above the limit of 1073741824 bytes",
    ),
    // The same as an 8-bit RGBA PNG read with a scale (it used to take 4.2 GB).
    (
        "scaled-rgba-32768-square-header.png",
        "32768x32768x1 f32 disparity map at 4 bytes per value needs 4294967296 bytes, above the limit of 1073741824 bytes",
    ),
    // The length of the file, not of the header window (it said "file has 256 bytes").
    (
        "pfm-300-spaces.pfm",
        "no width in the first 256 bytes (file has 300 bytes)",
    ),
    ("npy-empty.npy", "not a .npy file: the file is empty (0 bytes)"),
    // A 1 GiB float32 array decodes to 1 GiB (it said "needs 2147483648 bytes").
    (
        "npy-1gib-float32-header-only.npy",
        "truncated: header says shape [16384, 16384] of \"<f4\" so the payload must be 1073741824 bytes, got 0",
    ),
    // Found by tests/fuzz.rs: a palette of 26 bytes (8 entries and 2 stray bytes) made the
    // png crate panic while expanding it.
    (
        "fuzz-crash-png-plte-26-bytes.bin",
        "invalid PNG: PLTE chunk of 26 bytes, expected 1 to 256 three-byte entries",
    ),
    // Found by tests/fuzz.rs: 3x2 and 1x1 EXR images declaring huge tiles, which the exr crate
    // sized its buffers by (2 GB and 1.1 GB under a 64 MiB limit).
    (
        "fuzz-crash-exr-536870976x64-tiles.bin",
        "exr: a 536870976x64 tile of 4-byte pixels needs 137438969856 bytes, above the limit of 1073741824 bytes",
    ),
    (
        "fuzz-crash-exr-64x16777280-tiles.bin",
        "exr: a 64x16777280 tile of 4-byte pixels needs 4294983680 bytes, above the limit of 1073741824 bytes",
    ),
];

fn bad_dir() -> PathBuf {
    common::repo().join("crates/goat-data/tests/bad")
}

#[test]
fn every_hostile_file_fails_with_a_clear_error() {
    let mut checked = 0;
    let mut names: Vec<String> = std::fs::read_dir(bad_dir())
        .expect("tests/bad exists")
        .map(|e| {
            e.expect("readable entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .filter(|n| n != "README.md")
        .collect();
    names.sort();
    // 8-bit inputs need a scale; give one so the decoders, not the option check, meet the bytes.
    let opts = ReadOptions {
        scale: Some(4.0),
        ..Default::default()
    };
    for name in &names {
        let (_, want) = EXPECTED
            .iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("tests/bad/{name} has no expectation in EXPECTED"));
        let path = bad_dir().join(name);
        // The kitti-* files are read as a user who knows the dataset would: as KITTI.
        let opts = if name.starts_with("kitti-") {
            ReadOptions {
                format: Some(goat_data::DisparityFormat::KittiPng),
                ..opts
            }
        } else {
            opts
        };
        let err = match read_disparity(&path, &opts) {
            Ok((m, f)) => panic!(
                "{name}: decoded as {} {}x{}",
                f.name(),
                m.width(),
                m.height()
            ),
            Err(e) => e,
        };
        let msg = err.to_string();
        assert!(
            msg.contains(name.as_str()),
            "{name}: message does not name the file: {msg}"
        );
        assert!(msg.contains(want), "{name}: expected {want:?} in {msg:?}");
        checked += 1;
    }
    println!("checked {checked} hostile files");
    assert_eq!(
        checked,
        EXPECTED.len(),
        "every expectation must have its file"
    );
    assert_eq!(checked, 34);
    assert_peak_below(256 << 20, "reading the hostile corpus");
}

#[test]
fn huge_headers_are_limit_errors_not_allocations() {
    for name in [
        "pfm-huge-dimensions.pfm",
        "kitti-huge-dimensions.png",
        "npy-huge-shape.npy",
    ] {
        let e = read_disparity(&bad_dir().join(name), &ReadOptions::default()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Limit, "{name}: {e}");
    }
}

/// Decodes every 7th prefix of a valid file of each format: none may panic, and none may
/// succeed with different content (a PNG missing only its end chunk still holds every pixel).
#[test]
fn truncated_valid_files_never_panic() {
    let data: Vec<f32> = (0..40 * 30).map(|i| (i % 97) as f32 * 0.5 + 0.25).collect();
    let map = DisparityMap::new(40, 30, data).unwrap();
    let files: Vec<(&str, Vec<u8>)> = vec![
        ("pfm", formats::pfm::encode_disparity(&map).unwrap()),
        (
            "kitti",
            kitti::encode(&map, kitti::Overflow::Error).unwrap(),
        ),
        ("exr", formats::exr::encode(&map).unwrap()),
        ("npy", formats::npy::encode_disparity(&map).unwrap()),
        ("scaled", formats::scaled::encode_png(&map, 4.0).unwrap()),
        ("pgm", formats::scaled::encode_pgm(&map, 4.0).unwrap()),
    ];
    let opts = ReadOptions {
        scale: Some(4.0),
        ..Default::default()
    };
    let mut prefixes = 0;
    for (name, bytes) in &files {
        let fmt = formats::resolve_format(bytes, Path::new("x"), &opts).unwrap();
        let full = formats::decode_disparity(bytes, fmt, &opts).unwrap();
        assert_eq!(full.width(), 40, "{name}");
        for cut in (0..bytes.len()).step_by(7) {
            let prefix = &bytes[..cut];
            let r = std::panic::catch_unwind(|| {
                let fmt = formats::resolve_format(prefix, Path::new("x.bin"), &opts);
                fmt.and_then(|f| formats::decode_disparity(prefix, f, &opts))
            });
            match r {
                Err(_) => panic!("{name}: decoder panicked on a {cut}-byte prefix"),
                Ok(Ok(m)) => assert_eq!(m, full, "{name}: a {cut}-byte prefix decoded differently"),
                Ok(Err(_)) => {}
            }
            prefixes += 1;
        }
    }
    println!("checked {prefixes} truncated prefixes");
    assert!(prefixes > 1000);
}

/// Fails when this process has ever held more than `bound` bytes (the tests of this file are
/// all small, so a peak above a few hundred MiB is one of them reading or allocating what a
/// hostile header declared).
fn assert_peak_below(bound: u64, what: &str) {
    let peak = peak_rss();
    assert!(
        peak < bound,
        "{what}: peak resident memory {peak} bytes, above {bound}"
    );
}

/// A PNG whose IHDR declares `w x h` at `depth` bits of colour type `color`, with one tiny IDAT.
fn png_header_only(w: u32, h: u32, depth: u8, color: u8) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([depth, color, 0, 0, 0]);
    png_chunk(&mut out, b"IHDR", &ihdr);
    png_chunk(&mut out, b"IDAT", &[0x78, 0x01, 0x63, 0, 0, 0, 1, 0, 1]);
    png_chunk(&mut out, b"IEND", &[]);
    out
}

/// A real `w x h` 16-bit grey PNG of zeros, streamed row by row (never whole in memory).
fn zero_png16(w: u32, h: u32) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        enc.set_compression(png::Compression::Fast);
        let mut wr = enc.write_header().unwrap();
        wr.set_filter(png::Filter::NoFilter);
        let mut stream = wr.stream_writer().unwrap();
        let row = vec![0u8; w as usize * 2];
        for _ in 0..h {
            std::io::Write::write_all(&mut stream, &row).unwrap();
        }
        stream.finish().unwrap();
    }
    out
}

/// The `.npy` v1 preamble (header padded to 64 bytes) for `dict`.
fn npy_preamble(dict: &str) -> Vec<u8> {
    let pad = (64 - (10 + dict.len() + 1) % 64) % 64;
    let hdr = format!("{dict}{}\n", " ".repeat(pad));
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((hdr.len() as u16).to_le_bytes());
    out.extend(hdr.as_bytes());
    out
}

/// `bytes` written to `dir/name`, then extended with a hole to `len` bytes (sparse: nothing is
/// written, the file system stores no data for the hole).
fn sparse_file(dir: &Path, name: &str, bytes: &[u8], len: u64) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    File::options()
        .write(true)
        .open(&p)
        .unwrap()
        .set_len(len)
        .unwrap();
    p
}

const GIB: u64 = 1 << 30;

/// Issue #15, item 3: every buffer a PNG decode makes is counted at its real size (4 bytes a
/// pixel for the map, not 1), so absurd declared sizes are refused before any allocation.
#[test]
fn png_decodes_count_the_decoded_buffers_at_their_real_size() {
    let limits = Limits::default();
    let msg = "32768x32768x1 f32 disparity map at 4 bytes per value needs 4294967296 bytes";
    // Header-only 16-bit and RGBA files declaring 32768x32768.
    let e = kitti::decode(&png_header_only(32768, 32768, 16, 0), &limits).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Limit, "{e}");
    assert!(e.message().contains(msg), "{e}");
    let e = formats::falling_things::decode(&png_header_only(32768, 32768, 16, 0), 768.0, &limits)
        .unwrap_err();
    assert!(e.message().contains(msg), "{e}");
    let rgba = png_header_only(32768, 32768, 8, 6);
    let e = formats::scaled::decode(&rgba, 4.0, &limits).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Limit, "{e}");
    assert!(e.message().contains(msg), "{e}");
    // A Middlebury mask decodes to 1 byte a pixel: 1 GiB, at the limit, so the RGBA file is
    // decoded a row at a time (no 4-byte RGBA frame) and fails on its missing rows.
    let e = formats::middlebury::decode_mask(&rgba, &limits).unwrap_err();
    assert!(e.message().contains("invalid PNG"), "{e}");
    // A real 1024x1024 16-bit map: 2 MiB as stored, 4 MiB decoded, above a 3 MiB limit.
    let png = zero_png16(1024, 1024);
    let tight = Limits::with_max_alloc(3 << 20);
    let e = kitti::decode(&png, &tight).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Limit, "{e}");
    assert!(e.message().contains("needs 4194304 bytes"), "{e}");
    assert_eq!(
        kitti::decode(&png, &Limits::with_max_alloc(4 << 20))
            .unwrap()
            .width(),
        1024
    );
    // The 2 MB valid 32768x32768 16-bit PNG of the issue (27 s and 6.3 GB before): refused at
    // once from its header.
    let big = zero_png16(32768, 32768);
    assert!(big.len() < 16 << 20, "{} bytes", big.len());
    let t = std::time::Instant::now();
    let e = kitti::decode(&big, &limits).unwrap_err();
    assert!(e.message().contains(msg), "{e}");
    assert!(t.elapsed().as_secs() < 2, "{:?}", t.elapsed());
    assert_peak_below(512 << 20, "decoding huge PNG headers");
}

/// The palette the png crate panicked on (tests/bad/fuzz-crash-png-plte-26-bytes.bin): every
/// PNG path refuses it cleanly.
#[test]
fn short_palettes_are_refused_by_every_png_decoder() {
    let bytes = std::fs::read(bad_dir().join("fuzz-crash-png-plte-26-bytes.bin")).unwrap();
    let l = Limits::default();
    let want = "PLTE chunk of 26 bytes";
    let errors = [
        formats::scaled::decode(&bytes, 4.0, &l)
            .map(|_| ())
            .unwrap_err(),
        formats::middlebury::decode_mask(&bytes, &l)
            .map(|_| ())
            .unwrap_err(),
        formats::image::decode(&bytes, &l).map(|_| ()).unwrap_err(),
    ];
    for e in errors {
        assert!(e.message().contains(want), "{e}");
    }
}

/// Issue #15, items 3 and 13: the `image` crate's refusals are ours, with the dimensions.
#[test]
fn image_crate_refusals_name_the_dimensions() {
    let e = formats::image::decode(&png_header_only(20000, 20000, 8, 2), &Limits::default())
        .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Limit, "{e}");
    assert!(
        e.message()
            .contains("20000x20000x3 Rgb8 image at 1 bytes per value needs 1200000000 bytes"),
        "{e}"
    );
    let e =
        formats::image::decode(&png_header_only(40000, 8, 8, 0), &Limits::default()).unwrap_err();
    assert!(e.message().contains("40000x8"), "{e}");
    // The 8-bit RGB conversion a network input needs is counted too: a 16-bit grey image
    // within the limit whose RGB copy is not.
    let g16 = image::ImageBuffer::from_fn(64, 64, |x, _| image::Luma([x as u16]));
    let bytes = formats::image::encode(
        &image::DynamicImage::ImageLuma16(g16),
        formats::image::ImageEncoding::Png,
    )
    .unwrap();
    let tight = Limits::with_max_alloc(64 * 64 * 2);
    assert!(formats::image::decode(&bytes, &tight).is_ok());
    let e = formats::image::decode_rgb8(&bytes, &tight).unwrap_err();
    assert!(e.message().contains("64x64x3 8-bit RGB conversion"), "{e}");
}

/// Issue #15, item 4: a file whose header gives its payload size is refused from its length
/// (metadata), never read whole: a 3 GiB sparse PFM with an 8x4 header, a 2 GiB `.npy`.
#[test]
fn sized_formats_are_checked_against_the_file_length_before_reading() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ReadOptions::default();
    for name in ["big.pfm", "big-pfm.bin"] {
        let p = sparse_file(dir.path(), name, b"Pf\n8 4\n-1\n", 3 * GIB);
        let e = read_disparity(&p, &opts).unwrap_err();
        let want = format!(
            "trailing bytes: header says 8x4x1 so the payload must be 128 bytes, got {}",
            3 * GIB - 10
        );
        assert!(e.message().contains(&want), "{e}");
        assert!(e.to_string().contains(name), "{e}");
    }
    // A 2 GiB float32 array: refused by its header (2 GiB decoded, at 4 bytes per value).
    let npy = npy_preamble("{'descr': '<f4', 'fortran_order': False, 'shape': (16384, 32768), }");
    let p = sparse_file(dir.path(), "big.npy", &npy, 2 * GIB + npy.len() as u64);
    let e = read_disparity(&p, &opts).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Limit, "{e}");
    assert!(
        e.message().contains(
            "32768x16384x1 float32 array decoded to f32 at 4 bytes per value needs 2147483648 bytes"
        ),
        "{e}"
    );
    // A mask of the same shape is within the limit but its file is not as long as it says.
    let npy = npy_preamble("{'descr': '|b1', 'fortran_order': False, 'shape': (16384, 32768), }");
    let p = sparse_file(dir.path(), "mask.npy", &npy, 4 * GIB);
    let e = formats::read_binary_mask(&p, &Limits::default()).unwrap_err();
    assert!(
        e.message()
            .contains("trailing bytes: header says shape [16384, 32768] of \"|b1\""),
        "{e}"
    );
    // A PGM says its size too.
    let p = sparse_file(dir.path(), "big.pgm", b"P5\n4 4\n255\n", 3 * GIB);
    let want = format!("PGM payload for 4x4 must be 16 bytes, got {}", 3 * GIB - 11);
    let e = formats::read_grey8(&p, &Limits::default()).unwrap_err();
    assert!(e.to_string().contains("big.pgm"), "{e}");
    assert!(e.message().contains(&want), "{e}");
    let e = formats::read_binary_mask(&p, &Limits::default()).unwrap_err();
    assert!(e.message().contains(&want), "{e}");
    let scaled = ReadOptions {
        scale: Some(4.0),
        ..Default::default()
    };
    let e = read_disparity(&p, &scaled).unwrap_err();
    assert!(e.message().contains(&want), "{e}");
    assert_peak_below(256 << 20, "checking sparse sized files");
}

/// Issue #15, item 4: any other file longer than the limit is refused from its metadata, with
/// both byte counts, by every file reader.
#[test]
fn files_above_the_limit_are_refused_before_reading() {
    let dir = tempfile::tempdir().unwrap();
    let map = DisparityMap::filled(4, 3, 2.5);
    let kitti = kitti::encode(&map, kitti::Overflow::Error).unwrap();
    let exr = formats::exr::encode(&map).unwrap();
    let grey = formats::scaled::encode_png(&map, 4.0).unwrap();
    let want = format!(
        "file has {} bytes, above the limit of 1073741824 bytes",
        2 * GIB
    );
    let limits = Limits::default();
    let check = |e: goat_data::Error, name: &str| {
        assert_eq!(e.kind(), ErrorKind::Limit, "{name}: {e}");
        assert!(e.message().contains(&want), "{name}: {e}");
        assert!(e.to_string().contains(name), "{name}: {e}");
    };
    let p = sparse_file(dir.path(), "k.png", &kitti, 2 * GIB);
    check(
        read_disparity(&p, &ReadOptions::default()).unwrap_err(),
        "k.png",
    );
    let p = sparse_file(dir.path(), "e.exr", &exr, 2 * GIB);
    check(
        read_disparity(&p, &ReadOptions::default()).unwrap_err(),
        "e.exr",
    );
    let p = sparse_file(dir.path(), "g.png", &grey, 2 * GIB);
    check(formats::read_image(&p, &limits).unwrap_err(), "g.png");
    check(formats::read_rgb8(&p, &limits).unwrap_err(), "g.png");
    check(formats::read_grey8(&p, &limits).unwrap_err(), "g.png");
    check(
        formats::read_middlebury_mask(&p, &limits).unwrap_err(),
        "g.png",
    );
    check(formats::read_binary_mask(&p, &limits).unwrap_err(), "g.png");
    check(
        goat_data::io::read_file_limited(&p, &limits).unwrap_err(),
        "g.png",
    );
    // Just under the limit the same readers go on to decode (and fail on the hole's zeros).
    let p = sparse_file(dir.path(), "under.png", &grey, 1 << 20);
    let e = formats::read_grey8(&p, &limits);
    assert!(e.is_ok(), "a PNG followed by zeros still decodes: {e:?}");
    assert_peak_below(256 << 20, "refusing sparse files");
}

/// Issue #15, item 4: directories, devices and FIFOs are refused before they are read (or, for
/// a FIFO, opened), by every reader.
#[test]
fn non_regular_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut cases: Vec<(PathBuf, &str)> = vec![(dir.path().to_path_buf(), "a directory")];
    let fifo = dir.path().join("pipe.pfm");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    if made {
        cases.push((fifo, "a FIFO (named pipe)"));
    } else {
        eprintln!("mkfifo unavailable: FIFO case skipped");
    }
    if Path::new("/dev/zero").exists() {
        cases.push((PathBuf::from("/dev/zero"), "a character device"));
    }
    let limits = Limits::default();
    for (p, what) in &cases {
        let errors = [
            read_disparity(p, &ReadOptions::default())
                .map(|_| ())
                .unwrap_err(),
            formats::read_image(p, &limits).map(|_| ()).unwrap_err(),
            formats::read_rgb8(p, &limits).map(|_| ()).unwrap_err(),
            formats::read_grey8(p, &limits).map(|_| ()).unwrap_err(),
            formats::read_middlebury_mask(p, &limits)
                .map(|_| ())
                .unwrap_err(),
            formats::read_binary_mask(p, &limits)
                .map(|_| ())
                .unwrap_err(),
            formats::image_size(p, &limits).map(|_| ()).unwrap_err(),
            goat_data::io::read_file(p).map(|_| ()).unwrap_err(),
            goat_data::io::with_file_bytes(p, |_| Ok(())).unwrap_err(),
        ];
        for e in errors {
            let msg = e.to_string();
            assert_eq!(e.kind(), ErrorKind::Io, "{msg}");
            assert!(
                msg.contains(&format!("is {what}, not a regular file")),
                "{msg}"
            );
            assert!(msg.contains(&*p.to_string_lossy()), "{msg}");
        }
    }
    for (p, what) in &cases {
        if what.contains("FIFO") {
            continue; // text may come from a pipe: see below
        }
        let e = goat_data::io::read_text(p).unwrap_err();
        assert!(
            e.to_string()
                .contains(&format!("is {what}, not a regular file")),
            "{e}"
        );
    }
    assert_peak_below(256 << 20, "refusing devices");
}

/// Text (lists, manifests, settings) may come from a named pipe, as a shell's `<(...)` gives
/// it, within a bound; binary readers refuse pipes (above).
#[test]
fn text_can_come_from_a_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("list.txt");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    if !made {
        eprintln!("mkfifo unavailable: skipped");
        return;
    }
    let writer = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::write(fifo, "a.pfm\nb.pfm\n").unwrap())
    };
    assert_eq!(goat_data::io::read_text(&fifo).unwrap(), "a.pfm\nb.pfm\n");
    writer.join().unwrap();
}

/// Issue #15, item 13: a PFM header message gives the file's length, not the header window's.
#[test]
fn pfm_header_messages_give_the_real_file_length() {
    let mut bytes = b"Pf".to_vec();
    bytes.resize(10 << 20, b' ');
    let e = formats::pfm::decode(&bytes, &Limits::default()).unwrap_err();
    assert!(
        e.message()
            .contains("no width in the first 256 bytes (file has 10485760 bytes)"),
        "{e}"
    );
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("spaces.pfm");
    std::fs::write(&p, &bytes).unwrap();
    let e = read_disparity(&p, &ReadOptions::default()).unwrap_err();
    assert!(e.message().contains("(file has 10485760 bytes)"), "{e}");
    // A width that runs past the window, and one too long to be a number.
    let mut long = b"Pf\n".to_vec();
    long.resize(10 << 20, b'7');
    let e = formats::pfm::decode(&long, &Limits::default()).unwrap_err();
    assert!(
        e.message().contains("the width is 253 or more bytes long"),
        "{e}"
    );
    let scale = format!("-{}", "1".repeat(68));
    let e = formats::pfm::decode(
        format!("Pf\n1 1\n{scale}\n\0\0\0\0").as_bytes(),
        &Limits::default(),
    )
    .unwrap_err();
    assert!(e.message().contains("the scale is 69 bytes long"), "{e}");
}

/// Issue #15, item 13: a `.npy` limit message states the decoded size, at 4 bytes per value
/// whatever the stored dtype (the decoder allocates `f32`s).
#[test]
fn npy_limit_messages_state_the_decoded_size() {
    let limits = Limits::with_max_alloc(512 << 20);
    for (descr, name) in [("<f4", "float32"), (">f8", "float64")] {
        let npy = npy_preamble(&format!(
            "{{'descr': '{descr}', 'fortran_order': False, 'shape': (16384, 16384), }}"
        ));
        let e = formats::npy::decode_disparity(&npy, &limits).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Limit, "{e}");
        let want = format!("16384x16384x1 {name} array decoded to f32 at 4 bytes per value needs 1073741824 bytes, above the limit of 536870912 bytes");
        assert_eq!(e.message(), want);
        // The same from a 1 GiB (sparse) file, refused from its header.
        let dir = tempfile::tempdir().unwrap();
        let p = sparse_file(
            dir.path(),
            "a.npy",
            &npy,
            GIB * if name == "float32" { 1 } else { 2 } + npy.len() as u64,
        );
        let e = read_disparity(
            &p,
            &ReadOptions {
                limits,
                ..Default::default()
            },
        )
        .unwrap_err();
        assert_eq!(e.message(), want);
    }
    assert_peak_below(256 << 20, "npy headers");
}

/// Issue #15, item 13: an empty `.npy` mask is reported as an empty `.npy`, by every mask
/// reader (it was "grey8: not a PNG file").
#[test]
fn empty_npy_masks_are_reported_as_empty() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("occ.npy");
    std::fs::write(&p, b"").unwrap();
    let limits = Limits::default();
    let errors = [
        goat_data::formats::read_occlusion_mask(&p, &limits)
            .map(|_| ())
            .unwrap_err(),
        formats::read_grey8(&p, &limits).map(|_| ()).unwrap_err(),
        formats::read_binary_mask(&p, &limits)
            .map(|_| ())
            .unwrap_err(),
        formats::read_middlebury_mask(&p, &limits)
            .map(|_| ())
            .unwrap_err(),
    ];
    for e in errors {
        let msg = e.to_string();
        assert!(msg.contains("occ.npy: npy:"), "{msg}");
        assert!(msg.contains("empty (0 bytes)"), "{msg}");
        assert!(!msg.contains("PNG"), "{msg}");
    }
    // Not empty but not a .npy either: the bytes are named.
    std::fs::write(&p, b"hello").unwrap();
    let e = formats::read_grey8(&p, &limits).unwrap_err();
    assert!(
        e.message()
            .contains("not a .npy file (bad magic; first bytes 68656c6c6f"),
        "{e}"
    );
}
