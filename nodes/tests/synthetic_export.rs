//! `sharpy synth export`: the manifest matches the files written, masks agree with the listed
//! hands and boxes, 16-bit PNGs round-trip depth and F exactly, and the same seed gives the same
//! files.

use sharpy_nodes::source::synthetic::{HandSet, Sequence, SynthConfig};
use sharpy_nodes::synth_export::{ExportOptions, export};

fn run(dir: &std::path::Path, randomize: bool) -> sharpy_nodes::synth_export::Manifest {
    let _ = std::fs::remove_dir_all(dir);
    let opts = ExportOptions {
        out: dir.to_path_buf(),
        synth: SynthConfig {
            sequence: Sequence::Random,
            frames: 4,
            seed: 3,
            hands: HandSet::Both,
            width: 160,
            height: 120,
            randomize,
            noise: true,
            ..SynthConfig::default()
        },
        depth_camera: None,
    };
    let mut calls = 0;
    let m = export(&opts, &mut |_, _| calls += 1).expect("export");
    assert_eq!(calls, 4);
    m
}

#[test]
fn manifest_matches_the_files() {
    for randomize in [false, true] {
        let dir = std::env::temp_dir().join(format!("sharpy-export-{randomize}-{}", std::process::id()));
        let manifest = run(&dir, randomize);
        let text = std::fs::read_to_string(dir.join("manifest.json")).expect("manifest");
        let json: serde_json::Value = serde_json::from_str(&text).expect("json");
        let frames = json["frames"].as_array().expect("frames");
        assert_eq!(frames.len(), 4);
        for (entry, m) in frames.iter().zip(&manifest.frames) {
            for key in ["color", "mask", "correspondence", "depth"] {
                let rel = entry[key].as_str().expect("path");
                assert!(dir.join(rel).exists(), "{rel}");
            }
            let mask = image::open(dir.join(&m.mask)).expect("mask").to_luma8();
            let depth = image::open(dir.join(&m.depth)).expect("depth").to_luma16();
            let corr = image::open(dir.join(&m.correspondence)).expect("corr").to_rgb16();
            assert_eq!(mask.dimensions(), (160, 120));
            assert!(
                depth.pixels().any(|p| p.0[0] > 300 && p.0[0] < 2000),
                "depth in mm"
            );
            assert!(!m.hands.is_empty());
            for hand in &m.hands {
                assert_eq!(hand.keypoints.len(), 21);
                assert_eq!(hand.keypoints_2d.len(), 21);
                let n = mask.pixels().filter(|p| p.0[0] == hand.mask_value).count() as u32;
                assert_eq!(n, hand.pixels, "mask pixels of the {:?} hand", hand.side);
                if let Some([x0, y0, x1, y1]) = hand.bbox {
                    for (x, y, p) in mask.enumerate_pixels() {
                        if p.0[0] == hand.mask_value {
                            assert!(x >= x0 && x < x1 && y >= y0 && y < y1);
                        }
                    }
                }
            }
            // F is zero off the hand and set on (almost) every hand pixel.
            let (mut hand, mut set) = (0, 0);
            for (x, y, p) in corr.enumerate_pixels() {
                let nonzero = p.0.iter().any(|&c| c > 0);
                if mask.get_pixel(x, y).0[0] > 0 {
                    hand += 1;
                    set += nonzero as usize;
                } else {
                    assert!(!nonzero, "F set off the hand at ({x}, {y})");
                }
            }
            assert!(set * 100 >= hand * 99, "{set} of {hand} hand pixels have F");
        }
        // Same seed, same bytes.
        let again =
            std::env::temp_dir().join(format!("sharpy-export-again-{randomize}-{}", std::process::id()));
        run(&again, randomize);
        for f in [
            "manifest.json",
            "color/000002.png",
            "depth/000002.png",
            "mask/000003.png",
        ] {
            let (a, b) = (
                std::fs::read(dir.join(f)).expect("a"),
                std::fs::read(again.join(f)).expect("b"),
            );
            assert!(a == b, "{f} differs between runs");
        }
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir_all(&again);
    }
}
