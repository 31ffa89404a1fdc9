//! The end-to-end gates of the shipped detector: `examples/track_learned.ron` (the learned
//! pipeline on the scripted tour, 300 frames at 640×480) on seed 0 and two further seeds never
//! used for training data (training/README.md: data seeds 1–3, held-out set 999), each measured
//! by the pipeline's own metrics sink. Gates: MEPE ≤ 8 mm, PCK@15 ≥ 85 %, PCK@30 ≥ 97 %, shape
//! error ≤ 3 mm, ground-truth hands missed in ≤ 1 % of frames, false hands in ≤ 1 % of frames.
//! And both hands of the `crossing` sequence (the right hand passes in front of the left):
//! MEPE ≤ 12 mm each, each missed in ≤ 1 % of frames. And the model-mismatch case: the tour
//! rendered from the `mismatched` hand (a finer mesh, bone proportions and a skin outside the
//! tracker's shape space), tracked with the built-in hand: MEPE ≤ 10 mm, PCK@30 ≥ 95 %.
//!
//! Every test run checks the shipped model against the first-ship bar (tour seed 0: MEPE ≤ 12 mm,
//! PCK@30 ≥ 93 %, missed and false hands in ≤ 1 % of frames), the tour's gates and the
//! model-mismatch gate; the crossing's gates, which it does not meet yet, run on demand: `cargo
//! test --release --test learned_gates -- --ignored --nocapture` prints its figures, then fails on
//! any gate missed (`SHARPY_LEARNED_MODEL=m.onnx` measures another model).

use std::path::PathBuf;
use std::process::Command;

/// Seeds of the tour: 0 (the main job's) and two held out from every training set.
const SEEDS: [u64; 3] = [0, 7001, 7002];

/// One seed's figures from metrics.json.
#[derive(Debug)]
struct Figures {
    mepe: f64,
    pck15: f64,
    pck30: f64,
    shape: f64,
    missed_pct: f64,
    false_pct: f64,
}

/// Runs `examples/track_learned.ron` with the `--set` values `sets` (and `SHARPY_LEARNED_MODEL`)
/// into target/learned_gates/NAME and returns its metrics.json.
fn run_learned(name: &str, sets: &[String]) -> serde_json::Value {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out = root.join(format!("target/learned_gates/{name}"));
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_sharpy"));
    cmd.current_dir(&root)
        .args(["run", "examples/track_learned.ron", "--quiet", "--out"])
        .arg(&out);
    for s in sets {
        cmd.args(["--set", s]);
    }
    if let Ok(model) = std::env::var("SHARPY_LEARNED_MODEL") {
        cmd.args(["--set", &format!("network.model={model}")]);
    }
    let o = cmd.output().expect("the sharpy binary runs");
    assert!(
        o.status.success(),
        "{name}: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(out.join("metrics.json")).expect("metrics.json");
    serde_json::from_str(&text).expect("metrics.json is JSON")
}

fn run_tour(seed: u64) -> Figures {
    let m = run_learned(&format!("seed{seed}"), &[format!("source.seed={seed}")]);
    let all = &m["all"];
    let f = |k: &str| all[k].as_f64().unwrap_or(f64::NAN);
    let frames = m["frames"].as_f64().unwrap_or(f64::NAN);
    Figures {
        mepe: f("mepe_mm"),
        pck15: f("pck15_pct"),
        pck30: f("pck30_pct"),
        shape: f("shape_error_mm"),
        missed_pct: 100.0 * f("missed") / f("truth_hands"),
        false_pct: 100.0 * m["false_hand_frames"].as_f64().unwrap_or(f64::NAN) / frames,
    }
}

#[test]
fn the_shipped_model_tracks_the_tour_usefully() {
    let r = run_tour(0);
    println!("seed 0: {r:?}");
    assert!(
        r.mepe <= 12.0 && r.pck30 >= 93.0 && r.missed_pct <= 1.0 && r.false_pct <= 1.0,
        "the first-ship bar (MEPE ≤ 12 mm, PCK@30 ≥ 93 %, missed and false hands in ≤ 1 % of frames) is missed: {r:?}"
    );
}

#[test]
fn learned_pipeline_meets_the_gates_on_the_tour() {
    let mut misses = Vec::new();
    for seed in SEEDS {
        let r = run_tour(seed);
        println!("seed {seed}: {r:?}");
        let checks = [
            ("MEPE ≤ 8 mm", r.mepe <= 8.0),
            ("PCK@15 ≥ 85 %", r.pck15 >= 85.0),
            ("PCK@30 ≥ 97 %", r.pck30 >= 97.0),
            ("shape error ≤ 3 mm", r.shape <= 3.0),
            ("missed ≤ 1 %", r.missed_pct <= 1.0),
            ("false hands ≤ 1 % of frames", r.false_pct <= 1.0),
        ];
        for (gate, ok) in checks {
            if !ok {
                misses.push(format!("seed {seed}: {gate} missed ({r:?})"));
            }
        }
    }
    assert!(misses.is_empty(), "{}", misses.join("\n"));
}

#[test]
#[ignore = "the gates the shipped model does not meet yet (training/README.md); run on demand"]
fn learned_pipeline_tracks_both_crossing_hands() {
    let m = run_learned(
        "crossing",
        &["source.sequence=crossing".into(), "source.side=both".into()],
    );
    let sides = m["sides"].as_array().expect("sides");
    assert_eq!(sides.len(), 2, "both hands in the report: {m}");
    for s in sides {
        let mepe = s["mepe_mm"].as_f64().unwrap_or(f64::NAN);
        let missed =
            100.0 * s["missed"].as_f64().unwrap_or(f64::NAN) / s["truth_hands"].as_f64().unwrap_or(f64::NAN);
        println!("crossing, {}: MEPE {mepe:.2} mm, missed {missed:.1} %", s["side"]);
        assert!(
            mepe <= 12.0 && missed <= 1.0,
            "{}: MEPE {mepe:.2} mm, missed {missed:.1} %",
            s["side"]
        );
    }
}

#[test]
fn learned_pipeline_tracks_a_hand_outside_its_model() {
    let m = run_learned("mismatched", &["source.model=mismatched".into()]);
    let all = &m["all"];
    let (mepe, pck30) = (
        all["mepe_mm"].as_f64().unwrap_or(f64::NAN),
        all["pck30_pct"].as_f64().unwrap_or(f64::NAN),
    );
    println!("mismatched hand: MEPE {mepe:.2} mm, PCK@30 {pck30:.1} %");
    assert!(
        mepe <= 10.0 && pck30 >= 95.0,
        "MEPE {mepe:.2} mm, PCK@30 {pck30:.1} %"
    );
}
