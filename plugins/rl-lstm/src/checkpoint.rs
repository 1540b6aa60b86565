//! Checkpoint bytes: the SDK's framing ([`engram_plugin::checkpoint`]: `MAGIC`, format
//! `VERSION`, bincode 2) around the [`Record`].

use engram_plugin::checkpoint::{self, Format};
use serde::{Deserialize, Serialize};

use crate::{RlLstmConfig, RlLstmError};

/// The rl-lstm checkpoint format ([`engram_plugin::checkpoint`]).
pub const FORMAT: Format = Format::new("rl-lstm", *b"ENGRLSTM", 1);
/// First bytes of every rl-lstm checkpoint.
pub const MAGIC: [u8; 8] = FORMAT.magic;
/// Format version this build writes and reads.
pub const VERSION: u32 = FORMAT.version;

/// The serializable form of [`engram_plugin::LearnerSpec`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct SpecRecord {
    pub n_actions: u64,
    pub n_categories: u64,
    pub vector_len: u64,
    pub seed: u64,
}

/// Everything a checkpoint holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Record {
    pub config: RlLstmConfig,
    pub spec: SpecRecord,
    /// Weights row after row, without padding (see [`crate::Lstm::weights`]).
    pub weights: Vec<f32>,
}

pub(crate) fn encode(record: &Record) -> Result<Vec<u8>, RlLstmError> {
    Ok(checkpoint::encode(&FORMAT, record)?)
}

pub(crate) fn decode(bytes: &[u8]) -> Result<Record, RlLstmError> {
    Ok(checkpoint::decode(&FORMAT, bytes)?)
}
