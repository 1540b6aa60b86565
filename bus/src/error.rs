//! The bus's one error type.

/// An error of iceoryx2, kept whole as the [`std::error::Error::source`] of a [`BusError`].
pub type Iceoryx2Error = Box<dyn std::error::Error + Send + Sync + 'static>;

/// What went wrong on the bus. Every message names the topic (or service) involved.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The pipeline or topic name is not a valid iceoryx2 service name.
    #[error("invalid name `{name}`: {reason}")]
    InvalidName {
        /// The offending name.
        name: String,
        /// Why it was refused.
        reason: String,
        /// iceoryx2's error, when iceoryx2 refused it.
        #[source]
        source: Option<Iceoryx2Error>,
    },
    /// Creating the iceoryx2 node failed.
    #[error("cannot create the iceoryx2 node `{node}` of pipeline `{pipeline}`")]
    Node {
        /// Pipeline name.
        pipeline: String,
        /// Node name.
        node: String,
        /// The iceoryx2 error.
        #[source]
        source: Iceoryx2Error,
    },
    /// Opening or creating a service, publisher, subscriber, notifier or listener failed.
    #[error("cannot open {what} on topic `{topic}`")]
    Open {
        /// Full service name, `engram/<pipeline>/<topic>`.
        topic: String,
        /// Which port (`publisher`, `subscriber`, `service`, …).
        what: &'static str,
        /// The iceoryx2 error.
        #[source]
        source: Iceoryx2Error,
    },
    /// Sending a sample failed.
    #[error("cannot send on topic `{topic}`")]
    Send {
        /// Full service name.
        topic: String,
        /// The iceoryx2 error.
        #[source]
        source: Iceoryx2Error,
    },
    /// Receiving a sample failed.
    #[error("cannot receive on topic `{topic}`")]
    Receive {
        /// Full service name.
        topic: String,
        /// The iceoryx2 error.
        #[source]
        source: Iceoryx2Error,
    },
    /// A slice sample was larger than the publisher can ever loan.
    #[error("sample of {len} values on topic `{topic}` is too large")]
    TooLarge {
        /// Full service name.
        topic: String,
        /// Requested length.
        len: usize,
    },
    /// The pipeline did not come up: too few subscribers on a topic before the deadline.
    #[error(
        "topic `{topic}` has {have} subscribers after {waited_ms} ms, the pipeline needs {want}"
    )]
    NotReady {
        /// Topic.
        topic: String,
        /// Connected.
        have: usize,
        /// Needed.
        want: usize,
        /// How long it waited.
        waited_ms: u64,
    },
    /// Shutdown was requested (Ctrl-C, SIGTERM) while waiting.
    #[error("shutdown requested")]
    Shutdown,
    /// A wait ran longer than its deadline (a peer is gone or stuck).
    #[error("no message on topic `{topic}` within {timeout_ms} ms")]
    Timeout {
        /// Full service name.
        topic: String,
        /// The deadline that passed.
        timeout_ms: u64,
    },
    /// The runtime directory cannot be used.
    #[error("runtime directory {path} {reason}")]
    RuntimeDir {
        /// The directory.
        path: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A lock or shared-memory file cannot be opened, locked or changed.
    #[error("{path}: {reason}")]
    Lock {
        /// The file.
        path: String,
        /// What failed.
        reason: String,
    },
    /// Another process owns the pipeline's name.
    #[error("pipeline `{pipeline}` is live: {holder} owns it (lock {lock}); stop it first or choose another pipeline.name")]
    PipelineLive {
        /// Pipeline name.
        pipeline: String,
        /// `pid N` of the owner.
        holder: String,
        /// The lock file.
        lock: String,
    },
    /// Processes of the pipeline (not its launcher) are still running.
    #[error("pipeline `{pipeline}` is in use by {nodes}; stop them first")]
    InUse {
        /// Pipeline name.
        pipeline: String,
        /// The live nodes, `name (pid N)`, comma-separated.
        nodes: String,
    },
    /// A file with the pipeline's name belongs to another user.
    #[error("shared-memory file {path} belongs to uid {owner}, not to this user: someone else made it under this pipeline's name; remove it (as root) or choose another pipeline.name")]
    ForeignFile {
        /// The file.
        path: String,
        /// Its owner.
        owner: u32,
    },
    /// In lockstep the recorder did not take frame `seq` off the bus in time.
    #[error("the recorder did not acknowledge frame {seq} within {timeout_ms} ms (it is stopped or gone); nothing was lost, the run stops here")]
    RecorderStalled {
        /// The frame waited for.
        seq: u64,
        /// How long.
        timeout_ms: u64,
    },
    /// A message was given to a publisher of another topic.
    #[error("a `{got}` message cannot be published on topic `{topic}`")]
    WrongTopic {
        /// The publisher's topic.
        topic: &'static str,
        /// The message's topic.
        got: &'static str,
    },
}
