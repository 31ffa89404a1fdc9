//! ROS 1 bag files (format 2.0), read record by record: the container under the `realsense_bag`
//! source. Chunks (uncompressed, bz2 or lz4) are opened one at a time, so memory is one chunk.
//!
//! The format (wiki.ros.org/Bags/Format/2.0): the line `#ROSBAG V2.0\n`, then records, each a
//! header (`u32` length, then fields `u32 len | name=value`) and data (`u32` length, bytes). The
//! `op` field names the record: 0x02 message data, 0x03 bag header, 0x04 index data, 0x05 chunk,
//! 0x06 chunk info, 0x07 connection. Messages and connections sit inside chunks; the index
//! records after them are not needed to read the file front to back, so a bag cut short (a
//! recording that was not closed) still yields every message before the cut.

use std::collections::BTreeMap;
use std::io::Read;

/// The first line of every bag of format 2.0.
pub const MAGIC: &[u8; 13] = b"#ROSBAG V2.0\n";

/// The longest record header read, bytes (a connection's message definition is a few kB).
pub const MAX_HEADER_BYTES: usize = 1 << 20;

/// The longest record (and chunk, compressed or not) read, bytes: as for MCAP, a 4K RGB image
/// is 25 MB, and a damaged length must not become a buffer of gigabytes.
pub const MAX_RECORD_BYTES: usize = crate::mcap_read::MAX_RECORD_BYTES;

/// What is wrong with a bag: where (the byte offset of the record in the file, or of the chunk
/// holding it) and what.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The file could not be read.
    #[error("reading: {0}")]
    Io(#[from] std::io::Error),
    /// The file is not a ROS 1 bag of format 2.0.
    #[error("not a ROS 1 bag (format 2.0): it starts with {0:?}, not \"#ROSBAG V2.0\"")]
    NotABag(String),
    /// A record does not follow the format.
    #[error("record at byte {offset}: {}{source}", if *in_chunk { "in the chunk: " } else { "" })]
    Malformed {
        /// Byte offset of the record (for a record inside a chunk: of the chunk).
        offset: u64,
        /// Whether the record is one inside the chunk at `offset`.
        in_chunk: bool,
        /// What is wrong.
        #[source]
        source: RecordError,
    },
}

/// What is wrong with one record of a bag (its place is [`BagError::Malformed`]'s).
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A header's field length is cut short.
    #[error("{header}: a field length is cut short")]
    FieldLength {
        /// Which header (`the record header`, `a connection's data`).
        header: &'static str,
    },
    /// A header's field runs past the header.
    #[error("{header}: a field of {len} bytes runs past the header")]
    FieldPastHeader {
        /// Which header.
        header: &'static str,
        /// The field's claimed length.
        len: u32,
    },
    /// A header field that is not `name=value`.
    #[error("{header}: a field has no '=' (name=value)")]
    FieldNoEquals {
        /// Which header.
        header: &'static str,
    },
    /// A field the record needs is absent.
    #[error("{record} has no {field:?} field")]
    MissingField {
        /// Which record (`a message record`, `connection 3 (/camera)`, …).
        record: String,
        /// The field's name.
        field: &'static str,
    },
    /// A fixed-size field of another size.
    #[error("{record}: {field:?} is {len} bytes, not {expected}")]
    FieldSize {
        /// Which record.
        record: String,
        /// The field's name.
        field: &'static str,
        /// Its length.
        len: usize,
        /// The length the format gives it.
        expected: usize,
    },
    /// A text field that is not UTF-8.
    #[error("{record}: {field:?} is not UTF-8")]
    NotUtf8 {
        /// Which record.
        record: String,
        /// The field's name.
        field: &'static str,
    },
    /// The `op` field is not one byte.
    #[error("the op field is {0} bytes, not 1")]
    OpSize(usize),
    /// No `op` field.
    #[error("the record header has no op field")]
    NoOp,
    /// A length beyond what is read (a damaged length must not become a huge buffer).
    #[error("{what} claims {len} bytes, more than the {limit} read")]
    TooLong {
        /// What claims it (`the record header`, `the record data`).
        what: &'static str,
        /// The claimed length.
        len: usize,
        /// The most that is read.
        limit: usize,
    },
    /// The file could not be read.
    #[error("{what}: {source}")]
    Read {
        /// What was being read.
        what: &'static str,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// The file ends inside a header or data.
    #[error("{what} is cut short: {got} of {len} bytes (the file ends)")]
    CutShort {
        /// What was being read.
        what: &'static str,
        /// Bytes read.
        got: usize,
        /// Bytes claimed.
        len: usize,
    },
    /// The file ends inside a record's header length.
    #[error("the header length is cut short (the file ends)")]
    HeaderLengthCutShort,
    /// The file ends inside a record's data length.
    #[error("the data length is cut short (the file ends)")]
    DataLengthCutShort,
    /// A message before the connection record it refers to.
    #[error("a message on connection {0} comes before that connection's record")]
    UnknownConnection(u32),
    /// A connection record that disagrees with an earlier one of the same id.
    #[error(
        "connection {conn} is {} ({}) here but {} ({}) before",
        here.topic,
        here.msg_type,
        before.topic,
        before.msg_type
    )]
    ConnectionChanged {
        /// The connection id.
        conn: u32,
        /// The connection as this record gives it (boxed: the two are rare and large).
        here: Box<Connection>,
        /// The connection as an earlier record gave it.
        before: Box<Connection>,
    },
    /// A chunk inside a chunk.
    #[error("a chunk inside a chunk")]
    NestedChunk,
    /// An op code this reader does not know (or one out of place).
    #[error("unexpected record op 0x{0:02x}")]
    UnexpectedOp(u8),
    /// A record of a chunk whose header length is cut short.
    #[error("a header length is cut short")]
    ChunkHeaderLength,
    /// A record of a chunk whose header runs past the chunk.
    #[error("a header of {0} bytes runs past the chunk")]
    ChunkHeaderPastEnd(u32),
    /// A record of a chunk whose data length is cut short.
    #[error("a data length is cut short")]
    ChunkDataLength,
    /// A record of a chunk whose data runs past the chunk.
    #[error("data of {0} bytes runs past the chunk")]
    ChunkDataPastEnd(u32),
    /// A chunk bigger uncompressed than is read.
    #[error("a chunk claims {size} bytes uncompressed, more than the {limit} read")]
    ChunkTooLarge {
        /// The chunk's `size` field.
        size: usize,
        /// The most that is read.
        limit: usize,
    },
    /// A chunk whose compressed bytes do not decompress.
    #[error("{compression} chunk does not decompress: {source}")]
    Decompress {
        /// `lz4` or `bz2`.
        compression: String,
        /// What the decompressor said.
        #[source]
        source: std::io::Error,
    },
    /// A compression this reader does not know.
    #[error("chunk compression {0:?}: only none, lz4 and bz2 are read")]
    Compression(String),
    /// A chunk that holds another number of bytes than its header says.
    #[error(
        "a {compression} chunk holds {}{} bytes, its header says {size}",
        (*got).min(*size),
        if got > size { "+" } else { "" }
    )]
    ChunkSize {
        /// The chunk's compression.
        compression: String,
        /// Bytes it decompressed to (at most `size + 1`: one past tells that it holds more).
        got: usize,
        /// The chunk's `size` field.
        size: usize,
    },
}

/// A connection: one topic with one message type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Connection {
    /// The topic, e.g. `/device_0/sensor_0/Depth_0/image/data`.
    pub topic: String,
    /// The message type, e.g. `sensor_msgs/Image`.
    pub msg_type: String,
}

/// One message as the bag holds it: its connection, its record time and its serialized bytes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagMessage {
    /// The connection id (see [`BagReader::connection`]).
    pub conn: u32,
    /// The record time, ns (when the recorder wrote it, not the sensor's stamp).
    pub time_ns: u64,
    /// The ROS 1 serialized message.
    pub data: Vec<u8>,
}

/// Record op codes.
mod op {
    pub const MESSAGE: u8 = 0x02;
    pub const BAG_HEADER: u8 = 0x03;
    pub const INDEX: u8 = 0x04;
    pub const CHUNK: u8 = 0x05;
    pub const CHUNK_INFO: u8 = 0x06;
    pub const CONNECTION: u8 = 0x07;
}

/// A record's header fields, by name.
struct Fields<'a>(Vec<(&'a [u8], &'a [u8])>);

impl<'a> Fields<'a> {
    /// Splits `len | name=value` fields; `what` names the header in errors.
    fn parse(mut bytes: &'a [u8], what: &'static str) -> Result<Self, RecordError> {
        let mut fields = Vec::new();
        while !bytes.is_empty() {
            let (len, rest) = split_u32(bytes).ok_or(RecordError::FieldLength { header: what })?;
            let field = rest
                .get(..len as usize)
                .ok_or(RecordError::FieldPastHeader { header: what, len })?;
            let eq = field
                .iter()
                .position(|&b| b == b'=')
                .ok_or(RecordError::FieldNoEquals { header: what })?;
            fields.push((&field[..eq], &field[eq + 1..]));
            bytes = &rest[len as usize..];
        }
        Ok(Fields(fields))
    }

    fn get(&self, name: &str) -> Option<&'a [u8]> {
        self.0
            .iter()
            .find(|(n, _)| *n == name.as_bytes())
            .map(|(_, v)| *v)
    }

    fn require(&self, name: &'static str, what: &str) -> Result<&'a [u8], RecordError> {
        self.get(name).ok_or_else(|| RecordError::MissingField {
            record: what.to_string(),
            field: name,
        })
    }

    /// A fixed-size field of `N` bytes.
    fn fixed<const N: usize>(&self, name: &'static str, what: &str) -> Result<[u8; N], RecordError> {
        let v = self.require(name, what)?;
        v.try_into().map_err(|_| RecordError::FieldSize {
            record: what.to_string(),
            field: name,
            len: v.len(),
            expected: N,
        })
    }

    fn u32(&self, name: &'static str, what: &str) -> Result<u32, RecordError> {
        self.fixed(name, what).map(u32::from_le_bytes)
    }

    fn text(&self, name: &'static str, what: &str) -> Result<String, RecordError> {
        let v = self.require(name, what)?;
        String::from_utf8(v.to_vec()).map_err(|_| RecordError::NotUtf8 {
            record: what.to_string(),
            field: name,
        })
    }

    fn op(&self) -> Result<u8, RecordError> {
        match self.get("op") {
            Some([op]) => Ok(*op),
            Some(v) => Err(RecordError::OpSize(v.len())),
            None => Err(RecordError::NoOp),
        }
    }

    /// A ROS time field (`u32` seconds, `u32` nanoseconds) in ns.
    fn time_ns(&self, name: &'static str, what: &str) -> Result<u64, RecordError> {
        let b: [u8; 8] = self.fixed(name, what)?;
        let sec = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        let nsec = u32::from_le_bytes([b[4], b[5], b[6], b[7]]);
        Ok(u64::from(sec) * 1_000_000_000 + u64::from(nsec))
    }
}

fn split_u32(b: &[u8]) -> Option<(u32, &[u8])> {
    let (head, rest) = b.split_first_chunk::<4>()?;
    Some((u32::from_le_bytes(*head), rest))
}

/// Reads `len` bytes (believed up to `limit`), growing the buffer only as bytes arrive, so that
/// a damaged length in a short file allocates no more than the file holds.
fn read_exact_bounded<R: Read>(
    r: &mut R,
    len: u32,
    limit: usize,
    what: &'static str,
) -> Result<Vec<u8>, RecordError> {
    let len = len as usize;
    if len > limit {
        return Err(RecordError::TooLong { what, len, limit });
    }
    let mut buf = Vec::with_capacity(len.min(1 << 20));
    r.take(len as u64)
        .read_to_end(&mut buf)
        .map_err(|source| RecordError::Read { what, source })?;
    if buf.len() != len {
        return Err(RecordError::CutShort {
            what,
            got: buf.len(),
            len,
        });
    }
    Ok(buf)
}

/// A record's header and data bytes.
type RawRecord = (Vec<u8>, Vec<u8>);

/// A decompressed chunk, its records read from `pos` on.
struct OpenChunk {
    offset: u64,
    data: Vec<u8>,
    pos: usize,
}

/// Reads the messages of a bag front to back.
pub struct BagReader<R: Read> {
    input: R,
    offset: u64,
    started: bool,
    chunk: Option<OpenChunk>,
    connections: BTreeMap<u32, Connection>,
}

impl<R: Read> BagReader<R> {
    /// A reader of `input`, a bag's bytes from the start (its first line is checked on the first
    /// read).
    pub fn new(input: R) -> Self {
        Self {
            input,
            offset: 0,
            started: false,
            chunk: None,
            connections: BTreeMap::new(),
        }
    }

    /// The connection `id`, once its record has been read (always before its messages).
    pub fn connection(&self, id: u32) -> Option<&Connection> {
        self.connections.get(&id)
    }

    /// Every connection read so far.
    pub fn connections(&self) -> impl Iterator<Item = (u32, &Connection)> {
        self.connections.iter().map(|(&id, c)| (id, c))
    }

    /// The next message, `Ok(None)` at the end of the file.
    pub fn next_message(&mut self) -> Result<Option<BagMessage>, BagError> {
        if !self.started {
            self.check_magic()?;
        }
        loop {
            if let Some(mut chunk) = self.chunk.take()
                && chunk.pos < chunk.data.len()
            {
                let offset = chunk.offset;
                let malformed = |source| BagError::Malformed {
                    offset,
                    in_chunk: true,
                    source,
                };
                let (header, data, next) = record_in(&chunk.data, chunk.pos).map_err(malformed)?;
                let message = self.record(header, data.to_vec(), true).map_err(malformed)?;
                chunk.pos = next;
                self.chunk = Some(chunk);
                if message.is_some() {
                    return Ok(message);
                }
                continue;
            }
            let offset = self.offset;
            let Some((header, data)) = self.read_record()? else {
                return Ok(None);
            };
            let malformed = |source| BagError::Malformed {
                offset,
                in_chunk: false,
                source,
            };
            let fields = Fields::parse(&header, "the record header").map_err(malformed)?;
            if fields.op().map_err(malformed)? == op::CHUNK {
                let data = open_chunk(&fields, data).map_err(malformed)?;
                self.chunk = Some(OpenChunk { offset, data, pos: 0 });
                continue;
            }
            if let Some(m) = self.record(&header, data, false).map_err(malformed)? {
                return Ok(Some(m));
            }
        }
    }

    fn check_magic(&mut self) -> Result<(), BagError> {
        let mut head = Vec::with_capacity(MAGIC.len());
        (&mut self.input)
            .take(MAGIC.len() as u64)
            .read_to_end(&mut head)?;
        if head != MAGIC {
            return Err(BagError::NotABag(String::from_utf8_lossy(&head).into_owned()));
        }
        self.offset = MAGIC.len() as u64;
        self.started = true;
        Ok(())
    }

    /// The next top-level record's header and data; `None` at a clean end of the file.
    fn read_record(&mut self) -> Result<Option<RawRecord>, BagError> {
        let offset = self.offset;
        let malformed = |source| BagError::Malformed {
            offset,
            in_chunk: false,
            source,
        };
        let mut len = [0u8; 4];
        let mut got = 0;
        while got < 4 {
            match self.input.read(&mut len[got..])? {
                0 if got == 0 => return Ok(None),
                0 => return Err(malformed(RecordError::HeaderLengthCutShort)),
                n => got += n,
            }
        }
        let header = read_exact_bounded(
            &mut self.input,
            u32::from_le_bytes(len),
            MAX_HEADER_BYTES,
            "the record header",
        )
        .map_err(malformed)?;
        let mut len = [0u8; 4];
        self.input
            .read_exact(&mut len)
            .map_err(|_| malformed(RecordError::DataLengthCutShort))?;
        let data = read_exact_bounded(
            &mut self.input,
            u32::from_le_bytes(len),
            MAX_RECORD_BYTES,
            "the record data",
        )
        .map_err(malformed)?;
        self.offset += 8 + header.len() as u64 + data.len() as u64;
        Ok(Some((header, data)))
    }

    /// Handles a record other than a chunk: a message is returned, a connection remembered, the
    /// index records skipped.
    fn record(
        &mut self,
        header: &[u8],
        data: Vec<u8>,
        in_chunk: bool,
    ) -> Result<Option<BagMessage>, RecordError> {
        let fields = Fields::parse(header, "the record header")?;
        match fields.op()? {
            op::MESSAGE => {
                let conn = fields.u32("conn", "a message record")?;
                if !self.connections.contains_key(&conn) {
                    return Err(RecordError::UnknownConnection(conn));
                }
                let time_ns = fields.time_ns("time", "a message record")?;
                Ok(Some(BagMessage { conn, time_ns, data }))
            }
            op::CONNECTION => {
                let conn = fields.u32("conn", "a connection record")?;
                let topic = fields.text("topic", "a connection record")?;
                let inner = Fields::parse(&data, "a connection's data")?;
                let msg_type = inner.text("type", &format!("connection {conn} ({topic})"))?;
                let c = Connection { topic, msg_type };
                match self.connections.get(&conn) {
                    // The summary after the chunks repeats every connection.
                    Some(known) if *known != c => {
                        return Err(RecordError::ConnectionChanged {
                            conn,
                            here: Box::new(c),
                            before: Box::new(known.clone()),
                        });
                    }
                    Some(_) => {}
                    None => {
                        self.connections.insert(conn, c);
                    }
                }
                Ok(None)
            }
            op::BAG_HEADER | op::INDEX | op::CHUNK_INFO if !in_chunk => Ok(None),
            op::CHUNK if in_chunk => Err(RecordError::NestedChunk),
            other => Err(RecordError::UnexpectedOp(other)),
        }
    }
}

/// The record at `pos` of a chunk's bytes: header, data and where the next begins.
fn record_in(bytes: &[u8], pos: usize) -> Result<(&[u8], &[u8], usize), RecordError> {
    let rest = bytes.get(pos..).unwrap_or_default();
    let (hlen, rest) = split_u32(rest).ok_or(RecordError::ChunkHeaderLength)?;
    let header = rest
        .get(..hlen as usize)
        .ok_or(RecordError::ChunkHeaderPastEnd(hlen))?;
    let rest = &rest[hlen as usize..];
    let (dlen, rest) = split_u32(rest).ok_or(RecordError::ChunkDataLength)?;
    let data = rest
        .get(..dlen as usize)
        .ok_or(RecordError::ChunkDataPastEnd(dlen))?;
    Ok((header, data, pos + 8 + hlen as usize + dlen as usize))
}

/// A chunk's records, decompressed; its `size` must be what comes out.
fn open_chunk(fields: &Fields<'_>, data: Vec<u8>) -> Result<Vec<u8>, RecordError> {
    let compression = fields.text("compression", "a chunk record")?;
    let size = fields.u32("size", "a chunk record")? as usize;
    if size > MAX_RECORD_BYTES {
        return Err(RecordError::ChunkTooLarge {
            size,
            limit: MAX_RECORD_BYTES,
        });
    }
    let decompress = |r: &mut dyn Read| -> Result<Vec<u8>, RecordError> {
        let mut out = Vec::with_capacity(size.min(1 << 24));
        // One byte past the size tells a chunk that holds more than it says.
        r.take(size as u64 + 1)
            .read_to_end(&mut out)
            .map_err(|source| RecordError::Decompress {
                compression: compression.clone(),
                source,
            })?;
        Ok(out)
    };
    let out = match compression.as_str() {
        "none" => data,
        "lz4" => decompress(&mut lz4_flex::frame::FrameDecoder::new(&data[..]))?,
        "bz2" => decompress(&mut bzip2::read::BzDecoder::new(&data[..]))?,
        other => return Err(RecordError::Compression(other.to_string())),
    };
    if out.len() != size {
        return Err(RecordError::ChunkSize {
            compression,
            got: out.len(),
            size,
        });
    }
    Ok(out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// One record: header fields and data.
    pub(crate) fn record(fields: &[(&str, &[u8])], data: &[u8]) -> Vec<u8> {
        let mut header = Vec::new();
        for (name, value) in fields {
            let len = (name.len() + 1 + value.len()) as u32;
            header.extend(len.to_le_bytes());
            header.extend(name.as_bytes());
            header.push(b'=');
            header.extend(*value);
        }
        let mut out = Vec::new();
        out.extend((header.len() as u32).to_le_bytes());
        out.extend(header);
        out.extend((data.len() as u32).to_le_bytes());
        out.extend(data);
        out
    }

    pub(crate) fn connection(conn: u32, topic: &str, msg_type: &str) -> Vec<u8> {
        let inner = record(&[("topic", topic.as_bytes()), ("type", msg_type.as_bytes())], &[]);
        // A connection's data is a header's fields without the two lengths around them.
        let hlen = u32::from_le_bytes([inner[0], inner[1], inner[2], inner[3]]) as usize;
        record(
            &[
                ("op", &[op::CONNECTION]),
                ("conn", &conn.to_le_bytes()),
                ("topic", topic.as_bytes()),
            ],
            &inner[4..4 + hlen],
        )
    }

    pub(crate) fn message(conn: u32, sec: u32, data: &[u8]) -> Vec<u8> {
        let mut time = sec.to_le_bytes().to_vec();
        time.extend(7u32.to_le_bytes());
        record(
            &[
                ("op", &[op::MESSAGE]),
                ("conn", &conn.to_le_bytes()),
                ("time", &time),
            ],
            data,
        )
    }

    pub(crate) fn chunk(compression: &str, records: &[u8]) -> Vec<u8> {
        let data = match compression {
            "lz4" => {
                let mut w = lz4_flex::frame::FrameEncoder::new(Vec::new());
                std::io::Write::write_all(&mut w, records).unwrap();
                w.finish().unwrap()
            }
            "bz2" => {
                let mut w = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::fast());
                std::io::Write::write_all(&mut w, records).unwrap();
                w.finish().unwrap()
            }
            _ => records.to_vec(),
        };
        record(
            &[
                ("op", &[op::CHUNK]),
                ("compression", compression.as_bytes()),
                ("size", &(records.len() as u32).to_le_bytes()),
            ],
            &data,
        )
    }

    pub(crate) fn bag(body: &[Vec<u8>]) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        out.extend(record(&[("op", &[op::BAG_HEADER])], &[b' '; 16]));
        for b in body {
            out.extend(b);
        }
        out
    }

    fn read_all(bytes: &[u8]) -> (Vec<BagMessage>, Option<BagError>) {
        let mut r = BagReader::new(bytes);
        let mut out = Vec::new();
        loop {
            match r.next_message() {
                Ok(Some(m)) => out.push(m),
                Ok(None) => return (out, None),
                Err(e) => return (out, Some(e)),
            }
        }
    }

    #[test]
    fn messages_come_out_of_every_kind_of_chunk_in_order() {
        for compression in ["none", "lz4", "bz2"] {
            let mut inner = connection(0, "/a", "std_msgs/Float32");
            inner.extend(message(0, 1, b"one"));
            inner.extend(connection(1, "/b", "std_msgs/UInt32"));
            inner.extend(message(1, 2, b"two"));
            let bytes = bag(&[
                chunk(compression, &inner),
                chunk(compression, &message(0, 3, b"three")),
            ]);
            let (msgs, err) = read_all(&bytes);
            assert!(err.is_none(), "{compression}: {err:?}");
            let got: Vec<(u32, u64, &[u8])> = msgs.iter().map(|m| (m.conn, m.time_ns, &m.data[..])).collect();
            assert_eq!(
                got,
                vec![
                    (0, 1_000_000_007, &b"one"[..]),
                    (1, 2_000_000_007, &b"two"[..]),
                    (0, 3_000_000_007, &b"three"[..])
                ],
                "{compression}"
            );
        }
    }

    #[test]
    fn a_bag_cut_short_yields_what_came_before_then_says_where() {
        let mut inner = connection(0, "/a", "std_msgs/Float32");
        inner.extend(message(0, 1, b"one"));
        let mut bytes = bag(&[chunk("none", &inner), chunk("none", &message(0, 2, b"two"))]);
        bytes.truncate(bytes.len() - 2);
        let (msgs, err) = read_all(&bytes);
        assert_eq!(msgs.len(), 1);
        let e = err.expect("cut").to_string();
        assert!(e.contains("cut short"), "{e}");
    }

    #[test]
    fn damage_is_named() {
        let (_, e) = read_all(b"#ROSBAG V1.2\nxxxx");
        assert!(e.unwrap().to_string().contains("not a ROS 1 bag"));
        let (_, e) = read_all(&bag(&[message(3, 1, b"x")]));
        assert!(e.unwrap().to_string().contains("comes before that connection"));
        let mut lying = chunk("none", &connection(0, "/a", "t"));
        // The size field claims one byte more than the chunk holds.
        let at = lying.windows(5).position(|w| w == b"size=").unwrap() + 5;
        lying[at] += 1;
        let (_, e) = read_all(&bag(&[lying]));
        assert!(e.unwrap().to_string().contains("its header says"), "size");
        let (_, e) = read_all(&bag(&[chunk("zstd", b"")]));
        assert!(e.unwrap().to_string().contains("only none, lz4 and bz2"));
        let mut huge = MAGIC.to_vec();
        huge.extend(u32::MAX.to_le_bytes());
        let (_, e) = read_all(&huge);
        assert!(e.unwrap().to_string().contains("more than the"));
    }
}
