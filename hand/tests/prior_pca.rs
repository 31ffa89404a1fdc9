//! The pose prior: variance explained by the top components of the built-in corpus, exact
//! reconstruction with all components, save/load round trip and file errors that name the field.

use sharpy_hand::prior::{PosePrior, PriorError, builtin_corpus, within_limits};

#[test]
fn top_ten_components_explain_95_percent() {
    let prior = PosePrior::builtin();
    assert_eq!(prior.n_components(), 23);
    let ratio = prior.explained_variance_ratio();
    let top: f64 = ratio.iter().take(10).sum();
    println!("explained by 10: {:.2}%", 100.0 * top);
    assert!(top >= 0.95, "{top}");
    assert!(ratio.windows(2).all(|w| w[0] >= w[1]));
    // Reconstruction error of the corpus from 10 components matches the discarded variance.
    let corpus = builtin_corpus(500, 3);
    assert!(corpus.iter().all(within_limits));
    let (mut err, mut total) = (0.0, 0.0);
    for p in &corpus {
        let c = prior.project(p);
        let r = prior.to_pose(&c[..10]);
        err += p.iter().zip(&r).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
        total += p
            .iter()
            .zip(&prior.mean)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>();
        let full = prior.to_pose(&c);
        assert!(p.iter().zip(&full).all(|(a, b)| (a - b).abs() < 1e-9));
    }
    assert!(err / total < 0.06, "{}", err / total);
}

#[test]
fn save_load_round_trip_and_errors() {
    let dir = std::env::temp_dir().join(format!("sharpy-prior-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("prior.json");
    let prior = PosePrior::builtin();
    prior.save(&path).expect("save");
    // serde_json parses floats to within an ulp, not always bit-exactly.
    let back = PosePrior::load(&path).expect("load");
    let close =
        |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
    assert!(close(&back.mean, &prior.mean) && close(&back.variances, &prior.variances));
    assert!(
        back.components
            .iter()
            .zip(&prior.components)
            .all(|(a, b)| close(a, b))
    );

    let bad = dir.join("bad.json");
    std::fs::write(
        &bad,
        r#"{"format":"sharpy-pose-prior","mean":[0.0],"components":[],"variances":[]}"#,
    )
    .expect("write");
    match PosePrior::load(&bad) {
        Err(e @ PriorError::Field { .. }) => {
            assert!(e.to_string().contains("mean") && e.to_string().contains("bad.json"))
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        PosePrior::load(&dir.join("missing.json")),
        Err(PriorError::Io { .. })
    ));
    std::fs::write(&bad, "not json").expect("write");
    assert!(matches!(PosePrior::load(&bad), Err(PriorError::Json { .. })));

    let corpus_path = dir.join("corpus.json");
    let corpus = builtin_corpus(50, 1);
    std::fs::write(
        &corpus_path,
        serde_json::to_string(&corpus.iter().map(|p| p.to_vec()).collect::<Vec<_>>()).expect("json"),
    )
    .expect("write");
    let loaded = PosePrior::load_corpus(&corpus_path).expect("corpus");
    assert_eq!(loaded.len(), corpus.len());
    assert!(loaded.iter().zip(&corpus).all(|(a, b)| close(a, b)));
    let user = PosePrior::from_corpus(&loaded).expect("prior");
    assert_eq!(user.n_components(), 23);
    assert!(PosePrior::from_corpus(&corpus[..1]).is_err());
    std::fs::remove_dir_all(&dir).ok();
}
