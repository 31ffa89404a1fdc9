//! The MCAP reader's record loop: the mcap crate's linear reader and record parser, with every
//! record's string lengths checked against the record before the parser sees them.
//!
//! The crate's parser reserves a string's claimed length (a u32 from the file) before it checks
//! it against the bytes of the record, so a damaged length asks the allocator for up to 4 GiB and
//! aborts the process where that is refused; and it slices an attachment's CRC off a record too
//! short to hold one (a panic). Checking first turns both into an error that names the record.
//! Otherwise this is the crate's `MessageReader`: schemas and channels are linked as
//! they are read (with its checks), messages are yielded in file order, summary records are parsed
//! but not re-checked.

use mcap::read::ChannelAccumulator;
use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::{McapError, Message};
use std::borrow::Cow;
use std::io::Read;

/// Most bytes handed to one read of the source.
const READ_STEP: usize = 1 << 20;

/// Why the record loop stopped.
#[derive(Debug)]
pub(crate) enum RecordError {
    /// The mcap crate's error (framing, CRC, decompression, linking).
    Mcap(McapError),
    /// A record whose fields do not fit in it.
    Malformed(MalformedRecord),
}

/// A record of an MCAP file whose strings or maps do not fit in it: which record, how long it
/// is, and which field overruns.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{record} record ({len} bytes): {}{field}", if *in_map { "in its map: " } else { "" })]
pub struct MalformedRecord {
    /// The record type (`channel`, `chunk index`, …).
    pub record: &'static str,
    /// The record's length, bytes.
    pub len: usize,
    /// Whether the field at fault is inside the record's string map.
    pub in_map: bool,
    /// What overruns.
    pub field: RecordFieldError,
}

/// One field of a record that does not fit in what is left of it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordFieldError {
    /// The record ends inside its fixed-size fields.
    #[error("ends inside its fixed fields ({left} bytes left, {need} needed)")]
    Fixed {
        /// Bytes left in the record.
        left: usize,
        /// Bytes the fields need.
        need: usize,
    },
    /// The record ends inside a length prefix.
    #[error("ends inside a {what} length")]
    Length {
        /// `string` or `map`.
        what: &'static str,
    },
    /// A string or map longer than what is left.
    #[error("a {what} claims {len} bytes but {left} are left in the record")]
    Overlong {
        /// `string` or `map`.
        what: &'static str,
        /// Its claimed length.
        len: usize,
        /// Bytes left in the record.
        left: usize,
    },
    /// A map of fixed-size entries whose length is not a whole number of them.
    #[error("its map of {len} bytes is not a whole number of {entry}-byte entries")]
    PartialEntry {
        /// The map's length, bytes.
        len: usize,
        /// One entry's size, bytes.
        entry: usize,
    },
}

/// Messages of an MCAP byte stream, in file order.
pub(crate) struct Messages<R> {
    source: R,
    reader: LinearReader,
    channels: ChannelAccumulator<'static>,
    past_data_end: bool,
    done: bool,
}

impl<R: Read> Messages<R> {
    /// Reads `source` with the linear reader's `options` (chunks are always opened, never emitted).
    pub(crate) fn new(source: R, options: LinearReaderOptions) -> Self {
        Self {
            source,
            reader: LinearReader::new_with_options(options.with_emit_chunks(false)),
            channels: ChannelAccumulator::default(),
            past_data_end: false,
            done: false,
        }
    }

    fn next_inner(&mut self) -> Option<Result<Message<'static>, RecordError>> {
        loop {
            let need = match self.reader.next_event()? {
                Err(e) => return Some(Err(RecordError::Mcap(e))),
                Ok(LinearReadEvent::ReadRequest(need)) => need,
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    if opcode == op::DATA_END {
                        // What follows is the summary: it repeats schemas and channels.
                        self.past_data_end = true;
                        continue;
                    }
                    if let Err(what) = check_record(opcode, data) {
                        return Some(Err(RecordError::Malformed(what)));
                    }
                    let record = match mcap::parse_record(opcode, data) {
                        Ok(r) => r,
                        Err(e) => return Some(Err(RecordError::Mcap(e))),
                    };
                    let linked = match record {
                        Record::Schema { header, data } if !self.past_data_end => {
                            self.channels.add_schema(header, Cow::Owned(data.into_owned()))
                        }
                        Record::Channel(channel) if !self.past_data_end => self.channels.add_channel(channel),
                        Record::Message { header, data } => {
                            let Some(channel) = self.channels.get(header.channel_id) else {
                                return Some(Err(RecordError::Mcap(McapError::UnknownChannel(
                                    header.sequence,
                                    header.channel_id,
                                ))));
                            };
                            return Some(Ok(Message {
                                channel,
                                sequence: header.sequence,
                                log_time: header.log_time,
                                publish_time: header.publish_time,
                                data: Cow::Owned(data.into_owned()),
                            }));
                        }
                        _ => Ok(()),
                    };
                    if let Err(e) = linked {
                        return Some(Err(RecordError::Mcap(e)));
                    }
                    continue;
                }
            };
            // The reader asks for a whole record at once and zero-fills a buffer of that size:
            // reading in steps keeps memory to what the file holds, not what a length claims.
            let step = need.min(READ_STEP);
            // `Read` says retry on `Interrupted`; notifying zero bytes would mean the end.
            let read = loop {
                match self.source.read(self.reader.insert(step)) {
                    Ok(n) => break n,
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                    Err(e) => return Some(Err(RecordError::Mcap(e.into()))),
                }
            };
            self.reader.notify_read(read);
        }
    }
}

impl<R: Read> Iterator for Messages<R> {
    type Item = Result<Message<'static>, RecordError>;

    /// The next message; after the first error, nothing.
    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let item = self.next_inner();
        if !matches!(item, Some(Ok(_))) {
            self.done = true;
        }
        item
    }
}

/// A record field, as laid out by the MCAP specification (little-endian).
#[derive(Clone, Copy)]
enum Field {
    /// Fixed-size fields: so many bytes.
    Fixed(usize),
    /// A string: u32 length, then that many bytes.
    Str,
    /// A map of strings to strings: u32 length in bytes, then (string, string) entries.
    StrMap,
    /// A map of fixed-size entries of so many bytes: u32 length in bytes, then the entries. The
    /// parser reads whole entries until it has passed the length, so a length that is not a
    /// whole number of entries moves every later field.
    FixedMap(usize),
}

/// The fields of each record type up to its last string, and the fixed fields after them that the
/// parser slices without checking; `None` for records without either.
fn strings_layout(opcode: u8) -> Option<(&'static str, &'static [Field])> {
    use Field::*;
    Some(match opcode {
        op::HEADER => ("header", &[Str, Str]),
        // Top-level chunks are opened by the linear reader; a chunk inside a chunk reaches the
        // record parser, which reserves its compression string's length before checking it.
        op::CHUNK => ("chunk", &[Fixed(28), Str, Fixed(8)]),
        op::SCHEMA => ("schema", &[Fixed(2), Str, Str]),
        op::CHANNEL => ("channel", &[Fixed(4), Str, Str, StrMap]),
        // Its map is u16 channel id → u64 message index offset.
        op::CHUNK_INDEX => ("chunk index", &[Fixed(32), FixedMap(10), Fixed(8), Str]),
        // Then the data length (u64) and, after the data, the CRC (u32): the parser cuts the CRC
        // off the end before it checks that there is room for it.
        op::ATTACHMENT => ("attachment", &[Fixed(16), Str, Str, Fixed(8), Fixed(4)]),
        op::ATTACHMENT_INDEX => ("attachment index", &[Fixed(40), Str, Str]),
        op::METADATA => ("metadata", &[Str, StrMap]),
        op::METADATA_INDEX => ("metadata index", &[Fixed(16), Str]),
        _ => return None,
    })
}

/// Checks that every string and map of a record fits in the record's `data`.
pub(crate) fn check_record(opcode: u8, data: &[u8]) -> Result<(), MalformedRecord> {
    let Some((name, fields)) = strings_layout(opcode) else {
        return Ok(());
    };
    let mut rest = data;
    let fail = |in_map: bool| {
        move |field: RecordFieldError| MalformedRecord {
            record: name,
            len: data.len(),
            in_map,
            field,
        }
    };
    for field in fields {
        match field {
            Field::Fixed(n) => rest = take(rest, *n).map_err(fail(false))?,
            Field::Str => rest = skip_string(rest).map_err(fail(false))?,
            Field::FixedMap(entry) => {
                let (map, after) = split_sized(rest, "map").map_err(fail(false))?;
                if map.len() % entry != 0 {
                    return Err(fail(false)(RecordFieldError::PartialEntry {
                        len: map.len(),
                        entry: *entry,
                    }));
                }
                rest = after;
            }
            Field::StrMap => {
                let (mut map, after) = split_sized(rest, "map").map_err(fail(false))?;
                while !map.is_empty() {
                    map = skip_string(map).map_err(fail(true))?;
                    map = skip_string(map).map_err(fail(true))?;
                }
                rest = after;
            }
        }
    }
    Ok(())
}

fn take(rest: &[u8], n: usize) -> Result<&[u8], RecordFieldError> {
    rest.get(n..).ok_or(RecordFieldError::Fixed {
        left: rest.len(),
        need: n,
    })
}

/// A u32 length prefix and the bytes it claims: (the bytes, what follows).
fn split_sized<'a>(rest: &'a [u8], what: &'static str) -> Result<(&'a [u8], &'a [u8]), RecordFieldError> {
    let Some((len, body)) = rest.split_first_chunk::<4>() else {
        return Err(RecordFieldError::Length { what });
    };
    let len = u32::from_le_bytes(*len) as usize;
    if len > body.len() {
        return Err(RecordFieldError::Overlong {
            what,
            len,
            left: body.len(),
        });
    }
    Ok(body.split_at(len))
}

fn skip_sized<'a>(rest: &'a [u8], what: &'static str) -> Result<&'a [u8], RecordFieldError> {
    split_sized(rest, what).map(|(_, after)| after)
}

fn skip_string(rest: &[u8]) -> Result<&[u8], RecordFieldError> {
    skip_sized(rest, "string")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &str) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s.as_bytes());
        v
    }

    #[test]
    fn a_well_formed_channel_passes_and_an_overlong_string_is_named() {
        let mut map = string("key");
        map.extend(string("value"));
        let mut channel = vec![1, 0, 2, 0];
        channel.extend(string("/camera/color"));
        channel.extend(string("protobuf"));
        channel.extend((map.len() as u32).to_le_bytes());
        channel.extend(&map);
        assert_eq!(check_record(op::CHANNEL, &channel), Ok(()));
        // The topic's length damaged: 2.8 GB claimed inside a 40-byte record.
        let mut bad = channel.clone();
        bad[4..8].copy_from_slice(&2_812_782_503u32.to_le_bytes());
        let err = check_record(op::CHANNEL, &bad).expect_err("overlong").to_string();
        assert!(
            err.contains("channel record") && err.contains("2812782503"),
            "{err}"
        );
        // A map entry's string running past the map.
        let mut bad = channel.clone();
        let at = channel.len() - map.len();
        bad[at..at + 4].copy_from_slice(&100u32.to_le_bytes());
        let err = check_record(op::CHANNEL, &bad).expect_err("map").to_string();
        assert!(err.contains("in its map"), "{err}");
        // Cut inside the fixed fields.
        assert!(check_record(op::CHANNEL, &channel[..3]).is_err());
        // A chunk index whose map length is not a whole number of (u16, u64) entries.
        let mut index = vec![0u8; 32];
        index.extend(10u32.to_le_bytes());
        index.extend([1, 0, 8, 0, 0, 0, 0, 0, 0, 0]);
        index.extend([0u8; 8]);
        index.extend(string("zstd"));
        index.extend([0u8; 16]);
        assert_eq!(check_record(op::CHUNK_INDEX, &index), Ok(()));
        index[32..36].copy_from_slice(&4u32.to_le_bytes());
        let err = check_record(op::CHUNK_INDEX, &index)
            .expect_err("partial entry")
            .to_string();
        assert!(
            err.contains("chunk index record") && err.contains("10-byte entries"),
            "{err}"
        );
        // Records without strings are not looked at.
        assert_eq!(check_record(op::MESSAGE, &[1, 2, 3]), Ok(()));
    }

    #[test]
    fn a_record_longer_than_the_file_costs_the_file_not_the_claim() {
        // Found by libFuzzer (slow inputs): a 1 KB file whose record claims 256 MiB made the
        // reader zero-fill a 256 MiB buffer before it found the file's end.
        struct Largest<'a>(&'a [u8], usize);
        impl Read for Largest<'_> {
            fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
                self.1 = self.1.max(buf.len());
                self.0.read(buf)
            }
        }
        let mut file = mcap::MAGIC.to_vec();
        file.push(op::HEADER);
        file.extend(((256u64 << 20) - 1).to_le_bytes());
        file.extend([0u8; 1000]);
        let mut source = Largest(&file, 0);
        let mut messages = Messages::new(&mut source, LinearReaderOptions::default());
        assert!(
            matches!(messages.next(), Some(Err(_))),
            "a cut record is an error"
        );
        assert!(messages.next().is_none());
        assert!(source.1 <= READ_STEP, "one read of {} bytes", source.1);
    }
}
