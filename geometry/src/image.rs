//! The owned row-major image that every sharpy message and node passes around.
//! Colour `Image<[u8; 3]>`, depth `Image<u16>` (mm) or `Image<f32>` (m), mask `Image<u8>`, points.

use crate::error::GeometryError;

/// An owned, row-major image: pixel (x, y) — column x, row y — lives at `data[y·width + x]`.
///
/// The fields are private so that `data.len() == width × height` always holds; this is what lets
/// every accessor be panic-free. Zero-sized images (width or height 0) are allowed and empty.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Image<T> {
    width: u32,
    height: u32,
    data: Vec<T>,
}

impl<T: Clone> Image<T> {
    /// A `width × height` image with every pixel set to `fill`.
    pub fn new(width: u32, height: u32, fill: T) -> Self {
        let len = width as usize * height as usize;
        Self {
            width,
            height,
            data: vec![fill; len],
        }
    }

    /// Sets every pixel to `value`.
    pub fn fill(&mut self, value: T) {
        self.data.fill(value);
    }

    /// Makes this a `width × height` image with every pixel `fill`, reusing the allocation: a
    /// buffer re-shaped every frame (a crop that follows the hand) allocates only when it grows
    /// past the largest size it has had.
    pub fn reset(&mut self, width: u32, height: u32, fill: T) {
        self.data.clear();
        // Exactly what is asked: a buffer kept across frames would otherwise grow to twice the
        // largest size it ever held (amortised doubling).
        self.data.reserve_exact(width as usize * height as usize);
        self.data.resize(width as usize * height as usize, fill);
        (self.width, self.height) = (width, height);
    }
}

impl<T> Image<T> {
    /// Wraps row-major `data`; errors unless `data.len() == width × height`.
    pub fn from_vec(width: u32, height: u32, data: Vec<T>) -> Result<Self, GeometryError> {
        let expected = width as usize * height as usize;
        if data.len() != expected {
            return Err(GeometryError::ImageDataLength {
                width,
                height,
                expected,
                got: data.len(),
            });
        }
        Ok(Self { width, height, data })
    }

    /// Builds an image by calling `f(x, y)` for every pixel in row-major order.
    pub fn from_fn(width: u32, height: u32, mut f: impl FnMut(u32, u32) -> T) -> Self {
        let mut data = Vec::with_capacity(width as usize * height as usize);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Self { width, height, data }
    }

    /// Width in pixels (number of columns).
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels (number of rows).
    pub fn height(&self) -> u32 {
        self.height
    }

    /// `(width, height)`.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// True when the image has no pixels.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Linear index of pixel (x, y) into [`Image::data`], or `None` outside the image.
    pub fn index(&self, x: u32, y: u32) -> Option<usize> {
        (x < self.width && y < self.height).then(|| y as usize * self.width as usize + x as usize)
    }

    /// The pixel at column `x`, row `y`, or `None` outside the image.
    pub fn get(&self, x: u32, y: u32) -> Option<&T> {
        self.index(x, y).and_then(|i| self.data.get(i))
    }

    /// Mutable access to the pixel at (x, y), or `None` outside the image.
    pub fn get_mut(&mut self, x: u32, y: u32) -> Option<&mut T> {
        self.index(x, y).and_then(|i| self.data.get_mut(i))
    }

    /// Writes `value` at (x, y); returns false (and writes nothing) outside the image.
    pub fn set(&mut self, x: u32, y: u32, value: T) -> bool {
        match self.get_mut(x, y) {
            Some(p) => {
                *p = value;
                true
            }
            None => false,
        }
    }

    /// Row `y` as a slice, or `None` outside the image.
    pub fn row(&self, y: u32) -> Option<&[T]> {
        let w = self.width as usize;
        (y < self.height).then(|| &self.data[y as usize * w..(y as usize + 1) * w])
    }

    /// All pixels, row-major.
    pub fn data(&self) -> &[T] {
        &self.data
    }

    /// All pixels, row-major, mutable (the length cannot change).
    pub fn data_mut(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// Gives the pixel buffer back, row-major.
    pub fn into_data(self) -> Vec<T> {
        self.data
    }

    /// Iterates `(x, y, &pixel)` in row-major order.
    pub fn pixels(&self) -> impl Iterator<Item = (u32, u32, &T)> + '_ {
        let w = self.width.max(1);
        self.data
            .iter()
            .enumerate()
            .map(move |(i, p)| ((i % w as usize) as u32, (i / w as usize) as u32, p))
    }

    /// A new image of the same size with `f` applied to every pixel.
    pub fn map<U>(&self, f: impl FnMut(&T) -> U) -> Image<U> {
        Image {
            width: self.width,
            height: self.height,
            data: self.data.iter().map(f).collect(),
        }
    }

    /// Errors with [`GeometryError::SizeMismatch`] unless this image is `width × height`.
    pub fn check_size(&self, what: &'static str, width: u32, height: u32) -> Result<(), GeometryError> {
        if self.width == width && self.height == height {
            Ok(())
        } else {
            Err(GeometryError::SizeMismatch {
                what,
                expected_w: width,
                expected_h: height,
                got_w: self.width,
                got_h: self.height,
            })
        }
    }
}
