//! Sources: the nodes that bring RGB-D frames (and ground truth, when known) into a pipeline.
//! `synthetic` renders scripted hand sequences; recorded-data sources sit beside it.

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_io::{DepthRegistration, IoResult, McapFrameReader, RealSenseBagReader, read_calibration};
use sharpy_messages::Frame;
use sharpy_runtime::{BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, Outputs, Port};

/// Every source's one output: the frames it reads or makes.
pub(crate) const FRAME: Port<Frame> = Port::new("frame");

pub mod folder;
pub mod mcap_reader;
pub mod realsense_bag;
pub mod synthetic;

/// Registers the source kinds.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    synthetic::register(r)?;
    folder::register(r)?;
    mcap_reader::register(r)?;
    realsense_bag::register(r)?;
    Ok(())
}

/// The `calibration` parameter of a source whose depth may come from a depth camera of its own:
/// the registration its calibration file describes, or `None` for an empty path (depth already
/// registered). A file that cannot be read or is not a valid calibration is refused with its
/// name and the field.
pub(crate) fn depth_registration(
    ctx: &BuildContext,
    path: &str,
) -> Result<Option<DepthRegistration>, BuildError> {
    if path.trim().is_empty() {
        return Ok(None);
    }
    let path = ctx.resolve_path(path);
    let rig = read_calibration(&path).map_err(|e| BuildError::param_error("calibration", e))?;
    DepthRegistration::new(&rig)
        .map(Some)
        .map_err(|e| BuildError::param_context("calibration", path.display(), e))
}

/// A recording whose colour and depth streams are paired by time (an MCAP file, a RealSense
/// bag): what [`PairedSource`] turns into a source node.
pub(crate) trait PairedReader: Send {
    /// The next frame, `Ok(None)` at the end; after a read error, the frames that could be
    /// completed come first, then the error.
    fn next_frame(&mut self) -> IoResult<Option<Frame>>;
    /// Colour images skipped: no depth image within the tolerance.
    fn skipped(&self) -> u64;
    /// Colour images skipped: stamped before one delivered before them.
    fn skipped_backwards(&self) -> u64;
}

impl PairedReader for McapFrameReader {
    fn next_frame(&mut self) -> IoResult<Option<Frame>> {
        McapFrameReader::next_frame(self)
    }
    fn skipped(&self) -> u64 {
        McapFrameReader::skipped(self)
    }
    fn skipped_backwards(&self) -> u64 {
        McapFrameReader::skipped_backwards(self)
    }
}

impl PairedReader for RealSenseBagReader {
    fn next_frame(&mut self) -> IoResult<Option<Frame>> {
        RealSenseBagReader::next_frame(self)
    }
    fn skipped(&self) -> u64 {
        RealSenseBagReader::skipped(self)
    }
    fn skipped_backwards(&self) -> u64 {
        RealSenseBagReader::skipped_backwards(self)
    }
}

/// A source node that streams a [`PairedReader`]'s frames on its `frame` port and warns, at the
/// end of the run, of the colour images it had to skip.
pub struct PairedSource<R> {
    reader: R,
}

impl<R: PairedReader> Node for PairedSource<R> {
    fn process(&mut self, _: &FrameContext, _: &Inputs, outputs: &mut Outputs) -> Result<Flow, NodeError> {
        match self.reader.next_frame().map_err(NodeError::from_error)? {
            Some(frame) => {
                outputs.put(FRAME, frame)?;
                Ok(Flow::Continue)
            }
            None => Ok(Flow::EndOfStream),
        }
    }

    fn summary(&self) -> Option<String> {
        let (no_partner, backwards) = (self.reader.skipped(), self.reader.skipped_backwards());
        let mut lines = Vec::new();
        if no_partner > 0 {
            lines.push(format!(
                "warning: {no_partner} colour image(s) skipped: no depth image within the tolerance"
            ));
        }
        if backwards > 0 {
            lines.push(format!(
                "warning: {backwards} frame(s) skipped: stamped before the frame delivered before them"
            ));
        }
        (!lines.is_empty()).then(|| lines.join("\n"))
    }

    fn warnings(&self) -> u64 {
        self.reader.skipped() + self.reader.skipped_backwards()
    }
}
