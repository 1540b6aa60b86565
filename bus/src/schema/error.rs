//! The error of CDR encoding and decoding and of topic look-ups.

/// Errors of CDR encoding and decoding, and of looking a topic up by name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SchemaError {
    /// A stamp too large for `builtin_interfaces/Time` (`int32` seconds).
    #[error("{topic} seq {seq}: stamp {stamp_ns} ns does not fit builtin_interfaces/Time (int32 seconds)")]
    StampOutOfRange {
        /// Bus topic.
        topic: &'static str,
        /// Sequence number of the message.
        seq: u64,
        /// The stamp.
        stamp_ns: u64,
    },
    /// A header's `len` disagrees with its payload.
    #[error("{topic} seq {seq}: header says {header_len} values but the payload has {got}")]
    LengthMismatch {
        /// Bus topic.
        topic: &'static str,
        /// Sequence number of the message.
        seq: u64,
        /// `len` of the header.
        header_len: u32,
        /// Length of the payload.
        got: usize,
    },
    /// A field holds a value its recorded type cannot carry.
    #[error(
        "{topic} seq {seq}: field {field} = {value} does not fit the recorded type (max {max})"
    )]
    FieldOutOfRange {
        /// Bus topic.
        topic: &'static str,
        /// Sequence number of the message.
        seq: u64,
        /// Field name.
        field: &'static str,
        /// Its value.
        value: u64,
        /// Largest value the field can carry.
        max: u64,
    },
    /// The encapsulation header is not little-endian plain CDR.
    #[error("{topic}: CDR encapsulation header {got:02x?}, expected 00 01 (CDR little-endian)")]
    BadEncapsulation {
        /// Bus topic.
        topic: &'static str,
        /// The first bytes found.
        got: Vec<u8>,
    },
    /// The message ends before its fields do.
    #[error("{topic}: CDR message ends at byte {len} while reading {field} (needs {needed} bytes from offset {offset})")]
    Truncated {
        /// Bus topic.
        topic: &'static str,
        /// Field being read.
        field: &'static str,
        /// Offset of the field in the message.
        offset: usize,
        /// Bytes the field needs.
        needed: usize,
        /// Length of the message.
        len: usize,
    },
    /// A decoded value is not valid for its field.
    #[error("{topic}: field {field} holds invalid value {value}")]
    InvalidValue {
        /// Bus topic.
        topic: &'static str,
        /// Field name.
        field: &'static str,
        /// The value.
        value: u64,
    },
    /// A decoded sequence is longer than the bus type holds.
    #[error("{topic}: field {field} has {len} elements, the bus type holds at most {max}")]
    TooLong {
        /// Bus topic.
        topic: &'static str,
        /// Field name.
        field: &'static str,
        /// Elements found.
        len: usize,
        /// Elements the bus type holds.
        max: usize,
    },
    /// Bytes left over after the last field.
    #[error("{topic}: {extra} bytes after the last field (message is {len} bytes)")]
    TrailingBytes {
        /// Bus topic.
        topic: &'static str,
        /// Number of extra bytes.
        extra: usize,
        /// Length of the message.
        len: usize,
    },
    /// A topic or schema name engram does not know.
    #[error("unknown topic or schema {0:?} (known: {known})", known = crate::topics::ALL.join(", "))]
    UnknownTopic(String),
}
