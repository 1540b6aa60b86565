//! Checkpoint bytes: `MAGIC` (8 bytes), format `VERSION` (u32 little-endian), then the
//! [`Record`] encoded with bincode 2 (serde, `config::standard()`).

use serde::{Deserialize, Serialize};

use crate::{RlLstmConfig, RlLstmError};

/// First bytes of every rl-lstm checkpoint.
pub const MAGIC: [u8; 8] = *b"ENGRLSTM";
/// Format version this build writes and reads.
pub const VERSION: u32 = 1;
const HEADER: usize = MAGIC.len() + 4;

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
    let body = bincode::serde::encode_to_vec(record, bincode::config::standard())
        .map_err(|e| RlLstmError::Decode(format!("encoding failed: {e}")))?;
    let mut bytes = Vec::with_capacity(HEADER + body.len());
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    bytes.extend_from_slice(&body);
    Ok(bytes)
}

pub(crate) fn decode(bytes: &[u8]) -> Result<Record, RlLstmError> {
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
        return Err(RlLstmError::BadMagic {
            expected: MAGIC,
            got: bytes[..bytes.len().min(MAGIC.len())].to_vec(),
        });
    }
    if bytes.len() < HEADER {
        return Err(RlLstmError::Decode(format!(
            "truncated header: {} bytes, expected at least {HEADER}",
            bytes.len()
        )));
    }
    let version = u32::from_le_bytes(bytes[MAGIC.len()..HEADER].try_into().expect("4 bytes"));
    if version != VERSION {
        return Err(RlLstmError::Version {
            expected: VERSION,
            got: version,
        });
    }
    let (record, used): (Record, usize) =
        bincode::serde::decode_from_slice(&bytes[HEADER..], bincode::config::standard())
            .map_err(|e| RlLstmError::Decode(format!("body does not decode: {e}")))?;
    if used != bytes.len() - HEADER {
        return Err(RlLstmError::Decode(format!(
            "{} trailing bytes after the body",
            bytes.len() - HEADER - used
        )));
    }
    Ok(record)
}
