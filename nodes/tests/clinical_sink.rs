//! The `clinical` sink: long-form CSV (header, one row per frame × hand × finger × measure, the
//! truth beside the estimate), the 3-frame filter driven by uncertainty verdicts, the summary file
//! and the PNG figure; on the ground truth itself the angles equal their truth.

mod uncertainty_common;

use sharpy_messages::{Frame, HandStates, SegmentUncertainty, Uncertainties};
use sharpy_nodes::source::synthetic::{Generator, HandSet, Sequence, SynthConfig};
use sharpy_runtime::{ParamValue, Params};
use sharpy_tracking::uncertainty::hand_uncertainty;
use std::sync::Arc;
use uncertainty_common::{node, pk, step, truth_states};

fn frames(n: usize) -> Vec<Arc<Frame>> {
    let mut g = Generator::new(SynthConfig {
        sequence: Sequence::Abduction,
        frames: n,
        hands: HandSet::Both,
        width: 160,
        height: 120,
        ..SynthConfig::default()
    })
    .expect("generator");
    (0..n as u64)
        .map(|i| Arc::new(g.frame(i).expect("frame")))
        .collect()
}

/// Verdicts: everything certain except the right index finger's middle segment at `bad` frames.
fn verdicts(states: &HandStates, bad: bool) -> Uncertainties {
    Uncertainties {
        frame: states.frame,
        hands: states
            .hands
            .iter()
            .map(|h| {
                let mut segs = [SegmentUncertainty::default(); 20];
                if bad && h.side == sharpy_messages::Side::Right {
                    segs[6].unobserved = true;
                }
                hand_uncertainty(h.side, segs)
            })
            .collect(),
    }
}

#[test]
fn csv_filter_summary_and_plot() {
    let dir = std::env::temp_dir().join(format!("sharpy-clinical-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    let (kind, mut n) = node("clinical", &[], &dir);
    n.start().expect("start");
    let fs = frames(12);
    for f in &fs {
        let states = truth_states(f);
        let unc = verdicts(&states, f.index == 4);
        step(
            &kind,
            n.as_mut(),
            f.index,
            vec![
                ("frame", Some(f.clone())),
                ("states", pk(states)),
                ("uncertainty", pk(unc)),
            ],
        );
    }
    let summary = n.summary().expect("measured");
    assert!(summary.contains("abduction"), "{summary}");
    n.finish().expect("finish");

    let csv = std::fs::read_to_string(dir.join("clinical.csv")).expect("csv");
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("frame,timestamp_ns,side,finger,measure,degrees,valid,truth_degrees,ideal_valid")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // 12 frames × 2 hands × (5 fingers × 4 measures − thumb DIP).
    assert_eq!(rows.len(), 12 * 2 * 19);
    for r in &rows {
        assert_eq!(r.len(), 9, "{r:?}");
        // The synthetic truth knows what is visible: the ideal filter judges every row.
        assert!(["true", "false"].contains(&r[8]), "{r:?}");
        let (deg, truth): (f64, f64) = (r[5].parse().expect("degrees"), r[7].parse().expect("truth"));
        // The states are the truth skinned again: the same angles.
        assert!((deg - truth).abs() < 0.01, "{r:?}");
        assert!(["left", "right"].contains(&r[2]));
        assert!(["abduction", "mcp_flexion", "pip_flexion", "dip_flexion"].contains(&r[4]));
    }
    // Right index flexion is discarded at frames 4, 5, 6 (uncertain within the last 3 frames);
    // index abduction too, and every abduction through the index? No: only fingers whose own or
    // reference (middle) segments were uncertain.
    let valid = |frame: &str, side: &str, finger: &str, measure: &str| {
        rows.iter()
            .find(|r| r[0] == frame && r[2] == side && r[3] == finger && r[4] == measure)
            .map(|r| r[6] == "true")
            .expect("row")
    };
    for f in 0..12 {
        let fs = f.to_string();
        let expect = !(4..=6).contains(&f);
        assert_eq!(valid(&fs, "right", "index", "pip_flexion"), expect, "frame {f}");
        assert_eq!(valid(&fs, "right", "index", "abduction"), expect, "frame {f}");
        assert!(valid(&fs, "right", "ring", "abduction"));
        assert!(valid(&fs, "left", "index", "pip_flexion"));
    }
    let sum = std::fs::read_to_string(dir.join("clinical_summary.csv")).expect("summary");
    assert!(sum.starts_with("side,finger,measure,n,mean,variance,n_valid"));
    let idx = sum
        .lines()
        .find(|l| l.starts_with("right,index,pip_flexion"))
        .expect("index row");
    let cols: Vec<&str> = idx.split(',').collect();
    assert_eq!(cols[3], "12");
    assert_eq!(cols[6], "9");
    for side in ["left", "right"] {
        let png = std::fs::read(dir.join(format!("clinical_{side}.png"))).expect("plot");
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert!(png.len() > 2000);
    }
}

/// `filter: all_in_window`: only a run of 3 uncertain frames discards; frames 3..=7 are uncertain,
/// so the measurements of frames 5, 6, 7 are discarded and 3, 4 (the run's start) are kept.
#[test]
fn all_in_window_filter_discards_runs_only() {
    let dir = std::env::temp_dir().join(format!("sharpy-clinical-all-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    let params = [
        ("filter", ParamValue::Str("all_in_window".into())),
        ("plots", ParamValue::Bool(false)),
    ];
    let (kind, mut n) = node("clinical", &params, &dir);
    n.start().expect("start");
    for f in &frames(10) {
        let states = truth_states(f);
        let unc = verdicts(&states, (3..=7).contains(&f.index));
        step(
            &kind,
            n.as_mut(),
            f.index,
            vec![
                ("frame", Some(f.clone())),
                ("states", pk(states)),
                ("uncertainty", pk(unc)),
            ],
        );
    }
    n.finish().expect("finish");
    let csv = std::fs::read_to_string(dir.join("clinical.csv")).expect("csv");
    for f in 0..10u64 {
        let row = csv
            .lines()
            .find(|l| l.starts_with(&format!("{f},")) && l.contains(",right,index,pip_flexion,"))
            .expect("row");
        let expect = !(5..=7).contains(&f);
        assert!(
            row.contains(if expect { ",true," } else { ",false," }),
            "frame {f}: {row}"
        );
    }
    // An unknown rule is refused at build time.
    let kind = sharpy_nodes::registry()
        .get("clinical")
        .expect("registered")
        .clone();
    let given = [("filter".to_string(), ParamValue::Str("sometimes".into()))].into();
    assert!(Params::resolve(&kind.params, given).is_err());
}

#[test]
fn without_uncertainty_everything_is_valid_and_no_truth_leaves_the_column_empty() {
    let dir = std::env::temp_dir().join(format!("sharpy-clinical-nt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    let (kind, mut n) = node(
        "clinical",
        &[("plots", sharpy_runtime::ParamValue::Bool(false))],
        &dir,
    );
    n.start().expect("start");
    for f in frames(3) {
        let states = truth_states(&f);
        let mut bare = (*f).clone();
        bare.ground_truth = None;
        step(
            &kind,
            n.as_mut(),
            f.index,
            vec![("frame", pk(bare)), ("states", pk(states))],
        );
    }
    n.finish().expect("finish");
    let csv = std::fs::read_to_string(dir.join("clinical.csv")).expect("csv");
    for l in csv.lines().skip(1) {
        assert!(l.ends_with(",true,,"), "{l}");
    }
    assert!(!dir.join("clinical_right.png").exists());
}
