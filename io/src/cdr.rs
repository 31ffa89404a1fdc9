//! A minimal CDR (OMG XCDR1, as ROS 2 serialises messages into MCAP) reader, enough to decode
//! `sensor_msgs/msg/Image` and `sensor_msgs/msg/CameraInfo` by hand.
//!
//! A message starts with a 4-byte encapsulation header (`00 00` big-endian, `00 01`
//! little-endian, then two option bytes). Each primitive is aligned to its own size (8 for
//! float64) counted from the end of the header; strings are a u32 length that includes the NUL,
//! sequences a u32 count. XCDR2 and parameter lists are rejected with a message saying so.

/// What is wrong with a CDR message: each variant names the field being read and, for a message
/// cut short, where.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// Fewer than the 4 bytes of the encapsulation header.
    #[error("CDR: message shorter than its 4-byte encapsulation header")]
    NoHeader,
    /// An encapsulation other than plain CDR (big- or little-endian).
    #[error(
        "CDR: encapsulation {:02x} {:02x} is not plain CDR (XCDR2 / parameter lists are not supported)",
        .0[0],
        .0[1]
    )]
    Encapsulation([u8; 2]),
    /// The message ends inside a field.
    #[error("CDR: message ends inside {field} ({need} bytes at offset {offset}, {have} left)")]
    Truncated {
        /// The field being read.
        field: String,
        /// Its offset in the message body (after the header), bytes.
        offset: usize,
        /// Bytes the field needs.
        need: usize,
        /// Bytes of the body after the offset.
        have: usize,
    },
    /// A string field that is not UTF-8.
    #[error("CDR: {field} is not UTF-8")]
    NotUtf8 {
        /// The field.
        field: String,
    },
    /// A sequence whose count cannot fit in the message (checked before allocating for it).
    #[error("CDR: {field} claims {count} doubles, more than the message holds")]
    TooLong {
        /// The field.
        field: String,
        /// The count the message gives.
        count: usize,
    },
}

/// Reads primitives from one CDR message.
pub struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    little: bool,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header and positions the reader after it.
    pub fn new(buf: &'a [u8]) -> Result<Self, CdrError> {
        let (head, body) = buf.split_at_checked(4).ok_or(CdrError::NoHeader)?;
        let little = match (head[0], head[1]) {
            (0, 0) => false,
            (0, 1) => true,
            (a, b) => return Err(CdrError::Encapsulation([a, b])),
        };
        Ok(Self { body, pos: 0, little })
    }

    fn align(&mut self, n: usize) {
        let rem = self.pos % n;
        if rem != 0 {
            self.pos += n - rem;
        }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], CdrError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.body.len())
            .ok_or_else(|| CdrError::Truncated {
                field: what.to_string(),
                offset: self.pos,
                need: n,
                have: self.body.len().saturating_sub(self.pos),
            })?;
        let s = &self.body[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], CdrError> {
        self.align(N);
        let b = self.take(N, what)?;
        let mut a = [0u8; N];
        a.copy_from_slice(b);
        Ok(a)
    }

    /// A u8 (also bool).
    pub fn u8(&mut self, what: &str) -> Result<u8, CdrError> {
        Ok(self.array::<1>(what)?[0])
    }

    /// A u32.
    pub fn u32(&mut self, what: &str) -> Result<u32, CdrError> {
        let a = self.array::<4>(what)?;
        Ok(if self.little {
            u32::from_le_bytes(a)
        } else {
            u32::from_be_bytes(a)
        })
    }

    /// An i32.
    pub fn i32(&mut self, what: &str) -> Result<i32, CdrError> {
        Ok(self.u32(what)? as i32)
    }

    /// A float64.
    pub fn f64(&mut self, what: &str) -> Result<f64, CdrError> {
        let a = self.array::<8>(what)?;
        Ok(if self.little {
            f64::from_le_bytes(a)
        } else {
            f64::from_be_bytes(a)
        })
    }

    /// A string (u32 length including the terminating NUL, then the bytes).
    pub fn string(&mut self, what: &str) -> Result<String, CdrError> {
        let len = self.u32(what)? as usize;
        let b = self.take(len, what)?;
        let b = b.strip_suffix(&[0]).unwrap_or(b);
        String::from_utf8(b.to_vec()).map_err(|_| CdrError::NotUtf8 {
            field: what.to_string(),
        })
    }

    /// A `uint8[]` sequence, borrowed.
    pub fn bytes(&mut self, what: &str) -> Result<&'a [u8], CdrError> {
        let len = self.u32(what)? as usize;
        self.take(len, what)
    }

    /// A `float64[]` sequence.
    pub fn f64_seq(&mut self, what: &str) -> Result<Vec<f64>, CdrError> {
        let len = self.u32(what)? as usize;
        if len > self.body.len() / 8 + 1 {
            return Err(CdrError::TooLong {
                field: what.to_string(),
                count: len,
            });
        }
        (0..len).map(|_| self.f64(what)).collect()
    }

    /// A `float64[N]` fixed array.
    pub fn f64_array(&mut self, n: usize, what: &str) -> Result<Vec<f64>, CdrError> {
        (0..n).map(|_| self.f64(what)).collect()
    }

    /// A `builtin_interfaces/Time` (sec i32, nanosec u32) as ns, negative clamped to 0.
    pub fn time_ns(&mut self, what: &str) -> Result<u64, CdrError> {
        let sec = self.i32(what)?;
        let nsec = self.u32(what)?;
        let ns = i64::from(sec) * 1_000_000_000 + i64::from(nsec);
        Ok(u64::try_from(ns).unwrap_or(0))
    }
}

/// Writes plain little-endian CDR: the MCAP writer's ROS 2 camera messages, and tests that need a
/// message from a second encoder.
#[derive(Default)]
pub struct CdrWriter {
    body: Vec<u8>,
}

impl CdrWriter {
    fn align(&mut self, n: usize) {
        while !self.body.len().is_multiple_of(n) {
            self.body.push(0);
        }
    }
    /// Appends a u8.
    pub fn u8(&mut self, v: u8) {
        self.body.push(v);
    }
    /// Appends a u32.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.body.extend_from_slice(&v.to_le_bytes());
    }
    /// Appends an i32.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.body.extend_from_slice(&v.to_le_bytes());
    }
    /// Appends a `builtin_interfaces/Time` (sec, nanosec) for a time in ns.
    pub fn time_ns(&mut self, ns: u64) {
        self.i32(i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX));
        self.u32((ns % 1_000_000_000) as u32);
    }
    /// Appends a float64.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.body.extend_from_slice(&v.to_le_bytes());
    }
    /// Appends a string with its NUL.
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.body.extend_from_slice(s.as_bytes());
        self.body.push(0);
    }
    /// Appends a byte sequence.
    pub fn bytes(&mut self, b: &[u8]) {
        self.u32(b.len() as u32);
        self.body.extend_from_slice(b);
    }
    /// Appends a byte sequence of `n` bytes that `fill` writes (no intermediate copy). CDR counts
    /// in u32: callers keep `n` below 4 GiB (frames are far smaller: the decoders cap them).
    pub fn bytes_with(&mut self, n: usize, fill: impl FnOnce(&mut [u8])) {
        debug_assert!(u32::try_from(n).is_ok(), "CDR sequence of {n} bytes");
        self.u32(n as u32);
        let start = self.body.len();
        self.body.resize(start + n, 0);
        fill(&mut self.body[start..]);
    }
    /// Appends a float64 sequence.
    pub fn f64_seq(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        self.f64_array(v);
    }
    /// Appends a fixed-size float64 array (no count).
    pub fn f64_array(&mut self, v: &[f64]) {
        for &x in v {
            self.f64(x);
        }
    }
    /// The message with its encapsulation header.
    pub fn finish(self) -> Vec<u8> {
        let mut out = vec![0, 1, 0, 0];
        out.extend(self.body);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_cut_short_says_where_and_by_how_much() {
        let mut w = CdrWriter::default();
        w.u32(7);
        w.string("frame");
        let mut bytes = w.finish();
        bytes.truncate(bytes.len() - 2);
        let mut r = CdrReader::new(&bytes).expect("header");
        assert_eq!(r.u32("height"), Ok(7));
        let e = r.string("frame_id").expect_err("cut");
        // The string's 6 bytes (with its NUL) start after the two u32s; 4 of them are left.
        assert_eq!(
            e,
            CdrError::Truncated {
                field: "frame_id".into(),
                offset: 8,
                need: 6,
                have: 4,
            }
        );
        assert_eq!(
            e.to_string(),
            "CDR: message ends inside frame_id (6 bytes at offset 8, 4 left)"
        );
        assert_eq!(
            CdrReader::new(&[0, 2, 0, 0]).err(),
            Some(CdrError::Encapsulation([0, 2]))
        );
        assert_eq!(CdrReader::new(&[0, 1]).err(), Some(CdrError::NoHeader));
    }
}
