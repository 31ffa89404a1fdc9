//! One refine call per hand at 640×480 (the model-fit half of the 15 ms budget): a tracking frame
//! (start = the truth moved by a typical inter-frame step, temporal reference set), ~1500 C3d
//! matches and ~2000 C2d pixels, with LM (default; also with stage 2 paired by position, the
//! real-frame graphs' `closest` pairing) and with Adam (the paper's schedule).
//!
//! Instruction counts (deterministic, unlike the shared machine's wall clock): `REFINE_ONLY=lm`
//! (or `adam`) runs just that fit `REFINE_REPS` times (default 1) on one workspace and exits, so
//! the totals of `REFINE_ONLY=lm REFINE_REPS=<1|3> valgrind --tool=callgrind
//! target/release/deps/refine-<hash> --bench` differ by two steady-state fits (the scene set-up and
//! the first fit's buffer allocation cancel). Count whole runs: `--toggle-collect` on `fit` stops
//! counting wherever a nested symbol matches too (it toggles on each entry).

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

#[path = "../tests/fit_common/mod.rs"]
mod fit_common;

use fit_common::{bent_pose, keypoint_error, perturbed, scene};
use sharpy_tracking::energy::{Reference, Workspace};
use sharpy_tracking::fit::{FitConfig, FitInput, Pairing, fit};
use sharpy_tracking::solver::SolverKind;

fn bench(c: &mut Criterion) {
    let mut truth = bent_pose();
    truth.trans[2] = 0.6;
    let s = scene(truth, 0.002, 10, 7, 7);
    let start = perturbed(&s.truth, 0.2);
    let input = FitInput {
        data: s.data(),
        start,
        reference: Reference {
            previous: Some(start),
            shape: None,
        },
        first_frame: false,
    };
    // REFINE_ONLY=<lm|adam>: one fit with that solver, no timing (for callgrind).
    let only = std::env::var("REFINE_ONLY").ok();
    if let Some(name) = only.as_deref() {
        let solver = SolverKind::from_name(name).expect("REFINE_ONLY: lm, adam or lbfgs");
        let cfg = FitConfig {
            solver,
            ..FitConfig::default()
        };
        let reps: usize = std::env::var("REFINE_REPS")
            .ok()
            .and_then(|r| r.parse().ok())
            .unwrap_or(1);
        let mut ws = Workspace::default();
        let mut r = fit(&s.ctx, &input, &cfg, &mut ws).expect("fit");
        for _ in 1..reps {
            r = fit(&s.ctx, &input, &cfg, &mut ws).expect("fit");
        }
        eprintln!(
            "{name}: {} iterations, {} evaluations, E {:.9e}, keypoints {:.4} mm",
            r.iterations,
            r.evaluations,
            r.energy,
            keypoint_error(&s.ctx, &r.params, &s.keypoints) * 1e3
        );
        return;
    }
    let mut group = c.benchmark_group("refine");
    group.sample_size(20);
    for (name, solver, pairing) in [
        ("lm", SolverKind::Lm, Pairing::Predicted),
        ("lm, closest pairs", SolverKind::Lm, Pairing::Closest),
        ("adam", SolverKind::Adam, Pairing::Predicted),
    ] {
        let cfg = FitConfig {
            solver,
            pairing,
            ..FitConfig::default()
        };
        let mut ws = Workspace::default();
        let r = fit(&s.ctx, &input, &cfg, &mut ws).expect("fit");
        eprintln!(
            "{name}: |C3d| {}, |C2d| {} (covered {}), {} iterations, {} evaluations, keypoints {:.2} → {:.2} mm",
            s.c3d.len(),
            s.c2d.len(),
            r.terms.n2d,
            r.iterations,
            r.evaluations,
            keypoint_error(&s.ctx, &start, &s.keypoints) * 1e3,
            keypoint_error(&s.ctx, &r.params, &s.keypoints) * 1e3
        );
        group.bench_function(name, |b| {
            b.iter(|| black_box(fit(&s.ctx, black_box(&input), &cfg, &mut ws).expect("fit")))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
