//! `sharpy synth export`: writes synthetic frames as a training set for the learned detector —
//! colour, hand mask, correspondence image F and depth as PNGs, and a `manifest.json` describing
//! every frame (files, intrinsics, hands with side, box, 3D and 2D keypoints).
//!
//! File formats: `color/N.png` RGB8; `mask/N.png` 8-bit, 0 background, 1 left hand, 2 right hand;
//! `correspondence/N.png` RGB16, F·65535 (zero off the hand); `depth/N.png` 16-bit millimetres.

use crate::{Generator, SynthConfig, SynthError};
use serde::Serialize;
use sharpy_geometry::{Image, Intrinsics};
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::correspondence::CorrespondenceError;
use sharpy_hand::{CorrespondenceSpace, Side};
use sharpy_io::png::{write_depth_png, write_png, write_rgb8};
use sharpy_io::{IoError, RigCalibration, write_calibration};
use sharpy_messages::{Frame, GroundTruth};
use std::path::{Path, PathBuf};

/// What to export: a synthetic configuration (the one the `synthetic` source and the CLI build
/// too, with its defaults), where to, and an optional second camera.
#[derive(Clone, Debug)]
pub struct ExportOptions {
    /// Output folder (created).
    pub out: PathBuf,
    /// The frames: sequence (or `randomize`), count, seed, hands, size, scene options, noise.
    /// With `randomize`, every frame also draws its own shape, and a third are blurred.
    pub synth: SynthConfig,
    /// A depth camera of its own beside the colour camera (its colour camera is replaced by the
    /// export's): its ideal depth goes to `depth_camera/N.png` in its units, and the rig, with
    /// the export's camera as the colour camera, to `depth_camera.json` (a `calibration.json`).
    pub depth_camera: Option<RigCalibration>,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions {
            out: PathBuf::from("synth"),
            synth: SynthConfig::default(),
            depth_camera: None,
        }
    }
}

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The generator failed.
    #[error("frame {frame}: {source}")]
    Synth {
        /// The frame.
        frame: u64,
        /// Why.
        #[source]
        source: SynthError,
    },
    /// A frame's image or the depth camera's calibration could not be written.
    #[error(transparent)]
    Io(#[from] IoError),
    /// A folder could not be created.
    #[error("cannot create {}: {source}", path.display())]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// The manifest could not be serialised.
    #[error("manifest: {0}")]
    Manifest(#[source] serde_json::Error),
    /// The manifest could not be written.
    #[error("cannot write {}: {source}", path.display())]
    WriteManifest {
        /// The manifest file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// The built-in hand has no correspondence space (its label bins go in the manifest).
    #[error("correspondence space of the built-in hand: {0}")]
    Correspondence(#[source] CorrespondenceError),
}

/// The manifest written beside the images.
#[derive(Clone, Debug, Serialize)]
pub struct Manifest {
    /// Format version.
    pub version: u32,
    /// Sequence name (or `randomized`).
    pub sequence: String,
    /// Seed.
    pub seed: u64,
    /// Camera viewpoint of randomized frames: `third_person` or `egocentric`.
    pub view: &'static str,
    /// Photographs that textured randomized scenes (0 = procedural textures only).
    pub photos: usize,
    /// Share of two-hand randomized frames with one hand partly in front of the other.
    pub occlusion: f64,
    /// Share of randomized hands in a closing or closed fist.
    pub fists: f64,
    /// Share of third-person randomized hands turned up to 180°.
    pub wide_turns: f64,
    /// Share of randomized hands with fingers bent back.
    pub hyperextension: f64,
    /// Meaning of the mask values.
    pub mask_values: [&'static str; 3],
    /// Scale of the correspondence PNG: F = value / 65535.
    pub correspondence_scale: u32,
    /// Depth PNG unit.
    pub depth_unit: &'static str,
    /// The bins of the segment labels d() of the built-in hand's correspondence space, per side,
    /// so that a trainer can score d(F) without the mesh.
    pub label_bins: PerSideBins,
    /// One entry per frame.
    pub frames: Vec<FrameEntry>,
}

/// [`LabelBins`] of the left and the right hand.
#[derive(Clone, Debug, Serialize)]
pub struct PerSideBins {
    /// Left hand.
    pub left: LabelBins,
    /// Right hand.
    pub right: LabelBins,
}

/// The bins of d() (`CorrespondenceSpace::label_of`): finger = the number of `hue_bounds` ≤ F's
/// hue, segment = the number of that finger's `sat_bounds` ≤ F's saturation.
#[derive(Clone, Debug, Serialize)]
pub struct LabelBins {
    /// Hue boundaries between neighbouring fingers (increasing).
    pub hue_bounds: Vec<f64>,
    /// Per finger: saturation boundaries palm|1, 1|2, 2|3.
    pub sat_bounds: Vec<[f64; 3]>,
}

impl LabelBins {
    fn of(side: Side) -> Result<Self, ExportError> {
        let space = CorrespondenceSpace::new(&builtin_hand(side)).map_err(ExportError::Correspondence)?;
        Ok(LabelBins {
            hue_bounds: space.hue_bounds.to_vec(),
            sat_bounds: space.sat_bounds.to_vec(),
        })
    }
}

/// One frame of the manifest.
#[derive(Clone, Debug, Serialize)]
pub struct FrameEntry {
    /// Frame index.
    pub index: u64,
    /// Colour PNG, relative to the manifest.
    pub color: String,
    /// Mask PNG.
    pub mask: String,
    /// Correspondence PNG.
    pub correspondence: String,
    /// Depth PNG.
    pub depth: String,
    /// Camera.
    pub intrinsics: Intrinsics,
    /// The hands in the frame (left first).
    pub hands: Vec<HandEntry>,
}

/// One hand of a manifest frame.
#[derive(Clone, Debug, Serialize)]
pub struct HandEntry {
    /// `left` or `right`.
    pub side: Side,
    /// Value of this hand in the mask PNG.
    pub mask_value: u8,
    /// Tight box of its visible pixels `[x0, y0, x1, y1]` (end exclusive); `None` if unseen.
    pub bbox: Option<[u32; 4]>,
    /// Visible pixels.
    pub pixels: u32,
    /// 21 keypoints (m, camera frame, manopth order).
    pub keypoints: Vec<[f64; 3]>,
    /// The same projected to pixels (u, v).
    pub keypoints_2d: Vec<[f64; 2]>,
    /// Per segment (20): visible fraction of its vertices.
    pub segment_visible: Vec<f32>,
    /// Shape β.
    pub betas: Vec<f64>,
    /// MANO axis-angle pose (48, flat mean).
    pub pose_axis_angle: Vec<f64>,
    /// Translation (m).
    pub trans: [f64; 3],
}

/// Mask value of a side.
pub fn mask_value(side: Side) -> u8 {
    match side {
        Side::Left => 1,
        Side::Right => 2,
    }
}

/// Runs the export; `progress(done, total)` is called after each frame.
pub fn export(opts: &ExportOptions, progress: &mut dyn FnMut(usize, usize)) -> Result<Manifest, ExportError> {
    let synth = &opts.synth;
    let cfg = SynthConfig {
        random_shape: synth.random_shape || synth.randomize,
        ..synth.clone()
    };
    let mut generator = Generator::new(cfg).map_err(|source| ExportError::Synth { frame: 0, source })?;
    for sub in ["color", "mask", "correspondence", "depth"] {
        let dir = opts.out.join(sub);
        std::fs::create_dir_all(&dir).map_err(|source| ExportError::CreateDir { path: dir, source })?;
    }
    let rig = opts.depth_camera.map(|rig| RigCalibration {
        color: *generator.intrinsics(),
        ..rig
    });
    if let Some(rig) = &rig {
        let dir = opts.out.join("depth_camera");
        std::fs::create_dir_all(&dir).map_err(|source| ExportError::CreateDir { path: dir, source })?;
        write_calibration(&opts.out.join("depth_camera.json"), rig)?;
    }
    let mut frames = Vec::with_capacity(synth.frames);
    for i in 0..synth.frames as u64 {
        let failed = |source| ExportError::Synth { frame: i, source };
        let mut frame = match &rig {
            Some(rig) => {
                let (frame, depth) = generator.frame_with_depth_camera(i, rig).map_err(failed)?;
                let path = opts.out.join(format!("depth_camera/{i:06}.png"));
                write_depth_png(&path, &depth)?;
                frame
            }
            None => generator.frame(i).map_err(failed)?,
        };
        if synth.randomize && i % 3 == 0 {
            // Motion / focus blur on a third of the frames (colour only, as a camera blurs).
            frame.color = box_blur(&frame.color, 1 + (i % 2) as u32);
        }
        frames.push(write_frame(&opts.out, &frame)?);
        progress(i as usize + 1, synth.frames);
    }
    let manifest = Manifest {
        version: 1,
        sequence: if synth.randomize {
            "randomized".into()
        } else {
            synth.sequence.name().into()
        },
        seed: synth.seed,
        view: synth.view.name(),
        photos: synth.photos.0.len(),
        occlusion: synth.occlusion,
        fists: synth.fists,
        wide_turns: synth.wide_turns,
        hyperextension: synth.hyperextension,
        mask_values: ["background", "left", "right"],
        correspondence_scale: 65535,
        depth_unit: "mm",
        label_bins: PerSideBins {
            left: LabelBins::of(Side::Left)?,
            right: LabelBins::of(Side::Right)?,
        },
        frames,
    };
    let path = opts.out.join("manifest.json");
    let text = serde_json::to_string_pretty(&manifest).map_err(ExportError::Manifest)?;
    std::fs::write(&path, text).map_err(|source| ExportError::WriteManifest { path, source })?;
    Ok(manifest)
}

/// Writes one frame's PNGs and returns its manifest entry.
fn write_frame(out: &Path, frame: &Frame) -> Result<FrameEntry, IoError> {
    let name = format!("{:06}.png", frame.index);
    let rel = |sub: &str| format!("{sub}/{name}");
    let empty = GroundTruth::default();
    let gt = frame.ground_truth.as_ref().unwrap_or(&empty);
    let (w, h) = frame.color.size();
    let index = gt.hand_index.clone().unwrap_or_else(|| Image::new(w, h, 0));
    let side_of: Vec<u8> = gt.hands.iter().map(|t| mask_value(t.side)).collect();
    let mask = index.map(|&k| {
        if k == 0 {
            0
        } else {
            side_of.get(k as usize - 1).copied().unwrap_or(0)
        }
    });
    let corr = gt
        .correspondence
        .clone()
        .unwrap_or_else(|| Image::new(w, h, [0.0; 3]));
    write_rgb8(&out.join(rel("color")), &frame.color)?;
    write_png(&out.join(rel("mask")), w, h, mask.data().to_vec(), |w, h, d| {
        image::GrayImage::from_raw(w, h, d)
    })?;
    let f16: Vec<u16> = corr
        .data()
        .iter()
        .flat_map(|c| c.map(|v| (v.clamp(0.0, 1.0) * 65535.0 + 0.5) as u16))
        .collect();
    write_png(&out.join(rel("correspondence")), w, h, f16, |w, h, d| {
        image::ImageBuffer::<image::Rgb<u16>, Vec<u16>>::from_raw(w, h, d)
    })?;
    write_png(
        &out.join(rel("depth")),
        w,
        h,
        frame.depth.data().to_vec(),
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw,
    )?;
    let hands = gt
        .hands
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let (bbox, pixels) = bbox_of(&index, (k + 1) as u8);
            HandEntry {
                side: t.side,
                mask_value: mask_value(t.side),
                bbox,
                pixels,
                keypoints: t.keypoints.to_vec(),
                keypoints_2d: t
                    .keypoints
                    .iter()
                    .map(|&p| frame.intrinsics.project(p).unwrap_or([f64::NAN; 2]))
                    .collect(),
                segment_visible: t.segment_visible.map(|v| v.to_vec()).unwrap_or_default(),
                betas: t.pose.as_ref().map(|p| p.betas.to_vec()).unwrap_or_default(),
                pose_axis_angle: t
                    .pose
                    .as_ref()
                    .map(|p| p.pose_axis_angle.to_vec())
                    .unwrap_or_default(),
                trans: t.pose.as_ref().map(|p| p.trans).unwrap_or_default(),
            }
        })
        .collect();
    Ok(FrameEntry {
        index: frame.index,
        color: rel("color"),
        mask: rel("mask"),
        correspondence: rel("correspondence"),
        depth: rel("depth"),
        intrinsics: frame.intrinsics,
        hands,
    })
}

/// Tight box and pixel count of the pixels equal to `k`.
fn bbox_of(index: &Image<u8>, k: u8) -> (Option<[u32; 4]>, u32) {
    let (mut x0, mut y0, mut x1, mut y1, mut n) = (u32::MAX, u32::MAX, 0, 0, 0u32);
    for (x, y, &v) in index.pixels() {
        if v == k {
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x + 1);
            y1 = y1.max(y + 1);
            n += 1;
        }
    }
    ((n > 0).then_some([x0, y0, x1, y1]), n)
}

/// Separable box blur of radius `r` (clamped at the borders).
fn box_blur(img: &Image<[u8; 3]>, r: u32) -> Image<[u8; 3]> {
    let (w, h) = img.size();
    let pass = |src: &Image<[u8; 3]>, horizontal: bool| {
        Image::from_fn(w, h, |x, y| {
            let mut acc = [0u32; 3];
            let mut n = 0;
            for d in -(r as i64)..=r as i64 {
                let (xx, yy) = if horizontal {
                    ((x as i64 + d).clamp(0, w as i64 - 1) as u32, y)
                } else {
                    (x, (y as i64 + d).clamp(0, h as i64 - 1) as u32)
                };
                if let Some(p) = src.get(xx, yy) {
                    for c in 0..3 {
                        acc[c] += p[c] as u32;
                    }
                    n += 1;
                }
            }
            acc.map(|a| (a / n.max(1)) as u8)
        })
    };
    pass(&pass(img, true), false)
}
