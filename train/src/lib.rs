//! engram-train: offline experience-replay training (paper §IV) of any learner plugin, the
//! policy bundle it produces, and the evaluation of a policy.
//!
//! - [`Dataset`] — recorded MCAP sessions → episodes of event [`Step`]s (observation = ARAVQ
//!   category + model vector, feasibility mask, executed action, reward, terminal), the events
//!   re-extracted with a frozen model-vector set.
//! - [`Trainer`] — replays a dataset through a learner loaded by the plugin loader (built-ins
//!   go through the same ABI path as a third party's): iterations, evaluation interval,
//!   keep-best, seed → [`TrainReport`] with the Fig. 6 curve, `solved_at`, the best checkpoint,
//!   wall time and iterations/s. The estimator is in [`estimate`]. [`Trainer::search`] trains
//!   again from other starts ([`Restarts`]) while the kept estimate is below the optimum.
//! - [`Bundle`] — one file with the learner's identity, config and checkpoint, the ARAVQ
//!   config, the frozen model vectors and the hashes of the sessions.
//! - [`Evaluation`] — correct / wrong / timeout with a Wilson interval, from the live pipeline
//!   or [`in_process`], which runs the nodes' own per-frame stage code in one process.
//!
//! ```no_run
//! use std::path::{Path, PathBuf};
//! use engram_train::{bundle_of, Dataset, DatasetOptions, TrainOptions, Trainer};
//!
//! # fn main() -> Result<(), engram_train::TrainError> {
//! let data = Dataset::from_sessions(&[PathBuf::from("exploration.mcap")], &DatasetOptions::default())?;
//! let plugin = engram_plugin::resolve("rl-lstm", &engram_plugin::search_path(&[]))?;
//! let trainer = Trainer::new(plugin, "", 3);
//! let options = TrainOptions { iterations: 50_000, ..TrainOptions::default() };
//! let report = trainer.train(&data, &options, &mut |p| eprintln!("{} {:.2}", p.iteration, p.estimate.reward))?;
//! println!("solved at {:?}, {:.0} iterations/s", report.solved_at, report.iterations_per_second);
//! bundle_of(&trainer, &data, &report).save(Path::new("policy.bundle"))?;
//! # Ok(())
//! # }
//! ```
#![deny(missing_docs)]

mod augment;
pub mod bundle;
mod dataset;
mod error;
pub mod estimate;
mod evaluate;
pub mod in_process;
mod layout;
#[cfg(feature = "plot")]
pub mod maze_plot;
#[cfg(feature = "plot")]
pub mod plot;
mod trainer;

pub use augment::Augmentation;
pub use bundle::{
    Bundle, BundleManifest, FoundLearner, LearnerIdentity, LearnerOrigin, LearnerSource,
};
pub use dataset::{new_switches_at, support_of, Dataset, DatasetOptions, Episode, SessionSource};
pub use engram_policy::Support;
pub use engram_replay::Step;
pub use error::TrainError;
pub use estimate::{
    estimate, estimate_on, matched_switches, matched_turns, recorded_first_turn, recorded_switches,
    Estimate, Estimator,
};
pub use evaluate::{wilson_interval, Counts, EpisodeOutcome, Evaluation};
pub use layout::{Role, SensorChannel, SensorLayout, Side};
pub use trainer::{
    Attempt, CurvePoint, Progress, Restarts, Search, TrainOptions, TrainReport, Trainer,
};

/// The bundle of a training run: `trainer`'s learner (and where it was loaded from) and config,
/// `report`'s kept checkpoint and learner seed, `data`'s ARAVQ config, frozen model vectors and
/// sessions.
pub fn bundle_of(trainer: &Trainer, data: &Dataset, report: &TrainReport) -> Bundle {
    let info = trainer.plugin().info();
    let spec = data.spec(trainer.n_actions(), report.learner_seed);
    Bundle {
        manifest: BundleManifest {
            learner: LearnerIdentity::of(info),
            learner_config: trainer.config().to_string(),
            spec: bundle::BundleSpec::from(&spec),
            aravq: data.aravq.clone(),
            model_dim: data.models.dim(),
            models: data.models.iter().map(<[f32]>::to_vec).collect(),
            sessions: data.sessions.clone(),
            support: report.constrained.then(|| data.support.clone()),
            new_switches_at: report.new_switches.then(|| data.new_switches_at.clone()),
            task: data.task.spec().to_string(),
            world: data.world.clone(),
            training: bundle::TrainingSummary {
                iterations: report.iterations,
                solved_at: report.solved_at,
                estimated_reward: report.estimated_reward,
                kept_at: report.kept_at,
                optimum: report.optimum,
                seed: (report.seed != report.learner_seed).then_some(report.seed),
            },
            engram_version: env!("CARGO_PKG_VERSION").to_string(),
        },
        checkpoint: report.checkpoint.clone(),
    }
}
