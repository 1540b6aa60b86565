//! engram-train: offline experience-replay training (paper §IV) of any learner plugin.
#![deny(missing_docs)]

mod error;
pub mod in_process;

pub use error::TrainError;
