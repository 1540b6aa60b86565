//! A learner plugin in the policy slot: resets its memory at each episode start, answers each
//! event with the best feasible action and all action values, and — with online learning on —
//! replays each finished episode once through the learner's update (episodic fine-tuning: the
//! learner acts with fixed weights inside an episode and learns from it at its end).

use std::path::PathBuf;

use engram_bus::{EpisodeEvent, EpisodeKind, NodeReport};
use engram_plugin::{LoadedLearner, Observation, PluginError, Transition};
use serde::{Deserialize, Serialize};

use crate::node::{EventContext, Policy};
use crate::Support;

/// The `[learner]` config section (used when `policy.kind = "learner"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnerConfig {
    /// Learner name (as `engram plugins` lists it), path to its shared library, or
    /// `python:module:Class` (a Python class, run by the plugin `python`). Default "rl-lstm".
    pub name: String,
    /// Extra directories to search for plugins (before `ENGRAM_PLUGIN_PATH`).
    pub plugin_path: Vec<PathBuf>,
    /// Checkpoint to load (e.g. `engram demo`'s `policy.ckpt`). Default: a fresh learner.
    pub checkpoint: Option<PathBuf>,
    /// The learner's own configuration text (TOML for the built-ins). Default: its defaults.
    pub config: String,
    /// Event categories (ARAVQ model vectors) the learner's input has. Default 8 (paper).
    pub categories: usize,
    /// A policy bundle (`engram train`'s output): the learner, its config and checkpoint, and
    /// ARAVQ's frozen model vectors, all from the one file; `name`, `config`, `checkpoint` and
    /// `categories` are then ignored. Default: none.
    pub bundle: Option<PathBuf>,
    /// Learn online from each finished episode. Default false.
    pub online: bool,
    /// Save the learner here when the node stops (online learning). Default: don't.
    pub save: Option<PathBuf>,
}

impl Default for LearnerConfig {
    fn default() -> Self {
        Self {
            name: "rl-lstm".into(),
            plugin_path: Vec::new(),
            checkpoint: None,
            config: String::new(),
            categories: 8,
            bundle: None,
            online: false,
            save: None,
        }
    }
}

struct Recorded {
    category: u32,
    vector: Vec<f32>,
    feasible: u32,
    action: u32,
}

/// A hosted learner plugin.
pub struct LearnerPolicy {
    learner: LoadedLearner,
    n_actions: usize,
    online: bool,
    save: Option<PathBuf>,
    episode: Vec<Recorded>,
    updates: u64,
    decisions: u64,
    support: Option<Support>,
    previous: Option<u32>,
    constrained: u64,
    /// (switch counts at which the data starts a new switch, the task's default action).
    new_switches_at: Option<(Vec<u32>, u32)>,
}

impl LearnerPolicy {
    /// Wraps a created learner.
    pub fn new(learner: LoadedLearner, config: &LearnerConfig) -> Self {
        let n_actions = learner.spec().n_actions;
        Self {
            learner,
            n_actions,
            online: config.online,
            save: config.save.clone(),
            episode: Vec::new(),
            updates: 0,
            decisions: 0,
            support: None,
            previous: None,
            constrained: 0,
            new_switches_at: None,
        }
    }

    /// Starts a new switch (a change to a behavior other than the task's `default`) only after
    /// as many earlier switches as the training data started one after (`at`; the T-maze's
    /// exploration: `[0]`, one turn per episode). At any other event only the default and the
    /// running behavior keep their values, every other action loses 1000 (order kept, so the
    /// executor's fallbacks still follow the values) — offline RL's unsupported actions: the
    /// data never shows what a switch there leads to.
    pub fn with_new_switches_at(mut self, at: Vec<u32>, default: u32) -> Self {
        self.new_switches_at = Some((at, default));
        self
    }

    /// Chooses only among the actions `support` says the training data took in each situation
    /// (a policy bundle's support; see [`Support`]): the values of the others are lowered to
    /// `f32::MIN` before they go to the executor.
    pub fn with_support(mut self, support: Support) -> Self {
        self.support = Some(support);
        self
    }
}

/// The feasible action with the highest value (all actions when the mask allows none).
pub fn best_feasible(values: &[f32], feasible: u32) -> u32 {
    let mut best: Option<(usize, f32)> = None;
    for (i, v) in values.iter().enumerate() {
        if feasible & (1 << i) != 0 && best.is_none_or(|(_, b)| *v > b) {
            best = Some((i, *v));
        }
    }
    match best {
        Some((i, _)) => i as u32,
        None if feasible != 0 => 0,
        None => best_feasible(values, u32::MAX),
    }
}

/// The new-switch constraint (see [`LearnerPolicy::with_new_switches_at`]): after `switches`
/// earlier switches, unless the data starts a new switch there, every action but `default` and
/// the running behavior loses 1000.
pub fn constrain_new_switches(
    values: &mut [f32],
    at: &[u32],
    default: u32,
    running: u32,
    switches: u32,
) {
    if at.contains(&switches) {
        return;
    }
    for (k, v) in values.iter_mut().enumerate() {
        if k as u32 != default && k as u32 != running {
            *v -= 1000.0;
        }
    }
}

impl Policy for LearnerPolicy {
    fn begin_episode(&mut self, _episode: u32) {
        self.episode.clear();
        self.previous = None;
        let _ = self.learner.begin_episode();
    }

    fn act(&mut self, ctx: &EventContext<'_>, values: &mut [f32]) -> Result<u32, PluginError> {
        let obs = Observation {
            category: ctx.event.winner.max(0) as u32,
            vector: ctx.vector,
        };
        self.learner.action_values(&obs, ctx.feasible, values)?;
        if let Some(support) = &self.support {
            let before = best_feasible(values, ctx.feasible);
            support.constrain(self.previous, obs.category, values);
            self.constrained += (best_feasible(values, ctx.feasible) != before) as u64;
        }
        self.previous = Some(obs.category);
        if let Some((at, default)) = &self.new_switches_at {
            constrain_new_switches(values, at, *default, ctx.running, ctx.switches);
        }
        let action = best_feasible(values, ctx.feasible);
        self.decisions += 1;
        if self.online {
            self.episode.push(Recorded {
                category: obs.category,
                vector: ctx.vector.to_vec(),
                feasible: ctx.feasible,
                action,
            });
        }
        Ok(action)
    }

    fn reward(&mut self, msg: &EpisodeEvent) -> Result<(), PluginError> {
        if !self.online || msg.kind() != Some(EpisodeKind::End) || self.episode.is_empty() {
            return Ok(());
        }
        self.learner.begin_episode()?;
        let mut values = vec![0.0f32; self.n_actions];
        let n = self.episode.len();
        for (i, r) in self.episode.iter().enumerate() {
            let last = i + 1 == n;
            let tr = Transition {
                observation: Observation {
                    category: r.category,
                    vector: &r.vector,
                },
                feasible: r.feasible,
                action: r.action,
                reward: if last { msg.reward } else { 0.0 },
                terminal: last,
            };
            self.learner.learn(&tr, &mut values)?;
            self.updates += 1;
        }
        self.episode.clear();
        Ok(())
    }

    fn n_actions(&self) -> usize {
        self.n_actions
    }

    fn finish(&mut self, report: &mut NodeReport) {
        report.note("decisions", self.decisions);
        if self.support.is_some() {
            report.note("constrained", self.constrained);
        }
        report.note("updates", self.updates);
        if let Some(path) = &self.save {
            match self.learner.save() {
                Ok(bytes) => {
                    if let Err(e) = std::fs::write(path, bytes) {
                        report.note("save_error", e);
                    }
                }
                Err(e) => report.note("save_error", e),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_switches_only_where_the_data_starts_them() {
        let mut v = [0.1, 0.9, 0.5];
        constrain_new_switches(&mut v, &[0], 0, 0, 0);
        assert_eq!(v, [0.1, 0.9, 0.5], "the first turn is free");
        constrain_new_switches(&mut v, &[0], 0, 1, 1);
        assert_eq!(
            best_feasible(&v, 0b111),
            1,
            "the running left turn carries on"
        );
        let mut w = [0.1, 0.9, 0.5];
        constrain_new_switches(&mut w, &[0], 0, 0, 1);
        assert_eq!(
            best_feasible(&w, 0b111),
            0,
            "forward running after one turn: no new turn"
        );
    }

    #[test]
    fn best_feasible_respects_the_mask() {
        assert_eq!(best_feasible(&[0.9, 0.1, 0.5], 0b110), 2);
        assert_eq!(best_feasible(&[0.9, 0.1, 0.5], 0b111), 0);
        assert_eq!(best_feasible(&[0.1, 0.9, 0.5], 0), 1);
    }
}
