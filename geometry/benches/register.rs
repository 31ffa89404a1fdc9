//! Registering one 640×480 depth frame into a 1280×720 colour camera (2.5 cm beside it, turned
//! 1°), one thread: the per-frame cost a source pays for a recording whose depth is not
//! registered. Target: ≤ 5 ms.

use criterion::{Criterion, criterion_group, criterion_main};
use sharpy_geometry::{Extrinsic, Image, Intrinsics, Registration};

fn bench(c: &mut Criterion) {
    let depth_k = Intrinsics::new(505.0, 507.0, 321.2, 243.9, 640, 480).expect("depth");
    let color = Intrinsics::new(915.0, 912.0, 641.3, 358.7, 1280, 720).expect("colour");
    let (s, co) = 1f64.to_radians().sin_cos();
    let to_color =
        Extrinsic::new([[co, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, co]], [0.025, 0.0, 0.0]).expect("rotation");
    // A tilted wall with a ball-like bump: every pixel measured, depths 0.6–1.2 m.
    let depth = Image::from_fn(640, 480, |x, y| {
        let (dx, dy) = (x as f64 - 320.0, y as f64 - 240.0);
        let bump = (-(dx * dx + dy * dy) / 8000.0).exp();
        (1200.0 - 0.3 * x as f64 - 500.0 * bump) as u16
    });
    let reg = Registration::new(depth_k, color, to_color).expect("registration");
    let mut out = Image::new(1, 1, 0u16);
    c.bench_function("register_640x480_into_1280x720", |b| {
        b.iter(|| reg.register(&depth, &mut out).expect("register"))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
