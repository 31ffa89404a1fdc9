//! The wire encoding of every pipeline message, for graphs that cross a process or a machine (the
//! zenoh bridge nodes): a fixed envelope, then the message's fields in declaration order.
//!
//! # Format (version [`WIRE_VERSION`])
//!
//! All integers and floats are little-endian; floats are IEEE 754 bit patterns, so a message
//! decodes to exactly the values that were encoded (NaN payloads included).
//!
//! | envelope field | bytes | meaning |
//! |---|---|---|
//! | magic | 4 | `SHRP` |
//! | version | 2 | [`WIRE_VERSION`] (a decoder refuses any other) |
//! | kind | 1 | [`Kind`]: 1 `Frame`, 2 `Hands`, 3 `Labelled`, 4 `Matches`, 5 `HandStates`, 6 `Uncertainties` |
//! | reserved | 1 | 0 |
//! | frame | 8 | the frame index the message belongs to |
//! | timestamp | 8 | the frame's capture time (ns; 0 when the sender does not know it) |
//! | length | 4 | bytes of the body that follows |
//!
//! The body uses these building blocks:
//!
//! - `bool`: one byte, 0 or 1; `Side`: 0 left, 1 right; `TrackStatus`: 0 initialized,
//!   1 tracking, 2 lost;
//! - fixed-size arrays: their elements in order, no length;
//! - `Option<T>`: one byte, 0 (none) or 1 followed by `T`;
//! - `Vec<T>`: a u32 count, then the elements; `String`: a u32 byte count, then UTF-8;
//! - `Image<T>`: u32 width, u32 height, then width × height pixels row by row, each pixel its
//!   channels in order.
//!
//! A struct is its fields in declaration order, with those building blocks (see the `Wire` impls
//! in this module's `types`). Decoding checks every length against the bytes that are left before
//! it allocates, so a damaged or hostile message is an error, never a large allocation or a panic.

mod types;

/// The version this build writes and reads.
pub const WIRE_VERSION: u16 = 3;
/// The envelope's first four bytes.
pub const MAGIC: [u8; 4] = *b"SHRP";
/// Bytes of the envelope before the body.
pub const ENVELOPE_BYTES: usize = 28;

/// Which message an envelope carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// [`crate::Frame`].
    Frame = 1,
    /// [`crate::Hands`].
    Hands = 2,
    /// [`crate::Labelled`].
    Labelled = 3,
    /// [`crate::Matches`].
    Matches = 4,
    /// [`crate::HandStates`].
    HandStates = 5,
    /// [`crate::Uncertainties`].
    Uncertainties = 6,
}

impl Kind {
    /// The kind of byte `b`, if it names one.
    pub fn from_byte(b: u8) -> Option<Kind> {
        use Kind::*;
        [Frame, Hands, Labelled, Matches, HandStates, Uncertainties]
            .into_iter()
            .find(|k| *k as u8 == b)
    }

    /// The message type's name, as a graph's port types are named.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Frame => "Frame",
            Kind::Hands => "Hands",
            Kind::Labelled => "Labelled",
            Kind::Matches => "Matches",
            Kind::HandStates => "HandStates",
            Kind::Uncertainties => "Uncertainties",
        }
    }
}

/// Why bytes did not decode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    /// Not an envelope of this format.
    #[error("not a sharpy wire message (no SHRP magic)")]
    Magic,
    /// Another version of the format.
    #[error("wire version {found}, this build reads version {WIRE_VERSION}")]
    Version {
        /// The version in the envelope.
        found: u16,
    },
    /// The envelope carries another message type than the one asked for.
    #[error("carries {found}, expected {expected}")]
    Kind {
        /// What the envelope says (its name, or the unknown byte).
        found: String,
        /// What the caller wanted.
        expected: &'static str,
    },
    /// A field is cut off or claims more bytes than are left.
    #[error("{what}: needs {needed} bytes, {left} left")]
    Truncated {
        /// Which field.
        what: &'static str,
        /// Bytes it needs.
        needed: u64,
        /// Bytes left in the message.
        left: usize,
    },
    /// A field holds a value outside its type (an enum tag, a bool, text that is not UTF-8).
    #[error("{what}: invalid value {value}")]
    Invalid {
        /// Which field.
        what: &'static str,
        /// The value found.
        value: u64,
    },
    /// Bytes follow the body's last field.
    #[error("{0} bytes after the message's last field")]
    Trailing(usize),
}

/// A message type with a wire encoding.
pub trait Wire: Sized {
    /// The kind written in the envelope.
    const KIND: Kind;
    /// Appends the body (no envelope).
    fn put(&self, w: &mut Writer);
    /// Reads a body written by [`Wire::put`].
    fn get(r: &mut Reader<'_>) -> Result<Self, WireError>;
}

/// The envelope of a message, read without decoding its body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Envelope {
    /// What the body is.
    pub kind: Kind,
    /// The frame index.
    pub frame: u64,
    /// The frame's capture time (ns).
    pub timestamp_ns: u64,
}

/// Encodes `msg` with its envelope.
pub fn encode<T: Wire>(msg: &T, frame: u64, timestamp_ns: u64) -> Vec<u8> {
    let mut w = Writer(Vec::with_capacity(ENVELOPE_BYTES + 1024));
    w.0.extend_from_slice(&MAGIC);
    w.u16(WIRE_VERSION);
    w.u8(T::KIND as u8);
    w.u8(0);
    w.u64(frame);
    w.u64(timestamp_ns);
    w.u32(0);
    msg.put(&mut w);
    let body = (w.0.len() - ENVELOPE_BYTES) as u32;
    w.0[ENVELOPE_BYTES - 4..ENVELOPE_BYTES].copy_from_slice(&body.to_le_bytes());
    w.0
}

/// Reads the envelope of `bytes` (checks magic, version, kind and body length).
pub fn envelope(bytes: &[u8]) -> Result<Envelope, WireError> {
    let mut r = Reader::new(bytes);
    if r.take(4, "magic")? != MAGIC {
        return Err(WireError::Magic);
    }
    let version = r.u16("version")?;
    if version != WIRE_VERSION {
        return Err(WireError::Version { found: version });
    }
    let kind_byte = r.u8("kind")?;
    let kind = Kind::from_byte(kind_byte).ok_or(WireError::Invalid {
        what: "kind",
        value: kind_byte.into(),
    })?;
    r.u8("reserved")?;
    let frame = r.u64("frame")?;
    let timestamp_ns = r.u64("timestamp")?;
    let len = r.u32("length")? as usize;
    if r.left() != len {
        return Err(if r.left() < len {
            WireError::Truncated {
                what: "body",
                needed: len as u64,
                left: r.left(),
            }
        } else {
            WireError::Trailing(r.left() - len)
        });
    }
    Ok(Envelope {
        kind,
        frame,
        timestamp_ns,
    })
}

/// Decodes a message of type `T` with its envelope.
pub fn decode<T: Wire>(bytes: &[u8]) -> Result<(Envelope, T), WireError> {
    let env = envelope(bytes)?;
    if env.kind != T::KIND {
        return Err(WireError::Kind {
            found: env.kind.name().into(),
            expected: T::KIND.name(),
        });
    }
    let mut r = Reader::new(&bytes[ENVELOPE_BYTES..]);
    let msg = T::get(&mut r)?;
    if r.left() > 0 {
        return Err(WireError::Trailing(r.left()));
    }
    Ok((env, msg))
}

/// Appends little-endian fields.
pub struct Writer(Vec<u8>);

impl Writer {
    /// One byte.
    pub fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    /// Two bytes.
    pub fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    /// Four bytes.
    pub fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    /// Eight bytes.
    pub fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    /// An f32's bits.
    pub fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }
    /// An f64's bits.
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    /// 0 or 1.
    pub fn bool(&mut self, v: bool) {
        self.u8(v as u8);
    }
    /// A count or byte length (u32; the pipeline's sizes are far below its range).
    pub fn len(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }
    /// Raw bytes.
    pub fn bytes(&mut self, b: &[u8]) {
        self.0.extend_from_slice(b);
    }
}

/// Reads little-endian fields, checking each against the bytes left.
pub struct Reader<'a> {
    bytes: &'a [u8],
}

impl<'a> Reader<'a> {
    /// Reads `bytes` from the start.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes }
    }

    /// Bytes not read yet.
    pub fn left(&self) -> usize {
        self.bytes.len()
    }

    /// The next `n` bytes.
    pub fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], WireError> {
        if n > self.bytes.len() {
            return Err(WireError::Truncated {
                what,
                needed: n as u64,
                left: self.bytes.len(),
            });
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        Ok(head)
    }

    fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], WireError> {
        let b = self.take(N, what)?;
        let mut out = [0u8; N];
        out.copy_from_slice(b);
        Ok(out)
    }

    /// One byte.
    pub fn u8(&mut self, what: &'static str) -> Result<u8, WireError> {
        Ok(self.array::<1>(what)?[0])
    }
    /// Two bytes.
    pub fn u16(&mut self, what: &'static str) -> Result<u16, WireError> {
        self.array(what).map(u16::from_le_bytes)
    }
    /// Four bytes.
    pub fn u32(&mut self, what: &'static str) -> Result<u32, WireError> {
        self.array(what).map(u32::from_le_bytes)
    }
    /// Eight bytes.
    pub fn u64(&mut self, what: &'static str) -> Result<u64, WireError> {
        self.array(what).map(u64::from_le_bytes)
    }
    /// An f32's bits.
    pub fn f32(&mut self, what: &'static str) -> Result<f32, WireError> {
        self.u32(what).map(f32::from_bits)
    }
    /// An f64's bits.
    pub fn f64(&mut self, what: &'static str) -> Result<f64, WireError> {
        self.u64(what).map(f64::from_bits)
    }
    /// 0 or 1.
    pub fn bool(&mut self, what: &'static str) -> Result<bool, WireError> {
        match self.u8(what)? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(WireError::Invalid {
                what,
                value: v.into(),
            }),
        }
    }
    /// A count of items of at least `item_bytes` each, checked against the bytes left (so that
    /// a damaged count never becomes a large allocation).
    pub fn count(&mut self, item_bytes: usize, what: &'static str) -> Result<usize, WireError> {
        let n = self.u32(what)? as usize;
        let needed = n as u64 * item_bytes.max(1) as u64;
        if needed > self.left() as u64 {
            return Err(WireError::Truncated {
                what,
                needed,
                left: self.left(),
            });
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests;
