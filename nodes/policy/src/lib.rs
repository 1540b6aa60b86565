//! engram-policy: what fills the `policy` slot of a live pipeline — the exploration policy that
//! collects training sessions, or a learner plugin (RL-LSTM, a baseline, a third party's).
//!
//! - [`Explorer`] / [`ExploreConfig`] — the task's default behavior where possible, the
//!   episode's choice at each decision, balanced over paths and cue states or seeded random.
//! - [`LearnerPolicy`] / [`LearnerConfig`] — a learner plugin hosted live, optional online
//!   learning from each finished episode.
//! - [`node::Policy`], [`node::PolicyStage`] and [`node::run`] — one `actions` answer per ARAVQ
//!   event, with the feasibility mask of the event's own frame.
//!
//! ```
//! use engram_policy::{Explorer, ExploreConfig};
//! let task = engram_task::builtin("tmaze").unwrap();
//! let explorer = Explorer::new(ExploreConfig::default(), 1, task.behaviors().clone(), task.explore_plan());
//! assert_eq!(explorer.values(0, 0), [1.0, 0.0, 0.5]); // the default (forward) first, then right
//! ```
#![deny(missing_docs)]

mod explore;
mod learner;
pub mod node;
mod stage;
mod support;

pub use explore::{ExploreConfig, ExploreMode, Explorer};
pub use learner::{best_feasible, constrain_new_switches, LearnerConfig, LearnerPolicy};
pub use support::{Situation, Support};
