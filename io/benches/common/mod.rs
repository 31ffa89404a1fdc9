//! Camera-like frames for the benches: smooth shading with per-pixel sensor noise in colour and
//! depth, and holes in the depth, so that compressors and PNG decoders see what a camera gives.

use sharpy_geometry::{Image, Intrinsics};
use sharpy_io::FolderFrame;

/// An H2O-like camera's intrinsics at `w × h`.
pub fn intrinsics(w: u32, h: u32) -> Intrinsics {
    Intrinsics {
        fx: 636.7,
        fy: 636.3,
        cx: 635.3,
        cy: 366.9,
        width: w,
        height: h,
    }
}

/// A deterministic camera-like frame of `w × h`.
pub fn frame(number: u64, w: u32, h: u32) -> FolderFrame {
    let mut rng = sharpy_rng::SplitMix64(number);
    let mut noise = move |amplitude: i32| rng.index(2 * amplitude as usize + 1) as i32 - amplitude;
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
