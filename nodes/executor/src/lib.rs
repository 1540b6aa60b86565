//! engram-executor: the paper's hand-coded behaviors (`forward`, `turn-left`, `turn-right`),
//! their feasibility from the IR sensors, the next-best fallback, and wheel commands.
//!
//! - [`Executor`] — fed each frame's sensors and odometry; at each ARAVQ event it takes the
//!   policy's action values ([`Executor::decide`]) and runs the best *feasible* behavior until the
//!   next event; [`Executor::command`] gives the wheel speeds and the feasibility mask.
//! - [`Feasibility`] — the median filter over the IR frames and the feasibility mask; the
//!   executor decides with it, and the policy stage computes the same mask at each event.
//! - [`Behavior`], [`ExecutorConfig`].
//! - `node` (feature `node`): [`node::ExecutorStage`], one frame's work from bus messages to the
//!   `motor` message, and [`node::run`], the node loop around it.
//!
//! ```
//! use engram_executor::{Behavior, Executor, ExecutorConfig};
//! let mut ex = Executor::new(ExecutorConfig::default());
//! ex.observe(&[0.5, 0.5, 0.5, 0.5], 0.0, 0.0, 0.0); // walls on both sides
//! // The policy would rather turn right, but only forward is possible in a corridor.
//! assert_eq!(ex.decide(&[0.1, 0.0, 0.9]), Behavior::Forward);
//! let cmd = ex.command();
//! assert!(cmd.left > 0.0 && cmd.right > 0.0);
//! ```
#![deny(missing_docs)]

mod behavior;
mod error;
mod feasibility;
#[cfg(feature = "node")]
pub mod node;
#[cfg(feature = "node")]
mod stage;

pub use behavior::{Behavior, Command, Executor, ExecutorConfig, N_BEHAVIORS};
pub use error::ExecutorError;
pub use feasibility::Feasibility;
