//! `tabular-q`: an example engram learner plugin written outside the engram workspace, from the
//! `engram-plugin` SDK's public API and docs alone.
//!
//! One-step Q-learning with a table indexed by the event category (it ignores the model
//! vector, and it has no memory: it cannot solve the T-maze, which is the point of RL-LSTM).
//!
//! Configuration (`key = value` lines, `#` comments, all optional):
//! - `alpha`: learning rate, default 0.1.
//! - `gamma`: discount, default 0.95.
//! - `initial`: the table's initial value, default 0.
//!
//! Build and load:
//! ```text
//! cargo build --release --manifest-path examples/third-party-learner/Cargo.toml
//! engram plugins examples/third-party-learner/target/release/libengram_tabular_q.so
//! ```
#![deny(missing_docs)]

use engram_plugin::advantage::max_feasible;
use engram_plugin::{Learner, LearnerError, LearnerSpec, Observation, Transition};

/// Tabular Q-learning on the event category.
#[derive(Debug, Clone, PartialEq)]
pub struct TabularQ {
    alpha: f32,
    gamma: f32,
    n_actions: usize,
    n_categories: usize,
    /// `q[category * n_actions + action]`.
    q: Vec<f32>,
    /// The step whose update waits for the next observation: (category, action, reward).
    pending: Option<(usize, usize, f32)>,
}

const MAGIC: &[u8; 8] = b"TABQ\0\0\0\x01";

impl TabularQ {
    fn row(&self, category: u32) -> Result<std::ops::Range<usize>, String> {
        let c = category as usize;
        if c >= self.n_categories {
            return Err(format!(
                "category {c} is out of range 0..{}",
                self.n_categories
            ));
        }
        Ok(c * self.n_actions..(c + 1) * self.n_actions)
    }

    /// The greedy value over the feasible actions of `category` (all actions if none is).
    fn best(&self, category: usize, feasible: u32) -> f32 {
        let row = &self.q[category * self.n_actions..(category + 1) * self.n_actions];
        match max_feasible(row, feasible) {
            Some(best) if best.is_finite() => best,
            _ => row.iter().copied().fold(f32::NEG_INFINITY, f32::max),
        }
    }

    fn update(&mut self, category: usize, action: usize, target: f32) -> f32 {
        let q = &mut self.q[category * self.n_actions + action];
        let td = target - *q;
        *q += self.alpha * td;
        td
    }
}

fn parse_config(config: &str) -> Result<(f32, f32, f32), String> {
    let (mut alpha, mut gamma, mut initial) = (0.1, 0.95, 0.0);
    for (number, line) in config.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let (key, value) = line.split_once('=').ok_or_else(|| {
            format!(
                "config line {}: expected key = value, got {line:?}",
                number + 1
            )
        })?;
        let value: f32 = value
            .trim()
            .parse()
            .map_err(|e| format!("config line {}: {}: {e}", number + 1, key.trim()))?;
        match key.trim() {
            "alpha" => alpha = value,
            "gamma" => gamma = value,
            "initial" => initial = value,
            other => {
                return Err(format!(
                    "config line {}: unknown key {other:?} (expected alpha, gamma, initial)",
                    number + 1
                ))
            }
        }
    }
    Ok((alpha, gamma, initial))
}

impl Learner for TabularQ {
    fn new(spec: &LearnerSpec, config: &str) -> Result<Self, LearnerError> {
        let (alpha, gamma, initial) = parse_config(config)?;
        if spec.n_categories == 0 {
            return Err("tabular-q needs n_categories > 0".into());
        }
        Ok(TabularQ {
            alpha,
            gamma,
            n_actions: spec.n_actions,
            n_categories: spec.n_categories,
            q: vec![initial; spec.n_actions * spec.n_categories],
            pending: None,
        })
    }

    fn begin_episode(&mut self) {
        self.pending = None;
    }

    fn action_values(
        &mut self,
        observation: &Observation<'_>,
        _feasible: u32,
        values: &mut [f32],
    ) -> Result<(), LearnerError> {
        let row = self.row(observation.category)?;
        values.copy_from_slice(&self.q[row]);
        Ok(())
    }

    /// Completes the pending step's update with this observation's greedy value, then, on a
    /// terminal step, completes this step's update too (target = reward). Returns the TD error
    /// of the last update completed.
    fn learn(
        &mut self,
        transition: &Transition<'_>,
        values: &mut [f32],
    ) -> Result<f32, LearnerError> {
        let row = self.row(transition.observation.category)?;
        let category = transition.observation.category as usize;
        let action = transition.action as usize;
        if action >= self.n_actions {
            return Err(format!("action {action} is out of range 0..{}", self.n_actions).into());
        }
        values.copy_from_slice(&self.q[row]);
        let mut td = 0.0;
        if let Some((c, a, r)) = self.pending.take() {
            let target = r + self.gamma * self.best(category, transition.feasible);
            td = self.update(c, a, target);
        }
        if transition.terminal {
            td = self.update(category, action, transition.reward);
        } else {
            self.pending = Some((category, action, transition.reward));
        }
        Ok(td)
    }

    fn save(&self) -> Result<Vec<u8>, LearnerError> {
        let mut bytes = MAGIC.to_vec();
        for n in [self.n_categories, self.n_actions] {
            bytes.extend_from_slice(&(n as u32).to_le_bytes());
        }
        for x in [self.alpha, self.gamma].iter().chain(&self.q) {
            bytes.extend_from_slice(&x.to_le_bytes());
        }
        Ok(bytes)
    }

    fn load(&mut self, checkpoint: &[u8]) -> Result<(), LearnerError> {
        let body = checkpoint
            .strip_prefix(MAGIC)
            .ok_or("not a tabular-q checkpoint (bad magic)")?;
        let words: Vec<[u8; 4]> = body
            .chunks(4)
            .map(|c| {
                c.try_into()
                    .map_err(|_| "checkpoint length is not a multiple of 4")
            })
            .collect::<Result<_, _>>()?;
        let expected = 4 + self.q.len();
        if words.len() != expected
            || u32::from_le_bytes(words[0]) as usize != self.n_categories
            || u32::from_le_bytes(words[1]) as usize != self.n_actions
        {
            return Err(format!(
                "checkpoint does not fit this learner ({} categories x {} actions)",
                self.n_categories, self.n_actions
            )
            .into());
        }
        self.alpha = f32::from_le_bytes(words[2]);
        self.gamma = f32::from_le_bytes(words[3]);
        for (q, w) in self.q.iter_mut().zip(&words[4..]) {
            *q = f32::from_le_bytes(*w);
        }
        self.pending = None;
        Ok(())
    }
}

engram_plugin::export_learner!(
    TabularQ,
    name = "tabular-q",
    version = env!("CARGO_PKG_VERSION"),
    description = "example third-party learner: one-step Q-learning on the event category",
    max_actions = 32,
);

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> LearnerSpec {
        LearnerSpec {
            n_actions: 2,
            n_categories: 2,
            vector_len: 0,
            seed: 0,
        }
    }

    fn step(category: u32, action: u32, reward: f32, terminal: bool) -> Transition<'static> {
        Transition::of_category(category, 0b11, action, reward, terminal)
    }

    #[test]
    fn the_update_is_one_step_q_learning() {
        let mut q = TabularQ::new(&spec(), "alpha = 0.5\ngamma = 0.5\ninitial = 2").unwrap();
        let mut values = [0.0; 2];
        q.begin_episode();
        assert_eq!(q.learn(&step(0, 1, 1.0, false), &mut values).unwrap(), 0.0);
        // Completes (0, 1): target 1 + 0.5 * 2 = 2, td 0; then terminal (1, 0): target 4, td 2.
        assert_eq!(q.learn(&step(1, 0, 4.0, true), &mut values).unwrap(), 2.0);
        assert_eq!(q.q, [2.0, 2.0, 3.0, 2.0]);
    }

    #[test]
    fn checkpoints_round_trip_and_bad_ones_are_refused() {
        let mut q = TabularQ::new(&spec(), "").unwrap();
        q.learn(&step(1, 1, 1.0, true), &mut [0.0; 2]).unwrap();
        let bytes = q.save().unwrap();
        let mut other = TabularQ::new(&spec(), "alpha = 0.9").unwrap();
        other.load(&bytes).unwrap();
        assert_eq!(other, q);
        assert!(other.load(&bytes[..bytes.len() - 4]).is_err());
        assert!(TabularQ::new(&spec(), "beta = 1")
            .unwrap_err()
            .to_string()
            .contains("unknown key"));
    }
}
