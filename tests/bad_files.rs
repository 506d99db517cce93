//! The hostile-file corpus in `tests/bad/` and truncations of valid files: every one must fail
//! with a clear error naming the file, never panic.

use std::path::{Path, PathBuf};

use goat_data::formats::{self, kitti, ReadOptions};
use goat_data::{read_disparity, DisparityMap, ErrorKind};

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
];

fn bad_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad")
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
    assert_eq!(checked, 23);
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
