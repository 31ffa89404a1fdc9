//! A minimal protobuf wire-format reader, enough to decode foxglove.RawImage and
//! foxglove.CameraCalibration by field number without generated code or a schema compiler.
//!
//! Unknown fields are skipped (forward compatible with newer schema versions); scalars are taken
//! from whatever wire type carries them, so both packed and unpacked repeated doubles work.

/// One field value as it appears on the wire.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WireValue<'a> {
    /// Wire type 0: varint (int32, int64, uint32, bool, enum).
    Varint(u64),
    /// Wire type 1: 8 little-endian bytes (double, fixed64).
    Fixed64(u64),
    /// Wire type 2: length-delimited (string, bytes, sub-message, packed repeated).
    Bytes(&'a [u8]),
    /// Wire type 5: 4 little-endian bytes (float, fixed32).
    Fixed32(u32),
}

impl WireValue<'_> {
    /// The value as an unsigned integer (varint or fixed width).
    pub fn as_u64(&self) -> Option<u64> {
        match *self {
            WireValue::Varint(v) | WireValue::Fixed64(v) => Some(v),
            WireValue::Fixed32(v) => Some(v as u64),
            WireValue::Bytes(_) => None,
        }
    }
}

/// Iterates the fields `(number, value)` of one message; yields one error and stops on a
/// malformed buffer.
pub struct Fields<'a> {
    buf: &'a [u8],
    pos: usize,
    failed: bool,
}

/// The fields of `buf`, a serialized message.
pub fn fields(buf: &[u8]) -> Fields<'_> {
    Fields {
        buf,
        pos: 0,
        failed: false,
    }
}

impl<'a> Fields<'a> {
    fn varint(&mut self) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = *self
                .buf
                .get(self.pos)
                .ok_or("protobuf: message ends inside a varint")?;
            self.pos += 1;
            v |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err("protobuf: varint longer than 10 bytes".into())
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| format!("protobuf: field of {n} bytes runs past the end of the message"))?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn next_field(&mut self) -> Result<(u32, WireValue<'a>), String> {
        let key = self.varint()?;
        let number = u32::try_from(key >> 3).map_err(|_| "protobuf: field number too large")?;
        let value = match key & 7 {
            0 => WireValue::Varint(self.varint()?),
            1 => {
                let b = self.take(8)?;
                WireValue::Fixed64(u64::from_le_bytes(
                    b.try_into().map_err(|_| "protobuf: bad fixed64")?,
                ))
            }
            2 => {
                let len = usize::try_from(self.varint()?).map_err(|_| "protobuf: length too large")?;
                WireValue::Bytes(self.take(len)?)
            }
            5 => {
                let b = self.take(4)?;
                WireValue::Fixed32(u32::from_le_bytes(
                    b.try_into().map_err(|_| "protobuf: bad fixed32")?,
                ))
            }
            t => return Err(format!("protobuf: unsupported wire type {t} (field {number})")),
        };
        Ok((number, value))
    }
}

impl<'a> Iterator for Fields<'a> {
    type Item = Result<(u32, WireValue<'a>), String>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.pos >= self.buf.len() {
            return None;
        }
        let r = self.next_field();
        self.failed = r.is_err();
        Some(r)
    }
}

/// A `google.protobuf.Timestamp` sub-message (seconds = 1, nanos = 2) as ns since the epoch;
/// negative times clamp to 0.
pub fn timestamp_ns(buf: &[u8]) -> Result<u64, String> {
    let (mut sec, mut nsec) = (0i64, 0i64);
    for f in fields(buf) {
        match f? {
            (1, v) => sec = v.as_u64().unwrap_or(0) as i64,
            (2, v) => nsec = v.as_u64().unwrap_or(0) as i32 as i64,
            _ => {}
        }
    }
    let ns = i128::from(sec) * 1_000_000_000 + i128::from(nsec);
    Ok(u64::try_from(ns.max(0)).unwrap_or(u64::MAX))
}

/// Appends doubles of a `repeated double` field: packed (one `Bytes`) or one `Fixed64` each.
pub fn push_doubles(out: &mut Vec<f64>, v: WireValue<'_>) -> Result<(), String> {
    match v {
        WireValue::Fixed64(bits) => out.push(f64::from_bits(bits)),
        WireValue::Bytes(b) => {
            if b.len() % 8 != 0 {
                return Err(format!("protobuf: packed doubles of {} bytes", b.len()));
            }
            out.extend(
                b.chunks_exact(8)
                    .filter_map(|c| c.try_into().ok().map(f64::from_le_bytes)),
            );
        }
        _ => return Err("protobuf: a repeated double has the wrong wire type".into()),
    }
    Ok(())
}

/// Encodes a varint (for tests and writers of protobuf fixtures).
pub fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// Encodes a length-delimited field.
pub fn put_bytes(out: &mut Vec<u8>, number: u32, bytes: &[u8]) {
    put_varint(out, (u64::from(number) << 3) | 2);
    put_varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// Encodes a fixed32 field.
pub fn put_fixed32(out: &mut Vec<u8>, number: u32, v: u32) {
    put_varint(out, (u64::from(number) << 3) | 5);
    out.extend_from_slice(&v.to_le_bytes());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors() {
        let mut m = Vec::new();
        put_fixed32(&mut m, 2, 32);
        put_bytes(&mut m, 4, b"rgb8");
        put_varint(&mut m, 9 << 3); // field 9, wire type 0 (varint)
        put_varint(&mut m, 300);
        let got: Vec<_> = fields(&m).collect::<Result<_, _>>().unwrap();
        assert_eq!(got[0], (2, WireValue::Fixed32(32)));
        assert_eq!(got[1], (4, WireValue::Bytes(b"rgb8")));
        assert_eq!(got[2], (9, WireValue::Varint(300)));
        let cut = &m[..m.len() - 1];
        assert!(fields(cut).any(|f| f.is_err()));
        let mut bad = Vec::new();
        put_bytes(&mut bad, 6, &[0; 10]);
        bad.truncate(5);
        assert!(fields(&bad).any(|f| f.is_err()));
    }
}
