//! A recording's two-camera calibration (`calibration.json`): what a source needs to register a
//! depth camera's images onto the colour camera's grid (`sharpy_geometry::register`).
//!
//! The file, JSON (every field required but the distortions):
//! ```json
//! {
//!   "color": {"fx": 915.0, "fy": 912.0, "cx": 641.3, "cy": 358.7, "width": 1280, "height": 720},
//!   "depth": {"fx": 505.0, "fy": 507.0, "cx": 321.2, "cy": 243.9, "width": 640, "height": 480},
//!   "depth_to_color": {
//!     "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
//!     "translation": [0.025, 0, 0]
//!   },
//!   "depth_unit_m": 0.001
//! }
//! ```
//! - `depth_to_color` maps a point of the depth camera's frame into the colour camera's,
//!   p_c = R·p_d + t (metres, OpenCV axes: x right, y down, z forward); R is row-major.
//! - `depth_unit_m`: metres per unit of the 16-bit depth images (0.001 for millimetres, or the
//!   camera's own depth scale; 32-bit float depth in metres is read as millimetres first: 0.001).
//! - `color.distortion` and `depth.distortion` (optional): Brown–Conrady `[k1, k2, p1, p2, k3]`.
//!   Lens distortion is not modelled: coefficients that are not all zero are refused (rectify the
//!   images first).

use crate::error::{IoError, IoResult};
use serde::{Deserialize, Serialize};
use sharpy_geometry::{Extrinsic, GeometryError, Image, Intrinsics, Registration};
use std::path::Path;

/// Why a depth image cannot be registered onto the colour camera's grid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegistrationError {
    /// The image is not the size the calibration gives the depth camera.
    #[error(
        "depth is {}×{} but the calibration gives the depth camera {}×{}",
        got.0,
        got.1,
        calibrated.0,
        calibrated.1
    )]
    DepthSize {
        /// The image's size (width, height).
        got: (u32, u32),
        /// The depth camera's size in the calibration.
        calibrated: (u32, u32),
    },
    /// The registration itself failed.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
}

/// A checked two-camera calibration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigCalibration {
    /// The colour camera's intrinsics: the registered frames'.
    pub color: Intrinsics,
    /// The depth camera's intrinsics: the size of the depth images.
    pub depth: Intrinsics,
    /// Depth camera frame → colour camera frame.
    pub depth_to_color: Extrinsic,
    /// Metres per depth image unit.
    pub depth_unit_m: f64,
}

#[derive(Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    width: u32,
    height: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    distortion: Option<Vec<f64>>,
}

#[derive(Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct ExtrinsicFile {
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
}

#[derive(Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct CalibrationFile {
    color: CameraFile,
    depth: CameraFile,
    depth_to_color: ExtrinsicFile,
    depth_unit_m: f64,
}

/// A depth camera's images in their units, onto the colour camera's grid in mm: what every source
/// of an unregistered recording applies to each depth image.
#[derive(Clone, Debug)]
pub struct DepthRegistration {
    registration: Registration,
    depth_unit_m: f64,
}

impl DepthRegistration {
    /// Prepares the registration of `calibration`'s cameras.
    pub fn new(calibration: &RigCalibration) -> Result<Self, GeometryError> {
        let registration =
            Registration::new(calibration.depth, calibration.color, calibration.depth_to_color)?;
        Ok(Self {
            registration,
            depth_unit_m: calibration.depth_unit_m,
        })
    }

    /// The colour camera the depth is registered onto.
    pub fn color(&self) -> &Intrinsics {
        self.registration.color()
    }

    /// The depth camera's image size.
    pub fn depth_size(&self) -> (u32, u32) {
        let k = self.registration.depth();
        (k.width, k.height)
    }

    /// `depth` (the depth camera's size, in its units; 0 = none) in mm on the colour grid; the
    /// error says how the size disagrees.
    pub fn apply(&self, mut depth: Image<u16>) -> Result<Image<u16>, RegistrationError> {
        if depth.size() != self.depth_size() {
            return Err(RegistrationError::DepthSize {
                got: depth.size(),
                calibrated: self.depth_size(),
            });
        }
        if self.depth_unit_m != 1e-3 {
            // Beyond what a u16 in mm holds: not measured.
            let to_mm = self.depth_unit_m * 1e3;
            for d in depth.data_mut() {
                let mm = (f64::from(*d) * to_mm).round();
                *d = if mm < f64::from(u16::MAX) { mm as u16 } else { 0 };
            }
        }
        let mut out = Image::new(1, 1, 0u16);
        self.registration.register(&depth, &mut out)?;
        Ok(out)
    }
}

/// Writes `calibration` in the format [`read_calibration`] reads (no distortion fields).
pub fn write_calibration(path: &Path, calibration: &RigCalibration) -> IoResult<()> {
    let camera = |k: &Intrinsics| CameraFile {
        fx: k.fx,
        fy: k.fy,
        cx: k.cx,
        cy: k.cy,
        width: k.width,
        height: k.height,
        distortion: None,
    };
    let file = CalibrationFile {
        color: camera(&calibration.color),
        depth: camera(&calibration.depth),
        depth_to_color: ExtrinsicFile {
            rotation: calibration.depth_to_color.rotation(),
            translation: calibration.depth_to_color.translation(),
        },
        depth_unit_m: calibration.depth_unit_m,
    };
    let text = serde_json::to_string_pretty(&file).map_err(|e| IoError::format(path, e.to_string()))?;
    std::fs::write(path, text + "\n").map_err(|e| IoError::io(path, e))
}

/// Reads and checks a calibration file; every error names the file and the field.
pub fn read_calibration(path: &Path) -> IoResult<RigCalibration> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::io(path, e))?;
    let file: CalibrationFile = serde_json::from_str(&text).map_err(|e| {
        IoError::format(
            path,
            format!("not a calibration file (see sharpy_io::calibration): {e}"),
        )
    })?;
    let camera = |name: &str, c: &CameraFile| -> IoResult<Intrinsics> {
        if let Some(d) = &c.distortion {
            if d.len() != 5 {
                return Err(IoError::format(
                    path,
                    format!(
                        "{name}.distortion: expected [k1, k2, p1, p2, k3], found {} values",
                        d.len()
                    ),
                ));
            }
            if d.iter().any(|&k| k != 0.0) {
                return Err(IoError::format(
                    path,
                    format!(
                        "{name}.distortion {d:?}: lens distortion is not supported; rectify the images and give zeros (or leave the field out)"
                    ),
                ));
            }
        }
        Intrinsics::new(c.fx, c.fy, c.cx, c.cy, c.width, c.height)
            .map_err(|e| IoError::format(path, format!("{name}: {e}")))
    };
    let color = camera("color", &file.color)?;
    let depth = camera("depth", &file.depth)?;
    let depth_to_color = Extrinsic::new(file.depth_to_color.rotation, file.depth_to_color.translation)
        .map_err(|e| IoError::format(path, format!("depth_to_color: {e}")))?;
    let unit = file.depth_unit_m;
    if !(unit.is_finite() && unit > 0.0 && unit <= 1.0) {
        return Err(IoError::format(
            path,
            format!(
                "depth_unit_m = {unit}: metres per depth unit must lie in (0, 1] (0.001 for millimetres)"
            ),
        ));
    }
    Ok(RigCalibration {
        color,
        depth,
        depth_to_color,
        depth_unit_m: unit,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"{
        "color": {"fx": 915.0, "fy": 912.0, "cx": 641.3, "cy": 358.7, "width": 1280, "height": 720},
        "depth": {"fx": 505.0, "fy": 507.0, "cx": 321.2, "cy": 243.9, "width": 640, "height": 480,
                  "distortion": [0, 0, 0, 0, 0]},
        "depth_to_color": {"rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "translation": [0.025, 0, 0]},
        "depth_unit_m": 0.001
    }"#;

    fn read(text: &str) -> IoResult<RigCalibration> {
        let dir = std::env::temp_dir().join(format!("sharpy_calibration_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!(
            "{:x}.json",
            text.len() * 31 + text.bytes().map(usize::from).sum::<usize>()
        ));
        std::fs::write(&path, text).unwrap();
        read_calibration(&path)
    }

    #[test]
    fn a_good_file_reads_back() {
        let c = read(GOOD).expect("good");
        let dir = std::env::temp_dir().join(format!("sharpy_calibration_{}", std::process::id()));
        let again = dir.join("written.json");
        write_calibration(&again, &c).unwrap();
        assert_eq!(read_calibration(&again).unwrap(), c);
        assert_eq!((c.color.width, c.depth.width), (1280, 640));
        assert_eq!(c.depth_unit_m, 0.001);
        assert_eq!(c.depth_to_color.apply([0.0; 3]), [0.025, 0.0, 0.0]);
    }

    #[test]
    fn each_bad_field_is_named() {
        let cases = [
            (GOOD.replace("\"fx\": 505.0", "\"fx\": 0.0"), "depth"),
            (
                GOOD.replace("[[1, 0, 0], [0, 1, 0]", "[[1, 0, 0], [0, 2, 0]"),
                "not orthonormal",
            ),
            (
                GOOD.replace(
                    "[[1, 0, 0], [0, 1, 0], [0, 0, 1]]",
                    "[[1, 0, 0], [0, 1, 0], [0, 0, -1]]",
                ),
                "reflection",
            ),
            (
                GOOD.replace("[0, 0, 0, 0, 0]", "[0.1, 0, 0, 0, 0]"),
                "lens distortion is not supported",
            ),
            (GOOD.replace("[0, 0, 0, 0, 0]", "[0, 0]"), "depth.distortion"),
            (GOOD.replace("0.001", "0"), "depth_unit_m"),
            (
                GOOD.replace("\"depth_unit_m\": 0.001", "\"depth_units\": 0.001"),
                "not a calibration file",
            ),
        ];
        for (text, expect) in cases {
            let e = read(&text).expect_err(expect).to_string();
            assert!(e.contains(expect) && e.contains(".json"), "{expect}: {e}");
        }
    }
}
