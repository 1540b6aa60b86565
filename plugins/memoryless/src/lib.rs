//! engram's memoryless baseline learner: tabular Advantage(λ) learning on the current event
//! only — one advantage value per (event category, action), no recurrent state. It is the
//! control for RL-LSTM: on a task that needs memory (the T-maze's cue) it stays at chance.
//!
//! - [`Memoryless`] implements [`engram_plugin::Learner`] with the same step semantics as
//!   `engram-rl-lstm` (eq. 9–11 of the paper with a table as the function approximator:
//!   ∂A(s,a)/∂w is 1 for the visited entry, 0 elsewhere).
//! - [`MemorylessConfig`] its TOML configuration (presets `"default"` and `"paper"`).
//!
//! # Example
//!
//! ```
//! use engram_memoryless::Memoryless;
//! use engram_plugin::{Learner, LearnerSpec, Observation, Transition};
//!
//! let spec = LearnerSpec { n_actions: 2, n_categories: 3, vector_len: 0, seed: 1 };
//! let mut learner = Memoryless::new(&spec, "alpha = 0.5").unwrap();
//! let mut values = [0.0; 2];
//! learner.begin_episode();
//! let td = learner
//!     .learn(
//!         &Transition {
//!             observation: Observation { category: 2, vector: &[] },
//!             feasible: 0b11,
//!             action: 1,
//!             reward: 1.0,
//!             terminal: true,
//!         },
//!         &mut values,
//!     )
//!     .unwrap();
//! // Terminal step from zero values: E = 0 + (1 - 0) / κ - 0 = 1 / 0.2.
//! assert!((td - 5.0).abs() < 1e-6);
//! let bytes = learner.save().unwrap();
//! let mut copy = Memoryless::new(&spec, "").unwrap();
//! copy.load(&bytes).unwrap();
//! assert_eq!(copy.table(), learner.table());
//! ```
#![deny(missing_docs)]

use engram_plugin::advantage::{max_feasible, Episode, Params, Traces};
use engram_plugin::checkpoint::{self, CheckpointError, Format};
use engram_plugin::config::{ConfigError, Presets};
use engram_plugin::{LearnerSpec, Observation, StepError, Transition, TypedLearner};
use serde::{Deserialize, Serialize};

/// The memoryless checkpoint format ([`engram_plugin::checkpoint`]).
pub const FORMAT: Format = Format::new("memoryless", *b"ENGRMEML", 1);
/// First bytes of every memoryless checkpoint.
pub const MAGIC: [u8; 8] = FORMAT.magic;
/// Checkpoint format version this build writes and reads.
pub const VERSION: u32 = FORMAT.version;

/// Everything that can go wrong creating, driving, saving or loading a [`Memoryless`].
#[derive(Debug, thiserror::Error)]
pub enum MemorylessError {
    /// The configuration text is not valid TOML, has an unknown key or a value of the wrong
    /// type, or names no preset.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A configuration value is outside its allowed range.
    #[error("memoryless config: `{key}` must be {expected}, got {got}")]
    ConfigValue {
        /// The TOML key.
        key: &'static str,
        /// What is allowed.
        expected: &'static str,
        /// What was given.
        got: String,
    },
    /// The spec cannot be served.
    #[error("memoryless spec: `{field}` must be {expected}, got {got}")]
    Spec {
        /// The spec field.
        field: &'static str,
        /// What is allowed.
        expected: &'static str,
        /// What was given.
        got: usize,
    },
    /// A call the learner contract refuses (bad category, length, action or mask, or a step after
    /// a terminal one).
    #[error(transparent)]
    Step(#[from] StepError),
    /// The checkpoint bytes are not a memoryless checkpoint (magic, version, body).
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The checkpoint is for a different problem shape.
    #[error("checkpoint: `{field}` is {got}, expected {expected}")]
    Mismatch {
        /// What differs.
        field: &'static str,
        /// What this learner needs.
        expected: usize,
        /// What the checkpoint holds.
        got: usize,
    },
}

/// Configuration of a [`Memoryless`] learner. In TOML every key is optional on top of the
/// preset (`preset = "default"` or `"paper"`); unknown keys are errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MemorylessConfig {
    /// Learning rate α. Default 0.05 (a table tolerates far larger steps than a network);
    /// paper preset 1e-4.
    pub alpha: f32,
    /// Discount factor γ in `[0, 1]`. Default and paper 0.95.
    pub gamma: f32,
    /// Trace decay λ in `[0, 1]`. Default and paper 0.8.
    pub lambda: f32,
    /// Advantage scaling κ in `(0, 1]`; 1 is Q-learning. Default and paper 0.2.
    pub kappa: f32,
    /// Every table entry starts at this value. Default 0.
    pub initial_value: f32,
}

impl Default for MemorylessConfig {
    fn default() -> Self {
        Self {
            alpha: 0.05,
            gamma: 0.95,
            lambda: 0.8,
            kappa: 0.2,
            initial_value: 0.0,
        }
    }
}

/// The presets TOML `preset = NAME` chooses from; the first is the default.
const PRESETS: Presets<MemorylessConfig> = Presets {
    learner: "memoryless",
    presets: &[
        ("default", MemorylessConfig::default),
        ("paper", MemorylessConfig::paper),
    ],
};

impl MemorylessConfig {
    /// The paper's parameters: α = 1e-4, γ = 0.95, λ = 0.8, κ = 0.2.
    pub fn paper() -> Self {
        Self {
            alpha: 1e-4,
            ..Self::default()
        }
    }

    /// Parses TOML text (empty text gives the defaults) and validates it.
    pub fn from_toml(text: &str) -> Result<Self, MemorylessError> {
        let c = PRESETS.from_toml(text)?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), MemorylessError> {
        let bad = |key, expected, got: f32| {
            Err(MemorylessError::ConfigValue {
                key,
                expected,
                got: got.to_string(),
            })
        };
        if !(self.alpha.is_finite() && self.alpha >= 0.0) {
            return bad("alpha", "a finite number >= 0", self.alpha);
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", "in [0, 1]", self.gamma);
        }
        if !(0.0..=1.0).contains(&self.lambda) {
            return bad("lambda", "in [0, 1]", self.lambda);
        }
        if !(self.kappa > 0.0 && self.kappa <= 1.0) {
            return bad("kappa", "in (0, 1]", self.kappa);
        }
        if !self.initial_value.is_finite() {
            return bad("initial_value", "finite", self.initial_value);
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Record {
    config: MemorylessConfig,
    n_actions: u64,
    n_categories: u64,
    table: Vec<f32>,
}

/// Tabular Advantage(λ) on the current event: `A(s, a) = table[category][a]`.
#[derive(Debug, Clone)]
pub struct Memoryless {
    config: MemorylessConfig,
    spec: LearnerSpec,
    /// `n_categories × n_actions`, row-major.
    table: Vec<f32>,
    /// Eligibility traces, same layout.
    traces: Vec<f32>,
    episode: Episode,
}

impl Memoryless {
    /// A learner for `spec` with `config`.
    pub fn with_config(
        spec: &LearnerSpec,
        config: MemorylessConfig,
    ) -> Result<Self, MemorylessError> {
        config.validate()?;
        if spec.n_actions == 0 || spec.n_actions > 32 {
            return Err(MemorylessError::Spec {
                field: "n_actions",
                expected: "in 1..=32",
                got: spec.n_actions,
            });
        }
        if spec.n_categories == 0 {
            return Err(MemorylessError::Spec {
                field: "n_categories",
                expected: "at least 1",
                got: 0,
            });
        }
        let n = spec.n_actions * spec.n_categories;
        Ok(Self {
            table: vec![config.initial_value; n],
            traces: vec![0.0; n],
            config,
            spec: spec.clone(),
            episode: Episode::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MemorylessConfig {
        &self.config
    }

    /// The advantage table, `n_categories × n_actions` row-major.
    pub fn table(&self) -> &[f32] {
        &self.table
    }

    fn row(&self, obs: &Observation<'_>) -> Result<usize, MemorylessError> {
        self.episode.check_running()?;
        self.spec.check_category(obs.category)?;
        Ok(obs.category as usize * self.spec.n_actions)
    }
}

/// The table and its traces in a step that visits entry `visited` (∂A/∂w is 1 there, 0
/// elsewhere).
struct TableStep<'a> {
    table: &'a mut [f32],
    traces: &'a mut [f32],
    visited: usize,
}

impl Traces for TableStep<'_> {
    fn apply_update(&mut self, step: f32) {
        self.table
            .iter_mut()
            .zip(self.traces.iter())
            .for_each(|(w, e)| *w += step * e);
    }

    fn accumulate_traces(&mut self, decay: f32) {
        self.traces.iter_mut().for_each(|e| *e *= decay);
        self.traces[self.visited] += 1.0;
    }
}

/// The learner's methods, with [`MemorylessError`]; [`engram_plugin::Learner`] comes from it.
impl TypedLearner for Memoryless {
    type Error = MemorylessError;

    fn new(spec: &LearnerSpec, config: &str) -> Result<Self, MemorylessError> {
        Self::with_config(spec, MemorylessConfig::from_toml(config)?)
    }

    fn begin_episode(&mut self) {
        self.traces.fill(0.0);
        self.episode.begin();
    }

    fn action_values(
        &mut self,
        observation: &Observation<'_>,
        _feasible: u32,
        values: &mut [f32],
    ) -> Result<(), MemorylessError> {
        self.spec.check_values(values)?;
        let row = self.row(observation)?;
        values.copy_from_slice(&self.table[row..row + self.spec.n_actions]);
        self.episode.drop_pending();
        Ok(())
    }

    fn learn(&mut self, tr: &Transition<'_>, values: &mut [f32]) -> Result<f32, MemorylessError> {
        self.spec.check_values(values)?;
        self.spec.check_action(tr.action)?;
        let n = self.spec.n_actions;
        let row = self.row(&tr.observation)?;
        let v_t = max_feasible(&self.table[row..row + n], tr.feasible).ok_or(
            StepError::NoFeasibleAction {
                mask: tr.feasible,
                n_actions: n,
            },
        )?;
        values.copy_from_slice(&self.table[row..row + n]);
        let a_t = self.table[row + tr.action as usize];
        let c = &self.config;
        let params = Params::new(c.alpha, c.gamma, c.lambda, c.kappa);
        let mut weights = TableStep {
            table: &mut self.table,
            traces: &mut self.traces,
            visited: row + tr.action as usize,
        };
        Ok(self.episode.learn(&mut weights, params, v_t, a_t, tr))
    }

    /// Checkpoint bytes: magic, version, then config, shape and table (bincode 2).
    fn save(&self) -> Result<Vec<u8>, MemorylessError> {
        let record = Record {
            config: self.config.clone(),
            n_actions: self.spec.n_actions as u64,
            n_categories: self.spec.n_categories as u64,
            table: self.table.clone(),
        };
        Ok(checkpoint::encode(&FORMAT, &record)?)
    }

    /// Replaces configuration and table with a checkpoint's (same n_actions and
    /// n_categories); resets the episode state.
    fn load(&mut self, bytes: &[u8]) -> Result<(), MemorylessError> {
        let rec: Record = checkpoint::decode(&FORMAT, bytes)?;
        rec.config.validate()?;
        for (field, expected, got) in [
            ("n_actions", self.spec.n_actions, rec.n_actions),
            ("n_categories", self.spec.n_categories, rec.n_categories),
            (
                "table length",
                self.spec.n_actions * self.spec.n_categories,
                rec.table.len() as u64,
            ),
        ] {
            if expected as u64 != got {
                return Err(MemorylessError::Mismatch {
                    field,
                    expected,
                    got: got as usize,
                });
            }
        }
        self.config = rec.config;
        self.table = rec.table;
        self.begin_episode();
        Ok(())
    }
}

#[cfg(test)]
mod tests;

// The learner's vtable (engram-plugin's ABI): `engram` registers it as the built-in `memoryless`,
// and plugin/ exports it as a plugin library.
engram_plugin::learner_vtable!(
    Memoryless,
    name = "memoryless",
    version = env!("CARGO_PKG_VERSION"),
    description = "memoryless baseline: tabular Advantage(lambda) on the current event only",
    max_actions = 32,
);
