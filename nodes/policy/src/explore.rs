//! The exploration policy: drives episodes to both goals, standing in the `policy` slot to
//! collect training sessions (the paper's 12 hand-driven episodes).
//!
//! It prefers `forward` wherever that is feasible, and at a junction turns the episode's way:
//! `balanced` turns right in episodes 0, 1, 4, 5, … and left in 2, 3, 6, 7, …, which with the
//! simulator's alternating lamp gives each (lamp, goal) pair equally often; `random` draws the
//! turn per episode from the seed. The values it publishes encode exactly that preference, and
//! the executor's next-best fallback does the rest.

use serde::{Deserialize, Serialize};

use rand::{RngExt, SeedableRng};

/// How the exploration policy picks each episode's turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExploreMode {
    /// Right, right, left, left, … (with an alternating lamp: all four combinations in 4 episodes).
    Balanced,
    /// Right or left with probability ½ per episode, from the seed.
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

/// Action indices of the T-maze behaviors (forward, turn-left, turn-right).
const FORWARD: usize = 0;
const LEFT: usize = 1;
const RIGHT: usize = 2;

/// The exploration policy's decision rule.
#[derive(Debug, Clone)]
pub struct Explorer {
    config: ExploreConfig,
    seed: u64,
}

impl Explorer {
    /// An explorer with `config`, drawing from `seed` in random mode.
    pub fn new(config: ExploreConfig, seed: u64) -> Self {
        Self { config, seed }
    }

    /// The turn (action index) episode `episode` takes at the junction.
    pub fn turn(&self, episode: u32) -> usize {
        match self.config.mode {
            ExploreMode::Balanced => {
                if (episode / 2) % 2 == 0 {
                    RIGHT
                } else {
                    LEFT
                }
            }
            ExploreMode::Random => {
                let mut rng =
                    rand_chacha::ChaCha8Rng::seed_from_u64(self.seed ^ (episode as u64) << 32);
                if rng.random_bool(0.5) {
                    RIGHT
                } else {
                    LEFT
                }
            }
        }
    }

    /// Action values for an event in `episode`: forward first, then the episode's turn.
    pub fn values(&self, episode: u32) -> [f32; 3] {
        let mut v = [0.0; 3];
        v[FORWARD] = 1.0;
        v[self.turn(episode)] = 0.5;
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn balanced_turns_right_twice_then_left_twice() {
        let e = Explorer::new(ExploreConfig::default(), 0);
        let turns: Vec<_> = (0..8).map(|ep| e.turn(ep)).collect();
        assert_eq!(turns, [RIGHT, RIGHT, LEFT, LEFT, RIGHT, RIGHT, LEFT, LEFT]);
    }

    #[test]
    fn random_mode_is_seeded_and_uses_both_turns() {
        let cfg = ExploreConfig {
            mode: ExploreMode::Random,
        };
        let a: Vec<_> = (0..40)
            .map(|ep| Explorer::new(cfg.clone(), 9).turn(ep))
            .collect();
        let b: Vec<_> = (0..40)
            .map(|ep| Explorer::new(cfg.clone(), 9).turn(ep))
            .collect();
        assert_eq!(a, b);
        assert!(a.contains(&LEFT) && a.contains(&RIGHT));
    }

    #[test]
    fn forward_is_always_preferred_where_feasible() {
        let e = Explorer::new(ExploreConfig::default(), 0);
        for ep in 0..4 {
            let v = e.values(ep);
            assert!(v[FORWARD] > v[LEFT] && v[FORWARD] > v[RIGHT]);
        }
    }
}
