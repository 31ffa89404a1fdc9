//! Pinhole camera intrinsics in the OpenCV convention: projection and back-projection.
//! Every frame carries one; sources produce it, `match`, `refine` and the rasterizer consume it.

use serde::{Deserialize, Serialize};

use crate::error::GeometryError;

/// Pinhole intrinsics of an undistorted camera, OpenCV convention.
///
/// Camera frame: x right, y down, z forward (metres). A point (x, y, z) projects to
/// `u = fx·x/z + cx`, `v = fy·y/z + cy` (pixels), and pixel (u, v) has its centre at exactly (u, v):
/// for a centred principal point `cx = (width − 1)/2`, `cy = (height − 1)/2`.
///
/// Values are `f64` because intrinsics come from calibration files and are used to build other
/// quantities (scaled intrinsics, Jacobians); hot loops convert to `f32` once.
///
/// The fields are public plain data (so messages can serialise them); [`Intrinsics::new`] and
/// [`Intrinsics::validate`] check them, and every function of this crate that takes intrinsics
/// validates them first.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x (column), pixels.
    pub cx: f64,
    /// Principal point y (row), pixels.
    pub cy: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

impl Default for Intrinsics {
    fn default() -> Self {
        Self::default_vga()
    }
}

impl Intrinsics {
    /// Validated intrinsics; see [`Intrinsics::validate`] for the rules.
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64, width: u32, height: u32) -> Result<Self, GeometryError> {
        let k = Self {
            fx,
            fy,
            cx,
            cy,
            width,
            height,
        };
        k.validate()?;
        Ok(k)
    }

    /// The same camera within what a calibration file's decimals and a message's f32 keep:
    /// the same size, and focal lengths and principal point within 0.01 px.
    pub fn approx_eq(&self, other: &Intrinsics) -> bool {
        const PX: f64 = 0.01;
        (self.width, self.height) == (other.width, other.height)
            && (self.fx - other.fx).abs() <= PX
            && (self.fy - other.fy).abs() <= PX
            && (self.cx - other.cx).abs() <= PX
            && (self.cy - other.cy).abs() <= PX
    }

    /// A 640×480 colour camera like an Azure Kinect or RealSense at VGA: fx = fy = 600 px,
    /// principal point at the image centre (319.5, 239.5).
    pub fn default_vga() -> Self {
        Self {
            fx: 600.0,
            fy: 600.0,
            cx: 319.5,
            cy: 239.5,
            width: 640,
            height: 480,
        }
    }

    /// Checks that fx, fy are finite and positive, cx, cy finite, width and height non-zero.
    /// The principal point may lie outside the image (cropped sensors).
    pub fn validate(&self) -> Result<(), GeometryError> {
        let bad = |field, value: f64, reason| Err(GeometryError::InvalidIntrinsics { field, value, reason });
        for (field, value) in [("fx", self.fx), ("fy", self.fy)] {
            if !value.is_finite() {
                return bad(field, value, "not finite");
            }
            if value <= 0.0 {
                return bad(field, value, "focal length must be positive");
            }
        }
        for (field, value) in [("cx", self.cx), ("cy", self.cy)] {
            if !value.is_finite() {
                return bad(field, value, "not finite");
            }
        }
        if self.width == 0 {
            return bad("width", 0.0, "image size must be non-zero");
        }
        if self.height == 0 {
            return bad("height", 0.0, "image size must be non-zero");
        }
        Ok(())
    }

    /// The same camera resampled to `width × height` (e.g. a downscaled depth stream).
    ///
    /// Pixel edges scale, not pixel centres: `fx' = fx·s`, `cx' = (cx + 0.5)·s − 0.5` with
    /// `s = width'/width` (same for y), so the image centre stays the image centre.
    pub fn scaled(&self, width: u32, height: u32) -> Result<Self, GeometryError> {
        self.validate()?;
        let sx = width as f64 / self.width as f64;
        let sy = height as f64 / self.height as f64;
        Self::new(
            self.fx * sx,
            self.fy * sy,
            (self.cx + 0.5) * sx - 0.5,
            (self.cy + 0.5) * sy - 0.5,
            width,
            height,
        )
    }

    /// The 3×3 camera matrix K, row-major.
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]]
    }

    /// Projects a camera-frame point to pixel coordinates `[u, v]`.
    ///
    /// `None` when the point is not in front of the camera (z ≤ 0) or not finite. The result may
    /// lie outside the image; see [`Intrinsics::contains`].
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        let [x, y, z] = p;
        if z <= 0.0 || !x.is_finite() || !y.is_finite() || !z.is_finite() {
            return None;
        }
        // u = fx·x/z + cx, v = fy·y/z + cy
        Some([self.fx * x / z + self.cx, self.fy * y / z + self.cy])
    }

    /// The camera-frame point at depth `z` (metres, along the optical axis) seen at pixel
    /// coordinates (u, v): the inverse of [`Intrinsics::project`] for z > 0.
    pub fn unproject(&self, u: f64, v: f64, z: f64) -> [f64; 3] {
        // x = (u − cx)·z/fx, y = (v − cy)·z/fy
        [(u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z]
    }

    /// The viewing ray through pixel coordinates (u, v), scaled so that its z component is 1.
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        self.unproject(u, v, 1.0)
    }

    /// True when pixel coordinates (u, v) fall on the image, i.e. within half a pixel of a pixel
    /// centre: `−0.5 ≤ u < width − 0.5` and the same for v.
    pub fn contains(&self, uv: [f64; 2]) -> bool {
        let [u, v] = uv;
        u >= -0.5 && v >= -0.5 && u < self.width as f64 - 0.5 && v < self.height as f64 - 0.5
    }

    /// The pixel (column, row) whose centre is nearest to (u, v), or `None` off the image.
    pub fn pixel_of(&self, uv: [f64; 2]) -> Option<(u32, u32)> {
        if !self.contains(uv) {
            return None;
        }
        let col = (uv[0] + 0.5).floor().clamp(0.0, (self.width - 1) as f64) as u32;
        let row = (uv[1] + 0.5).floor().clamp(0.0, (self.height - 1) as f64) as u32;
        Some((col, row))
    }
}
