//! The one error type of sharpy's file formats.
//! Every variant names the file and, where there is one, the topic, line or frame it concerns.

use std::path::PathBuf;
use thiserror::Error;

/// Errors reading or writing recordings and results. Paths are shown as given, so the message
/// points the user at the exact file (for a folder recording: the frame's own PNG or text file).
#[derive(Debug, Error)]
pub enum IoError {
    /// The operating system could not open, read or write a file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A PNG could not be decoded.
    #[error("{}: {source}", path.display())]
    Png {
        /// The image file.
        path: PathBuf,
        /// What the decoder said.
        source: png::DecodingError,
    },
    /// A PNG could not be encoded.
    #[error("{}: {source}", path.display())]
    Image {
        /// The image file.
        path: PathBuf,
        /// What the decoder said.
        source: image::ImageError,
    },
    /// A file is readable but its content is not what the format requires (wrong bit depth,
    /// sizes that disagree, a number that does not parse, …).
    #[error("{}: {what}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, in words.
        what: String,
    },
    /// The MCAP container itself is broken: truncated, bad CRC, bad record. Frames before the
    /// damage have already been delivered.
    #[error("{}: corrupt or truncated MCAP after {frames} frame(s): {source}", path.display())]
    Mcap {
        /// The MCAP file.
        path: PathBuf,
        /// Frames successfully read before the error.
        frames: u64,
        /// The MCAP library's error.
        source: mcap::McapError,
    },
    /// A record of an MCAP file has fields that do not fit in it (a damaged length). Frames
    /// before the damage have already been delivered.
    #[error("{}: corrupt MCAP after {frames} frame(s): {what}", path.display())]
    McapRecord {
        /// The MCAP file.
        path: PathBuf,
        /// Frames successfully read before the error.
        frames: u64,
        /// Which record and which field.
        #[source]
        what: crate::MalformedRecord,
    },
    /// The ROS 1 bag container itself is broken: truncated, a bad record or chunk. Frames before
    /// the damage have already been delivered.
    #[error("{}: corrupt or truncated ROS bag after {frames} frame(s): {source}", path.display())]
    Bag {
        /// The bag file.
        path: PathBuf,
        /// Frames successfully read before the error.
        frames: u64,
        /// What the bag reader found.
        source: crate::rosbag::BagError,
    },
    /// One message inside a recording (MCAP or ROS bag) cannot be decoded.
    #[error("{}: topic {topic}, message at log time {log_time} ns: {what}", path.display())]
    Message {
        /// The recording.
        path: PathBuf,
        /// Topic of the message.
        topic: String,
        /// Log time of the message (ns), to find it with other tools.
        log_time: u64,
        /// What is wrong: the decoder's error ([`crate::camera_msgs::CameraMsgError`],
        /// [`crate::ros1_msgs::Ros1Error`], [`crate::tf::TfError`]) or, for a message that
        /// decodes but cannot be used, the reason in words. Boxed because one recording mixes
        /// several decoders; downcast it to reach the decoder's own type.
        #[source]
        what: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A recording's two cameras cannot be registered onto one grid (a size beyond the
    /// rasterizer, a camera that does not project).
    #[error("{}: {context}: {source}", path.display())]
    Registration {
        /// The recording (or its calibration file).
        path: PathBuf,
        /// Which cameras, in words.
        context: String,
        /// What the geometry crate refused.
        #[source]
        source: sharpy_geometry::GeometryError,
    },
    /// A folder recording's depth image that its `calibration.json` cannot register (another
    /// size than the calibration's depth camera).
    #[error("{}: {source} (calibration.json)", path.display())]
    DepthRegistration {
        /// The depth image.
        path: PathBuf,
        /// Why it cannot be registered.
        #[source]
        source: crate::RegistrationError,
    },
    /// A file could not be created.
    #[error("cannot create {}: {source}", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// An image could not be encoded into its file or written (a full disk).
    #[error("cannot write {}: {source}", path.display())]
    ImageWrite {
        /// The image file.
        path: PathBuf,
        /// What the encoder said (an OS error included).
        #[source]
        source: image::ImageError,
    },
    /// The recording lacks a stream the reader needs (no depth channel, unknown topic, …).
    #[error("{}: {what}", path.display())]
    Missing {
        /// The file.
        path: PathBuf,
        /// What is missing and what is there instead.
        what: String,
    },
    /// Writing an MCAP file failed.
    #[error("{}: writing MCAP: {source}", path.display())]
    McapWrite {
        /// The MCAP file.
        path: PathBuf,
        /// The MCAP library's error.
        source: mcap::McapError,
    },
    /// A JSON line of a results file does not parse or does not match the row format.
    #[error("{}: line {line}: {source}", path.display())]
    Json {
        /// The JSONL file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What serde said.
        source: serde_json::Error,
    },
}

impl IoError {
    /// An OS error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        IoError::Io {
            path: path.into(),
            source,
        }
    }

    /// A message of `topic` in the recording `path`, logged at `log_time` (ns), that cannot be
    /// decoded or used: `what` is the decoder's error, or a reason in words.
    pub fn message(
        path: impl Into<PathBuf>,
        topic: &str,
        log_time: u64,
        what: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> Self {
        IoError::Message {
            path: path.into(),
            topic: topic.to_string(),
            log_time,
            what: what.into(),
        }
    }

    /// A content error on `path`.
    pub fn format(path: impl Into<PathBuf>, what: impl Into<String>) -> Self {
        IoError::Format {
            path: path.into(),
            what: what.into(),
        }
    }
}

/// Result with [`IoError`].
pub type IoResult<T> = Result<T, IoError>;
