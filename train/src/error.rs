//! [`TrainError`]: everything that can go wrong building a dataset, training, bundling or
//! evaluating. Messages name the file, learner or key involved.

/// What went wrong in offline training or evaluation.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// ARAVQ refused its configuration or model vectors.
    #[error(transparent)]
    Aravq(#[from] engram_aravq::AravqError),
    /// A learner plugin failed (load, create, a call).
    #[error(transparent)]
    Plugin(#[from] engram_plugin::PluginError),
    /// The hosted policy failed.
    #[error("policy: {0}")]
    Policy(String),
    /// The in-process pipeline's simulator or executor config is out of range.
    #[error("invalid in-process pipeline config: {0}")]
    Config(String),
}
