//! The crate's one error type, and how it reaches Python (`engram.EngramError`).

use pyo3::PyErr;

/// What went wrong; every message names the file, key or value at fault.
#[derive(Debug, thiserror::Error)]
pub enum PyEngramError {
    /// Reading a session failed (the replay crate's message names the file).
    #[error(transparent)]
    Replay(#[from] engram_replay::ReplayError),
    /// Building the trainer's dataset failed.
    #[error(transparent)]
    Train(#[from] engram_train::TrainError),
    /// The task is unknown or its config is bad.
    #[error(transparent)]
    Task(#[from] engram_task::TaskError),
    /// The pipeline config (the built-in one with the `--set`-style overrides) is bad.
    #[error(transparent)]
    Config(#[from] engram_pipeline::ConfigError),
    /// ARAVQ refused its config or model vectors.
    #[error(transparent)]
    Aravq(#[from] engram_aravq::AravqError),
    /// An argument has a value that cannot be used.
    #[error("{what} = {got}: expected {expected}")]
    Invalid {
        /// The argument.
        what: &'static str,
        /// Its value.
        got: String,
        /// What it must be.
        expected: String,
    },
}

impl From<PyEngramError> for PyErr {
    fn from(e: PyEngramError) -> PyErr {
        // The whole chain, so the cause (a file's line, a key) is in the one message.
        let mut text = e.to_string();
        let mut source = std::error::Error::source(&e);
        while let Some(s) = source {
            let line = s.to_string();
            if !text.contains(&line) {
                text.push_str(": ");
                text.push_str(&line);
            }
            source = s.source();
        }
        crate::EngramError::new_err(text)
    }
}
