//! engram-sim: a simulated robot in any world — the paper's T-maze by default — and the source
//! node that puts it on the bus.
//!
//! - [`World`] — a differential-drive robot in an [`engram_world::World`] (walls, start, cue
//!   lamps, goals, rewards, timeout: a world file, or the T-maze generated from
//!   [`MazeConfig`]): kinematics at the physics rate, wall collisions, 4 side-looking noisy IR
//!   sensors and a light sensor at the frame rate, wheel odometry. Pure and seeded.
//! - [`SimConfig`] — every rate and noise figure, and the world (`world`, or `maze`), with the
//!   defaults documented; [`SimConfig::world`] resolves and validates it.
//! - `node` (feature `node`): [`node::SourceStage`], the source's work per episode and frame
//!   from and to bus messages, and [`node::run`], the source node loop around it.
//!
//! ```
//! use engram_sim::{SimConfig, World, SENSOR_LEN};
//! let mut world = World::new(SimConfig::default(), 7);
//! world.begin_episode(0);
//! let mut frame = [0.0f32; SENSOR_LEN];
//! world.sense(&mut frame);
//! // In the stem both walls are near: IR proximities well above 0.
//! assert!(frame[..4].iter().filter(|v| **v > 0.2).count() >= 3);
//! let step = world.step(0.15, 0.15); // drive forward one frame
//! assert!(step.end.is_none());
//! ```
#![deny(missing_docs)]

mod config;
#[cfg(feature = "node")]
pub mod node;
#[cfg(feature = "node")]
mod stage;
mod world;

/// The world description the simulator runs ([`SimConfig::world`]).
pub use engram_world;

pub use config::{
    EpisodeConfig, LightSchedule, MazeConfig, RobotConfig, SensorConfig, SimConfig, SimError,
};
pub use world::{EpisodeEnd, OdometryEstimate, Pose, StepResult, World, SENSOR_LEN, SENSOR_NAMES};
