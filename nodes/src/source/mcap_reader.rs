//! The `mcap_reader` source: RGB-D frames from an MCAP recording made by other tools (Foxglove
//! RawImage + CameraCalibration, or ROS 2 sensor_msgs Image + CameraInfo), colour and depth
//! paired by timestamp. A damaged file gives its readable frames, then an error.

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_io::{McapFrameReader, McapReadOptions};
use sharpy_runtime::{BuildContext, BuildError, NodeKind, Params};

use super::FRAME;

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
        |ctx, params| Ok(Box::new(build(ctx, params)?)),
    )
    .output(FRAME.output("colour paired with the nearest depth image, intrinsics from the calibration"))
    .params(McapReaderConfig::specs())
}

sharpy_runtime::node_config! {
    /// The `mcap_reader` node's parameters.
    pub struct McapReaderConfig {
        /// the MCAP file
        path: String = String::new() => required_path(),
        /// colour image topic; empty: the first channel with a colour encoding
        color_topic: String = String::new() => text(),
        /// depth image topic; empty: the first channel with 16UC1/mono16/32FC1
        depth_topic: String = String::new() => text(),
        /// calibration topic; empty: the first CameraCalibration/CameraInfo channel
        calibration_topic: String = String::new() => text(),
        /// largest colour–depth time difference of a pair; colour images without a partner are skipped
        tolerance: f64 = 20.0 => float(0.0, 10_000.0, "ms"),
        /// a calibration.json (sharpy_io::calibration) when the depth topic is a depth camera's own, not registered to colour: it is registered as frames are read; empty = registered already
        calibration: String = String::new() => path(),
    }
}

/// Streams frames from one MCAP file.
pub type McapSource = super::PairedSource<McapFrameReader>;

/// Opens the recording a node's parameters name (its content is checked as frames are read).
pub fn build(ctx: &BuildContext, params: &Params) -> Result<McapSource, BuildError> {
    let c = McapReaderConfig::from_params(params)?;
    let path = ctx.resolve_path(&c.path);
    let topic = |t: String| (!t.is_empty()).then_some(t);
    let opts = McapReadOptions {
        color_topic: topic(c.color_topic),
        depth_topic: topic(c.depth_topic),
        calibration_topic: topic(c.calibration_topic),
        tolerance_ns: (c.tolerance * 1e6).round() as u64,
        registration: super::depth_registration(ctx, &c.calibration)?,
    };
    let reader = McapFrameReader::open(&path, opts).map_err(|e| BuildError::param_error("path", e))?;
    Ok(super::PairedSource { reader })
}
