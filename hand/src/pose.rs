//! Parameter types of the hand: MANO's axis-angle/PCA pose with shape and translation, and the
//! anatomical parameter set Ω = (R, t, θ ∈ R^23, β ∈ R^10) that initialisation and refinement optimise.

use crate::model::{HandModel, NUM_BETAS};
use thiserror::Error;

pub use sharpy_core::counts::{NUM_ANATOMICAL, NUM_FULL_POSE, NUM_HAND_POSE};
/// Number of parameters in Ω = (R 3, t 3, θ 23, β 10), the columns of every Jacobian.
pub const NUM_PARAMS: usize = 3 + 3 + NUM_ANATOMICAL + NUM_BETAS;
/// Column of the first global-rotation (axis-angle) parameter in Ω.
pub const PARAM_ROT: usize = 0;
/// Column of the first translation parameter in Ω.
pub const PARAM_TRANS: usize = 3;
/// Column of the first anatomical pose parameter θ in Ω.
pub const PARAM_THETA: usize = 6;
/// Column of the first shape parameter β in Ω.
pub const PARAM_BETA: usize = PARAM_THETA + NUM_ANATOMICAL;

/// A bad parameter set: wrong length, not finite, or more PCA components than the model has.
#[derive(Debug, Error, PartialEq)]
pub enum PoseError {
    /// A parameter vector had the wrong length.
    #[error("parameter `{field}`: expected {expected} values, got {got}")]
    WrongLength {
        /// Name of the parameter (`pose`, `betas`, …).
        field: &'static str,
        /// Required length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A parameter was NaN or infinite.
    #[error("parameter `{field}`: value {index} is not finite")]
    NonFinite {
        /// Name of the parameter.
        field: &'static str,
        /// Index of the offending value.
        index: usize,
    },
    /// More PCA coefficients than the model's `hands_components` rows.
    #[error("PCA pose: {given} coefficients given but the model has {available} components")]
    TooManyComponents {
        /// Coefficients given.
        given: usize,
        /// Components in the model.
        available: usize,
    },
}

/// Rejects NaN/∞ values, naming the field.
pub(crate) fn check_finite(field: &'static str, values: &[f64]) -> Result<(), PoseError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(PoseError::NonFinite { field, index }),
        None => Ok(()),
    }
}

/// Resolved MANO parameters, the input of [`crate::skinning::Skinner::forward`]: full 48-D
/// axis-angle pose (global rotation first, then joints 1..15; any mean pose already added), shape
/// and translation.
#[derive(Clone, Debug, PartialEq)]
pub struct ManoParams {
    /// Axis-angle per joint: `pose[3k..3k+3]` is joint k's local rotation (k = 0 is global).
    pub pose: [f64; NUM_FULL_POSE],
    /// Shape coefficients β.
    pub betas: [f64; NUM_BETAS],
    /// Translation added last (metres).
    pub trans: [f64; 3],
}

impl Default for ManoParams {
    fn default() -> Self {
        Self {
            pose: [0.0; NUM_FULL_POSE],
            betas: [0.0; NUM_BETAS],
            trans: [0.0; 3],
        }
    }
}

impl ManoParams {
    /// Builds the parameters from slices, checking lengths and finiteness.
    pub fn from_slices(pose: &[f64], betas: &[f64], trans: &[f64]) -> Result<Self, PoseError> {
        let mut p = Self::default();
        copy_checked("pose", pose, &mut p.pose)?;
        copy_checked("betas", betas, &mut p.betas)?;
        copy_checked("trans", trans, &mut p.trans)?;
        Ok(p)
    }
}

/// Copies `src` into `dst` after checking its length and finiteness.
fn copy_checked(field: &'static str, src: &[f64], dst: &mut [f64]) -> Result<(), PoseError> {
    if src.len() != dst.len() {
        return Err(PoseError::WrongLength {
            field,
            expected: dst.len(),
            got: src.len(),
        });
    }
    check_finite(field, src)?;
    dst.copy_from_slice(src);
    Ok(())
}

/// The hand (non-global) part of a MANO pose, as manopth accepts it.
// A parameter value, not stored in bulk: the 360-byte variant costs nothing worth boxing.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum HandPose {
    /// 45 axis-angle values, joints 1..15.
    AxisAngle([f64; NUM_HAND_POSE]),
    /// `ncomps` PCA coefficients c: hand pose = Σ_i c_i·hands_components[i] (manopth `use_pca`).
    Pca(Vec<f64>),
}

/// MANO parameters as a user gives them (manopth's `ManoLayer` inputs), before the PCA and the
/// optional mean pose are resolved into [`ManoParams`].
#[derive(Clone, Debug, PartialEq)]
pub struct ManoInput {
    /// Global rotation, axis-angle.
    pub global_rot: [f64; 3],
    /// Hand pose: axis-angle or PCA coefficients.
    pub hand_pose: HandPose,
    /// Shape coefficients β.
    pub betas: [f64; NUM_BETAS],
    /// Translation (metres).
    pub trans: [f64; 3],
    /// As manopth's `flat_hand_mean` (default true): when false `hands_mean` is added to the pose.
    pub flat_hand_mean: bool,
}

impl ManoInput {
    /// Resolves PCA and mean pose into a full 48-D axis-angle pose (manopth `ManoLayer.forward`:
    /// full_pose = [global, hands_mean + coeffs·components[:ncomps]]).
    pub fn resolve(&self, model: &HandModel) -> Result<ManoParams, PoseError> {
        check_finite("global_rot", &self.global_rot)?;
        check_finite("betas", &self.betas)?;
        check_finite("trans", &self.trans)?;
        let mut hand = [0.0; NUM_HAND_POSE];
        match &self.hand_pose {
            HandPose::AxisAngle(p) => {
                check_finite("hand_pose", p)?;
                hand = *p;
            }
            HandPose::Pca(coeffs) => {
                check_finite("pca", coeffs)?;
                let available = model.hands_components.len() / NUM_HAND_POSE;
                if coeffs.len() > available {
                    return Err(PoseError::TooManyComponents {
                        given: coeffs.len(),
                        available,
                    });
                }
                for (i, c) in coeffs.iter().enumerate() {
                    let row = &model.hands_components[i * NUM_HAND_POSE..(i + 1) * NUM_HAND_POSE];
                    for (h, r) in hand.iter_mut().zip(row) {
                        *h += c * r;
                    }
                }
            }
        }
        if !self.flat_hand_mean {
            for (h, m) in hand.iter_mut().zip(&model.hands_mean) {
                *h += m;
            }
        }
        let mut pose = [0.0; NUM_FULL_POSE];
        pose[..3].copy_from_slice(&self.global_rot);
        pose[3..].copy_from_slice(&hand);
        Ok(ManoParams {
            pose,
            betas: self.betas,
            trans: self.trans,
        })
    }
}

/// The paper's parameter set Ω = (R, t, θ, β): what initialisation and refinement optimise.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct HandParams {
    /// Global rotation R, axis-angle about the wrist joint.
    pub rot: [f64; 3],
    /// Translation t (metres), added last.
    pub trans: [f64; 3],
    /// Anatomical pose θ, order [`crate::anatomical::ANATOMICAL_NAMES`].
    pub theta: [f64; NUM_ANATOMICAL],
    /// Shape β.
    pub betas: [f64; NUM_BETAS],
}

impl HandParams {
    /// Ω as one vector in Jacobian column order (R, t, θ, β).
    pub fn to_vector(&self) -> [f64; NUM_PARAMS] {
        let mut x = [0.0; NUM_PARAMS];
        x[PARAM_ROT..PARAM_TRANS].copy_from_slice(&self.rot);
        x[PARAM_TRANS..PARAM_THETA].copy_from_slice(&self.trans);
        x[PARAM_THETA..PARAM_BETA].copy_from_slice(&self.theta);
        x[PARAM_BETA..].copy_from_slice(&self.betas);
        x
    }

    /// Ω from a vector in Jacobian column order, checking length and finiteness.
    pub fn from_vector(x: &[f64]) -> Result<Self, PoseError> {
        if x.len() != NUM_PARAMS {
            return Err(PoseError::WrongLength {
                field: "omega",
                expected: NUM_PARAMS,
                got: x.len(),
            });
        }
        check_finite("omega", x)?;
        let mut p = Self::default();
        p.rot.copy_from_slice(&x[PARAM_ROT..PARAM_TRANS]);
        p.trans.copy_from_slice(&x[PARAM_TRANS..PARAM_THETA]);
        p.theta.copy_from_slice(&x[PARAM_THETA..PARAM_BETA]);
        p.betas.copy_from_slice(&x[PARAM_BETA..]);
        Ok(p)
    }
}
