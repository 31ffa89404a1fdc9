//! Turns separate colour, depth and calibration streams into RGB-D frames — what the MCAP reader
//! and the live ROS 2 subscriber share. Each colour image is paired with the depth image nearest
//! in time (within a tolerance) and the latest calibration at or before it.
//!
//! Streams are pushed in arrival order; a colour image waits until the depth and calibration
//! streams have reached its time (or the queue is full, or the stream ends), so a lagging depth
//! stream does not lose pairs. Memory is bounded: at most [`MAX_PENDING`] colour images wait.

use crate::calibration::DepthRegistration;
use sharpy_geometry::{Image, Intrinsics};
use sharpy_messages::Frame;
use std::collections::VecDeque;
use std::fmt;

/// Colour images waiting for their depth partner beyond this count are resolved with what has
/// been seen (bounds memory when one stream lags or stops).
pub const MAX_PENDING: usize = 64;

/// Why a colour image cannot become a frame: the stream is unusable from here on.
#[derive(Clone, Debug, PartialEq)]
pub enum PairError {
    /// No calibration arrived at or before (nor anywhere after) the colour image.
    NoCalibration {
        /// The colour image's time, ns.
        color_ns: u64,
    },
    /// The stream's colour intrinsics are not those of the colour camera that its depth is
    /// registered onto.
    Intrinsics {
        /// The colour image's time, ns.
        color_ns: u64,
        /// The stream's own colour intrinsics.
        stream: Intrinsics,
        /// The registration's colour camera.
        registration: Intrinsics,
    },
    /// An image's size disagrees with the calibration's (or depth with colour).
    Size {
        /// The index the frame would have had.
        frame: u64,
        /// The colour image's time, ns.
        color_ns: u64,
        /// Which image: "the colour image" or "the depth image (must be registered to colour)".
        what: &'static str,
        /// The image's width and height.
        size: (u32, u32),
        /// The calibration's width and height.
        calibrated: (u32, u32),
    },
}

impl fmt::Display for PairError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PairError::Intrinsics {
                color_ns,
                stream,
                registration,
            } => write!(
                f,
                "the colour image at {color_ns} ns comes with intrinsics fx {} fy {} cx {} cy {}, but the registration's colour camera has fx {} fy {} cx {} cy {}: the calibration is of another camera or mode",
                stream.fx,
                stream.fy,
                stream.cx,
                stream.cy,
                registration.fx,
                registration.fy,
                registration.cx,
                registration.cy
            ),
            PairError::NoCalibration { color_ns } => {
                write!(f, "no camera calibration for the colour image at {color_ns} ns")
            }
            PairError::Size {
                frame,
                color_ns,
                what,
                size,
                calibrated,
            } => write!(
                f,
                "frame {frame} (colour at {color_ns} ns): {what} is {}×{} but the calibration says {}×{}",
                size.0, size.1, calibrated.0, calibrated.1
            ),
        }
    }
}

impl std::error::Error for PairError {}

/// Pairs timed colour, depth and calibration messages into frames, in colour order.
#[derive(Debug)]
pub struct FramePairer {
    tolerance_ns: u64,
    pending: VecDeque<(u64, Image<[u8; 3]>)>,
    depths: VecDeque<(u64, Image<u16>)>,
    calibs: Vec<(u64, Intrinsics)>,
    max_color_t: Option<u64>,
    max_depth_t: Option<u64>,
    max_calib_t: Option<u64>,
    ready: VecDeque<Frame>,
    delivered: u64,
    skipped: u64,
    backwards: u64,
    /// Depth images of another camera, registered onto the colour grid as frames are made.
    registration: Option<DepthRegistration>,
}

impl FramePairer {
    /// A pairer that accepts a depth image up to `tolerance_ns` away from its colour image.
    pub fn new(tolerance_ns: u64) -> Self {
        Self {
            tolerance_ns,
            pending: VecDeque::new(),
            depths: VecDeque::new(),
            calibs: Vec::new(),
            max_color_t: None,
            max_depth_t: None,
            max_calib_t: None,
            ready: VecDeque::new(),
            delivered: 0,
            skipped: 0,
            backwards: 0,
            registration: None,
        }
    }

    /// Depth images from the depth camera of `registration`'s calibration, of its size and
    /// units, registered onto the colour grid as each frame is made (a stream whose depth is not
    /// aligned to colour).
    pub fn with_registration(mut self, registration: DepthRegistration) -> Self {
        self.set_registration(registration);
        self
    }

    /// [`Self::with_registration`] once the stream has described its cameras (before the first
    /// [`Self::resolve`]).
    pub fn set_registration(&mut self, registration: DepthRegistration) {
        self.registration = Some(registration);
    }

    /// Colour images waiting for their partners.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Adds a colour image taken at `t` (ns). One stamped before a colour image already added (a
    /// clock jump, a spliced recording) would run the tracker's time backwards: it is skipped and
    /// counted ([`Self::skipped_backwards`]).
    pub fn push_color(&mut self, t: u64, image: Image<[u8; 3]>) {
        if self.max_color_t.is_some_and(|x| t < x) {
            self.backwards += 1;
            return;
        }
        self.max_color_t = Some(t);
        self.pending.push_back((t, image));
    }

    /// Adds a depth image (mm, registered to colour) taken at `t` (ns). At most
    /// 2·[`MAX_PENDING`] wait for a colour partner: a stream whose colour stops (or never comes)
    /// must not hold every depth image of the recording.
    pub fn push_depth(&mut self, t: u64, image: Image<u16>) {
        self.max_depth_t = Some(self.max_depth_t.map_or(t, |x| x.max(t)));
        self.depths.push_back((t, image));
        if self.depths.len() > 2 * MAX_PENDING {
            self.depths.pop_front();
        }
    }

    /// Adds a calibration valid from `t` (ns).
    pub fn push_calibration(&mut self, t: u64, k: Intrinsics) {
        self.max_calib_t = Some(self.max_calib_t.map_or(t, |x| x.max(t)));
        self.calibs.push((t, k));
        // Only the latest calibration at or before a pending image matters, and the first one
        // (for images before any calibration): keep the list short.
        if self.calibs.len() > 2 * MAX_PENDING {
            let oldest_needed = self.pending.front().map_or(t, |p| p.0);
            let keep_from = self
                .calibs
                .iter()
                .rposition(|c| c.0 <= oldest_needed)
                .unwrap_or(0);
            self.calibs.drain(1..keep_from.max(1));
        }
    }

    /// Turns waiting colour images into frames once their partners are known; at `end` (no more
    /// messages will come) every waiting image is resolved with what has been seen.
    pub fn resolve(&mut self, end: bool) -> Result<(), PairError> {
        while let Some(&(tc, _)) = self.pending.front() {
            let forced = end || self.pending.len() > MAX_PENDING;
            let depth_known = self.max_depth_t.is_some_and(|t| t >= tc);
            let calib_known = self.max_calib_t.is_some_and(|t| t >= tc)
                || (!self.calibs.is_empty() && self.max_color_t.is_some_and(|t| t > tc));
            if !(forced || (depth_known && calib_known)) {
                break;
            }
            let Some((tc, color)) = self.pending.pop_front() else {
                break;
            };
            let tol = self.tolerance_ns;
            let best = self
                .depths
                .iter()
                .filter(|(td, _)| td.abs_diff(tc) <= tol)
                .min_by_key(|(td, _)| td.abs_diff(tc));
            let Some((_, depth)) = best else {
                self.skipped += 1;
                continue;
            };
            let depth = depth.clone();
            let Some(&(_, intrinsics)) = self
                .calibs
                .iter()
                .rev()
                .find(|c| c.0 <= tc)
                .or(self.calibs.first())
            else {
                return Err(PairError::NoCalibration { color_ns: tc });
            };
            let calibrated = (intrinsics.width, intrinsics.height);
            let size_error = |size: (u32, u32), what| PairError::Size {
                frame: self.delivered + self.ready.len() as u64,
                color_ns: tc,
                what,
                size,
                calibrated,
            };
            if color.size() != calibrated {
                return Err(size_error(color.size(), "the colour image"));
            }
            if let Some(reg) = &self.registration
                && !reg.color().approx_eq(&intrinsics)
            {
                return Err(PairError::Intrinsics {
                    color_ns: tc,
                    stream: intrinsics,
                    registration: *reg.color(),
                });
            }
            let depth = match &self.registration {
                Some(reg) => {
                    let got = depth.size();
                    reg.apply(depth).map_err(|_| PairError::Size {
                        frame: self.delivered + self.ready.len() as u64,
                        color_ns: tc,
                        what: "the depth image (the depth camera's, per the calibration file)",
                        size: got,
                        calibrated: reg.depth_size(),
                    })?
                }
                None => depth,
            };
            if depth.size() != color.size() {
                return Err(size_error(
                    depth.size(),
                    "the depth image (must be registered to colour)",
                ));
            }
            // Depth images too old for any later colour image are no longer needed.
            while self.depths.front().is_some_and(|d| d.0.saturating_add(tol) < tc) && self.depths.len() > 1 {
                self.depths.pop_front();
            }
            self.ready.push_back(Frame {
                index: 0,
                timestamp_ns: tc,
                intrinsics,
                color,
                depth,
                ground_truth: None,
            });
        }
        Ok(())
    }

    /// The next completed frame, numbered from 0 in delivery order.
    pub fn pop(&mut self) -> Option<Frame> {
        let mut f = self.ready.pop_front()?;
        f.index = self.delivered;
        self.delivered += 1;
        Some(f)
    }

    /// Frames handed out by [`Self::pop`].
    pub fn delivered(&self) -> u64 {
        self.delivered
    }

    /// Frames handed out by [`Self::pop`] plus those completed and waiting to be.
    pub fn completed(&self) -> u64 {
        self.delivered + self.ready.len() as u64
    }

    /// Colour images skipped so far because no depth image was within the tolerance.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Colour images skipped so far because their time was before an earlier colour image's.
    pub fn skipped_backwards(&self) -> u64 {
        self.backwards
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn k(w: u32, h: u32) -> Intrinsics {
        Intrinsics {
            width: w,
            height: h,
            ..Intrinsics::default()
        }
    }

    #[test]
    fn colour_waits_for_a_lagging_depth_stream_and_takes_the_nearest() {
        let mut p = FramePairer::new(20_000_000);
        // A camera driver sends its calibration with every image.
        p.push_calibration(100_000_000, k(2, 1));
        p.push_color(100_000_000, Image::new(2, 1, [1; 3]));
        p.resolve(false).unwrap();
        assert!(p.pop().is_none(), "depth has not reached the colour's time yet");
        p.push_depth(90_000_000, Image::new(2, 1, 9));
        p.push_depth(105_000_000, Image::new(2, 1, 10));
        p.resolve(false).unwrap();
        let f = p.pop().expect("a frame");
        assert_eq!(
            (f.index, f.timestamp_ns, f.depth.get(0, 0)),
            (0, 100_000_000, Some(&10))
        );
    }

    #[test]
    fn a_depth_camera_of_its_own_is_registered_onto_the_colour_grid() {
        use crate::calibration::{DepthRegistration, RigCalibration};
        use sharpy_geometry::Extrinsic;
        let color = Intrinsics::new(40.0, 40.0, 15.5, 11.5, 32, 24).unwrap();
        let depth_k = Intrinsics::new(20.0, 20.0, 7.5, 5.5, 16, 12).unwrap();
        let rig = RigCalibration {
            color,
            depth: depth_k,
            depth_to_color: Extrinsic::IDENTITY,
            depth_unit_m: 0.0005,
        };
        let mut p = FramePairer::new(1_000).with_registration(DepthRegistration::new(&rig).unwrap());
        p.push_calibration(0, color);
        p.push_color(0, Image::new(32, 24, [1; 3]));
        // A flat wall 1 m away in half-millimetre units, at half the colour resolution.
        p.push_depth(0, Image::new(16, 12, 2000));
        p.resolve(true).unwrap();
        let f = p.pop().expect("a frame");
        assert_eq!(f.depth.size(), (32, 24));
        assert!(
            f.depth.data().iter().all(|&d| d == 1000),
            "every colour pixel at 1000 mm"
        );
        // Depth of the colour camera's size, against a calibration that says otherwise.
        p.push_color(10, Image::new(32, 24, [1; 3]));
        p.push_depth(10, Image::new(32, 24, 2000));
        let e = p.resolve(true).unwrap_err().to_string();
        assert!(
            e.contains("32×24") && e.contains("16×12") && e.contains("calibration file"),
            "{e}"
        );
        // A stream whose colour camera is not the calibration's (another mode, another camera).
        let mut p = FramePairer::new(1_000).with_registration(DepthRegistration::new(&rig).unwrap());
        p.push_calibration(0, Intrinsics::new(41.0, 40.0, 15.5, 11.5, 32, 24).unwrap());
        p.push_color(0, Image::new(32, 24, [1; 3]));
        p.push_depth(0, Image::new(16, 12, 2000));
        let e = p.resolve(true).unwrap_err().to_string();
        assert!(
            e.contains("fx 41") && e.contains("fx 40") && e.contains("another camera"),
            "{e}"
        );
    }

    #[test]
    fn depth_without_colour_is_not_held_without_bound() {
        let mut p = FramePairer::new(1_000);
        for t in 0..10 * MAX_PENDING as u64 {
            p.push_depth(t * 33_000_000, Image::new(4, 3, 500));
        }
        assert_eq!(p.depths.len(), 2 * MAX_PENDING);
        p.resolve(true).unwrap();
        assert!(p.pop().is_none());
    }

    #[test]
    fn backwards_and_unpaired_colour_images_are_counted_not_framed() {
        let mut p = FramePairer::new(1_000);
        p.push_calibration(0, k(1, 1));
        p.push_color(10_000, Image::new(1, 1, [0; 3]));
        p.push_color(5_000, Image::new(1, 1, [0; 3]));
        p.resolve(true).unwrap();
        assert!(p.pop().is_none());
        assert_eq!((p.skipped(), p.skipped_backwards()), (1, 1));
    }

    #[test]
    fn a_depth_image_of_another_size_names_the_frame() {
        let mut p = FramePairer::new(0);
        p.push_calibration(7, k(2, 2));
        p.push_color(7, Image::new(2, 2, [0; 3]));
        p.push_depth(7, Image::new(1, 2, 0));
        let e = p.resolve(false).unwrap_err().to_string();
        assert!(e.contains("frame 0 (colour at 7 ns): the depth image"), "{e}");
    }
}
