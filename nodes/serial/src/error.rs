//! [`SerialError`]: everything that can go wrong between engram and a robot.

/// An error of the hardware link, naming the endpoint and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum SerialError {
    /// The port or socket could not be opened.
    #[error("cannot open the robot link {endpoint}: {reason}")]
    Open {
        /// The serial port or TCP address.
        endpoint: String,
        /// The OS's words.
        reason: String,
    },
    /// Reading or writing the link failed (the robot was unplugged, the socket reset).
    #[error("robot link {endpoint}: {reason}")]
    Io {
        /// The serial port or TCP address.
        endpoint: String,
        /// The OS's words.
        reason: String,
    },
    /// Another owner (a pipeline, a probe) holds the robot: one pipeline per robot, also while
    /// it reconnects ([`crate::PortLock`]).
    #[error(
        "the robot on {endpoint} is in use by {holder} (is a pipeline already running on this \
         robot? lock file {lock})"
    )]
    InUse {
        /// The serial port or TCP address.
        endpoint: String,
        /// What the holder wrote in the lock file: `pid <pid> <owner>`.
        holder: String,
        /// The lock file.
        lock: String,
    },
    /// The lock file of a robot could not be made.
    #[error("cannot take the robot's lock file {path}: {reason}")]
    Lock {
        /// The lock file.
        path: String,
        /// The OS's words.
        reason: String,
    },
    /// No hello came within the timeout after a connect.
    #[error(
        "no hello from the robot on {endpoint} within {timeout_ms} ms{hint}",
        hint = if *wrong_version > 0 {
            format!(
                " (it sent {wrong_version} frames of protocol version {last_version}; engram \
                 speaks version {})",
                crate::PROTOCOL_VERSION
            )
        } else if *garbage_bytes > 0 {
            format!(" ({garbage_bytes} bytes arrived but none was a valid frame: wrong baud rate?)")
        } else {
            String::new()
        }
    )]
    NoHello {
        /// The serial port or TCP address.
        endpoint: String,
        /// How long it waited.
        timeout_ms: u64,
        /// Frames of another protocol version seen meanwhile.
        wrong_version: u64,
        /// The last such version.
        last_version: u8,
        /// Bytes of invalid frames seen meanwhile.
        garbage_bytes: u64,
    },
    /// The robot announced another sensor layout than the one the pipeline runs with.
    #[error(
        "the robot on {endpoint} announced {got} sensors ({got_names}); the pipeline was started \
         with {expected} ({expected_names})"
    )]
    LayoutChanged {
        /// The serial port or TCP address.
        endpoint: String,
        /// Sensors the pipeline expects.
        expected: usize,
        /// Their names.
        expected_names: String,
        /// Sensors announced now.
        got: usize,
        /// Their names.
        got_names: String,
    },
    /// A bad setting (endpoint, baud rate, timeouts).
    #[error("invalid robot link setting `{key}`: {reason}")]
    InvalidConfig {
        /// The setting.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// The emulator's pseudo-terminal or socket could not be set up.
    #[error("robot emulator: {0}")]
    Emulator(String),
    /// The bus failed (source node).
    #[cfg(feature = "node")]
    #[error(transparent)]
    Bus(#[from] engram_bus::BusError),
}
