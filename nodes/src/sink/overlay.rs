//! The `overlay` sink: one PNG per frame with the hand mesh drawn semi-transparently over the
//! colour image, segments coloured by the uncertainty verdict, plus the 21 keypoints and bones.
//!
//! Before tracking exists (no `states` input) it draws the ground-truth hand, so a synthetic
//! sequence can be inspected on its own; ground truth is tinted green to tell it apart.

use sharpy_geometry::{Colors, Image, Intrinsics, RasterOptions, Rasterizer, ShadeOptions};
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_hand::correspondence::CorrespondenceError;
use sharpy_hand::segments::label_color;
use sharpy_hand::skinning::SkinError;
use sharpy_hand::{CorrespondenceSpace, HandModel, ManoParams, NUM_KEYPOINTS, PerSide, Side, Skinner};
use sharpy_messages::{Frame, HandStates, HandUncertainty, Uncertainties};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use std::path::PathBuf;

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const STATES: Port<HandStates> = Port::new("states");
const UNCERTAINTY: Port<Uncertainties> = Port::new("uncertainty");

/// Registers the `overlay` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `overlay` node kind: ports and parameters.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "overlay",
        "PNG per frame: hand mesh over the colour image (grey = unobserved, red = error-prone), keypoints, bones",
        |ctx, params| Ok(Box::new(Overlay::build(ctx, params)?)),
    )
    .input(FRAME.required("the frame to draw on"))
    .input(STATES.optional("tracked hands (camera-frame mesh); without it the ground truth is drawn"))
    .input(UNCERTAINTY.optional("per-segment verdicts that colour the mesh"))
    .params(OverlayConfig::specs())
    .param(crate::model::model_param())
}

sharpy_runtime::node_config! {
    /// The `overlay` node's parameters (and the shared `model`).
    pub struct OverlayConfig {
        /// write every N-th frame
        every: usize = 1 => count(1, 1_000_000, "frames"),
        /// sub-folder of the output folder for the PNGs
        prefix: String = "overlay".to_string() => text(),
        /// opacity of the mesh over the image
        opacity: f64 = 0.55 => float(0.0, 1.0, ""),
    }
}

/// Skin-ish colour of a trusted segment (linear 0–1).
const SKIN: [f32; 3] = [0.95, 0.75, 0.6];
/// Tint of the ground-truth hand.
const TRUTH: [f32; 3] = [0.55, 0.95, 0.55];
/// Unobserved segments.
const GREY: [f32; 3] = [0.55, 0.55, 0.55];
/// Error-prone segments.
const RED: [f32; 3] = [1.0, 0.15, 0.1];

/// Why a hand model cannot be drawn.
#[derive(Debug, thiserror::Error)]
enum SideModelError {
    /// Its segment labels cannot be derived.
    #[error(transparent)]
    Correspondence(#[from] CorrespondenceError),
    /// Its arrays do not fit together for skinning.
    #[error(transparent)]
    Skin(#[from] SkinError),
}

/// Faces, labels and skinner of one side's model.
struct SideModel {
    faces: Vec<[u32; 3]>,
    /// Segment label of each triangle (its first vertex's).
    tri_labels: Vec<u8>,
    skinner: Skinner,
}

impl SideModel {
    fn new(model: HandModel) -> Result<Self, SideModelError> {
        let space = CorrespondenceSpace::new(&model)?;
        let labels = space.vertex_labels();
        let tri_labels = model
            .faces
            .iter()
            .map(|f| labels.get(f[0] as usize).copied().unwrap_or(0))
            .collect();
        let skinner = Skinner::new(&model)?;
        Ok(SideModel {
            faces: model.faces,
            tri_labels,
            skinner,
        })
    }
}

/// One hand to draw.
struct DrawHand<'a> {
    side: Side,
    vertices: Vec<[f32; 3]>,
    keypoints: [[f64; 3]; NUM_KEYPOINTS],
    base: [f32; 3],
    verdict: Option<&'a HandUncertainty>,
}

/// The overlay sink.
pub struct Overlay {
    dir: PathBuf,
    every: u64,
    opacity: f32,
    /// Both hand models (see `crate::model::load_models`), prepared at build: allocated at
    /// start, not when a side first appears.
    models: PerSide<SideModel>,
    raster: Rasterizer,
    written: u64,
    /// Frames without pixels, not drawn.
    blank: u64,
}

impl Overlay {
    /// Builds the sink; the folder is `<out>/<prefix>`.
    pub fn build(ctx: &BuildContext, params: &Params) -> Result<Self, BuildError> {
        let c = OverlayConfig::from_params(params)?;
        let prefix = c.prefix.as_str();
        if prefix.contains("..") {
            return Err(BuildError::param(
                "prefix",
                "must stay inside the output folder (no `..`)",
            ));
        }
        let loaded = crate::model::load_models(ctx, params.str("model")?)?;
        let models = PerSide::try_from_fn(|side| {
            SideModel::new(loaded[side].clone())
                .map_err(|e| BuildError::param_context("model", "hand model", e))
        })?;
        Ok(Overlay {
            models,
            dir: ctx.out_path(prefix),
            every: c.every.max(1) as u64,
            opacity: c.opacity as f32,
            raster: Rasterizer::new(RasterOptions::default()),
            written: 0,
            blank: 0,
        })
    }

    /// PNGs written so far.
    pub fn written(&self) -> u64 {
        self.written
    }
}

impl Node for Overlay {
    fn start(&mut self) -> Result<(), NodeError> {
        std::fs::create_dir_all(&self.dir)
            .map_err(|e| NodeError::with_context(format_args!("cannot create {}", self.dir.display()), e))
    }

    fn process(&mut self, ctx: &FrameContext, inputs: &Inputs, _: &mut Outputs) -> Result<Flow, NodeError> {
        if !ctx.frame.is_multiple_of(self.every) {
            return Ok(Flow::Continue);
        }
        let frame = inputs.require(FRAME)?;
        if frame.color.is_empty() {
            // A frame without pixels (one lost on the way from a remote camera): nothing to draw.
            self.blank += 1;
            return Ok(Flow::Continue);
        }
        let states = inputs.get(STATES)?;
        let verdicts = inputs.get(UNCERTAINTY)?;
        let mut hands = Vec::new();
        if let Some(states) = states {
            for (k, h) in states.hands.iter().enumerate() {
                let verdict = verdicts.and_then(|u| {
                    u.hands
                        .get(k)
                        .filter(|v| v.side == h.side)
                        .or_else(|| u.hands.iter().find(|v| v.side == h.side))
                });
                hands.push(DrawHand {
                    side: h.side,
                    vertices: h.vertices.clone(),
                    keypoints: h.keypoints,
                    base: SKIN,
                    verdict,
                });
            }
        } else if let Some(gt) = &frame.ground_truth {
            for h in &gt.hands {
                // Keypoint annotations without a pose draw as keypoints alone.
                let vertices = match &h.pose {
                    Some(pose) => {
                        let params = ManoParams::from_slices(&pose.pose_axis_angle, &pose.betas, &pose.trans)
                            .map_err(|e| {
                                NodeError::with_context(
                                    format_args!("ground truth of frame {}", frame.index),
                                    e,
                                )
                            })?;
                        let skinner = &self.models[h.side].skinner;
                        let mut out = skinner.output();
                        skinner.forward(&params, &mut out);
                        out.vertices.iter().map(|v| v.map(|c| c as f32)).collect()
                    }
                    None => Vec::new(),
                };
                hands.push(DrawHand {
                    side: h.side,
                    vertices,
                    keypoints: h.keypoints,
                    base: TRUTH,
                    verdict: None,
                });
            }
        }
        let image = self.draw(frame, &hands)?;
        let path = self.dir.join(format!("{:06}.png", frame.index));
        sharpy_io::png::write_rgb8(&path, &image).map_err(NodeError::from_error)?;
        self.written += 1;
        Ok(Flow::Continue)
    }

    fn summary(&self) -> Option<String> {
        let blank = if self.blank > 0 {
            format!(" ({} frames without pixels skipped)", self.blank)
        } else {
            String::new()
        };
        Some(format!(
            "overlay: {} PNGs in {}{blank}",
            self.written,
            self.dir.display()
        ))
    }
}

impl Overlay {
    /// The frame's colour image with the hands drawn over it.
    fn draw(&mut self, frame: &Frame, hands: &[DrawHand<'_>]) -> Result<Image<[u8; 3]>, NodeError> {
        let mut image = frame.color.clone();
        let intr = frame.intrinsics;
        let (mut verts, mut tris, mut colors) = (Vec::new(), Vec::new(), Vec::new());
        for hand in hands.iter().filter(|h| !h.vertices.is_empty()) {
            // A hand without a mesh (keypoint annotations) gets its skeleton only.
            let model = &self.models[hand.side];
            if hand.vertices.len() != model.skinner.num_vertices() {
                return Err(NodeError::new(format!(
                    "{} hand has {} vertices but the model has {}",
                    hand.side.name(),
                    hand.vertices.len(),
                    model.skinner.num_vertices()
                )));
            }
            let base = verts.len() as u32;
            for (f, &label) in model.faces.iter().zip(&model.tri_labels) {
                tris.push(f.map(|i| i + base));
                colors.push(segment_color(hand, label));
            }
            verts.extend_from_slice(&hand.vertices);
        }
        if !tris.is_empty() && image.size() == (intr.width, intr.height) {
            let vis = self
                .raster
                .render(&verts, &tris, &intr)
                .map_err(NodeError::from_error)?;
            let opts = ShadeOptions {
                opacity: self.opacity,
                ..ShadeOptions::default()
            };
            vis.shade_into(Colors::PerTriangle(&colors), &opts, &mut image)
                .map_err(NodeError::from_error)?;
        }
        for hand in hands {
            draw_skeleton(&mut image, &intr, hand);
        }
        Ok(image)
    }
}

fn segment_color(hand: &DrawHand<'_>, label: u8) -> [f32; 3] {
    match hand.verdict.and_then(|v| v.segments.get(label as usize)) {
        Some(s) if s.error_2d || s.error_3d => RED,
        Some(s) if s.unobserved => GREY,
        _ => hand.base,
    }
}

fn draw_skeleton(image: &mut Image<[u8; 3]>, intr: &Intrinsics, hand: &DrawHand<'_>) {
    let px: Vec<Option<[f64; 2]>> = hand.keypoints.iter().map(|&k| intr.project(k)).collect();
    for (parent, k) in sharpy_core::keypoints::bones() {
        if let (Some(a), Some(b)) = (px[parent], px[k]) {
            draw_line(image, a, b, [255, 255, 255]);
        }
    }
    for (k, p) in px.iter().enumerate() {
        let Some(p) = p else { continue };
        let finger = if k == 0 { 2 } else { (k - 1) / 4 };
        let uncertain = hand
            .verdict
            .and_then(|v| v.uncertain_keypoints.get(k).copied())
            .unwrap_or(false);
        let color = if uncertain {
            [255, 30, 30]
        } else {
            label_color((4 * finger + 3) as u8)
        };
        draw_dot(image, *p, 2, color);
    }
}

/// A line by DDA, clipped to the image; endpoints in pixel coordinates.
fn draw_line(image: &mut Image<[u8; 3]>, a: [f64; 2], b: [f64; 2], color: [u8; 3]) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let steps = dx.abs().max(dy.abs()).ceil().min(10_000.0) as usize;
    for i in 0..=steps {
        let t = if steps == 0 { 0.0 } else { i as f64 / steps as f64 };
        let (x, y) = ((a[0] + t * dx).round(), (a[1] + t * dy).round());
        if x >= 0.0 && y >= 0.0 {
            image.set(x as u32, y as u32, color);
        }
    }
}

/// A filled disc of radius `r` px with a dark rim.
fn draw_dot(image: &mut Image<[u8; 3]>, c: [f64; 2], r: i64, color: [u8; 3]) {
    let (cx, cy) = (c[0].round() as i64, c[1].round() as i64);
    for y in cy - r - 1..=cy + r + 1 {
        for x in cx - r - 1..=cx + r + 1 {
            let d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
            if x < 0 || y < 0 || d2 > (r + 1) * (r + 1) {
                continue;
            }
            let col = if d2 <= r * r { color } else { [20, 20, 20] };
            image.set(x as u32, y as u32, col);
        }
    }
}
