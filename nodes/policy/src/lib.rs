//! engram-policy: what fills the `policy` slot of a live pipeline — the exploration policy that
//! collects training sessions, or a learner plugin (RL-LSTM, a baseline, a third party's).
//!
//! - [`Explorer`] / [`ExploreConfig`] — forward where possible, the episode's turn at the
//!   junction, balanced over lamp states or seeded random.
//! - [`LearnerPolicy`] / [`LearnerConfig`] — a learner plugin hosted live, optional online
//!   learning from each finished episode.
//! - [`node::Policy`], [`node::PolicyStage`] and [`node::run`] — one `actions` answer per ARAVQ
//!   event, with the feasibility mask of the event's own frame.
//!
//! ```
//! use engram_policy::{Explorer, ExploreConfig};
//! let explorer = Explorer::new(ExploreConfig::default(), 1);
//! assert_eq!(explorer.values(0), [1.0, 0.0, 0.5]); // forward first, then right
//! ```
#![deny(missing_docs)]

mod explore;
mod learner;
pub mod node;
mod stage;
mod support;

pub use explore::{ExploreConfig, ExploreMode, Explorer};
pub use learner::{best_feasible, constrain_new_turns, LearnerConfig, LearnerPolicy};
pub use support::{Situation, Support};
