//! engram-task: the task boundary. Everything specific to a task lives behind [`Task`]: the
//! sensor roles (which channels steer the behaviors, which are noisy range readings, which carry
//! the cue), the behavior set with its feasibility and wheel commands ([`Controller`],
//! [`FeasibilityFilter`]), how cue codes read, the estimator that selects the network, how the
//! exploration policy covers the goals, and the world the simulator runs. The generic layers
//! (bus, recorder, replay, train, the policy host, view) ask a task and name none of these.
//!
//! - [`Task`], [`BehaviorSet`], [`SensorRole`], [`Controller`], [`FeasibilityFilter`].
//! - [`corridor`]: the paper's corridor robot (forward, turn-left, turn-right over four side IR
//!   sensors) and the tasks built on it.
//! - [`builtin`] / [`BUILTIN_TASKS`]: the tasks by name; [`resolve`]: a name or a task file
//!   ([`file`]: a task described as data, outside engram's crates).
//! - [`TaskC`] ([`Task::export_c`]): a task's controller as C99, for the policy that
//!   `engram export --c` writes for a robot's microcontroller.
//!
//! ```
//! use engram_task::{builtin, ExecutorConfig, OdometryPose};
//! let task = builtin("tmaze").unwrap();
//! assert_eq!(task.behaviors().names(), ["forward", "turn-left", "turn-right"]);
//! let layout: Vec<String> = ["ir_left_front", "ir_left_rear", "ir_right_front", "ir_right_rear", "light"]
//!     .iter().map(|s| s.to_string()).collect();
//! let mut controller = task.controller(&layout, &ExecutorConfig::default()).unwrap();
//! controller.observe(&[0.5, 0.5, 0.5, 0.5, 0.1], OdometryPose::default()); // a corridor
//! // The policy would rather turn right, but only the default (forward) can run here.
//! assert_eq!(controller.decide(&[0.1, 0.0, 0.9]), task.behaviors().default);
//! ```
#![deny(missing_docs)]

mod behaviors;
mod controller;
pub mod corridor;
mod error;
pub mod export_c;
pub mod file;
mod roles;
mod task;

use std::sync::Arc;

pub use behaviors::{best_feasible, BehaviorSet, BehaviorSpec};
pub use controller::{Controller, FeasibilityFilter, OdometryPose, WheelCommand};
pub use corridor::ExecutorConfig;
pub use error::TaskError;
pub use export_c::TaskC;
pub use file::{load_file, resolve};
pub use roles::{SensorRole, Side};
pub use task::{EstimatorKind, ExplorePlan, Task};

/// The task a config that names none runs: the paper's T-maze.
pub const DEFAULT_TASK: &str = "tmaze";

/// The built-in tasks' names: the memory-task suite of the corridor robot.
pub const BUILTIN_TASKS: &[&str] = corridor::SUITE_TASKS;

/// The built-in task named `name`.
pub fn builtin(name: &str) -> Result<Arc<dyn Task>, TaskError> {
    match corridor::CorridorTask::suite(name) {
        Some(t) => Ok(Arc::new(t)),
        None => Err(TaskError::UnknownTask {
            name: name.to_string(),
            known: BUILTIN_TASKS.join(", "),
        }),
    }
}
