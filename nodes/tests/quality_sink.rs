//! The `quality` sink takes refine's own measure of a fit only where it names one fit: a side with
//! two fitted hands gets each hand's own render, not one figure for both.

mod uncertainty_common;

use sharpy_core::PerSide;
use sharpy_messages::{FitQualities, Frame, HandFrameQuality, HandStates};
use sharpy_nodes::source::synthetic::{Generator, HandSet, Sequence, SynthConfig};
use std::sync::Arc;
use uncertainty_common::{Front, node, pk, step, truth_state};

fn frame() -> Arc<Frame> {
    let mut g = Generator::new(SynthConfig {
        sequence: Sequence::Abduction,
        frames: 1,
        hands: HandSet::Right,
        width: 320,
        height: 240,
        ..SynthConfig::default()
    })
    .expect("generator");
    Arc::new(g.frame(0).expect("frame"))
}

/// The depth residuals the sink writes for `states`, given refine's `measured` figures.
fn residuals(f: &Arc<Frame>, states: HandStates, measured: FitQualities, name: &str) -> Vec<f64> {
    let dir = std::env::temp_dir().join(format!("sharpy-quality-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    let matches = Front::new(&[], &dir).matches(f).expect("matches");
    let (kind, mut n) = node("quality", &[], &dir);
    n.start().expect("start");
    step(
        &kind,
        n.as_mut(),
        0,
        vec![
            ("frame", Some(f.clone())),
            ("states", pk(states)),
            ("matches", Some(matches)),
            ("surface", pk(measured)),
        ],
    );
    n.finish().expect("finish");
    let rows = std::fs::read_to_string(dir.join("quality.jsonl")).expect("quality.jsonl");
    let row: serde_json::Value = serde_json::from_str(rows.lines().next().expect("a row")).expect("row");
    row["hands"]
        .as_array()
        .expect("hands")
        .iter()
        .map(|h| h["depth_residual_mm"].as_f64().expect("a residual"))
        .collect()
}

#[test]
fn refines_measure_stands_for_a_side_only_when_it_has_one_fit() {
    let f = frame();
    let truth = &f.ground_truth.as_ref().expect("truth").hands[0];
    let fit = truth_state(truth);
    let marker = HandFrameQuality {
        depth_residual_mm: Some(999.0),
        ..HandFrameQuality::default()
    };
    let measured = FitQualities {
        frame: 0,
        hands: PerSide::new(None, Some(marker)),
    };
    let one = HandStates {
        frame: 0,
        hands: vec![fit.clone()],
    };
    assert_eq!(
        residuals(&f, one, measured.clone(), "one"),
        [999.0],
        "one fit: refine's figure"
    );
    let two = HandStates {
        frame: 0,
        hands: vec![fit.clone(), fit],
    };
    let own = residuals(&f, two, measured, "two");
    assert_eq!(own.len(), 2);
    assert!(
        own.iter().all(|&r| r < 50.0),
        "two fits of one side, each rendered: {own:?}"
    );
}
