//! The `folder` source: RGB-D frames from an H2O-style recording folder (`rgb/`, `depth/`,
//! `cam_intrinsics.txt`, optional `hand_pose/` ground truth), read one frame per call.

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_io::H2oFolder;
use sharpy_messages::Frame;
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, OutputSpec, Outputs,
    Params,
};

/// Registers the `folder` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `folder` node kind: ports and parameters.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "folder",
        "RGB-D frames from an H2O-layout folder (rgb/, depth/ 16-bit mm, cam_intrinsics.txt, optional hand_pose/)",
        |ctx, params| Ok(Box::new(FolderSource::build(ctx, params)?)),
    )
    .output(OutputSpec::of::<Frame>(
        "frame",
        "colour, depth (mm), intrinsics; ground-truth keypoints when hand_pose/ has the frame",
    ))
    .params(FolderConfig::specs())
}

sharpy_runtime::node_config! {
    /// The `folder` node's parameters.
    pub struct FolderConfig {
        /// the recording folder
        path: String = String::new() => required_path(),
        /// first frame number (file name) to read
        start: usize = 0 => count(0, i64::MAX, "frame number"),
        /// stop before this frame number; -1 reads to the end
        stop: i64 = -1 => int(-1, i64::MAX, "frame number"),
        /// read every step-th of the selected frames
        step: usize = 1 => count(1, 1_000_000, "frames"),
    }
}

/// Reads the selected frames of one folder in order.
pub struct FolderSource {
    folder: H2oFolder,
    numbers: Vec<u64>,
}

impl FolderSource {
    /// Opens the folder (intrinsics and frame list are checked here, before the run starts).
    pub fn build(ctx: &BuildContext, params: &Params) -> Result<Self, BuildError> {
        let c = FolderConfig::from_params(params)?;
        let path = ctx.resolve_path(&c.path);
        let folder = H2oFolder::open(&path).map_err(|e| BuildError::param("path", e.to_string()))?;
        let start = c.start as u64;
        let stop = (c.stop >= 0).then_some(c.stop as u64);
        let numbers = folder.select(start, stop, c.step);
        if numbers.is_empty() {
            return Err(BuildError::param(
                "start",
                format!(
                    "no frames of {} in the selection (frames {}..={} exist)",
                    path.display(),
                    folder.numbers().first().copied().unwrap_or(0),
                    folder.numbers().last().copied().unwrap_or(0)
                ),
            ));
        }
        Ok(Self { folder, numbers })
    }
}

impl Node for FolderSource {
    fn process(&mut self, ctx: &FrameContext, _: &Inputs, outputs: &mut Outputs) -> Result<Flow, NodeError> {
        let Some(&number) = usize::try_from(ctx.frame).ok().and_then(|i| self.numbers.get(i)) else {
            return Ok(Flow::EndOfStream);
        };
        // The two PNGs decode on two threads while a pool worker idles (a core no node uses).
        let f = self
            .folder
            .read_with(number, ctx.idle_workers() > 0)
            .map_err(|e| NodeError::new(e.to_string()))?;
        outputs.put(
            "frame",
            Frame {
                index: ctx.frame,
                timestamp_ns: f.timestamp_ns,
                intrinsics: self.folder.intrinsics(),
                color: f.color,
                depth: f.depth,
                ground_truth: f.ground_truth,
            },
        )?;
        Ok(Flow::Continue)
    }

    fn expected_frames(&self) -> Option<u64> {
        Some(self.numbers.len() as u64)
    }
}
