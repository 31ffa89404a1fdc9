//! The `quality` sink: for recordings without ground truth, whether each fit explains what the
//! camera saw and whether the track holds together (`sharpy_tracking::quality` defines the figures).

use serde::Serialize;
use sharpy_geometry::{RasterOptions, Rasterizer};
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_hand::{PerSide, Side};
use sharpy_messages::{FitQualities, Frame, HandStates, Matches, TrackStatus};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use sharpy_tracking::quality::{
    HandFrameQuality, MaskInImage, QualityReport, QualitySummary, hand_frame_quality,
};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const MATCHES: Port<Matches> = Port::new("matches");
const STATES: Port<HandStates> = Port::new("states");
const SURFACE: Port<FitQualities> = Port::new("surface");

/// Registers the `quality` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `quality` node kind: ports and parameters.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "quality",
        "Fit quality without ground truth: depth residual, silhouette agreement, bone-length spread, jitter, lost share",
        |ctx, params| Ok(Box::new(QualitySink::build(ctx, params)?)),
    )
    .input(FRAME.required("the frame (depth and intrinsics)"))
    .input(STATES.required("fitted hands (camera-frame mesh)"))
    .input(MATCHES.optional(
        "the detector's hand masks; unconnected = each fit's own pixels (no silhouette figures)",
    ))
    .input(SURFACE.optional(
        "refine's own measure of each fit against the same masks, taken as it is; a side it lacks is rendered here",
    ))
    .params(QualityConfig::specs())
    .param(crate::model::model_param())
}

sharpy_runtime::node_config! {
    /// The `quality` node's parameters (and the shared `model`).
    pub struct QualityConfig {
        /// per-frame figures, one JSON row per frame, relative to the run's output folder
        file: String = "quality.jsonl".to_string() => path(),
        /// the recording's figures, written at the end, relative to the run's output folder
        summary_file: String = "quality.json".to_string() => path(),
    }
}

/// One hand's row in the per-frame file.
#[derive(Serialize)]
struct HandRow {
    side: Side,
    status: TrackStatus,
    #[serde(flatten)]
    quality: Option<HandFrameQuality>,
}

#[derive(Serialize)]
struct FrameRow {
    frame: u64,
    hands: Vec<HandRow>,
}

/// Writes the quality figures.
pub struct QualitySink {
    path: PathBuf,
    summary_path: PathBuf,
    writer: Option<BufWriter<File>>,
    faces: PerSide<Vec<[u32; 3]>>,
    vertex_counts: PerSide<usize>,
    raster: Rasterizer,
    report: QualityReport,
}

impl QualitySink {
    /// Loads the hand model's faces; the files are created in `start`.
    pub fn build(ctx: &BuildContext, params: &Params) -> Result<Self, BuildError> {
        let c = QualityConfig::from_params(params)?;
        let models = crate::model::load_models(ctx, params.str("model")?)?;
        Ok(Self {
            path: ctx.out_path(&c.file),
            summary_path: ctx.out_path(&c.summary_file),
            writer: None,
            vertex_counts: PerSide::from_fn(|s| models[s].v_template.len()),
            faces: models.map(|m| m.faces),
            raster: Rasterizer::new(RasterOptions::default()),
            report: QualityReport::default(),
        })
    }

    /// The recording's figures so far.
    pub fn report(&self) -> QualitySummary {
        self.report.summary()
    }
}

impl Node for QualitySink {
    fn start(&mut self) -> Result<(), NodeError> {
        let file = File::create(&self.path).map_err(|e| NodeError::with_context(self.path.display(), e))?;
        self.writer = Some(BufWriter::new(file));
        Ok(())
    }

    fn process(&mut self, _: &FrameContext, inputs: &Inputs, _: &mut Outputs) -> Result<Flow, NodeError> {
        let frame = inputs.require(FRAME)?;
        let states = inputs.require(STATES)?;
        let matches = inputs.get(MATCHES)?;
        // Refine measured its fits against the detector's masks: the same figures, when this sink
        // reads those masks too.
        let measured = inputs.get(SURFACE)?.filter(|_| matches.is_some());
        let intr = frame.intrinsics;
        let fits_frame = frame.depth.size() == (intr.width, intr.height);
        let mut row = FrameRow {
            frame: frame.index,
            hands: Vec::new(),
        };
        // Refine measures one fit per side: a side with two states renders its own.
        let one_per_side = PerSide::from_fn(|s| states.hands.iter().filter(|h| h.side == s).count() == 1);
        for h in &states.hands {
            let lost = h.status == TrackStatus::Lost;
            // A hand without its mesh (or a mesh of another model) cannot be rendered: only its
            // keypoints count.
            let quality = if let Some(q) = measured
                .filter(|_| one_per_side[h.side])
                .and_then(|m| m.hands[h.side])
            {
                Some(q)
            } else if fits_frame && h.vertices.len() == self.vertex_counts[h.side] {
                let mask = matches
                    .and_then(|m| m.hands.iter().find(|hm| hm.labelled.detection.side == h.side))
                    .map(|hm| MaskInImage {
                        mask: &hm.labelled.detection.mask,
                        origin: [hm.labelled.detection.bbox.x0, hm.labelled.detection.bbox.y0],
                    });
                let fit = self
                    .raster
                    .render(&h.vertices, &self.faces[h.side], &intr)
                    .map_err(|e| {
                        NodeError::with_context(format_args!("rendering the {} hand", h.side.name()), e)
                    })?;
                Some(hand_frame_quality(fit, &frame.depth, mask))
            } else {
                None
            };
            self.report
                .add(frame.index, h.side, &h.keypoints, lost, quality.as_ref());
            row.hands.push(HandRow {
                side: h.side,
                status: h.status,
                quality,
            });
        }
        let w = self.writer.as_mut().ok_or("quality file was not opened")?;
        let io = |e: std::io::Error| NodeError::with_context(self.path.display(), e);
        serde_json::to_writer(&mut *w, &row).map_err(|e| NodeError::with_context(self.path.display(), e))?;
        w.write_all(b"\n").map_err(io)?;
        w.flush().map_err(io)?;
        Ok(Flow::Continue)
    }

    fn finish(&mut self) -> Result<(), NodeError> {
        if let Some(w) = self.writer.as_mut() {
            w.flush()
                .map_err(|e| NodeError::with_context(self.path.display(), e))?;
        }
        let json = serde_json::to_string_pretty(&self.report.summary())
            .map_err(|e| NodeError::with_context("quality summary", e))?;
        std::fs::write(&self.summary_path, json + "\n")
            .map_err(|e| NodeError::with_context(self.summary_path.display(), e))
    }

    fn summary(&self) -> Option<String> {
        let s = self.report.summary();
        let mm = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1} mm"));
        let pct = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.0} %", 100.0 * v));
        let mut out = String::from("quality (median over fits not lost):");
        for side in Side::BOTH {
            let t = &s.sides[side];
            if t.fits == 0 {
                continue;
            }
            out += &format!(
                "\n  {:<5} {} fits, {} lost; depth residual {} (bias {}); fit covers mask {}, mask covers fit {}; bone spread ≤ {}; jitter {} per frame² (p95 {})",
                side.name(),
                t.fits,
                pct(t.lost_share),
                mm(t.depth_residual_mm),
                mm(t.depth_bias_mm),
                pct(t.fit_covers_mask),
                pct(t.mask_covers_fit),
                mm(t.bone_std_max_mm),
                mm(t.jitter_median_mm),
                mm(t.jitter_p95_mm),
            );
        }
        if let Some(d) = s.left_right_bone_diff_max_mm {
            out += &format!("\n  left and right bone lengths differ by ≤ {d:.1} mm");
        }
        out += &format!(
            "\n  per frame: {}, summary: {}",
            self.path.display(),
            self.summary_path.display()
        );
        Some(out)
    }
}
