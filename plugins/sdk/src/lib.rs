//! placeholder docs (being written)
#![deny(missing_docs)]

pub mod abi;
mod error;
pub mod export;
mod learner;
mod loader;

pub use error::PluginError;
pub use learner::{Learner, LearnerSpec, Observation, Transition};
pub use loader::{
    discover, resolve, search_path, search_path_from, Discovery, LearnerPlugin, LoadedLearner,
    PluginInfo, Rejected, PLUGIN_PATH_ENV,
};
