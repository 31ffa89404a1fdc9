//! A small, defensive reader and writer for NumPy `.npy` arrays (format versions 1–3), the
//! members of a MANO `.npz`: numeric dtypes only, C or Fortran order, either byte order.

/// The values of an array, widened: floats to `f64`, integers to `i64` (unsigned values above
/// `i64::MAX` saturate, which only matters for "no parent" markers).
#[derive(Clone, Debug, PartialEq)]
pub enum NpyData {
    /// A float array (`f4`, `f8`).
    Float(Vec<f64>),
    /// An integer or boolean array (`i1`..`i8`, `u1`..`u8`, `b1`).
    Int(Vec<i64>),
}

/// A parsed array: shape, values in C (row-major) order, and the dtype string as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyArray {
    /// Dimensions (empty for a scalar).
    pub shape: Vec<usize>,
    /// Values, row-major.
    pub data: NpyData,
    /// The `descr` of the header, e.g. `<f8`.
    pub descr: String,
}

impl NpyArray {
    /// Number of elements.
    pub fn len(&self) -> usize {
        match &self.data {
            NpyData::Float(v) => v.len(),
            NpyData::Int(v) => v.len(),
        }
    }

    /// Whether the array has no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values as `f64` (integers converted).
    pub fn to_f64(&self) -> Vec<f64> {
        match &self.data {
            NpyData::Float(v) => v.clone(),
            NpyData::Int(v) => v.iter().map(|&x| x as f64).collect(),
        }
    }
}

const MAGIC: &[u8] = b"\x93NUMPY";

/// What is wrong with an `.npy` array. The caller adds the file and the array's name
/// ([`crate::ModelError::Npy`]).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum NpyError {
    /// The file does not start with `\x93NUMPY`.
    #[error("not an .npy array (bad magic)")]
    BadMagic,
    /// A format version other than 1, 2 or 3.
    #[error("unsupported .npy format version {0}")]
    Version(u8),
    /// The header is longer than the file.
    #[error("truncated .npy header")]
    TruncatedHeader,
    /// The header is not UTF-8 text.
    #[error("header is not text")]
    HeaderNotText,
    /// A key the header must have is absent (or, for `fortran_order`, not `True`/`False`).
    #[error("header has no {}'{key}'", if *key == "fortran_order" { "valid " } else { "" })]
    MissingKey {
        /// `descr`, `fortran_order` or `shape`.
        key: &'static str,
    },
    /// A shape that is not a tuple of sizes.
    #[error("bad shape {0:?}")]
    BadShape(String),
    /// A shape whose element or byte count overflows.
    #[error("shape too large")]
    ShapeTooLarge,
    /// A dtype string without a kind.
    #[error("bad dtype {0:?}")]
    BadDtype(String),
    /// A dtype other than the numeric ones read.
    #[error("unsupported dtype {0:?}")]
    UnsupportedDtype(String),
    /// Fewer data bytes than the shape needs.
    #[error("data truncated: shape {shape:?} of {descr} needs {need} bytes, found {found}")]
    TruncatedData {
        /// The shape in the header.
        shape: Vec<usize>,
        /// The dtype.
        descr: String,
        /// Bytes the shape needs.
        need: usize,
        /// Bytes present.
        found: usize,
    },
}

/// Parses one `.npy` file; the caller adds file and array names to an error.
pub fn parse_npy(bytes: &[u8]) -> Result<NpyArray, NpyError> {
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(NpyError::BadMagic);
    }
    let major = bytes[6];
    let (header_len, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10usize),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(NpyError::TruncatedHeader);
            }
            let n = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
            (n as usize, 12)
        }
        v => return Err(NpyError::Version(v)),
    };
    let end = start
        .checked_add(header_len)
        .filter(|&e| e <= bytes.len())
        .ok_or(NpyError::TruncatedHeader)?;
    let header = std::str::from_utf8(&bytes[start..end]).map_err(|_| NpyError::HeaderNotText)?;
    let descr = dict_value(header, "descr").ok_or(NpyError::MissingKey { key: "descr" })?;
    let descr = descr.trim_matches(|c| c == '\'' || c == '"').to_string();
    let fortran = match dict_value(header, "fortran_order").map(str::trim) {
        Some("True") => true,
        Some("False") => false,
        _ => return Err(NpyError::MissingKey { key: "fortran_order" }),
    };
    let shape = parse_shape(dict_value(header, "shape").ok_or(NpyError::MissingKey { key: "shape" })?)?;
    let count = shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or(NpyError::ShapeTooLarge)?;
    let (kind, size, big) = parse_descr(&descr)?;
    let nbytes = count.checked_mul(size).ok_or(NpyError::ShapeTooLarge)?;
    let body = &bytes[end..];
    if body.len() < nbytes {
        return Err(NpyError::TruncatedData {
            found: body.len(),
            shape,
            descr,
            need: nbytes,
        });
    }
    let body = &body[..nbytes];
    let word = |i: usize| -> [u8; 8] {
        let mut w = [0u8; 8];
        let chunk = &body[i * size..(i + 1) * size];
        if big {
            for (k, b) in chunk.iter().rev().enumerate() {
                w[k] = *b;
            }
        } else {
            w[..size].copy_from_slice(chunk);
        }
        w
    };
    let mut data = match (kind, size) {
        ('f', 8) => NpyData::Float((0..count).map(|i| f64::from_le_bytes(word(i))).collect()),
        ('f', 4) => NpyData::Float(
            (0..count)
                .map(|i| {
                    let w = word(i);
                    f32::from_le_bytes([w[0], w[1], w[2], w[3]]) as f64
                })
                .collect(),
        ),
        ('i', _) => NpyData::Int(
            (0..count)
                .map(|i| {
                    // Sign-extend from `size` bytes.
                    let raw = u64::from_le_bytes(word(i));
                    let shift = 64 - 8 * size as u32;
                    ((raw << shift) as i64) >> shift
                })
                .collect(),
        ),
        ('u', _) | ('b', 1) => NpyData::Int(
            (0..count)
                .map(|i| i64::try_from(u64::from_le_bytes(word(i))).unwrap_or(i64::MAX))
                .collect(),
        ),
        _ => return Err(NpyError::UnsupportedDtype(descr)),
    };
    if fortran && shape.len() > 1 {
        data = match data {
            NpyData::Float(v) => NpyData::Float(fortran_to_c(&v, &shape)),
            NpyData::Int(v) => NpyData::Int(fortran_to_c(&v, &shape)),
        };
    }
    Ok(NpyArray { shape, data, descr })
}

/// Reorders column-major values to row-major.
fn fortran_to_c<T: Copy>(v: &[T], shape: &[usize]) -> Vec<T> {
    let n = shape.len();
    let mut fstride = vec![1usize; n];
    for k in 1..n {
        fstride[k] = fstride[k - 1] * shape[k - 1];
    }
    let mut idx = vec![0usize; n];
    let mut out = Vec::with_capacity(v.len());
    for _ in 0..v.len() {
        let off: usize = idx.iter().zip(&fstride).map(|(i, s)| i * s).sum();
        out.push(v[off]);
        // Increment the multi-index in C order (last axis fastest).
        for k in (0..n).rev() {
            idx[k] += 1;
            if idx[k] < shape[k] {
                break;
            }
            idx[k] = 0;
        }
    }
    out
}

/// (kind, item size, big-endian) of a dtype string such as `<f8`, `|u1`, `>i4`.
fn parse_descr(descr: &str) -> Result<(char, usize, bool), NpyError> {
    let mut chars = descr.chars();
    let (order, rest) = match chars.next() {
        Some(c @ ('<' | '>' | '|' | '=')) => (c, chars.as_str()),
        _ => ('=', descr),
    };
    let mut rc = rest.chars();
    let kind = rc.next().ok_or_else(|| NpyError::BadDtype(descr.to_string()))?;
    let size: usize = rc
        .as_str()
        .parse()
        .map_err(|_| NpyError::UnsupportedDtype(descr.to_string()))?;
    let ok = matches!(
        (kind, size),
        ('f', 4 | 8) | ('i', 1 | 2 | 4 | 8) | ('u', 1 | 2 | 4 | 8) | ('b', 1)
    );
    if !ok {
        return Err(NpyError::UnsupportedDtype(descr.to_string()));
    }
    Ok((kind, size, order == '>'))
}

/// The raw text of `key`'s value in a Python dict literal (up to the next top-level comma).
fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let pos = header
        .find(&format!("'{key}'"))
        .or_else(|| header.find(&format!("\"{key}\"")))?;
    let after = &header[pos + key.len() + 2..];
    let colon = after.find(':')?;
    let value = after[colon + 1..].trim_start();
    let mut depth = 0i32;
    for (i, c) in value.char_indices() {
        match c {
            '(' | '[' => depth += 1,
            ')' | ']' => {
                depth -= 1;
                if depth < 0 {
                    return Some(value[..i].trim());
                }
                if depth == 0 && value.starts_with('(') {
                    return Some(value[..=i].trim());
                }
            }
            ',' | '}' if depth == 0 => return Some(value[..i].trim()),
            _ => {}
        }
    }
    None
}

/// Parses a shape tuple like `(778, 3)`, `(45,)` or `()`.
fn parse_shape(text: &str) -> Result<Vec<usize>, NpyError> {
    let inner = text
        .trim()
        .strip_prefix('(')
        .and_then(|t| t.strip_suffix(')'))
        .ok_or_else(|| NpyError::BadShape(text.to_string()))?;
    inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.trim_end_matches('L')
                .parse::<usize>()
                .map_err(|_| NpyError::BadShape(text.to_string()))
        })
        .collect()
}

fn header_bytes(descr: &str, shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_txt = if shape.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut h = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_txt}, }}");
    // Pad with spaces so that the data starts on a 64-byte boundary (format 1.0).
    let total = MAGIC.len() + 4 + h.len() + 1;
    h.push_str(&" ".repeat((64 - total % 64) % 64));
    h.push('\n');
    let mut out = MAGIC.to_vec();
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    out.extend_from_slice(h.as_bytes());
    out
}

/// Serialises a row-major `f64` array as `<f8`.
pub fn write_npy_f64(shape: &[usize], data: &[f64]) -> Vec<u8> {
    let mut out = header_bytes("<f8", shape);
    for x in data {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}

/// Serialises a row-major integer array as `<i8`.
pub fn write_npy_i64(shape: &[usize], data: &[i64]) -> Vec<u8> {
    let mut out = header_bytes("<i8", shape);
    for x in data {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}

/// Serialises a row-major integer array as `<i4` (values must fit).
pub fn write_npy_i32(shape: &[usize], data: &[i32]) -> Vec<u8> {
    let mut out = header_bytes("<i4", shape);
    for x in data {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}
