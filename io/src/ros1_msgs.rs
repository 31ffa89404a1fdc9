//! ROS 1 messages as a bag stores them, decoded by hand: `sensor_msgs/Image`, `CameraInfo`,
//! `geometry_msgs/Transform` and the `std_msgs` scalars, what the RealSense bag source reads.
//!
//! ROS 1 serialization is little-endian and packed (no alignment); a string or a variable array
//! is a `u32` count, then its elements; a `Header` is `u32 seq`, `time stamp` (`u32` seconds,
//! `u32` nanoseconds), `string frame_id`.

use crate::camera_msgs::{CalibrationMsg, RawImageMsg};
pub use crate::tf::Transform;

/// What is wrong with a ROS 1 message: each variant names the message type and the field.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Ros1Error {
    /// The message ends inside a field.
    #[error("{message}: the message ends inside {field} ({need} bytes at offset {offset} of {len})")]
    Truncated {
        /// The message type, e.g. `sensor_msgs/Image`.
        message: &'static str,
        /// The field being read.
        field: &'static str,
        /// Where the field starts, bytes.
        offset: usize,
        /// Bytes the field needs.
        need: usize,
        /// The message's length, bytes.
        len: usize,
    },
    /// A string field that is not UTF-8.
    #[error("{message}: {field} is not UTF-8")]
    NotUtf8 {
        /// The message type.
        message: &'static str,
        /// The field.
        field: &'static str,
    },
    /// An array whose count cannot fit in what is left of the message (checked before
    /// allocating for it).
    #[error("{message}: {field} claims {count} doubles, more than the message holds")]
    TooLong {
        /// The message type.
        message: &'static str,
        /// The field.
        field: &'static str,
        /// The count the message gives.
        count: usize,
    },
}

/// Reads primitives from one ROS 1 message; every error names the field.
struct Ros1Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
    message: &'static str,
}

impl<'a> Ros1Reader<'a> {
    fn new(bytes: &'a [u8], message: &'static str) -> Self {
        Self {
            bytes,
            pos: 0,
            message,
        }
    }

    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], Ros1Error> {
        let s = self
            .pos
            .checked_add(n)
            .and_then(|end| self.bytes.get(self.pos..end))
            .ok_or(Ros1Error::Truncated {
                message: self.message,
                field,
                offset: self.pos,
                need: n,
                len: self.bytes.len(),
            })?;
        self.pos += n;
        Ok(s)
    }

    fn fixed<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], Ros1Error> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N, field)?);
        Ok(a)
    }

    fn u8(&mut self, field: &'static str) -> Result<u8, Ros1Error> {
        Ok(self.fixed::<1>(field)?[0])
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, Ros1Error> {
        self.fixed(field).map(u32::from_le_bytes)
    }

    fn f32(&mut self, field: &'static str) -> Result<f32, Ros1Error> {
        self.fixed(field).map(f32::from_le_bytes)
    }

    fn f64(&mut self, field: &'static str) -> Result<f64, Ros1Error> {
        self.fixed(field).map(f64::from_le_bytes)
    }

    fn bytes(&mut self, field: &'static str) -> Result<&'a [u8], Ros1Error> {
        let n = self.u32(field)? as usize;
        self.take(n, field)
    }

    fn string(&mut self, field: &'static str) -> Result<String, Ros1Error> {
        let b = self.bytes(field)?;
        String::from_utf8(b.to_vec()).map_err(|_| Ros1Error::NotUtf8 {
            message: self.message,
            field,
        })
    }

    fn f64s(&mut self, n: usize, field: &'static str) -> Result<Vec<f64>, Ros1Error> {
        // The count comes from the file: check it against what is left before allocating.
        if n > (self.bytes.len() - self.pos.min(self.bytes.len())) / 8 {
            return Err(Ros1Error::TooLong {
                message: self.message,
                field,
                count: n,
            });
        }
        (0..n).map(|_| self.f64(field)).collect()
    }

    /// A `std_msgs/Header`: its stamp in ns and its frame id.
    fn header(&mut self) -> Result<(u64, String), Ros1Error> {
        self.u32("header.seq")?;
        let sec = self.u32("header.stamp.secs")?;
        let nsec = self.u32("header.stamp.nsecs")?;
        let frame_id = self.string("header.frame_id")?;
        Ok((u64::from(sec) * 1_000_000_000 + u64::from(nsec), frame_id))
    }
}

/// Decodes a `sensor_msgs/Image` (the pixels are copied once, into the returned message).
pub fn image(bytes: &[u8]) -> Result<RawImageMsg, Ros1Error> {
    let mut r = Ros1Reader::new(bytes, "sensor_msgs/Image");
    let (stamp_ns, frame_id) = r.header()?;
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

/// A `sensor_msgs/CameraInfo`: the size and K, and the lens model the reader must check.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraInfo {
    /// Stamp, size and K.
    pub calibration: CalibrationMsg,
    /// The distortion model's name (`plumb_bob`, or RealSense's `Brown Conrady`, …).
    pub distortion_model: String,
    /// Its coefficients.
    pub d: Vec<f64>,
}

/// Decodes a `sensor_msgs/CameraInfo` (the fields after K are not needed).
pub fn camera_info(bytes: &[u8]) -> Result<CameraInfo, Ros1Error> {
    let mut r = Ros1Reader::new(bytes, "sensor_msgs/CameraInfo");
    let (stamp_ns, frame_id) = r.header()?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let distortion_model = r.string("distortion_model")?;
    let n = r.u32("D")? as usize;
    let d = r.f64s(n, "D")?;
    let k = r.f64s(9, "K")?;
    Ok(CameraInfo {
        calibration: CalibrationMsg {
            stamp_ns,
            frame_id,
            width,
            height,
            k,
        },
        distortion_model,
        d,
    })
}

/// Decodes a `geometry_msgs/Transform`.
pub fn transform(bytes: &[u8]) -> Result<Transform, Ros1Error> {
    let mut r = Ros1Reader::new(bytes, "geometry_msgs/Transform");
    let mut v = [0.0; 7];
    for (x, name) in v.iter_mut().zip([
        "translation.x",
        "translation.y",
        "translation.z",
        "rotation.x",
        "rotation.y",
        "rotation.z",
        "rotation.w",
    ]) {
        *x = r.f64(name)?;
    }
    Ok(Transform {
        translation: [v[0], v[1], v[2]],
        rotation: [v[3], v[4], v[5], v[6]],
    })
}

/// Decodes a `std_msgs/Float32`.
pub fn float32(bytes: &[u8]) -> Result<f32, Ros1Error> {
    Ros1Reader::new(bytes, "std_msgs/Float32").f32("data")
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A ROS 1 `Header` with the stamp `sec`.
    pub(crate) fn header(sec: u32, frame_id: &str) -> Vec<u8> {
        let mut b = 0u32.to_le_bytes().to_vec();
        b.extend(sec.to_le_bytes());
        b.extend(0u32.to_le_bytes());
        b.extend((frame_id.len() as u32).to_le_bytes());
        b.extend(frame_id.as_bytes());
        b
    }

    pub(crate) fn string(s: &str) -> Vec<u8> {
        let mut b = (s.len() as u32).to_le_bytes().to_vec();
        b.extend(s.as_bytes());
        b
    }

    #[test]
    fn an_image_and_a_camera_info_decode() {
        let mut b = header(3, "cam");
        b.extend(1u32.to_le_bytes());
        b.extend(2u32.to_le_bytes());
        b.extend(string("mono16"));
        b.push(0);
        b.extend(4u32.to_le_bytes());
        b.extend(8u32.to_le_bytes());
        b.extend([1, 0, 2, 0, 0, 0, 0, 0]);
        let m = image(&b).unwrap();
        assert_eq!((m.stamp_ns, m.width, m.height, m.step), (3_000_000_000, 2, 1, 4));
        assert_eq!(m.encoding, "mono16");
        assert!(image(&b[..b.len() - 1]).unwrap_err().to_string().contains("data"));

        let mut c = header(1, "cam");
        c.extend(480u32.to_le_bytes());
        c.extend(640u32.to_le_bytes());
        c.extend(string("Brown Conrady"));
        c.extend(5u32.to_le_bytes());
        for v in [0.0f64; 5]
            .iter()
            .chain(&[600.0, 0.0, 320.0, 0.0, 601.0, 240.0, 0.0, 0.0, 1.0])
        {
            c.extend(v.to_le_bytes());
        }
        let info = camera_info(&c).unwrap();
        assert_eq!(info.distortion_model, "Brown Conrady");
        assert_eq!(info.calibration.intrinsics().unwrap().fy, 601.0);
        let mut lying = c.clone();
        let at = header(1, "cam").len() + 8 + string("Brown Conrady").len();
        lying[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(
            camera_info(&lying)
                .unwrap_err()
                .to_string()
                .contains("more than the message holds")
        );
    }
}
