//! The `folder` source: RGB-D frames from an H2O-style recording folder (`rgb/`, `depth/`,
//! `cam_intrinsics.txt`, optional `hand_pose/` ground truth), read one frame per call; other
//! file names through the `color` and `depth` patterns, unregistered depth through a
//! `calibration.json` (`sharpy_io::folder`).

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_io::{FolderLayout, FramePattern, H2oFolder};
use sharpy_messages::Frame;
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params,
};

use super::FRAME;

/// Registers the `folder` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `folder` node kind: ports and parameters.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "folder",
        "RGB-D frames from a recording folder (H2O's rgb/, depth/ 16-bit mm, cam_intrinsics.txt, optional hand_pose/; other file names by pattern, PNG or JPEG colour; depth registered to colour through calibration.json)",
        |ctx, params| Ok(Box::new(FolderSource::build(ctx, params)?)),
    )
    .output(FRAME.output(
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
        /// colour files: a path in the folder with {n} or {n:0W} for the frame number (PNG or JPEG), e.g. color/color_{n:04}.jpeg
        color: String = sharpy_io::folder::H2O_COLOR_PATTERN.to_string() => text(),
        /// depth files (16-bit PNG), likewise, e.g. depth/depth_{n:04}.png
        depth: String = sharpy_io::folder::H2O_DEPTH_PATTERN.to_string() => text(),
    }
}

/// Reads the selected frames of one folder in order.
pub struct FolderSource {
    folder: H2oFolder,
    numbers: Vec<u64>,
    /// The next entry of `numbers` to read (frames skipped leave no gap in the frame index).
    next: usize,
    skips: Skips,
}

impl FolderSource {
    /// Opens the folder (intrinsics and frame list are checked here, before the run starts).
    pub fn build(ctx: &BuildContext, params: &Params) -> Result<Self, BuildError> {
        let c = FolderConfig::from_params(params)?;
        let path = ctx.resolve_path(&c.path);
        let layout = FolderLayout {
            color: FramePattern::parse(&c.color).map_err(|e| BuildError::param_error("color", e))?,
            depth: FramePattern::parse(&c.depth).map_err(|e| BuildError::param_error("depth", e))?,
        };
        let folder = H2oFolder::open_with(&path, layout).map_err(|e| BuildError::param_error("path", e))?;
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
        Ok(Self {
            folder,
            numbers,
            next: 0,
            skips: Skips::default(),
        })
    }
}

impl Node for FolderSource {
    fn process(&mut self, ctx: &FrameContext, _: &Inputs, outputs: &mut Outputs) -> Result<Flow, NodeError> {
        let f = loop {
            let Some(&number) = self.numbers.get(self.next) else {
                return Ok(Flow::EndOfStream);
            };
            self.next += 1;
            // The two PNGs decode on two threads while a pool worker idles (a core no node uses).
            match self.folder.read_with(number, ctx.idle_workers() > 0) {
                Ok(f) => {
                    self.skips.in_a_row = 0;
                    break f;
                }
                // A frame whose files are missing, unreadable or of mismatched sizes is skipped:
                // one bad frame of a long recording must not end the run. Many in a row mean the
                // recording itself is broken.
                Err(e) => {
                    self.skips.note(number, e.to_string());
                    if self.skips.in_a_row >= MAX_SKIPPED_IN_A_ROW {
                        return Err(NodeError::new(format!(
                            "{MAX_SKIPPED_IN_A_ROW} frames in a row could not be read; the last: {e}"
                        )));
                    }
                }
            }
        };
        if f.depth.data().iter().all(|&d| d == 0) {
            // Kept (the detector still sees the colour), but the fit has no 3D data on it.
            self.skips.depthless += 1;
        }
        outputs.put(
            FRAME,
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

    fn warnings(&self) -> u64 {
        self.skips.count + self.skips.depthless
    }

    fn summary(&self) -> Option<String> {
        let s = &self.skips;
        let mut lines = Vec::new();
        if s.count > 0 {
            lines.push(format!(
                "warning: {} frame(s) skipped, files missing or unreadable:",
                s.count
            ));
            lines.extend(s.first.iter().map(|(n, e)| format!("  frame {n}: {e}")));
            if s.count > s.first.len() as u64 {
                lines.push(format!("  … and {} more", s.count - s.first.len() as u64));
            }
        }
        if s.depthless > 0 {
            lines.push(format!(
                "warning: {} frame(s) with no valid depth pixel (tracked from colour alone)",
                s.depthless
            ));
        }
        (!lines.is_empty()).then(|| lines.join("\n"))
    }
}

/// Frames the folder source could not read, or read without depth.
#[derive(Default)]
struct Skips {
    /// Frames skipped so far.
    count: u64,
    /// The current run of skipped frames.
    in_a_row: usize,
    /// The first few (file number, error), for the summary.
    first: Vec<(u64, String)>,
    /// Frames read whose depth image is all zero.
    depthless: u64,
}

impl Skips {
    fn note(&mut self, number: u64, error: String) {
        self.count += 1;
        self.in_a_row += 1;
        if self.first.len() < 5 {
            self.first.push((number, error));
        }
    }
}

/// Unreadable frames in a row after which the recording is taken as broken and the run stops.
const MAX_SKIPPED_IN_A_ROW: usize = 30;
