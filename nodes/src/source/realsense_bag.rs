//! The `realsense_bag` source: RGB-D frames from a RealSense recording (the ROS 1 bag of the
//! RealSense Viewer and `rs-record`), its depth registered onto the colour grid with the bag's own
//! calibration. A damaged file gives its readable frames, then an error.

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_io::{RealSenseBagOptions, RealSenseBagReader};
use sharpy_runtime::{BuildContext, BuildError, NodeKind, Params};

use super::FRAME;

/// Registers the `realsense_bag` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `realsense_bag` node kind: ports and parameters.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "realsense_bag",
        "RGB-D frames from a RealSense .bag (ROS 1), depth registered to colour with the bag's intrinsics and extrinsics",
        |ctx, params| Ok(Box::new(build(ctx, params)?)),
    )
    .output(FRAME.output(
        "colour paired with the nearest depth image, registered onto the colour grid, in mm",
    ))
    .params(RealSenseBagConfig::specs())
}

sharpy_runtime::node_config! {
    /// The `realsense_bag` node's parameters.
    pub struct RealSenseBagConfig {
        /// the .bag file
        path: String = String::new() => required_path(),
        /// largest colour–depth time difference of a pair; colour images without a partner are skipped
        tolerance: f64 = 20.0 => float(0.0, 10_000.0, "ms"),
        /// metres per depth unit for a bag without the Depth_Units option (0: such a bag is refused); the bag's own option wins
        depth_unit_m: f64 = 0.0 => float(0.0, 1.0, "m"),
    }
}

/// Streams frames from one RealSense bag.
pub type RealSenseBagSource = super::PairedSource<RealSenseBagReader>;

/// Opens the recording a node's parameters name (its content is checked as frames are read).
pub fn build(ctx: &BuildContext, params: &Params) -> Result<RealSenseBagSource, BuildError> {
    let c = RealSenseBagConfig::from_params(params)?;
    let path = ctx.resolve_path(&c.path);
    let opts = RealSenseBagOptions {
        tolerance_ns: (c.tolerance * 1e6).round() as u64,
        depth_unit_m: (c.depth_unit_m > 0.0).then_some(c.depth_unit_m),
    };
    let reader = RealSenseBagReader::open(&path, opts).map_err(|e| BuildError::param_error("path", e))?;
    Ok(super::PairedSource { reader })
}
