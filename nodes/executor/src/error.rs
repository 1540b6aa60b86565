//! The executor's one error type.

/// What went wrong in the executor.
#[derive(Debug, thiserror::Error)]
pub enum ExecutorError {
    /// A config value out of its range: the key (below `executor`) and why.
    #[error("invalid executor config: `{key}`: {reason}")]
    InvalidConfig {
        /// Key, e.g. `turn_rate`.
        key: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A bus operation of the executor node failed.
    #[cfg(feature = "node")]
    #[error(transparent)]
    Bus(#[from] engram_bus::BusError),
}
