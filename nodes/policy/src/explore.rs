//! The exploration policy: drives episodes to every goal, standing in the `policy` slot to
//! collect training sessions (the paper's 12 hand-driven episodes).
//!
//! It prefers the task's default behavior wherever that is feasible, and at each decision
//! (where the default cannot run) takes the episode's choice among the task's
//! [`ExplorePlan::choices`]: `balanced` walks through every path (one choice per decision) and
//! keeps each path for [`ExplorePlan::cue_period`] episodes, so every path meets every cue state
//! equally often (the T-maze: right, right, left, left, … with its alternating lamp gives each
//! (lamp, goal) pair once in 4 episodes); `random` draws each choice from the seed. The values it
//! publishes encode exactly that preference, and the executor's next-best fallback does the rest.

use engram_task::{BehaviorSet, ExplorePlan};
use serde::{Deserialize, Serialize};

use rand::{RngExt, SeedableRng};

/// How the exploration policy picks each episode's turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExploreMode {
    /// Every path in turn, each for a cue period (module docs).
    Balanced,
    /// Each choice uniformly, from the seed.
    Random,
}

/// The `[explore]` config section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExploreConfig {
    /// Turn schedule. Default balanced.
    pub mode: ExploreMode,
}

impl Default for ExploreConfig {
    fn default() -> Self {
        Self {
            mode: ExploreMode::Balanced,
        }
    }
}

/// The exploration policy's decision rule.
#[derive(Debug, Clone)]
pub struct Explorer {
    config: ExploreConfig,
    seed: u64,
    behaviors: BehaviorSet,
    plan: ExplorePlan,
}

impl Explorer {
    /// An explorer of a task with `behaviors` and `plan`, with `config`, drawing from `seed` in
    /// random mode.
    pub fn new(
        config: ExploreConfig,
        seed: u64,
        behaviors: BehaviorSet,
        plan: ExplorePlan,
    ) -> Self {
        Self {
            config,
            seed,
            behaviors,
            plan,
        }
    }

    /// The behavior (action index) episode `episode` chooses at its decision `decision` (0 for
    /// the first switch of the episode).
    pub fn choice(&self, episode: u32, decision: u32) -> u32 {
        let choices = &self.plan.choices;
        let n = choices.len().max(1) as u64;
        let k = match self.config.mode {
            ExploreMode::Balanced => {
                let paths = n.saturating_pow(self.plan.decisions.max(1));
                let path = (episode / self.plan.cue_period.max(1)) as u64 % paths;
                (path / n.saturating_pow(decision)) % n
            }
            ExploreMode::Random => {
                let mut rng =
                    rand_chacha::ChaCha8Rng::seed_from_u64(self.seed ^ (episode as u64) << 32);
                let mut k = 0;
                // One draw per decision; with two choices a fair coin, as before the suite.
                for _ in 0..=decision {
                    k = if n == 2 {
                        (!rng.random_bool(0.5)) as u64
                    } else {
                        rng.random_range(0..n)
                    };
                }
                k
            }
        };
        choices
            .get(k as usize)
            .copied()
            .unwrap_or(self.behaviors.default)
    }

    /// Action values for an event in `episode` after `switches` switches: the default first,
    /// then the choice of the next decision.
    pub fn values(&self, episode: u32, switches: u32) -> Vec<f32> {
        let mut v = vec![0.0; self.behaviors.len()];
        if let Some(c) = v.get_mut(self.choice(episode, switches) as usize) {
            *c = 0.5;
        }
        if let Some(d) = v.get_mut(self.behaviors.default as usize) {
            *d = 1.0;
        }
        v
    }

    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        self.behaviors.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use engram_task::Task;

    const FORWARD: usize = 0;
    const LEFT: u32 = 1;
    const RIGHT: u32 = 2;

    fn explorer(config: ExploreConfig, seed: u64) -> Explorer {
        let t = engram_task::corridor::CorridorTask::tmaze();
        Explorer::new(config, seed, t.behaviors().clone(), t.explore_plan())
    }

    #[test]
    fn balanced_turns_right_twice_then_left_twice() {
        let e = explorer(ExploreConfig::default(), 0);
        let turns: Vec<_> = (0..8).map(|ep| e.choice(ep, 0)).collect();
        assert_eq!(turns, [RIGHT, RIGHT, LEFT, LEFT, RIGHT, RIGHT, LEFT, LEFT]);
    }

    #[test]
    fn random_mode_is_seeded_and_uses_both_turns() {
        let cfg = ExploreConfig {
            mode: ExploreMode::Random,
        };
        let a: Vec<_> = (0..40)
            .map(|ep| explorer(cfg.clone(), 9).choice(ep, 0))
            .collect();
        let b: Vec<_> = (0..40)
            .map(|ep| explorer(cfg.clone(), 9).choice(ep, 0))
            .collect();
        assert_eq!(a, b);
        assert!(a.contains(&LEFT) && a.contains(&RIGHT));
    }

    #[test]
    fn balanced_over_two_decisions_covers_every_path_for_each_cue_state() {
        let plan = ExplorePlan {
            choices: vec![RIGHT, LEFT],
            decisions: 2,
            cue_period: 4,
            random_cues: 0,
        };
        let t = engram_task::corridor::CorridorTask::tmaze();
        let e = Explorer::new(ExploreConfig::default(), 0, t.behaviors().clone(), plan);
        let paths: Vec<_> = (0..16)
            .step_by(4)
            .map(|ep| (e.choice(ep, 0), e.choice(ep, 1)))
            .collect();
        assert_eq!(
            paths,
            [(RIGHT, RIGHT), (LEFT, RIGHT), (RIGHT, LEFT), (LEFT, LEFT)]
        );
        assert_eq!(e.choice(3, 1), RIGHT, "a path holds for the cue period");
    }

    #[test]
    fn forward_is_always_preferred_where_feasible() {
        let e = explorer(ExploreConfig::default(), 0);
        for ep in 0..4 {
            let v = e.values(ep, 0);
            assert!(v[FORWARD] > v[LEFT as usize] && v[FORWARD] > v[RIGHT as usize]);
        }
    }
}
