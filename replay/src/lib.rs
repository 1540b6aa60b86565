//! engram-replay: reads recorded sessions (MCAP files written by engram-recorder) back.
//!
//! - [`SessionReader`] over the sans-io [`ReaderCore`] — reads a file as far as it is whole: a
//!   file cut off by a killed recorder yields every complete chunk and ends with
//!   [`Ending::Damaged`]; corrupt or random bytes give a clear [`Ending`] or [`ReplayError`],
//!   never a panic.
//! - [`inspect`] → [`Inspection`] — channels, counts, duration, episodes with outcomes, events
//!   per episode, model vectors; as text ([`Inspection::to_text`]) or JSON
//!   ([`Inspection::to_json`]).
//! - [`read_episodes`] → [`Episode`]s of [`Step`]s (event observation, executed action,
//!   feasibility mask, reward) and raw sensor [`Frame`]s, for the offline trainer.
//! - [`recover`] — a complete, indexed copy of every whole chunk of a damaged file (bad chunks
//!   are skipped and reported by offset, the rest is kept).
//! - [`run_replay`] — republishes a session on the bus with its timing (`--rate`, `--max`,
//!   `--loop`, `--topics`); [`ReplaySource`] hands a source node the recorded frames.
//!
//! ```no_run
//! use std::path::Path;
//! # fn main() -> Result<(), engram_replay::ReplayError> {
//! let report = engram_replay::inspect(Path::new("session.mcap"))?;
//! print!("{}", report.to_text());
//! for episode in engram_replay::read_episodes(Path::new("session.mcap"), false)? {
//!     println!("episode {}: {} steps", episode.index, episode.steps.len());
//! }
//! # Ok(())
//! # }
//! ```
#![deny(missing_docs)]

mod chunk;
mod episodes;
mod inspect;
mod json;
pub mod node;
mod publish;
pub mod reader;
mod recover;

pub use episodes::{
    build_steps, episodes_from_messages, read_episodes, read_messages, read_session, task_name_of,
    Episode, EventAt, Frame, Reward, SessionData, Step,
};
pub use inspect::{inspect, ChannelSummary, EpisodeSummary, Inspection, ModelVectors};
pub use json::message_to_json;
pub use publish::{run_replay, ReplayOptions, ReplaySource, ReplaySummary, SourceFrame, Speed};
pub use reader::{
    read_all, read_metadata, ChannelInfo, Ending, Item, RawMessage, ReadOptions, ReaderCore,
    SessionReader,
};
pub use recover::{recover, BadChunk, RecoverSummary, RECOVERED_METADATA_NAME};

/// What went wrong reading or replaying a session. Messages name the file involved.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Reading or writing a file failed.
    #[error("cannot read or write {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not MCAP at all.
    #[error("{path} is not an MCAP file: it starts with {got:02x?}, expected the MCAP magic 89 4d 43 41 50 30 0d 0a")]
    NotMcap {
        /// The file.
        path: String,
        /// Its first bytes.
        got: Vec<u8>,
    },
    /// The session names a task this build does not know.
    #[error(transparent)]
    Task(#[from] engram_task::TaskError),
    /// The file is damaged (for callers that need all of it).
    #[error("{path} is damaged at byte {offset}: {error}{}", if *truncated { " (run `engram recover` to save its whole part)" } else { "" })]
    Damaged {
        /// The file.
        path: String,
        /// Offset of the first unreadable record.
        offset: u64,
        /// What is wrong.
        error: String,
        /// Whether the file just ends there.
        truncated: bool,
    },
    /// Writing MCAP failed.
    #[error("MCAP writer failed to {what} in {path}: {source}")]
    Mcap {
        /// The output file.
        path: String,
        /// What was being done.
        what: &'static str,
        /// The mcap crate's error.
        source: mcap::McapError,
    },
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] engram_bus::BusError),
    /// An option has a value that cannot be used.
    #[error("replay option {option} = {value}: expected {expected}")]
    InvalidOption {
        /// Option name.
        option: &'static str,
        /// Its value.
        value: String,
        /// What it must be.
        expected: &'static str,
    },
}
