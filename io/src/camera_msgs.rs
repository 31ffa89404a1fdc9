//! Camera messages as the MCAP reader finds them — foxglove.RawImage / CameraCalibration
//! (protobuf or JSON) and ROS 2 sensor_msgs Image / CameraInfo (CDR) — decoded to one common
//! form, then converted to sharpy's colour (RGB8) and depth (u16 mm) images.

use crate::cdr::{CdrError, CdrReader};
use crate::ros2_msgs;
use base64::Engine;
use foxglove::Decode;
use foxglove::schemas::{CameraCalibration, RawImage, Timestamp};
use serde::Deserialize;
use sharpy_geometry::{GeometryError, Image, Intrinsics};

/// The protobuf decoder's error (the same for every foxglove schema).
type ProtobufError = <RawImage as Decode>::Error;

/// What is wrong with a camera message, in any wire format, or with its pixels.
#[derive(Debug, thiserror::Error)]
pub enum CameraMsgError {
    /// A protobuf message that does not decode.
    #[error("protobuf {schema}: {source}")]
    Protobuf {
        /// `RawImage` or `CameraCalibration`.
        schema: &'static str,
        /// What the decoder said.
        #[source]
        source: ProtobufError,
    },
    /// A JSON message that does not parse as its schema.
    #[error("JSON {schema}: {source}")]
    Json {
        /// `RawImage` or `CameraCalibration`.
        schema: &'static str,
        /// What serde said (with line and column).
        #[source]
        source: serde_json::Error,
    },
    /// The `data` of a JSON image that is not base64.
    #[error("JSON RawImage: data is not base64: {0}")]
    Base64(#[source] base64::DecodeError),
    /// A ROS 2 (CDR) message that does not decode.
    #[error(transparent)]
    Cdr(#[from] CdrError),
    /// A calibration whose K is not 3×3.
    #[error("calibration K has {0} values, expected 9")]
    KLength(usize),
    /// Intrinsics that no camera has (zero size, non-positive focal length…).
    #[error(transparent)]
    Intrinsics(GeometryError),
    /// An image of no pixels.
    #[error("{encoding} image is empty ({width}×{height})")]
    Empty {
        /// The pixel encoding.
        encoding: String,
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
    /// Rows shorter than their pixels.
    #[error("{encoding} image: step {step} is less than width {width} × {bytes_per_pixel} bytes")]
    Step {
        /// The pixel encoding.
        encoding: String,
        /// Bytes per row, as the message gives them.
        step: usize,
        /// Width in pixels.
        width: u32,
        /// Bytes per pixel of the encoding.
        bytes_per_pixel: usize,
    },
    /// Fewer pixel bytes than the size and the step need.
    #[error("{encoding} image {width}×{height}: data has {have} bytes, needs {need}")]
    DataLength {
        /// The pixel encoding.
        encoding: String,
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// Bytes present.
        have: usize,
        /// Bytes needed.
        need: usize,
    },
    /// The converted pixels do not make an image (a size the geometry crate refuses).
    #[error(transparent)]
    Image(GeometryError),
    /// A colour encoding the reader does not convert.
    #[error("unsupported colour encoding {0:?}")]
    ColorEncoding(String),
    /// A depth encoding the reader does not convert.
    #[error("unsupported depth encoding {0:?}")]
    DepthEncoding(String),
}

/// How a channel's messages are encoded, from its schema name and message encoding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wire {
    /// foxglove.* in protobuf.
    FoxgloveProto,
    /// foxglove.* in JSON (bytes as base64).
    FoxgloveJson,
    /// ROS 2 sensor_msgs in CDR.
    Ros2Cdr,
}

/// What a channel carries, as far as the reader cares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChannelKind {
    /// Raw images (colour or depth: decided by the encoding of its first message).
    Image(Wire),
    /// Camera calibrations.
    Calibration(Wire),
    /// Coordinate-frame transforms (ROS 2 `tf2_msgs/msg/TFMessage`, CDR).
    Tf,
}

/// Classifies a channel from its schema name and message encoding; `None`: not a camera stream.
pub fn classify(schema_name: &str, message_encoding: &str) -> Option<ChannelKind> {
    let wire = match message_encoding {
        "protobuf" if schema_name.starts_with("foxglove.") => Wire::FoxgloveProto,
        "json" if schema_name.starts_with("foxglove.") => Wire::FoxgloveJson,
        "cdr" => Wire::Ros2Cdr,
        _ => return None,
    };
    match schema_name {
        crate::tf::TF_MESSAGE if wire == Wire::Ros2Cdr => Some(ChannelKind::Tf),
        "foxglove.RawImage" | ros2_msgs::IMAGE => Some(ChannelKind::Image(wire)),
        "foxglove.CameraCalibration" | ros2_msgs::CAMERA_INFO => Some(ChannelKind::Calibration(wire)),
        _ => None,
    }
}

/// A raw image message in any of the supported wire formats.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawImageMsg {
    /// Header time (ns), 0 when the message has none.
    pub stamp_ns: u64,
    /// The camera's coordinate frame (ROS `header.frame_id`), empty when the message has none.
    pub frame_id: String,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Pixel encoding (`rgb8`, `16UC1`, …).
    pub encoding: String,
    /// Bytes per row.
    pub step: u32,
    /// Multi-byte pixels are big-endian (ROS `is_bigendian`; foxglove is always little-endian).
    pub big_endian: bool,
    /// Pixel bytes.
    pub data: Vec<u8>,
}

/// A camera calibration message in any of the supported wire formats.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CalibrationMsg {
    /// Header time (ns), 0 when the message has none.
    pub stamp_ns: u64,
    /// The camera's coordinate frame (ROS `header.frame_id`), empty when the message has none.
    pub frame_id: String,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The 3×3 camera matrix K, row-major.
    pub k: Vec<f64>,
}

impl CalibrationMsg {
    /// Pinhole intrinsics from K and the size; distortion is ignored (sharpy expects
    /// undistorted, registered images).
    pub fn intrinsics(&self) -> Result<Intrinsics, CameraMsgError> {
        let [fx, _, cx, _, fy, cy, ..] = self.k[..] else {
            return Err(CameraMsgError::KLength(self.k.len()));
        };
        Intrinsics::new(fx, fy, cx, cy, self.width, self.height).map_err(CameraMsgError::Intrinsics)
    }
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct JsonTime {
    sec: i64,
    nsec: i64,
}

impl JsonTime {
    fn ns(&self) -> u64 {
        u64::try_from(i128::from(self.sec) * 1_000_000_000 + i128::from(self.nsec)).unwrap_or(0)
    }
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct JsonRawImage {
    timestamp: JsonTime,
    frame_id: String,
    width: u32,
    height: u32,
    encoding: String,
    step: u32,
    data: String,
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct JsonCalibration {
    timestamp: JsonTime,
    frame_id: String,
    width: u32,
    height: u32,
    #[serde(rename = "K")]
    k: Vec<f64>,
}

/// A protobuf timestamp in ns, 0 when the message has none.
fn stamp_ns(t: Option<Timestamp>) -> u64 {
    t.map_or(0, |t| t.total_nanos())
}

/// Decodes a raw image message.
pub fn decode_image(wire: Wire, data: &[u8]) -> Result<RawImageMsg, CameraMsgError> {
    match wire {
        Wire::FoxgloveProto => {
            let m = RawImage::decode(data).map_err(|source| CameraMsgError::Protobuf {
                schema: "RawImage",
                source,
            })?;
            Ok(RawImageMsg {
                stamp_ns: stamp_ns(m.timestamp),
                frame_id: m.frame_id,
                width: m.width,
                height: m.height,
                encoding: m.encoding,
                step: m.step,
                big_endian: false,
                data: m.data.into(),
            })
        }
        Wire::FoxgloveJson => {
            let j: JsonRawImage = serde_json::from_slice(data).map_err(|source| CameraMsgError::Json {
                schema: "RawImage",
                source,
            })?;
            let bytes = base64::engine::general_purpose::STANDARD
                .decode(j.data.as_bytes())
                .map_err(CameraMsgError::Base64)?;
            Ok(RawImageMsg {
                stamp_ns: j.timestamp.ns(),
                frame_id: j.frame_id,
                width: j.width,
                height: j.height,
                encoding: j.encoding,
                step: j.step,
                big_endian: false,
                data: bytes,
            })
        }
        Wire::Ros2Cdr => {
            let mut r = CdrReader::new(data)?;
            let stamp_ns = r.time_ns("header.stamp")?;
            let frame_id = r.string("header.frame_id")?;
            let height = r.u32("height")?;
            let width = r.u32("width")?;
            let encoding = r.string("encoding")?;
            let big_endian = r.u8("is_bigendian")? != 0;
            let step = r.u32("step")?;
            let data = r.bytes("data")?.to_vec();
            Ok(RawImageMsg {
                stamp_ns,
                frame_id,
                width,
                height,
                encoding,
                step,
                big_endian,
                data,
            })
        }
    }
}

/// Decodes a camera calibration message.
pub fn decode_calibration(wire: Wire, data: &[u8]) -> Result<CalibrationMsg, CameraMsgError> {
    match wire {
        Wire::FoxgloveProto => {
            let m = CameraCalibration::decode(data).map_err(|source| CameraMsgError::Protobuf {
                schema: "CameraCalibration",
                source,
            })?;
            Ok(CalibrationMsg {
                stamp_ns: stamp_ns(m.timestamp),
                frame_id: m.frame_id,
                width: m.width,
                height: m.height,
                k: m.k,
            })
        }
        Wire::FoxgloveJson => {
            let j: JsonCalibration = serde_json::from_slice(data).map_err(|source| CameraMsgError::Json {
                schema: "CameraCalibration",
                source,
            })?;
            Ok(CalibrationMsg {
                stamp_ns: j.timestamp.ns(),
                frame_id: j.frame_id,
                width: j.width,
                height: j.height,
                k: j.k,
            })
        }
        Wire::Ros2Cdr => {
            let mut r = CdrReader::new(data)?;
            let stamp_ns = r.time_ns("header.stamp")?;
            let frame_id = r.string("header.frame_id")?;
            let height = r.u32("height")?;
            let width = r.u32("width")?;
            r.string("distortion_model")?;
            r.f64_seq("d")?;
            let k = r.f64_array(9, "k")?;
            Ok(CalibrationMsg {
                stamp_ns,
                frame_id,
                width,
                height,
                k,
            })
        }
    }
}

/// Whether an image encoding is one the reader takes as colour.
pub fn is_color_encoding(e: &str) -> bool {
    matches!(e, "rgb8" | "bgr8" | "rgba8" | "bgra8" | "mono8")
}

/// Whether an image encoding is one the reader takes as depth.
pub fn is_depth_encoding(e: &str) -> bool {
    matches!(e, "16UC1" | "mono16" | "32FC1")
}

/// The rows of an image, each `row_bytes` long, checking `step` and the data length.
fn rows(m: &RawImageMsg, bytes_per_pixel: usize) -> Result<impl Iterator<Item = &[u8]>, CameraMsgError> {
    if m.width == 0 || m.height == 0 {
        return Err(CameraMsgError::Empty {
            encoding: m.encoding.clone(),
            width: m.width,
            height: m.height,
        });
    }
    let row_bytes = (m.width as usize).saturating_mul(bytes_per_pixel);
    let step = if m.step == 0 { row_bytes } else { m.step as usize };
    if step < row_bytes {
        return Err(CameraMsgError::Step {
            encoding: m.encoding.clone(),
            step,
            width: m.width,
            bytes_per_pixel,
        });
    }
    // Sizes come from the file: saturate rather than overflow on absurd values.
    let need = step
        .saturating_mul((m.height as usize).saturating_sub(1))
        .saturating_add(row_bytes);
    if m.data.len() < need {
        return Err(CameraMsgError::DataLength {
            encoding: m.encoding.clone(),
            width: m.width,
            height: m.height,
            have: m.data.len(),
            need,
        });
    }
    Ok((0..m.height as usize).filter_map(move |y| m.data.get(y * step..y * step + row_bytes)))
}

/// The rows of `m` (`bpp` bytes per pixel) converted pixel by pixel with `f` into one buffer of
/// the final size. Generic over `f`, so that each encoding's loop is compiled with its pixel
/// conversion inlined (through a function pointer, a call per pixel kept it from vectorising).
fn convert_rows<T>(m: &RawImageMsg, bpp: usize, f: impl Fn(&[u8]) -> T) -> Result<Image<T>, CameraMsgError> {
    // Row by row into a buffer of the final size (a flattened iterator has no size hint, and
    // collecting it would regrow the buffer many times per frame); rows() has checked the sizes
    // against the data, so the capacity is bounded by the file.
    let rows = rows(m, bpp)?;
    let mut data: Vec<T> = Vec::with_capacity(m.width as usize * m.height as usize);
    for r in rows {
        data.extend(r.chunks_exact(bpp).map(&f));
    }
    Image::from_vec(m.width, m.height, data).map_err(CameraMsgError::Image)
}

/// Converts a colour message to RGB (rgb8, bgr8, rgba8, bgra8 or mono8).
pub fn to_color(m: &RawImageMsg) -> Result<Image<[u8; 3]>, CameraMsgError> {
    match m.encoding.as_str() {
        "rgb8" => convert_rows(m, 3, |p| [p[0], p[1], p[2]]),
        "bgr8" => convert_rows(m, 3, |p| [p[2], p[1], p[0]]),
        "rgba8" => convert_rows(m, 4, |p| [p[0], p[1], p[2]]),
        "bgra8" => convert_rows(m, 4, |p| [p[2], p[1], p[0]]),
        "mono8" => convert_rows(m, 1, |p| [p[0], p[0], p[0]]),
        e => Err(CameraMsgError::ColorEncoding(e.to_string())),
    }
}

/// Converts a depth message to millimetres: 16UC1 / mono16 are taken as mm, 32FC1 as metres
/// (rounded to mm; NaN, infinite, non-positive or beyond 65.535 m become 0 = no measurement).
pub fn to_depth_mm(m: &RawImageMsg) -> Result<Image<u16>, CameraMsgError> {
    let to_mm = sharpy_geometry::depth::metres_to_mm;
    match (m.encoding.as_str(), m.big_endian) {
        ("16UC1" | "mono16", false) => convert_rows(m, 2, |p| u16::from_le_bytes([p[0], p[1]])),
        ("16UC1" | "mono16", true) => convert_rows(m, 2, |p| u16::from_be_bytes([p[0], p[1]])),
        ("32FC1", false) => convert_rows(m, 4, |p| to_mm(f32::from_le_bytes([p[0], p[1], p[2], p[3]]))),
        ("32FC1", true) => convert_rows(m, 4, |p| to_mm(f32::from_be_bytes([p[0], p[1], p[2], p[3]]))),
        (e, _) => Err(CameraMsgError::DepthEncoding(e.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cdr::CdrWriter;

    #[test]
    fn ros_image_and_conversions() {
        let mut w = CdrWriter::default();
        w.u32(5);
        w.u32(7);
        w.string("cam");
        w.u32(2); // height
        w.u32(2); // width
        w.string("bgr8");
        w.u8(0);
        w.u32(8); // step with 2 bytes padding per row
        w.bytes(&[1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0]);
        let m = decode_image(Wire::Ros2Cdr, &w.finish()).unwrap();
        assert_eq!(m.stamp_ns, 5_000_000_007);
        let c = to_color(&m).unwrap();
        assert_eq!(c.data(), &[[3, 2, 1], [6, 5, 4], [9, 8, 7], [12, 11, 10]]);
        let short = RawImageMsg {
            data: vec![0; 3],
            ..m.clone()
        };
        assert!(to_color(&short).unwrap_err().to_string().contains("needs"));
        // Sizes from a hostile file are checked against the data before anything is allocated.
        let huge = RawImageMsg {
            width: 100_000,
            height: 100_000,
            step: 0,
            data: vec![0; 3],
            ..m
        };
        assert!(to_color(&huge).unwrap_err().to_string().contains("needs"));
        let huge_depth = RawImageMsg {
            encoding: "16UC1".into(),
            ..huge.clone()
        };
        assert!(
            to_depth_mm(&huge_depth)
                .unwrap_err()
                .to_string()
                .contains("needs")
        );
        let empty = RawImageMsg {
            width: 0,
            height: u32::MAX,
            ..huge
        };
        assert!(to_color(&empty).unwrap_err().to_string().contains("empty"));
        let f = RawImageMsg {
            width: 3,
            height: 1,
            encoding: "32FC1".into(),
            data: [0.5f32, f32::NAN, -1.0]
                .iter()
                .flat_map(|x| x.to_le_bytes())
                .collect(),
            ..Default::default()
        };
        assert_eq!(to_depth_mm(&f).unwrap().data(), &[500, 0, 0]);
    }
}
