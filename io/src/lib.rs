//! sharpy's file formats, at both edges of the pipeline: recordings in (H2O-style folders, MCAP
//! from Foxglove or ROS 2 tools, RealSense ROS 1 bags) and results out (JSONL rows, MCAP for
//! Foxglove, PNG images).
//!
//! Everything here is plain library code, usable without the runtime; the `folder`,
//! `mcap_reader`, `realsense_bag`, `jsonl` and `mcap_writer` node kinds are thin wrappers. Errors are
//! [`IoError`]s naming the file and, where there is one, the topic, line or frame.

#![warn(missing_docs)]

pub mod calibration;
pub mod camera_msgs;
pub mod cdr;
pub mod error;
pub mod folder;
pub mod foxglove_msgs;
pub mod frame_pairing;
pub mod jsonl;
pub mod mcap_read;
mod mcap_records;
pub mod mcap_write;
pub mod png;
pub mod realsense_bag;
pub mod ros1_msgs;
pub mod ros2_msgs;
pub mod rosbag;
pub mod tf;

pub use calibration::{
    DepthRegistration, RegistrationError, RigCalibration, read_calibration, write_calibration,
};
pub use error::{IoError, IoResult};
pub use folder::{FolderFrame, FolderLayout, FramePattern, H2oFolder, PatternError, PatternProblem};
pub use foxglove_msgs::MeshTopology;
pub use frame_pairing::{FramePairer, PairError};
pub use jsonl::{GroundTruthRow, HandRow, JsonlWriter, Row, read_rows, write_row};
pub use mcap_read::{McapFrameReader, McapReadOptions};
pub use mcap_records::{MalformedRecord, RecordFieldError};
pub use mcap_write::{CameraEncoding, ChunkCompression, McapRecorder};
pub use realsense_bag::{RealSenseBagOptions, RealSenseBagReader};
