//! Speed targets of the hand model (one core): forward pass (vertices + normals + keypoints)
//! under 50 µs, forward pass plus the full 39-column Jacobian under 300 µs.

use criterion::{Criterion, criterion_group, criterion_main};
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::jacobian::JacobianOutput;
use sharpy_hand::model::{HandModel, Side};
use sharpy_hand::pose::HandParams;
use sharpy_hand::skinning::Skinner;
use std::hint::black_box;

/// The model benchmarked: the built-in hand.
fn bench_model() -> HandModel {
    builtin_hand(Side::Right)
}

fn params() -> HandParams {
    let mut p = HandParams::default();
    for (i, t) in p.theta.iter_mut().enumerate() {
        *t = 0.1 + 0.03 * i as f64;
    }
    p.rot = [0.3, -0.2, 0.1];
    p.trans = [0.0, 0.0, 0.5];
    p.betas = [0.5, -0.3, 0.2, 0.1, 0.0, -0.1, 0.2, 0.3, -0.2, 0.1];
    p
}

fn skinning(c: &mut Criterion) {
    let model = bench_model();
    let s = Skinner::new(&model).expect("valid model");
    let p = params();
    let mano = s.hand_to_mano(&p).expect("axes");
    let mut out = s.output();
    let mut jac = JacobianOutput::default();
    let name = format!("{} vertices", s.num_vertices());
    c.bench_function(&format!("forward ({name})"), |b| {
        b.iter(|| s.forward(black_box(&mano), &mut out))
    });
    c.bench_function(&format!("forward_hand ({name})"), |b| {
        b.iter(|| s.forward_hand(black_box(&p), &mut out))
    });
    c.bench_function(&format!("forward_with_jacobian ({name})"), |b| {
        b.iter(|| s.forward_with_jacobian(black_box(&p), &mut out, &mut jac))
    });
    let ids: Vec<u32> = (0..s.num_vertices() as u32).step_by(5).collect();
    c.bench_function(&format!("jacobian_for ({} of {name})", ids.len()), |b| {
        b.iter(|| s.jacobian_for(black_box(&p), &ids, &mut out, &mut jac))
    });
}

criterion_group!(benches, skinning);
criterion_main!(benches);
