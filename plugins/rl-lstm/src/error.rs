//! The crate's one error type.

/// Everything that can go wrong creating, driving, saving or loading an [`crate::RlLstm`].
#[derive(Debug, thiserror::Error)]
pub enum RlLstmError {
    /// The configuration text is not valid TOML, has an unknown key or a value of the wrong
    /// type, or names no preset.
    #[error(transparent)]
    Config(#[from] engram_plugin::config::ConfigError),
    /// A configuration value is outside its allowed range.
    #[error("rl-lstm config: `{key}` must be {expected}, got {got}")]
    ConfigValue {
        /// The TOML key.
        key: &'static str,
        /// What is allowed.
        expected: &'static str,
        /// What was given.
        got: String,
    },
    /// The learner spec cannot be served (for example too many actions).
    #[error("rl-lstm spec: `{field}` must be {expected}, got {got}")]
    Spec {
        /// The [`engram_plugin::LearnerSpec`] field.
        field: &'static str,
        /// What is allowed.
        expected: &'static str,
        /// What was given.
        got: usize,
    },
    /// An observation's vector has the wrong length for the vector encoding.
    #[error("observation vector has {got} values, expected vector_len {expected}")]
    VectorLen {
        /// The spec's vector length.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A call the learner contract refuses (bad category, length, action or mask, or a step after
    /// a terminal one).
    #[error(transparent)]
    Step(#[from] engram_plugin::StepError),
    /// The checkpoint bytes are not an rl-lstm checkpoint (magic, version, body).
    #[error(transparent)]
    Checkpoint(#[from] engram_plugin::checkpoint::CheckpointError),
    /// The checkpoint decodes but is inconsistent or does not fit this learner.
    #[error("checkpoint: `{field}` is {got}, expected {expected}")]
    Mismatch {
        /// What differs.
        field: &'static str,
        /// What this learner (or the checkpoint's own config) needs.
        expected: usize,
        /// What the checkpoint holds.
        got: usize,
    },
}
