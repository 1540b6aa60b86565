//! The task crate's one error type.

/// What went wrong building or asking a task.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// A config value out of its range: the key (below `executor`) and why.
    #[error("invalid executor config: `{key}`: {reason}")]
    InvalidConfig {
        /// Key, e.g. `turn_rate`.
        key: String,
        /// What is wrong with it.
        reason: String,
    },
    /// No task of this name is built in.
    #[error("no task named `{name}`; the built-in tasks are {known}")]
    UnknownTask {
        /// The name asked for.
        name: String,
        /// The built-in names, comma-separated.
        known: String,
    },
    /// The source's sensor layout lacks a channel the task's behaviors steer with.
    #[error("task `{task}` needs a sensor channel for {role}, and the layout [{layout}] has none")]
    MissingChannel {
        /// The task.
        task: String,
        /// What the channel is for, e.g. `ir_left_front`.
        role: String,
        /// The layout's names, comma-separated.
        layout: String,
    },
    /// A task file that cannot be read or is malformed: the file, the line (when known), the
    /// key and what is wrong.
    #[error("{file}{}: `{key}`: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    File {
        /// The task file.
        file: String,
        /// The line of the key, 1-based.
        line: Option<usize>,
        /// The key, e.g. `task.world`.
        key: String,
        /// What is wrong.
        message: String,
    },
}
