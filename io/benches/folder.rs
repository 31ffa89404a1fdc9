//! Reading one 1280×720 colour + depth pair of an H2O-layout folder (the `folder` source's cost
//! per frame): serial, and with the two PNGs decoded on two threads.
//!
//! The frames are made here, camera-like: smooth shading with per-pixel sensor noise in colour
//! and depth, and holes in the depth: 1.35 MB colour and 0.52 MB depth PNG per frame, a little
//! harder to decode than the reference H2O sample's (1.1 and 0.25 MB).

use criterion::{Criterion, criterion_group, criterion_main};
use sharpy_geometry::{Image, Intrinsics};
use sharpy_io::folder::write_h2o_folder;
use sharpy_io::{FolderFrame, H2oFolder};
use std::hint::black_box;

/// A deterministic camera-like frame of `w × h`.
fn frame(number: u64, w: u32, h: u32) -> FolderFrame {
    let mut s = 0x9E37_79B9_7F4A_7C15u64 ^ number;
    let mut noise = move |amplitude: i32| {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 33) % (2 * amplitude as u64 + 1)) as i32 - amplitude
    };
    let mut color = Vec::with_capacity((w * h) as usize);
    let mut depth = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        for x in 0..w {
            let shade = |k: u32| ((x * k / w + y * (255 - k) / h) % 256) as i32;
            color.push([shade(180), shade(120), shade(60)].map(|c| (c + noise(3)).clamp(0, 255) as u8));
            // A floor sloping away, a hole every so often (dropout), ±2 mm noise.
            let hole = (x / 40 + y / 30) % 11 == 0;
            depth.push(if hole {
                0
            } else {
                (700 + y / 2 + x / 8) as u16 + noise(1) as u16
            });
        }
    }
    FolderFrame {
        number,
        timestamp_ns: number * 33_333_333,
        color: Image::from_vec(w, h, color).expect("size"),
        depth: Image::from_vec(w, h, depth).expect("size"),
        ground_truth: None,
    }
}

fn bench(c: &mut Criterion) {
    let (w, h) = (1280, 720);
    let dir = std::env::temp_dir().join(format!("sharpy-folder-bench-{}", std::process::id()));
    let intrinsics = Intrinsics {
        fx: 636.7,
        fy: 636.3,
        cx: 635.3,
        cy: 366.9,
        width: w,
        height: h,
    };
    let frames: Vec<FolderFrame> = (0..4).map(|n| frame(n, w, h)).collect();
    write_h2o_folder(&dir, &intrinsics, &frames).expect("write the bench folder");
    let size = |sub: &str| std::fs::metadata(dir.join(sub).join("000000.png")).map_or(0, |m| m.len());
    eprintln!(
        "folder: {w}×{h}, colour PNG {:.2} MB, depth PNG {:.2} MB",
        size("rgb") as f64 / 1e6,
        size("depth") as f64 / 1e6
    );
    let folder = H2oFolder::open(&dir).expect("open the bench folder");
    let mut group = c.benchmark_group("folder");
    group.sample_size(20);
    for (name, parallel) in [("pair_serial", false), ("pair_parallel", true)] {
        let mut n = 0u64;
        group.bench_function(name, |b| {
            b.iter(|| {
                n = (n + 1) % 4;
                black_box(folder.read_with(n, parallel).expect("read"))
            })
        });
    }
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
