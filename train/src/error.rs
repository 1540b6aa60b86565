//! [`TrainError`]: everything that can go wrong building a dataset, training, bundling or
//! evaluating. Messages name the file, learner or key involved.

use std::path::PathBuf;

/// What went wrong in offline training or evaluation.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A session file could not be read at all (not MCAP, unreadable).
    #[error("session {path}: {source}")]
    Session {
        /// The file.
        path: PathBuf,
        /// What the reader said.
        source: engram_replay::ReplayError,
    },
    /// A session lacks a topic the dataset needs.
    #[error("session {path} has no {missing} channel (it has: {present}); a training session needs /sensors, /motor and /episode, as `engram run --record` writes them")]
    MissingTopic {
        /// The file.
        path: PathBuf,
        /// The topic missing.
        missing: String,
        /// The topics it has.
        present: String,
    },
    /// Sessions (or model vectors) of different sensor layouts.
    #[error("{what} has sensor frames of {got} values, expected {expected} ({why})")]
    Layout {
        /// The session or model-vector set.
        what: String,
        /// Its sensor length.
        got: usize,
        /// The length expected.
        expected: usize,
        /// Where the expectation comes from.
        why: String,
    },
    /// No complete episode (with its end and every motor command) in the sessions.
    #[error("no complete episode in {paths}: a training episode needs its start, its end, and a motor command for every frame ({detail}); nothing can be learned without episode ends, which on a robot a person gives with `engram reward R --end-episode`")]
    NoEpisodes {
        /// The files.
        paths: String,
        /// What was found instead.
        detail: String,
    },
    /// Every episode ended with the same reward: no choice can be told better than another.
    #[error("all {episodes} episodes of {paths} ended with reward {reward}: nothing tells a good choice from a bad one, so nothing can be learned; the episodes need different rewards (a person gives each its own with `engram reward R --end-episode`: e.g. 1 at the correct goal, -0.5 at the wrong one)")]
    SameReward {
        /// The files.
        paths: String,
        /// Episodes.
        episodes: usize,
        /// The one reward.
        reward: f32,
    },
    /// A session's recorded config could not be read for its ARAVQ parameters or its sensor
    /// layout.
    #[error("session {path}: its recorded config is unusable: {reason}")]
    SessionConfig {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// ARAVQ refused its configuration or model vectors.
    #[error(transparent)]
    Aravq(#[from] engram_aravq::AravqError),
    /// A learner plugin failed (load, create, a call).
    #[error(transparent)]
    Plugin(#[from] engram_plugin::PluginError),
    /// A training option has a value that cannot be used.
    #[error("training option {option} = {value}: {expected}")]
    InvalidOption {
        /// Option name.
        option: &'static str,
        /// Its value.
        value: String,
        /// What it must be.
        expected: &'static str,
    },
    /// A policy bundle is malformed.
    #[error("policy bundle {path}: {reason}")]
    Bundle {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A bundle's learner is not the plugin found for it.
    #[error("policy bundle {path} was trained with learner {want}, but {found}")]
    BundleLearner {
        /// The bundle.
        path: PathBuf,
        /// The learner it names (name, version, ABI).
        want: String,
        /// What was found instead.
        found: String,
    },
    /// A bundle's learner chooses among another number of actions than the task has behaviors.
    #[error("policy bundle {path} was trained for task `{bundle_task}` with {bundle_actions} actions, but task `{task}` has {task_behaviors} behaviors ({names})")]
    BundleTask {
        /// The bundle.
        path: PathBuf,
        /// The task the bundle records.
        bundle_task: String,
        /// Its learner's action count.
        bundle_actions: usize,
        /// The pipeline's task.
        task: String,
        /// That task's behavior count.
        task_behaviors: usize,
        /// Their names.
        names: String,
    },
    /// Reading or writing a file failed.
    #[error("cannot {what} {path}: {source}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A plot could not be drawn or written.
    #[error("cannot plot {path}: {reason}")]
    Plot {
        /// The output file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The hosted policy failed.
    #[error("policy: {0}")]
    Policy(String),
    /// The in-process pipeline's simulator or executor config is out of range.
    #[error("invalid in-process pipeline config: {0}")]
    Config(String),
}
