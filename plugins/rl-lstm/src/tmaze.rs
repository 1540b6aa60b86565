//! A discrete T-maze (Bakker 2002, "Reinforcement Learning with Long Short-Term Memory",
//! NIPS): the benchmark that needs memory, for tests, examples and benches of any [`Learner`].
//!
//! ```text
//!   start(cue) ─ corridor ─ corridor ─ … ─ junction ─┬─ left goal
//!   position 0   1 … N−1                  N          └─ right goal
//! ```
//! - Observations (categories, with the NIPS paper's 3-bit vectors): `0` start with the cue
//!   "goal left" `[0,1,1]`, `1` start with the cue "goal right" `[1,1,0]`, `2` corridor `[1,0,1]`
//!   (all corridor cells look alike), `3` junction `[0,1,0]`. The cue is seen only at the start,
//!   N steps before the junction.
//! - Actions: `0` forward, `1` left, `2` right. In the start and corridor cells only forward is
//!   feasible (the mask), at the junction only left and right: the one decision of an episode
//!   is at the junction, so exploration is pure chance there and the paper's "behaviors with
//!   execution conditions" become the mask.
//! - Rewards: the NIPS paper's, +4 at the correct goal, −0.1 at the wrong one, 0 elsewhere.
//! - Training (as the robot paper's offline learning from exploration): episodes with a random
//!   cue and a random junction action, fed to [`Learner::learn`]; the greedy policy is checked
//!   with [`Learner::action_values`] on both cues.

use engram_plugin::{Learner, LearnerError, LearnerSpec, Observation, Transition};
use rand::{Rng, RngExt};

/// Action "forward" (the only one feasible before the junction).
pub const FORWARD: u32 = 0;
/// Action "turn left" (feasible at the junction).
pub const LEFT: u32 = 1;
/// Action "turn right" (feasible at the junction).
pub const RIGHT: u32 = 2;
/// Number of actions.
pub const N_ACTIONS: usize = 3;
/// Number of observation categories.
pub const N_CATEGORIES: usize = 4;

const VECTORS: [[f32; 3]; N_CATEGORIES] = [[0., 1., 1.], [1., 1., 0.], [1., 0., 1.], [0., 1., 0.]];
const CORRIDOR: u32 = 2;
const JUNCTION: u32 = 3;

/// The T-maze of corridor length `length` (the cue is `length` steps before the junction).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TMaze {
    /// Corridor length N ≥ 1.
    pub length: usize,
    /// Reward at the correct goal. Default 4 (NIPS paper).
    pub reward_correct: f32,
    /// Reward at the wrong goal. Default −0.1 (NIPS paper).
    pub reward_wrong: f32,
}

/// How a training run on the T-maze went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Episodes trained until the greedy policy was correct for both cues at `streak`
    /// consecutive checks (counted at the first of them), or `None` within the budget.
    pub solved_after: Option<usize>,
    /// Learning iterations (event steps) trained until then, or the whole budget.
    pub iterations: u64,
}

impl TMaze {
    /// A maze of corridor length `length` with the NIPS paper's rewards.
    pub fn new(length: usize) -> Self {
        Self {
            length: length.max(1),
            reward_correct: 4.0,
            reward_wrong: -0.1,
        }
    }

    /// The spec a learner for this maze needs.
    pub fn spec(seed: u64) -> LearnerSpec {
        LearnerSpec {
            n_actions: N_ACTIONS,
            n_categories: N_CATEGORIES,
            vector_len: 3,
            seed,
        }
    }

    /// The observation at `position` of an episode with `cue` (0: goal left, 1: goal right).
    pub fn observation(&self, cue: u32, position: usize) -> Observation<'static> {
        let category = if position == 0 {
            cue
        } else if position < self.length {
            CORRIDOR
        } else {
            JUNCTION
        };
        Observation {
            category,
            vector: &VECTORS[category as usize],
        }
    }

    /// The feasibility mask at `position`.
    pub fn feasible(&self, position: usize) -> u32 {
        if position < self.length {
            1 << FORWARD
        } else {
            (1 << LEFT) | (1 << RIGHT)
        }
    }

    /// The reward for `turn` at the junction of an episode with `cue`.
    pub fn reward(&self, cue: u32, turn: u32) -> f32 {
        if turn == LEFT + cue {
            self.reward_correct
        } else {
            self.reward_wrong
        }
    }

    /// Trains `learner` on one episode with `cue` and junction action `turn`; returns the
    /// number of iterations (`length + 1`).
    pub fn train_episode<L: Learner>(
        &self,
        learner: &mut L,
        cue: u32,
        turn: u32,
    ) -> Result<u64, LearnerError> {
        learner.begin_episode();
        let mut values = [0.0; N_ACTIONS];
        for pos in 0..=self.length {
            let at_junction = pos == self.length;
            let action = if at_junction { turn } else { FORWARD };
            learner.learn(
                &Transition {
                    observation: self.observation(cue, pos),
                    feasible: self.feasible(pos),
                    action,
                    reward: if at_junction {
                        self.reward(cue, turn)
                    } else {
                        0.0
                    },
                    terminal: at_junction,
                },
                &mut values,
            )?;
        }
        Ok(self.length as u64 + 1)
    }

    /// The greedy junction action of `learner` after the corridor with `cue` (ties go left).
    pub fn greedy_turn<L: Learner>(&self, learner: &mut L, cue: u32) -> Result<u32, LearnerError> {
        learner.begin_episode();
        let mut values = [0.0; N_ACTIONS];
        for pos in 0..=self.length {
            learner.action_values(&self.observation(cue, pos), self.feasible(pos), &mut values)?;
        }
        Ok(if values[RIGHT as usize] > values[LEFT as usize] {
            RIGHT
        } else {
            LEFT
        })
    }

    /// Number of cues (0 and 1) for which the greedy policy turns correctly.
    pub fn correct_cues<L: Learner>(&self, learner: &mut L) -> Result<u32, LearnerError> {
        let mut n = 0;
        for cue in 0..2 {
            n += u32::from(self.greedy_turn(learner, cue)? == LEFT + cue);
        }
        Ok(n)
    }

    /// Trains on up to `budget` random episodes (random cue, random turn), checking the greedy
    /// policy every `check_every` episodes; solved when both cues are right at `streak`
    /// consecutive checks.
    pub fn train<L: Learner, R: Rng>(
        &self,
        learner: &mut L,
        rng: &mut R,
        budget: usize,
        check_every: usize,
        streak: usize,
    ) -> Result<Outcome, LearnerError> {
        let check_every = check_every.max(1);
        let mut iterations = 0;
        let mut run = 0;
        let mut first = None;
        let mut first_iterations = 0;
        for episode in 1..=budget {
            let cue = rng.random_range(0..2u32);
            let turn = if rng.random_bool(0.5) { LEFT } else { RIGHT };
            iterations += self.train_episode(learner, cue, turn)?;
            if episode % check_every == 0 {
                if self.correct_cues(learner)? == 2 {
                    if run == 0 {
                        first = Some(episode);
                        first_iterations = iterations;
                    }
                    run += 1;
                    if run >= streak {
                        return Ok(Outcome {
                            solved_after: first,
                            iterations: first_iterations,
                        });
                    }
                } else {
                    run = 0;
                }
            }
        }
        Ok(Outcome {
            solved_after: None,
            iterations,
        })
    }
}
