//! correspond + match per hand at 640×480 (the front half of the 15 ms budget): d(F) over the
//! hand's box, then segment-constrained and unconstrained matching at the default stride/cap.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

#[path = "../tests/front_common/mod.rs"]
mod front_common;

use front_common::{scene, truth_detection};
use sharpy_hand::Side;
use sharpy_tracking::labels::label_detection;
use sharpy_tracking::matching::{MatchConfig, MatchMode, Matcher};

fn bench(c: &mut Criterion) {
    let s = scene(Side::Right);
    let det = truth_detection(&s);
    let (lab, _) = label_detection(&s.space, &det).expect("labels");
    let seg = Matcher::new(&s.space, MatchMode::Segment).expect("matcher");
    let all = Matcher::new(&s.space, MatchMode::Unconstrained).expect("matcher");
    let cfg = MatchConfig::default();
    let (_, st) = seg
        .match_hand(&lab, &s.frame.depth, &s.frame.intrinsics, &cfg)
        .expect("match");
    eprintln!(
        "hand: {} labelled pixels, box {}×{}, stride {}, |C3d| {}",
        st.labelled,
        det.bbox.width(),
        det.bbox.height(),
        st.stride,
        st.matched
    );
    c.bench_function("correspond (d(F) over the box)", |b| {
        b.iter(|| label_detection(&s.space, black_box(&det)).expect("labels"))
    });
    for (name, m) in [("segment", &seg), ("unconstrained", &all)] {
        c.bench_function(&format!("match {name} (default stride/cap)"), |b| {
            b.iter(|| {
                m.match_hand(black_box(&lab), &s.frame.depth, &s.frame.intrinsics, &cfg)
                    .expect("match")
            })
        });
    }
    let full = MatchConfig {
        stride: 1,
        max_points: 0,
        ..cfg
    };
    c.bench_function("match segment (every pixel)", |b| {
        b.iter(|| {
            seg.match_hand(black_box(&lab), &s.frame.depth, &s.frame.intrinsics, &full)
                .expect("match")
        })
    });
    c.bench_function("correspond + match segment", |b| {
        b.iter(|| {
            let (l, _) = label_detection(&s.space, black_box(&det)).expect("labels");
            seg.match_hand(&l, &s.frame.depth, &s.frame.intrinsics, &cfg)
                .expect("match")
        })
    });
    c.bench_function("matcher build (20 trees + 1)", |b| {
        b.iter(|| Matcher::new(black_box(&s.space), MatchMode::Segment).expect("matcher"))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
