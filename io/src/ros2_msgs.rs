//! ROS 2 camera messages as the MCAP writer records them: `sensor_msgs/msg/Image` (the image
//! bytes as they are, no base64) and `sensor_msgs/msg/CameraInfo` in CDR, with the `ros2msg`
//! schema texts that let Foxglove and ROS 2 tools decode them; the reader takes them back
//! (`camera_msgs`).

use crate::cdr::CdrWriter;
use sharpy_geometry::Intrinsics;

/// Schema name of an image channel.
pub const IMAGE: &str = "sensor_msgs/msg/Image";
/// Schema name of a calibration channel.
pub const CAMERA_INFO: &str = "sensor_msgs/msg/CameraInfo";

/// The message definitions a `ros2msg` schema ends with: the types its fields refer to.
const HEADER_DEPENDENCIES: &str = "\
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
";

/// The `ros2msg` schema of [`IMAGE`].
pub fn image_schema() -> String {
    format!(
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\n\
         uint32 step\nuint8[] data\n{HEADER_DEPENDENCIES}"
    )
}

/// The `ros2msg` schema of [`CAMERA_INFO`].
pub fn camera_info_schema() -> String {
    format!(
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\n\
         float64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\n\
         sensor_msgs/RegionOfInterest roi\n{HEADER_DEPENDENCIES}\
         ================================================================================\n\
         MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\n\
         uint32 width\nbool do_rectify\n"
    )
}

fn header(w: &mut CdrWriter, stamp_ns: u64, frame_id: &str) {
    w.time_ns(stamp_ns);
    w.string(frame_id);
}

/// An image of `width × height` with `step` bytes per row in ROS `encoding` (little-endian
/// samples); `fill` writes its `step · height` bytes straight into the message.
pub fn image(
    stamp_ns: u64,
    frame_id: &str,
    (width, height): (u32, u32),
    encoding: &str,
    step: u32,
    fill: impl FnOnce(&mut [u8]),
) -> Vec<u8> {
    let mut w = CdrWriter::default();
    header(&mut w, stamp_ns, frame_id);
    w.u32(height);
    w.u32(width);
    w.string(encoding);
    w.u8(0);
    w.u32(step);
    w.bytes_with(step as usize * height as usize, fill);
    w.finish()
}

/// The pinhole calibration `k` (no distortion: sharpy's frames are undistorted).
pub fn camera_info(stamp_ns: u64, frame_id: &str, k: &Intrinsics) -> Vec<u8> {
    let mut w = CdrWriter::default();
    header(&mut w, stamp_ns, frame_id);
    w.u32(k.height);
    w.u32(k.width);
    w.string("plumb_bob");
    w.f64_seq(&[0.0; 5]);
    w.f64_array(&[k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0]);
    w.f64_array(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    w.f64_array(&[k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0]);
    w.u32(0);
    w.u32(0);
    for _ in 0..4 {
        w.u32(0);
    }
    w.u8(0);
    w.finish()
}
