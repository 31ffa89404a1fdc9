//! A learned detector's calibration: the uncertainty test's thresholds that depend on how noisy
//! one model's F is, measured by the `detector_calibration` sink and kept beside the model.
//!
//! The file is JSON (`NAME.calibration.json` beside `NAME.onnx`) and names the model it was
//! measured for by the CRC-32 of its bytes, so that a calibration never silently serves another
//! model. How ε_2d is chosen: [`choose_eps_2d`].

use serde::{Deserialize, Serialize};
use sharpy_tracking::uncertainty::{is_error_2d, ratio};
use std::path::{Path, PathBuf};

/// Why a calibration cannot be used. Each names the calibration (its file, or the shipped one).
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// The file could not be read.
    #[error("calibration {file}: {source}")]
    Read {
        /// The file.
        file: String,
        /// Why it could not be read.
        source: std::io::Error,
    },
    /// The text is not a calibration's JSON.
    #[error("calibration {name}: not a detector calibration: {source}")]
    Parse {
        /// The calibration.
        name: String,
        /// What the JSON parser found wrong (with its line and column).
        source: serde_json::Error,
    },
    /// ε_2d cannot be an L1 error of three channels in [0, 1].
    #[error(
        "calibration {name}: eps_2d {eps_2d} lies outside (0, 3], the range of an L1 error of three channels in [0, 1]"
    )]
    Eps2d {
        /// The calibration.
        name: String,
        /// Its `eps_2d`.
        eps_2d: f64,
    },
    /// It was measured for another model than the one it is given to.
    #[error(
        "calibration {name} was measured for another model ({measured_for}, CRC-32 {measured_crc32:08x}) than {model} (CRC-32 {model_crc32:08x}); recalibrate with examples/calibrate_detector.ron (--set network.model=...) or set `calibration: \"none\"`"
    )]
    OtherModel {
        /// The calibration.
        name: String,
        /// The model it names.
        measured_for: String,
        /// That model's CRC-32.
        measured_crc32: u32,
        /// The model it was given to.
        model: String,
        /// The CRC-32 of that model's bytes.
        model_crc32: u32,
    },
}

/// The calibration of one detector model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// The model it was measured for, as the detections named it (information only).
    pub model: String,
    /// CRC-32 of the model's bytes; a detector refuses a calibration of another model.
    pub model_crc32: u32,
    /// ε_2d: L1 correspondence error in [0, 1]^3 units above which a pixel of this model counts as
    /// error-prone in the uncertainty test.
    pub eps_2d: f64,
    /// How it was measured.
    pub measurement: Measurement,
}

/// The measurement behind a [`Calibration`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// Frames that carried ground truth.
    pub frames: u64,
    /// Segments judged (truly visible, with at least `min_pixels` pixels).
    pub segments: u64,
    /// Pixels whose error was measured (on the detection's mask and the true hand).
    pub pixels: u64,
    /// τ_2d the threshold was chosen for (a segment is error-prone when this fraction of its
    /// pixels exceed ε_2d).
    pub tau_2d: f64,
    /// Fraction of the judged segments that ε_2d lets pass the 2D test when placed exactly.
    pub coverage: f64,
    /// Segments with fewer predicted pixels were not judged.
    pub min_pixels: usize,
    /// Per-pixel L1 error percentiles (50, 90, 99) over all measured pixels.
    pub pixel_l1_p50_p90_p99: [f64; 3],
}

impl Calibration {
    /// Reads a calibration file; errors name the file.
    pub fn load(path: &Path) -> Result<Self, CalibrationError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| CalibrationError::Read {
            file: file.clone(),
            source,
        })?;
        Self::parse(&file, &text)
    }

    /// Parses a calibration's JSON; `name` names it in errors.
    pub fn parse(name: &str, text: &str) -> Result<Self, CalibrationError> {
        let c: Calibration = serde_json::from_str(text).map_err(|source| CalibrationError::Parse {
            name: name.to_string(),
            source,
        })?;
        if !(c.eps_2d.is_finite() && c.eps_2d > 0.0 && c.eps_2d <= 3.0) {
            return Err(CalibrationError::Eps2d {
                name: name.to_string(),
                eps_2d: c.eps_2d,
            });
        }
        Ok(c)
    }

    /// Checks that this calibration, `name`, was measured for `model`, whose bytes have CRC-32
    /// `crc`.
    pub fn check_model(&self, name: &str, model: &str, crc: u32) -> Result<(), CalibrationError> {
        if self.model_crc32 == crc {
            return Ok(());
        }
        Err(CalibrationError::OtherModel {
            name: name.to_string(),
            measured_for: self.model.clone(),
            measured_crc32: self.model_crc32,
            model: model.to_string(),
            model_crc32: crc,
        })
    }

    /// Where a model's calibration lives: `NAME.calibration.json` beside `NAME.onnx`.
    pub fn beside(model: &Path) -> PathBuf {
        model.with_extension("calibration.json")
    }
}

/// The error statistic of one segment in one frame: the `k`-th largest of its pixel `errors`,
/// where `k` is the smallest count of error-prone pixels among its `n` predicted ones that the 2D
/// test flags (`is_error_2d`, the test's own rule); pixels off the true hand count in `n` only
/// (the uncertainty test counts pixels outside the rendered fit in its denominator only). The
/// segment passes the 2D test at threshold ε exactly when ε ≥ this value; 0 when too few pixels
/// are on the hand to be flagged at any ε.
pub fn segment_statistic(errors: &mut [f64], n: usize, tau_2d: f64) -> f64 {
    let Some(k) = (1..=n).find(|&w| is_error_2d(ratio(w, n), tau_2d)) else {
        return 0.0;
    };
    if k > errors.len() {
        return 0.0;
    }
    errors.sort_unstable_by(|a, b| b.total_cmp(a));
    errors[k - 1]
}

/// ε_2d such that a fraction `coverage` of the judged segments pass the 2D test when placed
/// exactly: the `coverage` quantile (nearest rank) of their [`segment_statistic`]s. `None` without
/// segments.
pub fn choose_eps_2d(statistics: &mut [f64], coverage: f64) -> Option<f64> {
    if statistics.is_empty() {
        return None;
    }
    statistics.sort_unstable_by(f64::total_cmp);
    let rank = ((coverage * statistics.len() as f64).ceil() as usize).clamp(1, statistics.len());
    Some(statistics[rank - 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_segment_passes_exactly_at_its_statistic() {
        // 10 pixels, τ = 0.4: flagged when ≥ 4 exceed ε; errors of 6 on the hand, 4 off it.
        let mut e = vec![0.5, 0.1, 0.3, 0.2, 0.4, 0.05];
        let s = segment_statistic(&mut e, 10, 0.4);
        assert_eq!(s, 0.2);
        let exceed = |eps: f64| {
            [0.5, 0.1, 0.3, 0.2, 0.4, 0.05]
                .iter()
                .filter(|&&x| x > eps)
                .count()
        };
        assert!(exceed(s) < 4 && exceed(s - 1e-9) >= 4);
        // Too few pixels on the hand to reach 4: always passes.
        assert_eq!(segment_statistic(&mut [0.9, 0.9], 10, 0.4), 0.0);
        // At any τ the statistic is where the test's own rule flips (f32 fractions included:
        // 7 of 10 do not reach 0.7).
        for t in 1..20 {
            let tau = t as f64 * 0.05;
            let errors: Vec<f64> = (1..=10).map(|i| i as f64).collect();
            let s = segment_statistic(&mut errors.clone(), 12, tau);
            let flagged = |eps: f64| is_error_2d(ratio(errors.iter().filter(|&&x| x > eps).count(), 12), tau);
            assert!(!flagged(s), "τ {tau}: passes at its statistic {s}");
            if s > 0.0 {
                assert!(flagged(s - 0.5), "τ {tau}: flagged just below {s}");
            }
        }
    }

    #[test]
    fn eps_is_the_coverage_quantile() {
        let mut s: Vec<f64> = (1..=20).map(|i| i as f64 / 100.0).collect();
        assert_eq!(choose_eps_2d(&mut s, 0.95), Some(0.19));
        assert_eq!(choose_eps_2d(&mut s, 1.0), Some(0.20));
        assert_eq!(choose_eps_2d(&mut [], 0.95), None);
    }

    #[test]
    fn a_calibration_of_another_model_is_refused() {
        let c = Calibration {
            model: "a.onnx".into(),
            model_crc32: 1,
            eps_2d: 0.2,
            measurement: Measurement {
                frames: 1,
                segments: 1,
                pixels: 1,
                tau_2d: 0.4,
                coverage: 0.95,
                min_pixels: 1,
                pixel_l1_p50_p90_p99: [0.1, 0.2, 0.3],
            },
        };
        assert!(c.check_model("x", "a.onnx", 1).is_ok());
        let err = c.check_model("x", "b.onnx", 2).unwrap_err().to_string();
        assert!(err.contains("another model") && err.contains("b.onnx"), "{err}");
        let bad = serde_json::to_string(&Calibration { eps_2d: -1.0, ..c }).expect("json");
        let err = Calibration::parse("x", &bad).unwrap_err();
        assert!(matches!(err, CalibrationError::Eps2d { .. }), "{err}");
        assert!(err.to_string().contains("eps_2d"), "{err}");
    }
}
