//! The crate's errors: a config problem names the file, the line and the key.

/// A config problem: where, which key, what.
#[derive(Debug, thiserror::Error)]
#[error(
    "{origin}{}{}: {message}",
    line.map(|l| format!(":{l}")).unwrap_or_default(),
    if key.is_empty() { String::new() } else { format!(": key `{key}`") }
)]
pub struct ConfigError {
    /// The file (or `--set k=v`).
    pub origin: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// Dotted key.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

/// What can go wrong in this crate: a config, or what resolving it needed (a session's recorded
/// config, a robot's hello, a file).
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A config value or file.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The config a session was recorded with could not be read.
    #[error("reading the config {} was recorded with: {source}", file.display())]
    Session {
        /// The session.
        file: std::path::PathBuf,
        /// Why.
        source: engram_replay::ReplayError,
    },
    /// The robot did not announce itself.
    #[error("asking the robot on {at} for its sensor layout: {source}")]
    Robot {
        /// Where it was asked.
        at: String,
        /// Why it failed.
        source: engram_serial::SerialError,
    },
    /// A file could not be written.
    #[error("writing {}: {source}", file.display())]
    Write {
        /// The file.
        file: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A file could not be read.
    #[error("reading {}: {source}", file.display())]
    Read {
        /// The file.
        file: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
}
