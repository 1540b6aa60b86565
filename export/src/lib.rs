//! engram-export: a trained policy bundle as C99 for a robot's microcontroller, so the robot
//! acts on what it learned with no computer in the loop (`engram export --policy B --c DIR`).
//!
//! The exported policy is the live pipeline's per-frame work, in the same order as one lockstep
//! frame (`train/src/in_process.rs`): the sources' sensor rule (a value a sensor cannot have
//! holds the channel's last good one), frozen ARAVQ (scale, model vectors, the n-frame buffer),
//! the policy host's constraints (the bundle's support and new-switch rule), the learner's
//! forward pass and recurrent state, and the task's behaviors, feasibility and wheel commands.
//! Three files, no allocation, no I/O:
//!
//! - `engram_policy.h`: the API — `engram_policy_reset()` at each episode start,
//!   `engram_policy_pose(x, y, theta)` with the frame's odometry, then
//!   `engram_policy_step(const float *sensors, engram_policy_motor *out)` — and the sizes as
//!   `#define`s;
//! - `engram_policy_weights.h`: every table as `static const` (model vectors, scale, support,
//!   the learner's weights, the task's constants);
//! - `engram_policy.c`: the code.
//!
//! The generic parts are written here; the learner's part comes from its plugin
//! ([`engram_plugin::Learner::export_c`], an optional ABI entry) and the task's from the task
//! boundary ([`engram_task::Task::export_c`]). A learner or task without one is refused with an
//! error naming it, and nothing is written.
//!
//! - [`export_bundle`]: a bundle file to a [`CPolicy`]; [`CPolicy::write`] puts it in a
//!   directory.
//! - [`ExportOptions`] / [`SensorLayout`]: the robot's sensors and the executor's tuning.
//! - [`SharedPolicy`]: the exported C built as a shared library, run on the emulated robot's
//!   side with no host ([`engram_serial::emulator::run_onboard`]).
//! - [`ExportError`]: the crate's one error type.
//!
//! ```no_run
//! use engram_export::{export_bundle, ExportOptions};
//! # fn main() -> Result<(), engram_export::ExportError> {
//! // The built-in learners must be registered first (the `engram` binary does it).
//! let policy = export_bundle("out/train/policy.bundle".as_ref(), &ExportOptions::default())?;
//! let files = policy.write("robot/policy".as_ref())?;
//! println!("{} files; link with -lm: {}", files.len(), policy.libm.join(", "));
//! # Ok(())
//! # }
//! ```
#![deny(missing_docs)]

mod render;
mod shared;

use std::path::{Path, PathBuf};

use engram_bus::guard::SensorRange;
use engram_task::ExecutorConfig;
use engram_train::Bundle;

pub use render::render;
pub use shared::SharedPolicy;

/// What went wrong exporting a policy. Nothing is written when any of these happens.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The bundle could not be read, or its learner found or loaded.
    #[error(transparent)]
    Bundle(#[from] engram_train::TrainError),
    /// The bundle names a task this engram does not have.
    #[error("bundle {path}: {source}")]
    Task {
        /// The bundle.
        path: PathBuf,
        /// Which task, and the known ones.
        source: engram_task::TaskError,
    },
    /// The learner has no C exporter.
    #[error("learner {learner} cannot be exported to C: its plugin has no `export_c` (bundle {path}); only learners that provide one (rl-lstm does) run on a microcontroller")]
    NoLearnerExporter {
        /// The learner (name, version, ABI).
        learner: String,
        /// The bundle.
        path: PathBuf,
    },
    /// The learner's exporter failed.
    #[error("learner {learner}: its C export failed: {source}")]
    LearnerExport {
        /// The learner.
        learner: String,
        /// What the plugin said.
        source: engram_plugin::PluginError,
    },
    /// The task has no C exporter.
    #[error(
        "task `{task}` cannot be exported to C: its behaviors have no `export_c` (bundle {path})"
    )]
    NoTaskExporter {
        /// The task.
        task: String,
        /// The bundle.
        path: PathBuf,
    },
    /// The task refused the layout or the executor config.
    #[error("task `{task}`: {source}")]
    TaskExport {
        /// The task.
        task: String,
        /// Why.
        source: engram_task::TaskError,
    },
    /// The bundle's shape does not fit the export (layout length, model vectors, scale).
    #[error("bundle {path}: {reason}")]
    Shape {
        /// The bundle.
        path: PathBuf,
        /// What does not fit.
        reason: String,
    },
    /// A shared library of an exported policy could not be loaded.
    #[error("policy library {path}: {reason}")]
    Library {
        /// The library.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A file could not be written.
    #[error("cannot {what} {path}: {source}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// The robot's sensor channels, in frame order: their names (the task finds its channels by
/// them) and announced ranges (the sensor rule's).
#[derive(Debug, Clone, PartialEq)]
pub struct SensorLayout {
    /// Channel names, e.g. `ir_left_front`.
    pub names: Vec<String>,
    /// Announced `[min, max]` per channel.
    pub ranges: Vec<SensorRange>,
}

impl SensorLayout {
    /// The simulator's and the emulator's layout (`engram_sim::SENSOR_NAMES`), every channel
    /// in `[0, 1]` as the simulator announces them.
    pub fn simulator() -> Self {
        let names: Vec<String> = engram_sim::SENSOR_NAMES
            .iter()
            .map(|s| s.to_string())
            .collect();
        Self {
            ranges: vec![SensorRange::new(0.0, 1.0); names.len()],
            names,
        }
    }
}

/// How to export.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportOptions {
    /// The pipeline's `[executor]` section: the behaviors' tuning. Default: its defaults.
    pub executor: ExecutorConfig,
    /// The robot's sensors. Default: [`SensorLayout::simulator`].
    pub layout: SensorLayout,
    /// Extra directories to look for the bundle's learner plugin in (before
    /// `ENGRAM_PLUGIN_PATH`). Default: none.
    pub plugin_path: Vec<PathBuf>,
}

impl Default for ExportOptions {
    fn default() -> Self {
        Self {
            executor: ExecutorConfig::default(),
            layout: SensorLayout::simulator(),
            plugin_path: Vec::new(),
        }
    }
}

/// An exported policy: the three files' text and what building them needs.
#[derive(Debug, Clone, PartialEq)]
pub struct CPolicy {
    /// `engram_policy.h`.
    pub header: String,
    /// `engram_policy_weights.h`.
    pub weights: String,
    /// `engram_policy.c`.
    pub source: String,
    /// The `<math.h>` functions the code calls (link with `-lm` when not empty).
    pub libm: Vec<String>,
    /// Where the C may differ from the host, one line each.
    pub notes: Vec<String>,
}

/// The names of the files [`CPolicy::write`] writes.
pub const FILES: [&str; 3] = [
    "engram_policy.h",
    "engram_policy_weights.h",
    "engram_policy.c",
];

impl CPolicy {
    /// Writes the three files into `dir` (made if missing); returns their paths.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>, ExportError> {
        std::fs::create_dir_all(dir).map_err(|source| ExportError::Io {
            what: "create the directory",
            path: dir.to_path_buf(),
            source,
        })?;
        let mut written = Vec::new();
        for (name, text) in FILES
            .iter()
            .zip([&self.header, &self.weights, &self.source])
        {
            let path = dir.join(name);
            std::fs::write(&path, text).map_err(|source| ExportError::Io {
                what: "write",
                path: path.clone(),
                source,
            })?;
            written.push(path);
        }
        Ok(written)
    }
}

/// Exports the bundle at `path`: reads it, finds its learner (built-ins first, then the plugin
/// search path), asks the learner and the task for their C and renders the whole policy.
pub fn export_bundle(path: &Path, options: &ExportOptions) -> Result<CPolicy, ExportError> {
    let bundle = Bundle::load(path)?;
    let task = engram_task::builtin(&bundle.manifest.task).map_err(|source| ExportError::Task {
        path: path.to_path_buf(),
        source,
    })?;
    bundle.check_task(task.as_ref(), path)?;
    let search = engram_plugin::search_path(&options.plugin_path);
    let mut learner = bundle.resolve_learner(&search, path)?;
    let who = bundle.manifest.learner.to_string();
    let learner_c = learner
        .export_c()
        .map_err(|source| ExportError::LearnerExport {
            learner: who.clone(),
            source,
        })?
        .ok_or_else(|| ExportError::NoLearnerExporter {
            learner: who,
            path: path.to_path_buf(),
        })?;
    render(&bundle, path, task.as_ref(), learner_c, options)
}
