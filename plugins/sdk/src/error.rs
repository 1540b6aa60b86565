//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong loading a plugin or calling its learner.
#[derive(Debug, thiserror::Error)]
pub enum PluginError {
    /// The shared library could not be opened (missing file, not a library, missing deps).
    #[error("cannot open plugin {path}: {source}")]
    Open {
        /// The file.
        path: PathBuf,
        /// What the dynamic loader said.
        source: libloading::Error,
    },
    /// The library has no handshake symbol.
    #[error("not an engram learner plugin: {path} has no symbol engram_plugin_abi_version")]
    NotAPlugin {
        /// The file.
        path: PathBuf,
    },
    /// The handshake returned another ABI version.
    #[error("plugin {path} has ABI version {found}, this host needs {expected}")]
    AbiMismatch {
        /// The file.
        path: PathBuf,
        /// The plugin's version.
        found: u32,
        /// This host's version ([`crate::abi::ABI_VERSION`]).
        expected: u32,
    },
    /// The handshake is there but the entry symbol is not.
    #[error("plugin {path} has no symbol engram_plugin_entry")]
    MissingEntry {
        /// The file.
        path: PathBuf,
    },
    /// The vtable is null, too small, or has a null or malformed field.
    #[error("plugin {path} has a bad vtable: {reason}")]
    BadVTable {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The spec asks for more actions than the plugin supports (or none).
    #[error("learner {learner} supports 1..={max} actions, the spec asks for {requested}")]
    TooManyActions {
        /// The learner's name.
        learner: String,
        /// The spec's `n_actions`.
        requested: usize,
        /// The plugin's `max_actions`.
        max: u32,
    },
    /// A spec field does not fit the ABI's `u32`.
    #[error("spec field {field} = {value} does not fit in 32 bits")]
    SpecOutOfRange {
        /// The field name.
        field: &'static str,
        /// Its value.
        value: usize,
    },
    /// A slice passed to a learner has the wrong length for its spec.
    #[error("{what} has length {got}, the learner's spec needs {expected}")]
    LengthMismatch {
        /// Which argument.
        what: &'static str,
        /// The length the spec implies.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A call into the plugin returned an error code (the learner's error, a caught panic, an
    /// invalid argument, a poisoned learner).
    #[error("learner {learner} failed in {op} (code {code}): {message}")]
    Call {
        /// The learner's name.
        learner: String,
        /// The operation (`create`, `learn`, ...).
        op: &'static str,
        /// The ABI error code (`ENGRAM_ERR_*`).
        code: i32,
        /// The plugin's message.
        message: String,
    },
    /// Discovery found a second plugin with a learner name already taken earlier in the
    /// search path; the first one wins.
    #[error("plugin {path} is shadowed: learner {name} is already provided by {by}")]
    Shadowed {
        /// The file left out.
        path: PathBuf,
        /// The learner name both provide.
        name: String,
        /// The file that provides it first.
        by: PathBuf,
    },
    /// No learner of that name in the search path.
    #[error("no learner plugin named {name:?} in {searched:?} (found: {available:?}); a file is loaded only by a path with a `/`, e.g. ./{name}")]
    NotFound {
        /// The name looked for.
        name: String,
        /// The directories searched.
        searched: Vec<PathBuf>,
        /// The names that were found.
        available: Vec<String>,
    },
}
