//! The H2O folder reader on its committed fixture (tests/fixtures/h2o_tiny), and every corrupt
//! input case erroring with the offending file named.

mod common;

use common::*;
use sharpy_hand::Side;
use sharpy_io::folder::{FolderFrame, write_h2o_folder};
use sharpy_io::{H2oFolder, IoError};
use sharpy_messages::{GroundTruth, HandTruth};
use std::path::PathBuf;

fn keypoints(i: u64, side: Side) -> [[f64; 3]; 21] {
    let s = if side == Side::Left { -0.1 } else { 0.1 };
    std::array::from_fn(|j| {
        [
            s + 0.01 * j as f64,
            -0.02 + 0.001 * i as f64,
            0.5 + 0.002 * j as f64,
        ]
    })
}

/// The fixture's frames: frame 0 has both hands, frame 1 only the right, frame 2 no hand_pose.
fn fixture_frames() -> Vec<FolderFrame> {
    (0..FRAMES)
        .map(|i| {
            let sides: &[Side] = match i {
                0 => &[Side::Left, Side::Right],
                _ => &[Side::Right],
            };
            let gt = GroundTruth {
                hands: sides
                    .iter()
                    .map(|&side| HandTruth {
                        side,
                        pose: None,
                        keypoints: keypoints(i, side),
                        segment_visible: None,
                    })
                    .collect(),
                ..GroundTruth::default()
            };
            FolderFrame {
                number: i,
                timestamp_ns: i * PERIOD_NS,
                color: color(i),
                depth: depth(i),
                ground_truth: (i < 2).then_some(gt),
            }
        })
        .collect()
}

fn fixture() -> PathBuf {
    fixtures().join("h2o_tiny")
}

/// Every file under `dir`, relative, sorted.
fn files_under(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read folder") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).expect("under dir").to_path_buf());
            }
        }
    }
    out.sort();
    out
}

/// The committed fixture is what the writer writes from `fixture_frames()`, byte for byte.
/// After a deliberate change of either, rewrite it:
/// `SHARPY_REGEN_FIXTURES=1 cargo test -p sharpy-io --test folder`.
#[test]
fn the_fixture_is_what_the_writer_writes() {
    if std::env::var_os("SHARPY_REGEN_FIXTURES").is_some() {
        let _ = std::fs::remove_dir_all(fixture());
        write_h2o_folder(&fixture(), &intrinsics(), &fixture_frames()).expect("write fixture");
    }
    let dir = scratch("rewritten_fixture");
    write_h2o_folder(&dir, &intrinsics(), &fixture_frames()).expect("write");
    let files = files_under(&dir);
    assert_eq!(files, files_under(&fixture()), "the same files");
    for f in files {
        assert!(
            std::fs::read(dir.join(&f)).expect("written")
                == std::fs::read(fixture().join(&f)).expect("committed"),
            "{} differs from the committed fixture",
            f.display()
        );
    }
}

#[test]
fn reads_the_fixture() {
    let folder = H2oFolder::open(fixture()).expect("open");
    assert_eq!(folder.intrinsics(), intrinsics());
    assert_eq!(folder.numbers(), &[0, 1, 2]);
    for expected in fixture_frames() {
        let got = folder.read(expected.number).expect("read");
        assert_eq!(got, expected, "frame {}", expected.number);
        // The two PNGs decoded on two threads give the same frame.
        let both = folder
            .read_with(expected.number, true)
            .expect("read on two threads");
        assert_eq!(both, expected, "frame {} on two threads", expected.number);
    }
    assert_eq!(folder.select(1, None, 1), vec![1, 2]);
    assert_eq!(folder.select(0, Some(2), 1), vec![0, 1]);
    assert_eq!(folder.select(0, None, 2), vec![0, 2]);
}

#[test]
fn timestamps_file_overrides_the_frame_rate() {
    let dir = scratch("timestamps");
    copy_tree(&fixture(), &dir);
    std::fs::write(dir.join("timestamps.txt"), "100\n250\n400\n").expect("write");
    let folder = H2oFolder::open(&dir).expect("open");
    assert_eq!(folder.read(1).expect("read").timestamp_ns, 250);
    std::fs::write(dir.join("timestamps.txt"), "100\n").expect("write");
    let err = H2oFolder::open(&dir).expect("open").read(2).expect_err("no line");
    assert!(err.to_string().contains("timestamps.txt"), "{err}");
}

/// Copies the fixture, breaks it with `damage`, and returns the error of opening + reading all.
fn broken(name: &str, damage: impl FnOnce(&std::path::Path)) -> IoError {
    let dir = scratch(name);
    copy_tree(&fixture(), &dir);
    damage(&dir);
    match H2oFolder::open(&dir) {
        Err(e) => e,
        Ok(f) => {
            let numbers = f.numbers().to_vec();
            numbers
                .into_iter()
                .find_map(|n| f.read(n).err())
                .expect("the damage must be reported")
        }
    }
}

#[test]
fn missing_depth_png_names_the_file() {
    let e = broken("nodepth", |d| {
        std::fs::remove_file(d.join("depth/000001.png")).expect("rm")
    });
    assert!(e.to_string().contains("depth/000001.png"), "{e}");
}

#[test]
fn eight_bit_depth_is_rejected() {
    let e = broken("depth8", |d| {
        let img = image::GrayImage::new(W, H);
        img.save(d.join("depth/000000.png")).expect("save");
    });
    let msg = e.to_string();
    assert!(
        msg.contains("depth/000000.png") && msg.contains("16-bit"),
        "{msg}"
    );
}

#[test]
fn rgba_colour_reads_as_its_rgb() {
    let dir = scratch("rgba");
    copy_tree(&fixture(), &dir);
    let rgb = H2oFolder::open(&dir).expect("open").read(1).expect("read").color;
    let rgba = image::RgbaImage::from_fn(W, H, |x, y| {
        let [r, g, b] = *rgb.get(x, y).expect("inside");
        image::Rgba([r, g, b, 7])
    });
    rgba.save(dir.join("rgb/000001.png")).expect("save");
    assert_eq!(
        H2oFolder::open(&dir).expect("open").read(1).expect("read").color,
        rgb
    );
}

#[test]
fn truncated_png_names_the_file_on_either_thread() {
    for (i, sub) in ["rgb", "depth"].iter().enumerate() {
        let dir = scratch(&format!("truncated{i}"));
        copy_tree(&fixture(), &dir);
        let path = dir.join(sub).join("000001.png");
        let bytes = std::fs::read(&path).expect("read");
        std::fs::write(&path, &bytes[..bytes.len() / 2]).expect("write");
        let folder = H2oFolder::open(&dir).expect("open");
        for parallel in [false, true] {
            let e = folder.read_with(1, parallel).expect_err("truncated");
            assert!(e.to_string().contains(&format!("{sub}/000001.png")), "{e}");
        }
    }
}

#[test]
fn a_header_claiming_a_huge_image_is_refused_before_allocating() {
    let e = broken("huge", |d| {
        let path = d.join("rgb/000000.png");
        let mut bytes = std::fs::read(&path).expect("read");
        // IHDR follows the 8-byte signature: length (4), "IHDR" (4), width (4), height (4), …,
        // its CRC over type and data after the 13 data bytes.
        bytes[16..20].copy_from_slice(&60_000u32.to_be_bytes());
        bytes[20..24].copy_from_slice(&60_000u32.to_be_bytes());
        let crc = crc32fast::hash(&bytes[12..29]);
        bytes[29..33].copy_from_slice(&crc.to_be_bytes());
        std::fs::write(&path, bytes).expect("write");
    });
    let msg = e.to_string();
    assert!(
        msg.contains("rgb/000000.png") && msg.contains("larger than"),
        "{msg}"
    );
}

#[test]
fn grey_colour_is_rejected() {
    let e = broken("colour16", |d| {
        let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(W, H);
        img.save(d.join("rgb/000002.png")).expect("save");
    });
    let msg = e.to_string();
    assert!(
        msg.contains("rgb/000002.png") && msg.contains("8-bit RGB"),
        "{msg}"
    );
}

#[test]
fn size_mismatches_name_both_sides() {
    let e = broken("depthsize", |d| {
        let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(W / 2, H);
        img.save(d.join("depth/000000.png")).expect("save");
    });
    let msg = e.to_string();
    assert!(
        msg.contains("depth/000000.png") && msg.contains("16×24") && msg.contains("registered"),
        "{msg}"
    );
    let e = broken("intrsize", |d| {
        std::fs::write(d.join("cam_intrinsics.txt"), "30 31 15.5 11.5 64 48").expect("write")
    });
    let msg = e.to_string();
    assert!(msg.contains("rgb/000000.png") && msg.contains("64×48"), "{msg}");
}

#[test]
fn bad_intrinsics_are_rejected() {
    for (name, text, needle) in [
        ("k5", "30 31 15.5 11.5 32", "expected 6 numbers"),
        ("knan", "30 abc 15.5 11.5 32 24", "\"abc\""),
        ("kneg", "-30 31 15.5 11.5 32 24", "fx"),
        ("kfrac", "30 31 15.5 11.5 32.5 24", "width"),
    ] {
        let e = broken(name, |d| {
            std::fs::write(d.join("cam_intrinsics.txt"), text).expect("write")
        });
        let msg = e.to_string();
        assert!(
            msg.contains("cam_intrinsics.txt") && msg.contains(needle),
            "{name}: {msg}"
        );
    }
    let e = broken("knone", |d| {
        std::fs::remove_file(d.join("cam_intrinsics.txt")).expect("rm")
    });
    assert!(e.to_string().contains("cam_intrinsics.txt"), "{e}");
}

#[test]
fn bad_hand_pose_names_the_file() {
    let e = broken("pose", |d| {
        std::fs::write(d.join("hand_pose/000001.txt"), "1 2 3").expect("write")
    });
    let msg = e.to_string();
    assert!(
        msg.contains("hand_pose/000001.txt") && msg.contains("128"),
        "{msg}"
    );
    let e = broken("posenan", |d| {
        let mut words = vec!["0"; 128];
        words[5] = "nan";
        std::fs::write(d.join("hand_pose/000000.txt"), words.join(" ")).expect("write")
    });
    assert!(e.to_string().contains("number 6"), "{e}");
}

#[test]
fn empty_or_missing_folders_are_errors() {
    let d = scratch("empty");
    std::fs::write(d.join("cam_intrinsics.txt"), "30 31 15.5 11.5 32 24").expect("write");
    std::fs::create_dir_all(d.join("rgb")).expect("mkdir");
    let e = H2oFolder::open(&d).expect_err("no frames");
    assert!(e.to_string().contains("no frames"), "{e}");
    let e = H2oFolder::open(d.join("nope")).expect_err("missing");
    assert!(e.to_string().contains("nope"), "{e}");
}
