//! The learned detector run on frames: the network on the tracking crop, its outputs decoded into
//! full-frame hands, and, frame to frame, the whole-frame search and the side memory.

use super::decode::{self, DecodeConfig, GuidedSides, Roi};
use super::model::{ModelError, NetworkModel, RawOutputs};
use super::{
    DEFAULT_INPUT_SIZE, NetworkError, SHIPPED_CALIBRATION, SHIPPED_MODEL, SHIPPED_MODEL_NAME, SideMemory,
    crop_resize, depth_plane, parse_input_size, roi_for, sample_depth_m,
};
use crate::calibration::{Calibration, CalibrationError};
use sharpy_geometry::Image;
use sharpy_hand::Side;
use sharpy_messages::{BBox, Calibrated2d, DetectedHand, DetectorInfo, Hands};
use std::path::PathBuf;

/// A hand the whole-frame search finds is a new one only if less than this share of its box lies
/// inside a box the crop already found (else it is that hand, or a patch of it, seen smaller).
const SEARCH_MAX_SHARE_INSIDE: f32 = 0.2;

/// The detector without the runtime: model, decoding settings and the ROI rule.
#[derive(Debug)]
pub struct NetworkDetector {
    model: NetworkModel,
    cfg: DecodeConfig,
    roi_margin: f32,
    /// Frames whose model outputs held NaN or ±∞ (reported with no hands).
    non_finite: std::sync::atomic::AtomicU64,
}

impl NetworkDetector {
    /// A detector from a loaded model.
    pub fn new(model: NetworkModel, cfg: DecodeConfig, roi_margin: f32) -> Self {
        NetworkDetector {
            model,
            cfg,
            roi_margin,
            non_finite: Default::default(),
        }
    }

    /// Frames so far whose model outputs were not all finite: [`Self::detect`] found no hands in
    /// them rather than decode NaN into masks and correspondences.
    pub fn non_finite_frames(&self) -> u64 {
        self.non_finite.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// The same detector running inference on `threads` threads ([`NetworkModel::with_threads`]).
    pub fn with_threads(mut self, threads: usize) -> Result<Self, ModelError> {
        self.model = self.model.with_threads(threads)?;
        Ok(self)
    }

    /// At most this many hands per frame.
    pub fn max_hands(&self) -> usize {
        self.cfg.max_hands
    }

    /// Threads inference runs on.
    pub fn threads(&self) -> usize {
        self.model.threads()
    }

    /// Loads `path` for `width × height` input (see [`NetworkModel::load`]).
    pub fn load(
        path: &std::path::Path,
        width: usize,
        height: usize,
        cfg: DecodeConfig,
        roi_margin: f32,
    ) -> Result<Self, ModelError> {
        Ok(Self::new(
            NetworkModel::load(path, width, height)?,
            cfg,
            roi_margin,
        ))
    }

    /// The shipped model ([`SHIPPED_MODEL`]) at [`DEFAULT_INPUT_SIZE`]; `None` when this build has
    /// none.
    pub fn shipped(cfg: DecodeConfig, roi_margin: f32) -> Option<Result<Self, NetworkError>> {
        let bytes = SHIPPED_MODEL?;
        let load = || -> Result<Self, NetworkError> {
            let (w, h) = parse_input_size(DEFAULT_INPUT_SIZE)?;
            Ok(Self::new(
                NetworkModel::from_bytes(SHIPPED_MODEL_NAME, bytes, w, h)?,
                cfg,
                roi_margin,
            ))
        };
        Some(load())
    }

    /// The region fed to the network: the full frame without previous hands, else their boxes'
    /// union grown by `roi_margin` of the largest box's longer side, widened to the input's
    /// aspect ratio and to at least the input's size, clipped to the frame.
    pub fn roi(&self, frame_width: u32, frame_height: u32, previous: Option<&Hands>) -> Roi {
        let (iw, ih) = self.model.input_size();
        roi_for(
            frame_width,
            frame_height,
            previous,
            self.roi_margin,
            (iw as u32, ih as u32),
        )
    }

    /// Whether the model takes depth (the RGB-D contract).
    pub fn takes_depth(&self) -> bool {
        self.model.takes_depth()
    }

    /// Detects the hands in `color` (with its registered `depth` in mm, which only an RGB-D model
    /// reads), cropping to the ROI of `previous`. Returns the hands (full-frame coordinates, left
    /// first) and the region that was used.
    pub fn detect(
        &self,
        color: &Image<[u8; 3]>,
        depth: &Image<u16>,
        previous: Option<&Hands>,
    ) -> Result<(Vec<DetectedHand>, Roi), NetworkError> {
        let (fw, fh) = color.size();
        let roi = self.roi(fw, fh, previous);
        let Some(out) = self.infer(color, depth, &roi)? else {
            return Ok((Vec::new(), roi));
        };
        let (instances, corr) = match &out {
            RawOutputs::Dense {
                logits,
                correspondence,
            } => {
                // Depth and the previous frame's sides tell a hand behind the other from a patch.
                let z = (depth.size() == color.size())
                    .then(|| sample_depth_m(depth, &roi, logits.width, logits.height));
                let had = |side| previous.is_some_and(|p| p.hands.iter().any(|h| h.side == side));
                let cues = decode::DenseCues {
                    depth: z.as_deref(),
                    tracked: [had(Side::Left), had(Side::Right)],
                };
                (decode::decode_dense(logits, &cues, &self.cfg), correspondence)
            }
            RawOutputs::Yolact { raw, correspondence } => {
                (decode::decode_yolact(raw, &self.cfg), correspondence)
            }
        };
        let hands: Vec<DetectedHand> = instances
            .iter()
            .filter_map(|i| decode::to_detected(i, corr, &roi, fw, fh))
            .collect();
        Ok((hands, roi))
    }

    /// The model's outputs on `roi` of the frame; `None` when they are not all finite (counted:
    /// no hand is better than a NaN hand).
    fn infer(
        &self,
        color: &Image<[u8; 3]>,
        depth: &Image<u16>,
        roi: &Roi,
    ) -> Result<Option<RawOutputs>, NetworkError> {
        let (fw, fh) = color.size();
        let (iw, ih) = self.model.input_size();
        let input = crop_resize(color, roi, iw, ih);
        let plane = if self.model.takes_depth() {
            if depth.size() != color.size() {
                return Err(NetworkError::DepthNotRegistered {
                    depth_width: depth.width(),
                    depth_height: depth.height(),
                    color_width: fw,
                    color_height: fh,
                });
            }
            Some(depth_plane(depth, roi, iw, ih))
        } else {
            None
        };
        let out = self.model.run(&input, plane.as_deref())?;
        if !out.is_finite() {
            self.non_finite.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            return Ok(None);
        }
        Ok(Some(out))
    }

    /// The hands `guides` found (a landmark model's, with side, box and landmarks), given their
    /// mask and F by the network: it runs on the crop around the guides' boxes; each hand's mask
    /// is the network's probability of "hand" inside its box ([`decode::decode_guided`]; the
    /// yolact layout: the instance overlapping the box most), cut at the wrist (beyond it lies
    /// the forearm); side, score and landmarks stay the guide's. A guide the network gives no
    /// pixel passes on as it came.
    pub fn detect_guided(
        &self,
        color: &Image<[u8; 3]>,
        depth: &Image<u16>,
        guides: &Hands,
    ) -> Result<(Vec<DetectedHand>, Roi), NetworkError> {
        let (fw, fh) = color.size();
        let roi = self.roi(fw, fh, Some(guides));
        if guides.hands.is_empty() {
            return Ok((Vec::new(), roi));
        }
        let Some(out) = self.infer(color, depth, &roi)? else {
            return Ok((guides.hands.clone(), roi));
        };
        let unit = |b: &BBox| {
            [
                (b.x0 as f32 - roi.x0) / roi.width,
                (b.y0 as f32 - roi.y0) / roi.height,
                (b.x1 as f32 - roi.x0) / roi.width,
                (b.y1 as f32 - roi.y0) / roi.height,
            ]
        };
        let mut gs: Vec<decode::Guide> = guides
            .hands
            .iter()
            .map(|h| decode::Guide {
                side: h.side,
                score: h.score,
                bbox: unit(&h.bbox),
            })
            .collect();
        let (instances, corr): (Vec<Option<decode::Instance>>, _) = match &out {
            RawOutputs::Dense {
                logits,
                correspondence,
            } => {
                if self.cfg.guided_sides == GuidedSides::Fused {
                    let shares = decode::left_shares(logits, &gs);
                    decode::fuse_sides(&mut gs, &shares);
                }
                (
                    decode::decode_guided(logits, &gs).into_iter().map(Some).collect(),
                    correspondence,
                )
            }
            RawOutputs::Yolact { raw, correspondence } => {
                let found = decode::decode_yolact(raw, &self.cfg);
                let per_guide = gs
                    .iter()
                    .map(|g| {
                        found
                            .iter()
                            .map(|i| (decode::iou(&i.bbox, &g.bbox), i))
                            .filter(|(o, _)| *o > 0.0)
                            .max_by(|a, b| a.0.total_cmp(&b.0))
                            .map(|(_, i)| decode::Instance {
                                side: g.side,
                                score: g.score,
                                bbox: g.bbox,
                                mask: i.mask.clone(),
                            })
                    })
                    .collect();
                (per_guide, correspondence)
            }
        };
        let hands = guides
            .hands
            .iter()
            .zip(&instances)
            .map(|(guide, inst)| {
                let Some(mut hand) = inst
                    .as_ref()
                    .and_then(|i| decode::to_detected(i, corr, &roi, fw, fh))
                else {
                    return guide.clone();
                };
                if let Some(l) = &guide.landmarks {
                    cut_at_wrist(&mut hand, l);
                }
                hand.landmarks = guide.landmarks;
                hand
            })
            .collect();
        Ok((hands, roi))
    }
}

/// Clears the mask and F of `hand` beyond its wrist (the forearm's side of the wrist line).
fn cut_at_wrist(hand: &mut DetectedHand, landmarks: &sharpy_messages::Landmarks2d) {
    let b = hand.bbox;
    for y in 0..b.height() {
        for x in 0..b.width() {
            let (fx, fy) = ((b.x0 + x) as f32 + 0.5, (b.y0 + y) as f32 + 0.5);
            if !landmarks.on_hand_side(fx, fy) {
                hand.mask.set(x, y, 0);
                hand.correspondence.set(x, y, [0.0; 3]);
            }
        }
    }
}

/// Where a detector's calibration comes from (the `network` node's `calibration` parameter; the
/// module docs of [`crate::calibration`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CalibrationSource {
    /// Uncalibrated (`none`).
    None,
    /// The shipped model's calibration, [`SHIPPED_CALIBRATION`] (uncalibrated in a build without
    /// one).
    Shipped,
    /// `NAME.calibration.json` beside the model `NAME.onnx` ([`Calibration::beside`]), when that
    /// file exists; uncalibrated otherwise.
    Beside(PathBuf),
    /// This file, which must exist.
    File(PathBuf),
}

/// The identity of the model `name` with bytes `bytes` (its CRC-32) and its calibration from
/// `source`, checked against the model's bytes: a calibration of another model is refused.
pub fn detector_info(
    source: &CalibrationSource,
    name: &str,
    bytes: &[u8],
) -> Result<DetectorInfo, CalibrationError> {
    let crc = crc32fast::hash(bytes);
    let found = match source {
        CalibrationSource::None => None,
        CalibrationSource::Shipped => SHIPPED_CALIBRATION
            .map(|text| {
                Calibration::parse("models/detector.calibration.json", text)
                    .map(|c| ("the shipped calibration".to_string(), c))
            })
            .transpose()?,
        CalibrationSource::Beside(model) => {
            let beside = Calibration::beside(model);
            beside
                .is_file()
                .then(|| Calibration::load(&beside).map(|c| (beside.display().to_string(), c)))
                .transpose()?
        }
        CalibrationSource::File(path) => Some((path.display().to_string(), Calibration::load(path)?)),
    };
    if let Some((file, c)) = &found {
        c.check_model(file, name, crc)?;
    }
    Ok(DetectorInfo {
        model: name.to_string(),
        model_crc32: crc,
        calibration: found.map(|(_, c)| Calibrated2d {
            eps_2d: c.eps_2d,
            tau_2d: c.measurement.tau_2d,
        }),
    })
}

/// The learned detector frame to frame, as the `network` node runs it on its own: each frame on
/// the tracking crop around the previous frame's hands; while the crop holds fewer than
/// `max_hands` hands, every `search_every` frames the whole frame as well, for a hand the crop
/// cannot see; the sides settled by a [`SideMemory`] when it keeps sides.
#[derive(Debug)]
pub struct NetworkTracker {
    detector: NetworkDetector,
    /// `keep_sides`: the side belief of the hands of the previous frame.
    sides: Option<SideMemory>,
    /// `search_every` (0 = never).
    search_every: u64,
    /// Frames since the network last saw the whole frame.
    since_full_frame: u64,
    /// Whole-frame searches run beside the crop.
    searches: u64,
}

impl NetworkTracker {
    /// `detector` run frame to frame, keeping the hands' sides when `keep_sides`, searching the
    /// whole frame every `search_every` frames (0 = never) while hands are missing.
    pub fn new(detector: NetworkDetector, keep_sides: bool, search_every: u64) -> Self {
        NetworkTracker {
            detector,
            sides: keep_sides.then(SideMemory::new),
            search_every,
            since_full_frame: 0,
            searches: 0,
        }
    }

    /// The detector it runs.
    pub fn detector(&self) -> &NetworkDetector {
        &self.detector
    }

    /// Whole-frame searches run so far beside the crop.
    pub fn searches(&self) -> u64 {
        self.searches
    }

    /// The hands of the frame `color` (with its registered `depth` in mm) on the crop around
    /// `previous`, the previous frame's hands, with a whole-frame search now and then, their sides
    /// kept by the side memory; and whether the network saw a crop rather than the whole frame.
    pub fn detect(
        &mut self,
        color: &Image<[u8; 3]>,
        depth: &Image<u16>,
        previous: Option<&Hands>,
    ) -> Result<(Vec<DetectedHand>, bool), NetworkError> {
        let (mut hands, roi) = self.detector.detect(color, depth, previous)?;
        let cropped = roi.is_crop_of(color.width(), color.height());
        self.since_full_frame = if cropped { self.since_full_frame + 1 } else { 0 };
        // The crop only sees where hands were: a hand entering the view, or lost outside the
        // crop, is found by looking at the whole frame now and then.
        if self.search_every > 0
            && self.since_full_frame >= self.search_every
            && hands.len() < self.detector.max_hands()
        {
            self.since_full_frame = 0;
            self.searches += 1;
            let (found, _) = self.detector.detect(color, depth, None)?;
            let new: Vec<DetectedHand> = found
                .into_iter()
                .filter(|f| {
                    hands
                        .iter()
                        .all(|h| h.side != f.side && f.bbox.share_inside(&h.bbox) < SEARCH_MAX_SHARE_INSIDE)
                })
                .collect();
            hands.extend(new);
            hands.sort_by_key(|h| h.side);
            hands.truncate(self.detector.max_hands());
        }
        if let Some(sides) = &mut self.sides {
            sides.apply(&mut hands);
        }
        Ok((hands, cropped))
    }
}
