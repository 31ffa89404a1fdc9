//! PNG images at the edge of the pipeline: 8-bit RGB colour and 16-bit depth in millimetres,
//! read exactly (no scaling, no colour conversion) and written losslessly.

use crate::error::{IoError, IoResult};
use image::{DynamicImage, ImageBuffer, ImageReader, Luma, Rgb};
use sharpy_geometry::Image;
use std::path::Path;

fn open(path: &Path) -> IoResult<DynamicImage> {
    let reader = ImageReader::open(path)
        .map_err(|e| IoError::io(path, e))?
        .with_guessed_format()
        .map_err(|e| IoError::io(path, e))?;
    reader.decode().map_err(|source| IoError::Image {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads an 8-bit colour PNG (RGB; an alpha channel is dropped). Grey, 16-bit or other layouts
/// are errors naming the file: a depth image in the colour folder is a common mix-up.
pub fn read_color_png(path: &Path) -> IoResult<Image<[u8; 3]>> {
    let img = open(path)?;
    let (w, h) = (img.width(), img.height());
    let data: Vec<[u8; 3]> = match img {
        DynamicImage::ImageRgb8(buf) => buf.pixels().map(|p| p.0).collect(),
        DynamicImage::ImageRgba8(buf) => buf.pixels().map(|p| [p.0[0], p.0[1], p.0[2]]).collect(),
        other => {
            return Err(IoError::format(
                path,
                format!("colour PNG must be 8-bit RGB or RGBA, found {:?}", other.color()),
            ));
        }
    };
    Image::from_vec(w, h, data).map_err(|e| IoError::format(path, e.to_string()))
}

/// Reads a 16-bit single-channel depth PNG (millimetres, 0 = no measurement). Any other layout,
/// 8-bit grey in particular (which would silently lose range), is an error naming the file.
pub fn read_depth_png(path: &Path) -> IoResult<Image<u16>> {
    let img = open(path)?;
    let (w, h) = (img.width(), img.height());
    match img {
        DynamicImage::ImageLuma16(buf) => {
            Image::from_vec(w, h, buf.into_raw()).map_err(|e| IoError::format(path, e.to_string()))
        }
        other => Err(IoError::format(
            path,
            format!(
                "depth PNG must be 16-bit grey (millimetres), found {:?}",
                other.color()
            ),
        )),
    }
}

/// Writes an 8-bit RGB PNG.
pub fn write_color_png(path: &Path, img: &Image<[u8; 3]>) -> IoResult<()> {
    let raw: Vec<u8> = img.data().iter().flatten().copied().collect();
    let buf = ImageBuffer::<Rgb<u8>, _>::from_raw(img.width(), img.height(), raw)
        .ok_or_else(|| IoError::format(path, "image buffer has the wrong length"))?;
    buf.save(path).map_err(|source| IoError::Image {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes a 16-bit grey PNG (depth in millimetres).
pub fn write_depth_png(path: &Path, img: &Image<u16>) -> IoResult<()> {
    let buf = ImageBuffer::<Luma<u16>, _>::from_raw(img.width(), img.height(), img.data().to_vec())
        .ok_or_else(|| IoError::format(path, "image buffer has the wrong length"))?;
    buf.save(path).map_err(|source| IoError::Image {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes an RGB image as an 8-bit PNG (fast compression: overlays are for looking at).
pub fn write_rgb8(path: &Path, image: &Image<[u8; 3]>) -> Result<(), String> {
    let (w, h) = image.size();
    let bytes: Vec<u8> = image.data().iter().flatten().copied().collect();
    write_png(path, w, h, bytes, image::RgbImage::from_raw)
}

/// Encodes a pixel buffer as PNG with fast compression (lossless; 16-bit samples are written
/// big-endian by the encoder): `make` builds the image from `w × h` and the samples.
pub fn write_png<P, C>(
    path: &Path,
    w: u32,
    h: u32,
    data: Vec<P::Subpixel>,
    make: impl FnOnce(u32, u32, Vec<P::Subpixel>) -> Option<image::ImageBuffer<P, C>>,
) -> Result<(), String>
where
    P: image::Pixel + image::PixelWithColorType,
    C: std::ops::Deref<Target = [P::Subpixel]>,
    [P::Subpixel]: image::EncodableLayout,
{
    let buf = make(w, h, data).ok_or_else(|| format!("{}: bad image size", path.display()))?;
    let file = std::fs::File::create(path).map_err(|e| format!("cannot create {}: {e}", path.display()))?;
    let encoder = image::codecs::png::PngEncoder::new_with_quality(
        std::io::BufWriter::new(file),
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Adaptive,
    );
    buf.write_with_encoder(encoder)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}
