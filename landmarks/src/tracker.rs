//! MediaPipe Hands' per-frame sequence: palm detection on the whole image while fewer than
//! `max_hands` hands are tracked, a region per palm, the landmark model in each region, and the
//! regions for the next frame from the landmarks found (MediaPipe's `hand_landmark_tracking_cpu`).

use crate::landmark::{HandLandmarks, LANDMARK_INPUT, decode_landmarks, landmarks_to_region};
use crate::model::TfliteModel;
use crate::palm::{
    Anchor, PALM_COORDS, PALM_INPUT, Palm, decode_palms, palm_anchors, palm_to_hand_region, weighted_nms,
};
use crate::rect::{Border, RotatedRect, warp_to_tensor};
use crate::{LandmarksError, SHIPPED_LANDMARK_MODEL, SHIPPED_PALM_MODEL};
use sharpy_core::counts::NUM_KEYPOINTS;
use sharpy_geometry::Image;

/// A tracked region replaces a palm's region that overlaps it by more than this IoU.
const SAME_HAND_IOU: f32 = 0.5;

/// How the hand tracker runs; the defaults are those of MediaPipe's Python solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerConfig {
    /// Most hands to find and track.
    pub max_hands: usize,
    /// Lowest palm detection score that starts a hand, in [0, 1].
    pub min_detection: f32,
    /// Hand presence score a hand's landmarks must exceed to be kept (and tracked), in [0, 1].
    pub min_presence: f32,
    /// Track from the previous frame's landmarks (video); `false` detects palms on every frame
    /// (still images).
    pub track: bool,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            max_hands: 2,
            min_detection: 0.5,
            min_presence: 0.5,
            track: true,
        }
    }
}

/// The palm detector and the landmark model, with the regions tracked from one frame to the next.
#[derive(Debug)]
pub struct HandTracker {
    palm: TfliteModel,
    landmark: TfliteModel,
    anchors: Vec<Anchor>,
    config: TrackerConfig,
    /// The regions the last frame's landmarks give for this one.
    tracked: Vec<RotatedRect>,
    /// The input tensor, reused from call to call.
    input: Vec<f32>,
    /// Whether the last call ran palm detection.
    detected: bool,
}

impl HandTracker {
    /// The models shipped in the binary: MediaPipe's `palm_detection_full` and
    /// `hand_landmark_full` (see `models/mediapipe/SOURCES.md`).
    /// [`LandmarksError::NotEmbedded`] in a build without them.
    pub fn shipped(config: TrackerConfig) -> Result<Self, LandmarksError> {
        let (Some(palm), Some(landmark)) = (SHIPPED_PALM_MODEL, SHIPPED_LANDMARK_MODEL) else {
            return Err(LandmarksError::NotEmbedded);
        };
        Self::new(
            ("palm_detection_full (shipped)", palm),
            ("hand_landmark_full (shipped)", landmark),
            config,
        )
    }

    /// The tracker with the palm model and the landmark model given as (name, TFLite bytes); a file
    /// that is not such a model is refused with its name.
    pub fn new(
        palm: (&str, &[u8]),
        landmark: (&str, &[u8]),
        config: TrackerConfig,
    ) -> Result<Self, LandmarksError> {
        let anchors = palm_anchors();
        let palm = TfliteModel::from_bytes(
            palm.0,
            palm.1,
            PALM_INPUT,
            &[anchors.len() * PALM_COORDS, anchors.len()],
        )?;
        let landmark =
            TfliteModel::from_bytes(landmark.0, landmark.1, LANDMARK_INPUT, &[3 * NUM_KEYPOINTS, 1, 1])?;
        Ok(Self {
            palm,
            landmark,
            anchors,
            config,
            tracked: Vec::new(),
            input: Vec::new(),
            detected: false,
        })
    }

    /// Runs both models on `threads` threads each (bit-identical for any count).
    pub fn with_threads(mut self, threads: usize) -> Result<Self, LandmarksError> {
        self.palm = self.palm.with_threads(threads)?;
        self.landmark = self.landmark.with_threads(threads)?;
        Ok(self)
    }

    /// How the tracker runs.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// Forgets the tracked hands: the next frame starts with palm detection.
    pub fn reset(&mut self) {
        self.tracked.clear();
    }

    /// Whether the last [`HandTracker::process`] ran the palm detector.
    pub fn ran_palm_detection(&self) -> bool {
        self.detected
    }

    /// The hands in `image` (RGB, as the camera sees it), at most `max_hands`, in the order of
    /// their regions: tracked hands first when a palm overlaps them, as MediaPipe lists them.
    pub fn process(&mut self, image: &Image<[u8; 3]>) -> Result<Vec<HandLandmarks>, LandmarksError> {
        let tracked = if self.config.track {
            std::mem::take(&mut self.tracked)
        } else {
            Vec::new()
        };
        self.detected = tracked.len() < self.config.max_hands;
        let mut regions = Vec::new();
        if self.detected {
            regions = self
                .detect_palms(image)?
                .iter()
                .take(self.config.max_hands)
                .map(|(_, region)| *region)
                .collect();
        }
        // A tracked hand wins over a palm found where it is.
        for t in tracked {
            regions.retain(|r| r.iou_unrotated(&t) <= SAME_HAND_IOU);
            regions.push(t);
        }
        let mut hands = Vec::new();
        for region in regions {
            if let Some(hand) = self.landmarks_in(image, &region)? {
                hands.push(hand);
            }
        }
        self.tracked = hands
            .iter()
            .map(|h| landmarks_to_region(&h.points))
            .filter(RotatedRect::is_valid)
            .collect();
        Ok(hands)
    }

    /// The palms in `image`, best first, each with the hand region it gives (image pixels).
    pub fn detect_palms(
        &mut self,
        image: &Image<[u8; 3]>,
    ) -> Result<Vec<(Palm, RotatedRect)>, LandmarksError> {
        let (w, h) = (image.width() as f32, image.height() as f32);
        // The whole image, letterboxed to the model's square input.
        let whole = RotatedRect {
            cx: w / 2.0,
            cy: h / 2.0,
            width: w.max(h),
            height: w.max(h),
            rotation: 0.0,
        };
        warp_to_tensor(image, &whole, PALM_INPUT, Border::Zero, &mut self.input);
        let out = self.palm.run(&self.input)?;
        let palms = weighted_nms(decode_palms(
            &out[0],
            &out[1],
            &self.anchors,
            self.config.min_detection,
        ));
        Ok(palms
            .into_iter()
            .map(|p| {
                let region = palm_to_hand_region(&p, &whole);
                (p, region)
            })
            .filter(|(_, r)| r.is_valid())
            .collect())
    }

    /// The landmark model on `region` of `image`: the hand's landmarks when its presence exceeds
    /// `min_presence`.
    pub fn landmarks_in(
        &mut self,
        image: &Image<[u8; 3]>,
        region: &RotatedRect,
    ) -> Result<Option<HandLandmarks>, LandmarksError> {
        warp_to_tensor(image, region, LANDMARK_INPUT, Border::Replicate, &mut self.input);
        let out = self.landmark.run(&self.input)?;
        let hand = decode_landmarks(&out[0], out[1][0], out[2][0], region);
        Ok(hand.filter(|h| h.presence > self.config.min_presence))
    }
}
