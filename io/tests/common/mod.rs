//! Shared helpers of sharpy-io's integration tests: the deterministic content of the fixtures
//! (kept in sync with tools/make_mcap_fixture.py) and scratch folders.

#![allow(dead_code)]

use sharpy_geometry::{Image, Intrinsics};
use std::path::{Path, PathBuf};

/// Fixture size.
pub const W: u32 = 32;
/// Fixture size.
pub const H: u32 = 24;
/// Frames per fixture.
pub const FRAMES: u64 = 3;
/// Frame period of the fixtures, ns.
pub const PERIOD_NS: u64 = 33_333_333;

/// The fixtures' intrinsics.
pub fn intrinsics() -> Intrinsics {
    Intrinsics::new(30.0, 31.0, 15.5, 11.5, W, H).expect("valid")
}

/// Colour of fixture frame `i`.
pub fn color(i: u64) -> Image<[u8; 3]> {
    Image::from_fn(W, H, |x, y| {
        let (x, y, i) = (x as u64, y as u64, i);
        [
            ((8 * x + 40 * i) % 256) as u8,
            ((10 * y) % 256) as u8,
            ((3 * (x + y) + i) % 256) as u8,
        ]
    })
}

/// Depth (mm) of fixture frame `i`.
pub fn depth(i: u64) -> Image<u16> {
    Image::from_fn(W, H, |x, y| (500 + 10 * x as u64 + y as u64 + 100 * i) as u16)
}

/// The repository's `tests/fixtures` folder.
pub fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures")
}

/// A fresh, empty scratch folder for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sharpy-io-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

/// Copies a folder tree.
pub fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read_dir") {
        let e = e.expect("entry");
        let target = to.join(e.file_name());
        if e.file_type().expect("type").is_dir() {
            copy_tree(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).expect("copy");
        }
    }
}
