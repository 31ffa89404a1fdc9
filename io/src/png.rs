//! PNG images at the edge of the pipeline: 8-bit RGB colour and 16-bit depth in millimetres,
//! read exactly (no scaling, no colour conversion) and written losslessly; JPEG colour is read.

use crate::error::{IoError, IoResult};
use image::{ImageBuffer, Luma, Rgb};
use sharpy_geometry::Image;
use std::fs::File;
use std::io::BufReader;
use std::io::BufWriter;
use std::path::Path;

/// The largest decoded image accepted (bytes): a header may claim any size, and the buffer is
/// allocated before the data is read.
const MAX_DECODED_BYTES: usize = 512 << 20;

/// Opens a PNG for decoding with the `png` crate directly (the pixels go straight into the
/// frame's buffer): palette and low-bit images are expanded, as viewers show them; 16-bit
/// samples stay 16-bit.
fn open(path: &Path) -> IoResult<png::Reader<BufReader<File>>> {
    let file = File::open(path).map_err(|e| IoError::io(path, e))?;
    let mut decoder = png::Decoder::new(BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND);
    let reader = decoder.read_info().map_err(|e| decode_error(path, e))?;
    match reader.output_buffer_size() {
        Some(n) if n <= MAX_DECODED_BYTES => Ok(reader),
        _ => Err(IoError::format(
            path,
            format!(
                "a {}×{} image is larger than the {} MiB accepted",
                reader.info().width,
                reader.info().height,
                MAX_DECODED_BYTES >> 20
            ),
        )),
    }
}

fn decode_error(path: &Path, source: png::DecodingError) -> IoError {
    IoError::Png {
        path: path.to_path_buf(),
        source,
    }
}

/// The decoded layout, in words ("16-bit Grayscale").
fn layout(reader: &png::Reader<BufReader<File>>) -> String {
    let (color, bits) = reader.output_color_type();
    format!("{}-bit {color:?}", bits as u8)
}

/// Reads an 8-bit colour PNG (RGB; an alpha channel is dropped). Grey, 16-bit or other layouts
/// are errors naming the file: a depth image in the colour folder is a common mix-up.
pub fn read_color_png(path: &Path) -> IoResult<Image<[u8; 3]>> {
    let mut reader = open(path)?;
    let (w, h) = (reader.info().width, reader.info().height);
    let pixels = w as usize * h as usize;
    let data: Vec<[u8; 3]> = match reader.output_color_type() {
        (png::ColorType::Rgb, png::BitDepth::Eight) => {
            let mut data = vec![[0u8; 3]; pixels];
            reader
                .next_frame(data.as_flattened_mut())
                .map_err(|e| decode_error(path, e))?;
            data
        }
        (png::ColorType::Rgba, png::BitDepth::Eight) => {
            let mut rgba = vec![[0u8; 4]; pixels];
            reader
                .next_frame(rgba.as_flattened_mut())
                .map_err(|e| decode_error(path, e))?;
            rgba.iter().map(|p| [p[0], p[1], p[2]]).collect()
        }
        _ => {
            return Err(IoError::format(
                path,
                format!("colour PNG must be 8-bit RGB or RGBA, found {}", layout(&reader)),
            ));
        }
    };
    Image::from_vec(w, h, data).map_err(|e| IoError::format(path, e.to_string()))
}

/// Reads a colour image by its extension: PNG ([`read_color_png`]) or JPEG (`.jpg`, `.jpeg`,
/// decoded to 8-bit RGB within the same size limit); any other extension is an error naming the
/// file.
pub fn read_color_image(path: &Path) -> IoResult<Image<[u8; 3]>> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("png") => read_color_png(path),
        Some("jpg" | "jpeg") => read_color_jpeg(path),
        _ => Err(IoError::format(path, "colour images must be .png, .jpg or .jpeg")),
    }
}

fn read_color_jpeg(path: &Path) -> IoResult<Image<[u8; 3]>> {
    let file = File::open(path).map_err(|e| IoError::io(path, e))?;
    let mut reader = image::ImageReader::with_format(BufReader::new(file), image::ImageFormat::Jpeg);
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(MAX_DECODED_BYTES as u64);
    reader.limits(limits);
    let decoded = reader
        .decode()
        .map_err(|e| IoError::format(path, format!("not a readable JPEG: {e}")))?
        .into_rgb8();
    let (w, h) = decoded.dimensions();
    let data = decoded.pixels().map(|p| p.0).collect();
    Image::from_vec(w, h, data).map_err(|e| IoError::format(path, e.to_string()))
}

/// Reads a 16-bit single-channel depth PNG (millimetres, 0 = no measurement). Any other layout,
/// 8-bit grey in particular (which would silently lose range), is an error naming the file.
pub fn read_depth_png(path: &Path) -> IoResult<Image<u16>> {
    let mut reader = open(path)?;
    let (w, h) = (reader.info().width, reader.info().height);
    if reader.output_color_type() != (png::ColorType::Grayscale, png::BitDepth::Sixteen) {
        return Err(IoError::format(
            path,
            format!(
                "depth PNG must be 16-bit grey (millimetres), found {}",
                layout(&reader)
            ),
        ));
    }
    let mut bytes = vec![[0u8; 2]; w as usize * h as usize];
    reader
        .next_frame(bytes.as_flattened_mut())
        .map_err(|e| decode_error(path, e))?;
    // PNG stores 16-bit samples big-endian.
    let data = bytes.iter().map(|&b| u16::from_be_bytes(b)).collect();
    Image::from_vec(w, h, data).map_err(|e| IoError::format(path, e.to_string()))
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

/// Writes an RGB image as an 8-bit PNG (fast compression: overlays are for looking at), encoded
/// from the image's own pixels.
pub fn write_rgb8(path: &Path, image: &Image<[u8; 3]>) -> IoResult<()> {
    let (w, h) = image.size();
    write_fast_png(path, |encoder| {
        image::ImageEncoder::write_image(
            encoder,
            image.data().as_flattened(),
            w,
            h,
            image::ExtendedColorType::Rgb8,
        )
    })
}

/// Encodes a pixel buffer as PNG with fast compression (lossless; 16-bit samples are written
/// big-endian by the encoder): `make` builds the image from `w × h` and the samples.
pub fn write_png<P, C>(
    path: &Path,
    w: u32,
    h: u32,
    data: Vec<P::Subpixel>,
    make: impl FnOnce(u32, u32, Vec<P::Subpixel>) -> Option<image::ImageBuffer<P, C>>,
) -> IoResult<()>
where
    P: image::Pixel + image::PixelWithColorType,
    C: std::ops::Deref<Target = [P::Subpixel]>,
    [P::Subpixel]: image::EncodableLayout,
{
    let buf = make(w, h, data).ok_or_else(|| IoError::format(path, "bad image size"))?;
    write_fast_png(path, |encoder| buf.write_with_encoder(encoder))
}

/// Creates `path` and lets `encode` write the PNG through a fast-compression encoder; the file is
/// flushed before this returns, so a write error (a full disk) is reported, not dropped.
fn write_fast_png(
    path: &Path,
    encode: impl FnOnce(image::codecs::png::PngEncoder<&mut BufWriter<File>>) -> image::ImageResult<()>,
) -> IoResult<()> {
    let file = File::create(path).map_err(|source| IoError::Create {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = BufWriter::new(file);
    let encoder = image::codecs::png::PngEncoder::new_with_quality(
        &mut out,
        image::codecs::png::CompressionType::Fast,
        // The Sub filter alone: on camera-like frames the adaptive choice (every filter tried on
        // every row) made files about 6 % smaller for about 1 ms more per 1280×720 frame.
        image::codecs::png::FilterType::Sub,
    );
    let write_error = |source| IoError::ImageWrite {
        path: path.to_path_buf(),
        source,
    };
    encode(encoder).map_err(write_error)?;
    // An OS error is one kind of `ImageError` (it reads as the OS error itself).
    std::io::Write::flush(&mut out).map_err(|e| write_error(image::ImageError::IoError(e)))
}
