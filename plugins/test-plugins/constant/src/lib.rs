//! Loader test fixture: a well-formed plugin whose learner is almost constant.
//!
//! Action k's value is `base + k + adjustment`, where `base` comes from the configuration text
//! (a number, default 1) and `adjustment` is the sum of every TD error learned so far (each
//! `learn` returns `reward - value(action)`), so tests can see calls reach the learner and
//! checkpoints carry state.
#![deny(missing_docs)]

use engram_plugin::{Learner, LearnerError, LearnerSpec, Observation, Transition};

/// The fixture learner.
pub struct Constant {
    base: f32,
    adjustment: f32,
    n_actions: usize,
    episodes: u32,
}

impl Constant {
    fn fill(&self, values: &mut [f32]) {
        for (k, v) in values.iter_mut().enumerate() {
            *v = self.base + k as f32 + self.adjustment;
        }
    }
}

impl Learner for Constant {
    fn new(spec: &LearnerSpec, config: &str) -> Result<Self, LearnerError> {
        let base = match config.trim() {
            "" => 1.0,
            text => text
                .parse()
                .map_err(|e| format!("config must be a number, got {text:?}: {e}"))?,
        };
        Ok(Constant {
            base,
            adjustment: 0.0,
            n_actions: spec.n_actions,
            episodes: 0,
        })
    }

    fn begin_episode(&mut self) {
        self.episodes += 1;
    }

    fn action_values(
        &mut self,
        _observation: &Observation<'_>,
        _feasible: u32,
        values: &mut [f32],
    ) -> Result<(), LearnerError> {
        self.fill(values);
        Ok(())
    }

    fn learn(
        &mut self,
        transition: &Transition<'_>,
        values: &mut [f32],
    ) -> Result<f32, LearnerError> {
        self.fill(values);
        let td = transition.reward - values[transition.action as usize];
        self.adjustment += td;
        Ok(td)
    }

    fn save(&self) -> Result<Vec<u8>, LearnerError> {
        let mut bytes = b"CONST".to_vec();
        bytes.extend_from_slice(&self.base.to_le_bytes());
        bytes.extend_from_slice(&self.adjustment.to_le_bytes());
        bytes.extend_from_slice(&(self.n_actions as u32).to_le_bytes());
        Ok(bytes)
    }

    fn load(&mut self, checkpoint: &[u8]) -> Result<(), LearnerError> {
        let body = checkpoint
            .strip_prefix(b"CONST")
            .filter(|b| b.len() == 12)
            .ok_or_else(|| format!("not a constant checkpoint ({} bytes)", checkpoint.len()))?;
        let word = |i: usize| <[u8; 4]>::try_from(&body[4 * i..4 * i + 4]).expect("4 bytes");
        let n_actions = u32::from_le_bytes(word(2)) as usize;
        if n_actions != self.n_actions {
            return Err(format!(
                "checkpoint is for {n_actions} actions, this learner has {}",
                self.n_actions
            )
            .into());
        }
        self.base = f32::from_le_bytes(word(0));
        self.adjustment = f32::from_le_bytes(word(1));
        Ok(())
    }
}

engram_plugin::export_learner!(
    Constant,
    name = "test-constant",
    version = "1.2.3",
    description = "loader test fixture: action k is worth base + k",
    max_actions = 8,
);
