//! The executor's one error type.

/// What went wrong in the executor.
#[derive(Debug, thiserror::Error)]
pub enum ExecutorError {
    /// The task could not build its controller.
    #[error(transparent)]
    Task(#[from] engram_task::TaskError),
    /// A bus operation of the executor node failed.
    #[cfg(feature = "node")]
    #[error(transparent)]
    Bus(#[from] engram_bus::BusError),
}
