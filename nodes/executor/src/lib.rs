//! engram-executor: runs a task's behaviors in the pipeline. The behaviors themselves, their
//! feasibility and their wheel commands are the task's ([`engram_task::Controller`]); this crate
//! only feeds the controller the bus's frames and answers each with a `motor` message.
//!
//! - `node` (feature `node`): [`node::ExecutorStage`], one frame's work from bus messages to the
//!   `motor` message, and [`node::run`], the node loop around it.
//!
//! ```
//! # #[cfg(feature = "node")] {
//! use engram_executor::node::ExecutorStage;
//! use engram_bus::{Odometry, SensorHeader};
//! use engram_task::{builtin, ExecutorConfig};
//! let task = builtin("tmaze").unwrap();
//! let layout: Vec<String> = (0..5).map(|i| format!("value{i}")).collect();
//! let mut stage = ExecutorStage::new(task.controller(&layout, &ExecutorConfig::default()).unwrap());
//! let frame = SensorHeader { seq: 0, stamp_ns: 0, episode: 0, len: 5 };
//! stage.observe(&frame, &[0.5; 5], &Odometry::default()); // a corridor
//! let motor = stage.command(None);
//! assert_eq!(motor.behavior, task.behaviors().default);
//! # }
//! ```
#![deny(missing_docs)]

mod error;
#[cfg(feature = "node")]
pub mod node;
#[cfg(feature = "node")]
mod stage;

pub use error::ExecutorError;
