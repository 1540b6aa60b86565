//! Checkpoint framing shared by learners (feature `checkpoint`): a learner's 8-byte magic, its
//! format version (u32 little-endian), then its record encoded with bincode 2 (serde,
//! `config::standard()`). Decoding checks each part and refuses trailing bytes.
//!
//! ```
//! use engram_plugin::checkpoint::{self, Format};
//!
//! const FORMAT: Format = Format { learner: "example", magic: *b"EXAMPLE1", version: 1 };
//! let bytes = checkpoint::encode(&FORMAT, &vec![0.5f32, 1.0]).unwrap();
//! assert_eq!(&bytes[..8], b"EXAMPLE1");
//! let back: Vec<f32> = checkpoint::decode(&FORMAT, &bytes).unwrap();
//! assert_eq!(back, [0.5, 1.0]);
//! assert!(checkpoint::decode::<Vec<f32>>(&FORMAT, &bytes[..10]).is_err());
//! ```

use serde::{de::DeserializeOwned, Serialize};

/// A learner's checkpoint format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Format {
    /// The learner's name, for messages.
    pub learner: &'static str,
    /// First bytes of every checkpoint of the learner.
    pub magic: [u8; 8],
    /// Format version this build writes and reads.
    pub version: u32,
}

impl Format {
    /// Bytes before the record: magic and version.
    pub const HEADER: usize = 8 + 4;

    /// The format of `learner`'s checkpoints: `magic`, then `version`.
    ///
    /// ```
    /// use engram_plugin::checkpoint::Format;
    ///
    /// const FORMAT: Format = Format::new("example", *b"EXAMPLE1", 1);
    /// assert_eq!(FORMAT, Format { learner: "example", magic: *b"EXAMPLE1", version: 1 });
    /// ```
    pub const fn new(learner: &'static str, magic: [u8; 8], version: u32) -> Self {
        Format {
            learner,
            magic,
            version,
        }
    }
}

/// Why checkpoint bytes are not a checkpoint of this format.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CheckpointError {
    /// The bytes do not start with the learner's magic.
    #[error("checkpoint: bad magic {got:?}, expected {expected:?} (not a {learner} checkpoint)")]
    BadMagic {
        /// The learner.
        learner: &'static str,
        /// Its magic.
        expected: [u8; 8],
        /// The first bytes found (fewer when the input is shorter).
        got: Vec<u8>,
    },
    /// The bytes end inside the header.
    #[error(
        "checkpoint: truncated header: {len} bytes, expected at least {}",
        Format::HEADER
    )]
    TruncatedHeader {
        /// Bytes given.
        len: usize,
    },
    /// Written by an incompatible format version.
    #[error("checkpoint: format version {got}, this build reads version {expected}")]
    Version {
        /// The version this build reads.
        expected: u32,
        /// The version found.
        got: u32,
    },
    /// The record does not encode (a learner's own bug) or decode (damaged bytes).
    #[error("checkpoint: {0}")]
    Body(String),
    /// Bytes follow the record.
    #[error("checkpoint: {0} trailing bytes after the body")]
    Trailing(usize),
}

/// `record` as checkpoint bytes of `format`.
pub fn encode<T: Serialize>(format: &Format, record: &T) -> Result<Vec<u8>, CheckpointError> {
    let body = bincode::serde::encode_to_vec(record, bincode::config::standard())
        .map_err(|e| CheckpointError::Body(format!("encoding failed: {e}")))?;
    let mut bytes = Vec::with_capacity(Format::HEADER + body.len());
    bytes.extend_from_slice(&format.magic);
    bytes.extend_from_slice(&format.version.to_le_bytes());
    bytes.extend_from_slice(&body);
    Ok(bytes)
}

/// The record in checkpoint bytes of `format`.
pub fn decode<T: DeserializeOwned>(format: &Format, bytes: &[u8]) -> Result<T, CheckpointError> {
    let magic = format.magic.len();
    if bytes.len() < magic || bytes[..magic] != format.magic {
        return Err(CheckpointError::BadMagic {
            learner: format.learner,
            expected: format.magic,
            got: bytes[..bytes.len().min(magic)].to_vec(),
        });
    }
    if bytes.len() < Format::HEADER {
        return Err(CheckpointError::TruncatedHeader { len: bytes.len() });
    }
    let version = u32::from_le_bytes(bytes[magic..Format::HEADER].try_into().expect("4 bytes"));
    if version != format.version {
        return Err(CheckpointError::Version {
            expected: format.version,
            got: version,
        });
    }
    let body = &bytes[Format::HEADER..];
    let (record, used): (T, usize) =
        bincode::serde::decode_from_slice(body, bincode::config::standard())
            .map_err(|e| CheckpointError::Body(format!("body does not decode: {e}")))?;
    if used != body.len() {
        return Err(CheckpointError::Trailing(body.len() - used));
    }
    Ok(record)
}

#[cfg(test)]
mod tests {
    use super::*;

    const F: Format = Format {
        learner: "test",
        magic: *b"TESTLRNR",
        version: 3,
    };

    #[test]
    fn every_damage_is_named() {
        let bytes = encode(&F, &(7u64, vec![1.0f32, 2.0])).unwrap();
        type R = (u64, Vec<f32>);
        assert_eq!(decode::<R>(&F, &bytes).unwrap(), (7, vec![1.0, 2.0]));
        let err = |b: &[u8]| decode::<R>(&F, b).unwrap_err().to_string();
        assert!(err(b"").contains("bad magic"));
        assert!(err(b"TESTLRNX\x03\0\0\0").contains("not a test checkpoint"));
        assert!(err(&bytes[..10]).contains("truncated header: 10 bytes"));
        let mut v = bytes.clone();
        v[8] = 2;
        assert!(err(&v).contains("format version 2, this build reads version 3"));
        assert!(err(&bytes[..bytes.len() - 1]).contains("does not decode"));
        let mut long = bytes.clone();
        long.push(0);
        assert!(err(&long).contains("1 trailing bytes"));
        // No cut of a checkpoint decodes.
        for cut in 0..bytes.len() {
            assert!(decode::<R>(&F, &bytes[..cut]).is_err(), "cut at {cut}");
        }
    }
}
