//! placeholder: the SDK helper writes the module docs, the C ABI, the export macro and the loader.
mod learner;
pub use learner::{Learner, LearnerSpec, Observation, Transition};
