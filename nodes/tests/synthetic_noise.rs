//! The synthetic sensor model: depth noise σ ≈ 1.5 mm at 0.5 m growing as z², measured on the
//! hand at two distances against the same frame rendered without noise; sequences stay within
//! the anatomical limits; the node kind runs as a source.

use sharpy_hand::ANATOMICAL_LIMITS;
use sharpy_nodes::source::synthetic::{Generator, SEQUENCE_NAMES, Sequence, SynthConfig};

/// σ (m) of noisy − ideal depth over hand pixels, leaving out dropouts and flying pixels.
fn sigma_at(distance: f64) -> f64 {
    let cfg = |noise| SynthConfig {
        sequence: Sequence::Abduction,
        frames: 10,
        distance,
        width: 320,
        height: 240,
        noise,
        forearm: false,
        seed: 5,
        ..SynthConfig::default()
    };
    let (mut clean, mut noisy) = (
        Generator::new(cfg(false)).expect("clean"),
        Generator::new(cfg(true)).expect("noisy"),
    );
    let mut res = Vec::new();
    for i in 0..3 {
        let (a, b) = (clean.frame(i).expect("a"), noisy.frame(i).expect("b"));
        let index = a
            .ground_truth
            .as_ref()
            .and_then(|g| g.hand_index.clone())
            .expect("index");
        for (x, y, &k) in index.pixels() {
            let (za, zb) = (*a.depth.get(x, y).expect("a"), *b.depth.get(x, y).expect("b"));
            if k == 0 || za == 0 || zb == 0 {
                continue;
            }
            let e = (zb as f64 - za as f64) * 1e-3;
            if e.abs() < 0.02 {
                res.push(e);
            }
        }
    }
    // Robust σ (median absolute deviation) so the remaining flying pixels do not count.
    res.sort_by(f64::total_cmp);
    let med = res[res.len() / 2];
    let mut dev: Vec<f64> = res.iter().map(|e| (e - med).abs()).collect();
    dev.sort_by(f64::total_cmp);
    1.4826 * dev[dev.len() / 2]
}

#[test]
fn depth_noise_grows_as_z_squared() {
    let near = sigma_at(0.5);
    let far = sigma_at(1.0);
    // Both sides are quantised to mm: the difference of two roundings adds up to ~0.4 mm.
    assert!((near - 0.0015).abs() < 0.0006, "σ at 0.5 m = {near}");
    let ratio = far / near;
    assert!(
        (3.0..5.0).contains(&ratio),
        "σ(1 m)/σ(0.5 m) = {ratio} (near {near}, far {far})"
    );
}

#[test]
fn ground_truth_poses_stay_within_anatomical_limits() {
    for name in SEQUENCE_NAMES {
        let seq = Sequence::from_name(name).expect("sequence");
        let mut g = Generator::new(SynthConfig {
            sequence: seq,
            frames: 60,
            width: 64,
            height: 48,
            noise: false,
            ..SynthConfig::default()
        })
        .expect("generator");
        for i in (0..60).step_by(3) {
            let f = g.frame(i).expect("frame");
            for h in &f.ground_truth.as_ref().expect("truth").hands {
                let pose = h.pose.as_ref().expect("synthetic truth has a pose");
                for (k, (&t, (lo, hi))) in pose.pose_anatomical.iter().zip(ANATOMICAL_LIMITS).enumerate() {
                    assert!(t >= lo - 1e-9 && t <= hi + 1e-9, "{name} frame {i}: θ{k} = {t}");
                }
            }
        }
    }
}

#[test]
fn node_kind_runs_as_a_source_and_ends() {
    use sharpy_runtime::{BuildContext, Flow, FrameContext, Inputs, Outputs, ParamValue, Params};
    let kind = sharpy_nodes::registry()
        .get("synthetic")
        .expect("registered")
        .clone();
    let mut given = std::collections::BTreeMap::new();
    given.insert("frames".to_string(), ParamValue::Int(3));
    given.insert("width".to_string(), ParamValue::Int(80));
    given.insert("height".to_string(), ParamValue::Int(60));
    given.insert("side".to_string(), ParamValue::Str("both".into()));
    let params = Params::resolve(&kind.params, given).expect("params");
    let ctx = BuildContext {
        node_id: "src".into(),
        out_dir: std::env::temp_dir(),
        base_dir: std::env::temp_dir(),
    };
    let mut node = (kind.factory)(&ctx, &params).expect("build");
    assert_eq!(node.expected_frames(), Some(3));
    for frame in 0..4u64 {
        let mut out = Outputs::for_specs(&kind.outputs);
        let flow = node
            .process(
                &FrameContext::new(frame, "src"),
                &Inputs::from_parts(&[], vec![]),
                &mut out,
            )
            .expect("process");
        if frame < 3 {
            assert_eq!(flow, Flow::Continue);
            let f = out.get::<sharpy_messages::Frame>("frame").expect("frame");
            assert_eq!((f.color.width(), f.depth.height()), (80, 60));
            assert_eq!(f.ground_truth.as_ref().expect("truth").hands.len(), 2);
        } else {
            assert_eq!(flow, Flow::EndOfStream);
        }
    }
    // A bad model path is a parameter error naming the file.
    let mut given = std::collections::BTreeMap::new();
    given.insert(
        "model".to_string(),
        ParamValue::Str("/nonexistent/mano.npz".into()),
    );
    let params = Params::resolve(&kind.params, given).expect("params");
    let err = (kind.factory)(&ctx, &params).err().expect("error");
    assert!(err.to_string().contains("mano.npz"), "{err}");
    // A MANO-format file (here: the built-in hand saved as .npz) loads and renders.
    let path = std::env::temp_dir().join(format!("sharpy-synth-model-{}.npz", std::process::id()));
    sharpy_hand::npz::save_npz(
        &sharpy_hand::builtin::builtin_hand(sharpy_hand::Side::Right),
        &path,
    )
    .expect("save");
    let mut given = std::collections::BTreeMap::new();
    given.insert("model".to_string(), ParamValue::Str(path.display().to_string()));
    given.insert("width".to_string(), ParamValue::Int(64));
    given.insert("height".to_string(), ParamValue::Int(48));
    let params = Params::resolve(&kind.params, given).expect("params");
    let mut node = (kind.factory)(&ctx, &params).expect("build with a model file");
    let mut out = Outputs::for_specs(&kind.outputs);
    node.process(
        &FrameContext::new(0, "src"),
        &Inputs::from_parts(&[], vec![]),
        &mut out,
    )
    .expect("process");
    assert!(out.get::<sharpy_messages::Frame>("frame").is_some());
    let _ = std::fs::remove_file(&path);
}
