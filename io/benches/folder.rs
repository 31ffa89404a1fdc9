//! Reading one 1280×720 colour + depth pair of an H2O-layout folder (the `folder` source's cost
//! per frame): serial, and with the two PNGs decoded on two threads.
//!
//! The frames are camera-like (`common::frame`): 1.35 MB colour and 0.52 MB depth PNG per
//! frame, a little harder to decode than the reference H2O sample's (1.1 and 0.25 MB).

mod common;

use common::{frame, intrinsics};
use criterion::{Criterion, criterion_group, criterion_main};
use sharpy_io::folder::write_h2o_folder;
use sharpy_io::{FolderFrame, H2oFolder};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let (w, h) = (1280, 720);
    let dir = std::env::temp_dir().join(format!("sharpy-folder-bench-{}", std::process::id()));
    let intrinsics = intrinsics(w, h);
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
