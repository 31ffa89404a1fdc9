//! The bodies of the six pipeline messages: each struct's fields in declaration order, with the
//! building blocks of the format (module docs).

use super::{Kind, Reader, Wire, WireError, Writer};
use crate::{
    BBox, Calibrated2d, DetectedHand, DetectorInfo, Frame, GroundTruth, HandMatches, HandState, HandStates,
    HandTruth, HandUncertainty, Hands, Labelled, LabelledHand, Landmarks2d, Match2d, Match3d, MatchFilters,
    Matches, PoseAndShape, SegmentUncertainty, Side, TrackStatus, Uncertainties,
};
use sharpy_geometry::{Image, Intrinsics};
use std::sync::Arc;

type R<'a, 'b> = &'a mut Reader<'b>;

/// A value with a fixed place in a body (a field, a pixel).
trait Field: Sized {
    /// Least bytes one value takes (for checking counts before allocating).
    const MIN_BYTES: usize;
    fn put(&self, w: &mut Writer);
    fn get(r: R, what: &'static str) -> Result<Self, WireError>;
}

macro_rules! scalar {
    ($t:ty, $n:expr, $put:ident, $get:ident) => {
        impl Field for $t {
            const MIN_BYTES: usize = $n;
            fn put(&self, w: &mut Writer) {
                w.$put(*self);
            }
            fn get(r: R, what: &'static str) -> Result<Self, WireError> {
                r.$get(what)
            }
        }
    };
}
scalar!(u8, 1, u8, u8);
scalar!(u16, 2, u16, u16);
scalar!(u32, 4, u32, u32);
scalar!(u64, 8, u64, u64);
scalar!(f32, 4, f32, f32);
scalar!(f64, 8, f64, f64);
scalar!(bool, 1, bool, bool);

impl<T: Field + Copy + Default, const N: usize> Field for [T; N] {
    const MIN_BYTES: usize = N * T::MIN_BYTES;
    fn put(&self, w: &mut Writer) {
        self.iter().for_each(|v| v.put(w));
    }
    fn get(r: R, what: &'static str) -> Result<Self, WireError> {
        let mut out = [T::default(); N];
        for v in &mut out {
            *v = T::get(r, what)?;
        }
        Ok(out)
    }
}

impl<T: Field> Field for Option<T> {
    const MIN_BYTES: usize = 1;
    fn put(&self, w: &mut Writer) {
        w.bool(self.is_some());
        if let Some(v) = self {
            v.put(w);
        }
    }
    fn get(r: R, what: &'static str) -> Result<Self, WireError> {
        Ok(if r.bool(what)? {
            Some(T::get(r, what)?)
        } else {
            None
        })
    }
}

impl<T: Field> Field for Vec<T> {
    const MIN_BYTES: usize = 4;
    fn put(&self, w: &mut Writer) {
        w.len(self.len());
        self.iter().for_each(|v| v.put(w));
    }
    fn get(r: R, what: &'static str) -> Result<Self, WireError> {
        let n = r.count(T::MIN_BYTES, what)?;
        (0..n).map(|_| T::get(r, what)).collect()
    }
}

impl Field for String {
    const MIN_BYTES: usize = 4;
    fn put(&self, w: &mut Writer) {
        w.len(self.len());
        w.bytes(self.as_bytes());
    }
    fn get(r: R, what: &'static str) -> Result<Self, WireError> {
        let n = r.count(1, what)?;
        let b = r.take(n, what)?;
        String::from_utf8(b.to_vec()).map_err(|e| WireError::Invalid {
            what,
            value: e.utf8_error().valid_up_to() as u64,
        })
    }
}

impl<T: Field + Copy + Default> Field for Image<T> {
    const MIN_BYTES: usize = 8;
    fn put(&self, w: &mut Writer) {
        w.u32(self.width());
        w.u32(self.height());
        self.data().iter().for_each(|v| v.put(w));
    }
    fn get(r: R, what: &'static str) -> Result<Self, WireError> {
        let (width, height) = (r.u32(what)?, r.u32(what)?);
        let n = width as u64 * height as u64;
        let needed = n * T::MIN_BYTES.max(1) as u64;
        if needed > r.left() as u64 {
            return Err(WireError::Truncated {
                what,
                needed,
                left: r.left(),
            });
        }
        let data = (0..n).map(|_| T::get(r, what)).collect::<Result<Vec<T>, _>>()?;
        Image::from_vec(width, height, data).map_err(|_| WireError::Invalid { what, value: n })
    }
}

impl Field for Side {
    const MIN_BYTES: usize = 1;
    fn put(&self, w: &mut Writer) {
        w.u8(match self {
            Side::Left => 0,
            Side::Right => 1,
        });
    }
    fn get(r: R, what: &'static str) -> Result<Self, WireError> {
        match r.u8(what)? {
            0 => Ok(Side::Left),
            1 => Ok(Side::Right),
            v => Err(WireError::Invalid {
                what,
                value: v.into(),
            }),
        }
    }
}

impl Field for TrackStatus {
    const MIN_BYTES: usize = 1;
    fn put(&self, w: &mut Writer) {
        w.u8(match self {
            TrackStatus::Initialized => 0,
            TrackStatus::Tracking => 1,
            TrackStatus::Lost => 2,
        });
    }
    fn get(r: R, what: &'static str) -> Result<Self, WireError> {
        match r.u8(what)? {
            0 => Ok(TrackStatus::Initialized),
            1 => Ok(TrackStatus::Tracking),
            2 => Ok(TrackStatus::Lost),
            v => Err(WireError::Invalid {
                what,
                value: v.into(),
            }),
        }
    }
}

/// A struct as its fields in declaration order: `record!(Type { field, … })`.
macro_rules! record {
    ($t:ty { $($f:ident),+ $(,)? }) => {
        impl Field for $t {
            const MIN_BYTES: usize = 1;
            fn put(&self, w: &mut Writer) {
                $( self.$f.put(w); )+
            }
            fn get(r: R, _: &'static str) -> Result<Self, WireError> {
                Ok(Self { $( $f: Field::get(r, concat!(stringify!($t), ".", stringify!($f)))?, )+ })
            }
        }
    };
}

record!(Intrinsics {
    fx,
    fy,
    cx,
    cy,
    width,
    height
});
record!(BBox { x0, y0, x1, y1 });
record!(Calibrated2d { eps_2d, tau_2d });
record!(DetectorInfo {
    model,
    model_crc32,
    calibration
});
record!(PoseAndShape {
    pose_axis_angle,
    pose_anatomical,
    global_rot,
    trans,
    betas
});
record!(HandTruth {
    side,
    pose,
    keypoints,
    segment_visible
});
record!(GroundTruth {
    hands,
    hand_index,
    correspondence
});
record!(LabelledHand {
    detection,
    labels,
    pixels_per_label
});
record!(Match3d {
    pixel,
    point,
    normal,
    vertex,
    label,
    distance
});
record!(Match2d { pixel, target, label });
record!(MatchFilters {
    t_depth,
    t_normal,
    max_distance
});
record!(HandMatches {
    labelled,
    c3d,
    c2d,
    median_depth,
    filters
});
record!(HandState {
    side,
    status,
    pose,
    keypoints,
    vertices,
    energy,
    iterations,
    num_matches
});
record!(SegmentUncertainty {
    unobserved,
    error_2d,
    error_3d,
    visible_ratio,
    error_2d_ratio,
    error_3d_ratio
});
record!(Landmarks2d { points, confidence });
record!(HandUncertainty {
    side,
    segments,
    uncertain_params,
    uncertain_keypoints,
    wrong_observations
});

impl Field for DetectedHand {
    const MIN_BYTES: usize = 1;
    fn put(&self, w: &mut Writer) {
        self.side.put(w);
        self.score.put(w);
        self.bbox.put(w);
        self.mask.put(w);
        self.correspondence.put(w);
        w.bool(self.detector.is_some());
        if let Some(d) = &self.detector {
            d.put(w);
        }
        self.landmarks.put(w);
    }
    fn get(r: R, _: &'static str) -> Result<Self, WireError> {
        Ok(DetectedHand {
            side: Field::get(r, "DetectedHand.side")?,
            score: Field::get(r, "DetectedHand.score")?,
            bbox: Field::get(r, "DetectedHand.bbox")?,
            mask: Field::get(r, "DetectedHand.mask")?,
            correspondence: Field::get(r, "DetectedHand.correspondence")?,
            detector: Option::<DetectorInfo>::get(r, "DetectedHand.detector")?.map(Arc::new),
            landmarks: Field::get(r, "DetectedHand.landmarks")?,
        })
    }
}

/// A top-level message: its fields in declaration order under the envelope of its kind.
macro_rules! message {
    ($t:ident { $($f:ident),+ $(,)? }) => {
        impl Wire for $t {
            const KIND: Kind = Kind::$t;
            fn put(&self, w: &mut Writer) {
                $( Field::put(&self.$f, w); )+
            }
            fn get(r: &mut Reader<'_>) -> Result<Self, WireError> {
                Ok(Self { $( $f: Field::get(r, concat!(stringify!($t), ".", stringify!($f)))?, )+ })
            }
        }
    };
}

message!(Frame {
    index,
    timestamp_ns,
    intrinsics,
    color,
    depth,
    ground_truth
});
message!(Hands { frame, hands });
message!(Labelled { frame, hands });
message!(Matches { frame, hands });
message!(HandStates { frame, hands });
message!(Uncertainties { frame, hands });
