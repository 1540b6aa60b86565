//! The bridge's one error type.

use engram_bus::BusError;

/// What can go wrong in the bridge.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// A `[bridge]` value is not valid.
    #[error("bridge.{key}: {message}")]
    Config {
        /// The key under `[bridge]`.
        key: &'static str,
        /// What is wrong with it.
        message: String,
    },
    /// The local iceoryx2 bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// Zenoh refused something (session, declaration, put).
    #[error("zenoh: {what}: {reason}")]
    Zenoh {
        /// What the bridge was doing.
        what: String,
        /// Zenoh's reason.
        reason: String,
    },
    /// The peer bridge did not appear in time.
    #[error(
        "bridge: peer `{peer}` did not join `{key}` within {waited_ms} ms \
         (is its half running, and do its listen/connect endpoints meet ours?)"
    )]
    PeerMissing {
        /// The peer's side name.
        peer: String,
        /// Its liveliness key expression.
        key: String,
        /// How long the bridge waited.
        waited_ms: u64,
    },
    /// The peer's progress could not be taken over (a bad answer, the file not written).
    #[error("bridge: handing the episodes' progress over via {path}: {reason}")]
    Handover {
        /// The file or key expression.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The peer bridge went away during the run.
    #[error(
        "bridge: peer `{peer}` lost ({how}) after {forwarded} messages sent and {received} \
         received; stopping this half"
    )]
    PeerLost {
        /// The peer's side name.
        peer: String,
        /// How it was noticed.
        how: String,
        /// Messages this half sent before.
        forwarded: u64,
        /// Messages this half received before.
        received: u64,
    },
    /// The forwarding thread stopped unexpectedly.
    #[error("bridge: the {0} thread failed")]
    Thread(&'static str),
}

impl BridgeError {
    pub(crate) fn zenoh(what: impl Into<String>, e: impl std::fmt::Display) -> Self {
        BridgeError::Zenoh {
            what: what.into(),
            reason: e.to_string(),
        }
    }
}
