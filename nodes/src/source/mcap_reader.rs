//! The `mcap_reader` source: RGB-D frames from an MCAP recording made by other tools (Foxglove
//! RawImage + CameraCalibration, or ROS 2 sensor_msgs Image + CameraInfo), colour and depth
//! paired by timestamp. A damaged file gives its readable frames, then an error.

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_io::{McapFrameReader, McapReadOptions};
use sharpy_messages::Frame;
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, OutputSpec, Outputs,
    ParamSpec, Params,
};

/// Registers the `mcap_reader` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `mcap_reader` node kind: ports and parameters.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "mcap_reader",
        "RGB-D frames from an MCAP file (foxglove.RawImage/CameraCalibration or ROS 2 sensor_msgs Image/CameraInfo)",
        |ctx, params| Ok(Box::new(McapSource::build(ctx, params)?)),
    )
    .output(OutputSpec::of::<Frame>("frame", "colour paired with the nearest depth image, intrinsics from the calibration"))
    .param(ParamSpec::path("path", None, "the MCAP file"))
    .param(ParamSpec::string("color_topic", "", "colour image topic; empty: the first channel with a colour encoding"))
    .param(ParamSpec::string("depth_topic", "", "depth image topic; empty: the first channel with 16UC1/mono16/32FC1"))
    .param(ParamSpec::string(
        "calibration_topic",
        "",
        "calibration topic; empty: the first CameraCalibration/CameraInfo channel",
    ))
    .param(ParamSpec::float(
        "tolerance",
        20.0,
        0.0,
        10_000.0,
        "ms",
        "largest colour–depth time difference of a pair; colour images without a partner are skipped",
    ))
}

/// Streams frames from one MCAP file.
pub struct McapSource {
    reader: McapFrameReader,
}

impl McapSource {
    /// Opens the file (its content is checked as frames are read).
    pub fn build(ctx: &BuildContext, params: &Params) -> Result<Self, BuildError> {
        let path = ctx.resolve_path(params.str("path")?);
        let topic = |name: &str| -> Result<Option<String>, BuildError> {
            let t = params.str(name)?;
            Ok((!t.is_empty()).then(|| t.to_string()))
        };
        let opts = McapReadOptions {
            color_topic: topic("color_topic")?,
            depth_topic: topic("depth_topic")?,
            calibration_topic: topic("calibration_topic")?,
            tolerance_ns: (params.f64("tolerance")? * 1e6).round() as u64,
        };
        let reader =
            McapFrameReader::open(&path, opts).map_err(|e| BuildError::param("path", e.to_string()))?;
        Ok(Self { reader })
    }
}

impl Node for McapSource {
    fn process(&mut self, _: &FrameContext, _: &Inputs, outputs: &mut Outputs) -> Result<Flow, NodeError> {
        match self
            .reader
            .next_frame()
            .map_err(|e| NodeError::new(e.to_string()))?
        {
            Some(frame) => {
                outputs.put("frame", frame)?;
                Ok(Flow::Continue)
            }
            None => Ok(Flow::EndOfStream),
        }
    }

    fn summary(&self) -> Option<String> {
        let n = self.reader.skipped();
        (n > 0).then(|| format!("{n} colour image(s) skipped: no depth image within the tolerance"))
    }
}
