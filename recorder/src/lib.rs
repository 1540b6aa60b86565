//! engram-recorder: records a pipeline's bus topics into one MCAP file that ROS 2 tools open
//! without engram (profile `ros2`, CDR messages, `ros2msg` schemas from
//! [`engram_bus::schema`], zstd chunks).
//!
//! - [`SessionWriter`] — engram messages → MCAP, with no bus in it: log and publish time from the
//!   message stamps, the session's [`SessionMetadata`] (pipeline config, engram version, ARAVQ
//!   parameters) as the metadata record `engram`, and a chunk closed at least every
//!   [`SessionOptions::flush_interval`], so a recorder killed with SIGKILL loses at most that
//!   much.
//! - [`run_recorder`] with [`RecorderOptions`] — the recorder node: subscribes to the topics of a
//!   running pipeline, writes every sample, counts per topic what arrived and what is missing
//!   (sequence gaps), and finishes the file on SIGINT/SIGTERM or another stop condition,
//!   returning a [`RecordSummary`].
//!
//! ```
//! use engram_recorder::{SessionOptions, SessionWriter};
//! use engram_bus::SensorHeader;
//!
//! # fn main() -> Result<(), engram_recorder::RecorderError> {
//! # let dir = tempfile::TempDir::new().unwrap();
//! let path = dir.path().join("session.mcap");
//! let mut w = SessionWriter::create(&path, SessionOptions::default())?;
//! for seq in 0..5 {
//!     let h = SensorHeader { seq, stamp_ns: seq * 200_000_000, episode: 0, len: 2 };
//!     w.write_sensors(&h, &[0.5, 1.0])?;
//! }
//! let summary = w.finish(None)?;
//! assert_eq!(summary.total_messages(), 5);
//! # Ok(())
//! # }
//! ```
//!
//! Recording a live pipeline (needs the pipeline's shared memory, so not run here):
//!
//! ```no_run
//! use engram_recorder::{run_recorder, RecorderOptions};
//! # fn main() -> Result<(), engram_recorder::RecorderError> {
//! let summary = run_recorder(RecorderOptions::new("tmaze", "session.mcap"))?;
//! println!("{} messages, {} missing", summary.total_messages(), summary.missing());
//! # Ok(())
//! # }
//! ```
#![deny(missing_docs)]

mod node;
mod session;

pub use node::{run_recorder, RecordSummary, RecorderOptions, StopReason, TopicStats};
pub use session::{
    SessionMetadata, SessionOptions, SessionSummary, SessionWriter, LIBRARY, METADATA_NAME,
    RECORDING_METADATA_NAME,
};

/// What went wrong while recording. Messages name the file or topic involved.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// A file operation failed.
    #[error("cannot {what} {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What was being done (`create`, `write`, …).
        what: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("MCAP writer failed to {what} in {path}: {source}")]
    Mcap {
        /// The file (or `<memory>`).
        path: String,
        /// What was being done.
        what: &'static str,
        /// The mcap crate's error.
        source: mcap::McapError,
    },
    /// A message could not be encoded.
    #[error(transparent)]
    Schema(#[from] engram_bus::schema::SchemaError),
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] engram_bus::BusError),
    /// The iceoryx2 WaitSet failed.
    #[error("recorder wait set failed")]
    WaitSet(#[source] engram_bus::Iceoryx2Error),
    /// An option has a value the recorder cannot use.
    #[error("recorder option {option} = {value}: expected {expected}")]
    InvalidOption {
        /// Option name.
        option: &'static str,
        /// Its value.
        value: String,
        /// What it must be.
        expected: &'static str,
    },
}

impl RecorderError {
    fn mcap(path: &str, what: &'static str, source: mcap::McapError) -> Self {
        RecorderError::Mcap {
            path: path.to_string(),
            what,
            source,
        }
    }
}
