//! Coordinate frames of a recording: the rigid transforms that join a depth camera's frame to the
//! colour camera's — from a ROS 2 recording's `/tf_static` (`tf2_msgs/msg/TFMessage`) or a
//! RealSense bag's `tf` topics — and the tree that composes them.

use crate::cdr::{CdrError, CdrReader};
use sharpy_geometry::{Extrinsic, GeometryError};
use sharpy_hand::rotation::quat_to_mat;
use std::collections::BTreeMap;

/// Schema name of a tf channel in MCAP.
pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";

/// What is wrong with a transform, a tf message or a question to the tree of frames.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TfError {
    /// A number that is NaN or infinite.
    #[error("not finite: translation {translation:?}, rotation {rotation:?}")]
    NotFinite {
        /// The translation, m.
        translation: [f64; 3],
        /// The quaternion `[x, y, z, w]`.
        rotation: [f64; 4],
    },
    /// A quaternion that is not a unit one.
    #[error("the rotation quaternion {rotation:?} has norm {norm:.6}, not 1: not a rotation")]
    NotARotation {
        /// The quaternion `[x, y, z, w]`.
        rotation: [f64; 4],
        /// Its norm.
        norm: f64,
    },
    /// The geometry crate refused the rigid transform.
    #[error(transparent)]
    Extrinsic(GeometryError),
    /// A tf message that does not decode.
    #[error(transparent)]
    Cdr(#[from] CdrError),
    /// A tf message whose transform count cannot fit in it (checked before allocating).
    #[error("TFMessage claims {count} transforms, more than its {bytes} bytes hold")]
    TooMany {
        /// The count the message gives.
        count: usize,
        /// The message's length.
        bytes: usize,
    },
    /// A transform of the tree that is not rigid.
    #[error("the transform {child} → {parent}: {source}")]
    Refused {
        /// The child frame.
        child: String,
        /// The parent frame.
        parent: String,
        /// What is wrong with it.
        #[source]
        source: Box<TfError>,
    },
    /// Following parents from a frame came back to it (a damaged file).
    #[error("the frames above {frame} form a loop")]
    Loop {
        /// The frame asked about.
        frame: String,
    },
    /// Two frames under different roots.
    #[error(
        "no chain of transforms joins {from} (under {from_root}) and {to} (under {to_root}); known: {}",
        if known.is_empty() { "none".to_string() } else { known.join(", ") }
    )]
    NotJoined {
        /// The first frame.
        from: String,
        /// Its root.
        from_root: String,
        /// The second frame.
        to: String,
        /// Its root.
        to_root: String,
        /// Every transform of the tree as `parent → child`.
        known: Vec<String>,
    },
}

/// A `geometry_msgs/Transform`: translation (m) and rotation quaternion `[x, y, z, w]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Translation, m.
    pub translation: [f64; 3],
    /// Rotation as a quaternion, `[x, y, z, w]`.
    pub rotation: [f64; 4],
}

impl Transform {
    /// The rigid transform p' = R·p + t, refused unless the numbers are finite and the quaternion
    /// is a unit one (a rotation).
    pub fn extrinsic(&self) -> Result<Extrinsic, TfError> {
        if self
            .translation
            .iter()
            .chain(&self.rotation)
            .any(|v| !v.is_finite())
        {
            return Err(TfError::NotFinite {
                translation: self.translation,
                rotation: self.rotation,
            });
        }
        let [x, y, z, w] = self.rotation;
        let norm = (x * x + y * y + z * z + w * w).sqrt();
        // Writers store quaternions from f32 matrices: unit to about 1e-6.
        if (norm - 1.0).abs() > 1e-3 {
            return Err(TfError::NotARotation {
                rotation: self.rotation,
                norm,
            });
        }
        let r = quat_to_mat([w / norm, x / norm, y / norm, z / norm]);
        Extrinsic::new(r, self.translation).map_err(TfError::Extrinsic)
    }
}

/// One `geometry_msgs/TransformStamped`: where `child` sits in `parent`
/// (p_parent = R·p_child + t).
#[derive(Clone, Debug, PartialEq)]
pub struct StampedTransform {
    /// The parent frame (`header.frame_id`).
    pub parent: String,
    /// The child frame (`child_frame_id`).
    pub child: String,
    /// Child → parent.
    pub transform: Transform,
}

/// Decodes a `tf2_msgs/msg/TFMessage` in CDR.
pub fn decode_tf_message(data: &[u8]) -> Result<Vec<StampedTransform>, TfError> {
    let mut r = CdrReader::new(data)?;
    let n = r.u32("transforms")? as usize;
    // Each transform takes at least 72 bytes: check the count before allocating for it.
    if n > data.len() / 72 + 1 {
        return Err(TfError::TooMany {
            count: n,
            bytes: data.len(),
        });
    }
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        r.time_ns("header.stamp")?;
        let parent = r.string("header.frame_id")?;
        let child = r.string("child_frame_id")?;
        let mut v = [0.0; 7];
        for x in &mut v {
            *x = r.f64("transform")?;
        }
        out.push(StampedTransform {
            parent,
            child,
            transform: Transform {
                translation: [v[0], v[1], v[2]],
                rotation: [v[3], v[4], v[5], v[6]],
            },
        });
    }
    Ok(out)
}

/// The longest chain of parents followed: a loop in a damaged file must not hang the reader.
const MAX_DEPTH: usize = 64;

/// Frames and their parents, each with the transform child → parent.
#[derive(Clone, Debug, Default)]
pub struct TfTree {
    parent_of: BTreeMap<String, (String, Extrinsic)>,
}

impl TfTree {
    /// Adds (or replaces) where `t.child` sits in `t.parent`; refuses a transform that is not a
    /// rigid one, naming the two frames.
    pub fn insert(&mut self, t: &StampedTransform) -> Result<(), TfError> {
        let e = t.transform.extrinsic().map_err(|e| TfError::Refused {
            child: t.child.clone(),
            parent: t.parent.clone(),
            source: Box::new(e),
        })?;
        self.parent_of.insert(t.child.clone(), (t.parent.clone(), e));
        Ok(())
    }

    /// Whether any transform has been added.
    pub fn is_empty(&self) -> bool {
        self.parent_of.is_empty()
    }

    /// `frame`'s root and the transform frame → root.
    fn to_root(&self, frame: &str) -> Result<(String, Extrinsic), TfError> {
        let mut at = frame.to_string();
        let mut acc = Extrinsic::IDENTITY;
        for _ in 0..MAX_DEPTH {
            match self.parent_of.get(&at) {
                Some((parent, e)) => {
                    acc = acc.then(e);
                    at = parent.clone();
                }
                None => return Ok((at, acc)),
            }
        }
        Err(TfError::Loop {
            frame: frame.to_string(),
        })
    }

    /// The transform from frame `from` to frame `to`, through their common root; the error says
    /// which frames are known when they are not joined.
    pub fn between(&self, from: &str, to: &str) -> Result<Extrinsic, TfError> {
        let (root_a, a) = self.to_root(from)?;
        let (root_b, b) = self.to_root(to)?;
        if root_a != root_b {
            let known: Vec<String> = self
                .parent_of
                .iter()
                .map(|(c, (p, _))| format!("{p} → {c}"))
                .collect();
            return Err(TfError::NotJoined {
                from: from.to_string(),
                from_root: root_a,
                to: to.to_string(),
                to_root: root_b,
                known,
            });
        }
        Ok(a.then(&b.inverse()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cdr::CdrWriter;

    fn stamped(parent: &str, child: &str, t: [f64; 3], q: [f64; 4]) -> StampedTransform {
        StampedTransform {
            parent: parent.into(),
            child: child.into(),
            transform: Transform {
                translation: t,
                rotation: q,
            },
        }
    }

    #[test]
    fn a_transform_must_be_a_rotation() {
        let half = std::f64::consts::FRAC_1_SQRT_2;
        // 90° about z: x → y.
        let t = Transform {
            translation: [0.01, 0.0, 0.0],
            rotation: [0.0, 0.0, half, half],
        };
        let p = t.extrinsic().unwrap().apply([1.0, 0.0, 0.0]);
        assert!((p[0] - 0.01).abs() < 1e-12 && (p[1] - 1.0).abs() < 1e-12, "{p:?}");
        let bad = Transform {
            rotation: [0.0, 0.0, 1.0, 1.0],
            ..t
        };
        assert!(
            bad.extrinsic()
                .unwrap_err()
                .to_string()
                .contains("not a rotation")
        );
        let nan = Transform {
            translation: [f64::NAN, 0.0, 0.0],
            ..t
        };
        assert!(nan.extrinsic().unwrap_err().to_string().contains("not finite"));
    }

    #[test]
    fn the_tree_joins_two_optical_frames_through_their_link() {
        // A RealSense ROS 2 wrapper's tree: link → depth frame → depth optical frame, and
        // link → colour frame (1.5 cm along y) → colour optical frame.
        let optical = [-0.5, 0.5, -0.5, 0.5];
        let mut w = CdrWriter::default();
        let list = [
            stamped(
                "camera_link",
                "camera_depth_frame",
                [0.0; 3],
                [0.0, 0.0, 0.0, 1.0],
            ),
            stamped(
                "camera_depth_frame",
                "camera_depth_optical_frame",
                [0.0; 3],
                optical,
            ),
            stamped(
                "camera_link",
                "camera_color_frame",
                [0.0, 0.015, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ),
            stamped(
                "camera_color_frame",
                "camera_color_optical_frame",
                [0.0; 3],
                optical,
            ),
        ];
        w.u32(list.len() as u32);
        for s in &list {
            w.time_ns(5);
            w.string(&s.parent);
            w.string(&s.child);
            for v in s.transform.translation.iter().chain(&s.transform.rotation) {
                w.f64(*v);
            }
        }
        let decoded = decode_tf_message(&w.finish()).unwrap();
        assert_eq!(decoded, list);
        let mut tree = TfTree::default();
        for s in &decoded {
            tree.insert(s).unwrap();
        }
        let e = tree
            .between("camera_depth_optical_frame", "camera_color_optical_frame")
            .unwrap();
        // The colour camera sits 1.5 cm along the link's y (left), which is −x in optical axes:
        // a point at the depth camera's origin is 1.5 cm right of the colour camera's.
        let p = e.apply([0.0, 0.0, 1.0]);
        assert!(
            (p[0] - 0.015).abs() < 1e-12 && p[1].abs() < 1e-12 && (p[2] - 1.0).abs() < 1e-12,
            "{p:?}"
        );
        let e = tree
            .between("camera_depth_optical_frame", "elsewhere")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no chain") && e.contains("camera_link → camera_depth_frame"),
            "{e}"
        );
        let mut looped = TfTree::default();
        looped
            .insert(&stamped("a", "b", [0.0; 3], [0.0, 0.0, 0.0, 1.0]))
            .unwrap();
        looped
            .insert(&stamped("b", "a", [0.0; 3], [0.0, 0.0, 0.0, 1.0]))
            .unwrap();
        assert!(looped.between("a", "c").unwrap_err().to_string().contains("loop"));
    }
}
