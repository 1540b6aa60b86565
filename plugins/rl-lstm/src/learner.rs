//! [`RlLstm`]: Advantage(λ) learning (eq. 9–11) with the [`Lstm`] as function approximator.

use engram_plugin::{Learner, LearnerSpec, Observation, Transition};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::checkpoint::{self, Record, SpecRecord};
use crate::network::{Group, Lstm};
use crate::{Encoding, RlLstmConfig, RlLstmError};

/// The Advantage-learning TD error of eq. 9:
/// `E = V(s_t) + (r_{t+1} + γ V(s_{t+1}) − V(s_t)) / κ − A(s_t, a_t)`.
///
/// With κ = 1 it is Q-learning's `r + γ V(s_{t+1}) − A(s_t, a_t)`. For a terminal step pass
/// `v_next = 0`.
pub fn td_error(v: f32, a: f32, reward: f32, gamma: f32, v_next: f32, kappa: f32) -> f32 {
    v + (reward + gamma * v_next - v) / kappa - a
}

/// V(s) = the largest of `values` among the actions whose bit is set in `feasible`, or `None`
/// when no bit below `values.len()` is set.
pub fn max_feasible(values: &[f32], feasible: u32) -> Option<f32> {
    values
        .iter()
        .enumerate()
        .filter(|&(k, _)| k < 32 && feasible & (1 << k) != 0)
        .map(|(_, &v)| v)
        .reduce(f32::max)
}

/// The half of a step's update that waits for the next observation.
#[derive(Debug, Clone, Copy)]
struct Pending {
    /// V(s_t).
    v: f32,
    /// A(s_t, a_t).
    a: f32,
    /// r_{t+1}.
    reward: f32,
}

/// The paper's learner: an LSTM with forget gates whose outputs are the advantage values
/// A(s, a_k), trained by Advantage(λ) learning over truncated-RTRL gradients.
///
/// Per [`Learner::learn`] call (one iteration): forward pass on the observation, CEC partials,
/// completion of the previous step's update with V(s_t) = max over the feasible actions
/// (`w += α E_TD e`), then `e = γλ e + ∂A(s_t, a_t)/∂w`. A terminal step also completes its own
/// update at once, with V(s_{t+1}) = 0 (target r_{t+1} only). [`Learner::action_values`]
/// advances the state without learning and drops a pending update.
#[derive(Debug, Clone)]
pub struct RlLstm {
    config: RlLstmConfig,
    spec: LearnerSpec,
    net: Lstm,
    pending: Option<Pending>,
    terminated: bool,
}

impl RlLstm {
    /// A learner for `spec` with `config`, weights drawn from `spec.seed`.
    pub fn with_config(spec: &LearnerSpec, config: RlLstmConfig) -> Result<Self, RlLstmError> {
        config.validate()?;
        if spec.n_actions == 0 || spec.n_actions > 32 {
            return Err(RlLstmError::Spec {
                field: "n_actions",
                expected: "in 1..=32",
                got: spec.n_actions,
            });
        }
        let n_in = match config.encoding {
            Encoding::OneHot => spec.n_categories,
            Encoding::Vector => spec.vector_len,
        };
        if n_in == 0 {
            let field = match config.encoding {
                Encoding::OneHot => "n_categories",
                Encoding::Vector => "vector_len",
            };
            return Err(RlLstmError::Spec {
                field,
                expected: "at least 1 for this encoding",
                got: 0,
            });
        }
        let mut net = Lstm::zeros(n_in, config.cells, config.hidden, spec.n_actions);
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        let r = config.init_range;
        let w: Vec<f32> = (0..net.n_weights())
            .map(|_| {
                if r > 0.0 {
                    rng.random_range(-r..r)
                } else {
                    0.0
                }
            })
            .collect();
        net.set_weights(&w);
        let bias = net.bias_col();
        let (c, h) = (config.cells, config.hidden);
        for (group, b) in [
            (Group::InputGate, config.input_gate_bias),
            (Group::ForgetGate, config.forget_gate_bias),
            (Group::OutputGate, config.output_gate_bias),
        ] {
            let first = Lstm::group_row(c, h, group);
            for j in 0..c {
                net.row_mut(first + j)[bias] += b;
            }
        }
        Ok(Self {
            config,
            spec: spec.clone(),
            net,
            pending: None,
            terminated: false,
        })
    }

    /// A learner for `spec` from TOML configuration text (see [`RlLstmConfig::from_toml`]).
    pub fn from_toml(spec: &LearnerSpec, config: &str) -> Result<Self, RlLstmError> {
        Self::with_config(spec, RlLstmConfig::from_toml(config)?)
    }

    /// The configuration.
    pub fn config(&self) -> &RlLstmConfig {
        &self.config
    }

    /// The spec the learner was made for.
    pub fn spec(&self) -> &LearnerSpec {
        &self.spec
    }

    /// The network (weights and state).
    pub fn network(&self) -> &Lstm {
        &self.net
    }

    /// Resets the per-episode state (activations, CEC states, partials, traces).
    pub fn reset(&mut self) {
        self.net.reset_state();
        self.pending = None;
        self.terminated = false;
    }

    fn check_values(&self, values: &[f32]) -> Result<(), RlLstmError> {
        if values.len() != self.spec.n_actions {
            return Err(RlLstmError::ValuesLen {
                expected: self.spec.n_actions,
                got: values.len(),
            });
        }
        Ok(())
    }

    /// Encodes `obs` into the input and runs the forward pass and the partials.
    fn advance(&mut self, obs: &Observation<'_>) -> Result<(), RlLstmError> {
        if self.terminated {
            return Err(RlLstmError::AfterTerminal);
        }
        match self.config.encoding {
            Encoding::OneHot => {
                let n = self.spec.n_categories;
                if obs.category as usize >= n {
                    return Err(RlLstmError::Category {
                        got: obs.category,
                        n_categories: n,
                    });
                }
                let x = self.net.input_mut();
                x.fill(0.0);
                x[obs.category as usize] = 1.0;
            }
            Encoding::Vector => {
                if obs.vector.len() != self.spec.vector_len {
                    return Err(RlLstmError::VectorLen {
                        expected: self.spec.vector_len,
                        got: obs.vector.len(),
                    });
                }
                self.net.input_mut().copy_from_slice(obs.vector);
            }
        }
        self.net.forward();
        self.net.update_partials();
        Ok(())
    }

    /// [`Learner::action_values`] with the crate's error type.
    pub fn values(
        &mut self,
        observation: &Observation<'_>,
        values: &mut [f32],
    ) -> Result<(), RlLstmError> {
        self.check_values(values)?;
        self.advance(observation)?;
        self.pending = None;
        values.copy_from_slice(self.net.outputs());
        Ok(())
    }

    /// [`Learner::learn`] with the crate's error type.
    pub fn step(&mut self, tr: &Transition<'_>, values: &mut [f32]) -> Result<f32, RlLstmError> {
        self.check_values(values)?;
        let n = self.spec.n_actions;
        if tr.action as usize >= n {
            return Err(RlLstmError::Action {
                got: tr.action,
                n_actions: n,
            });
        }
        let mask_ok = (0..n).any(|k| tr.feasible & (1 << k) != 0);
        if !mask_ok {
            return Err(RlLstmError::NoFeasibleAction {
                mask: tr.feasible,
                n_actions: n,
            });
        }
        self.advance(&tr.observation)?;
        let c = &self.config;
        let (alpha, gamma, kappa) = (c.alpha, c.gamma, c.kappa);
        let decay = c.gamma * c.lambda;
        let out = self.net.outputs();
        values.copy_from_slice(out);
        let v_t = max_feasible(out, tr.feasible).expect("mask checked above");
        let a_t = out[tr.action as usize];
        // ∂A(s_t, a_t)/∂w with the weights that produced A(s_t, ·), before they move.
        self.net.prepare_gradient(tr.action as usize);
        let mut completed = 0.0;
        if let Some(p) = self.pending.take() {
            completed = td_error(p.v, p.a, p.reward, gamma, v_t, kappa);
            self.net.apply_update(alpha * completed);
        }
        self.net.accumulate_traces(decay);
        if tr.terminal {
            completed = td_error(v_t, a_t, tr.reward, gamma, 0.0, kappa);
            self.net.apply_update(alpha * completed);
            self.terminated = true;
        } else {
            self.pending = Some(Pending {
                v: v_t,
                a: a_t,
                reward: tr.reward,
            });
        }
        Ok(completed)
    }

    /// Checkpoint bytes: magic, version, then config, spec and weights (bincode 2).
    pub fn to_bytes(&self) -> Result<Vec<u8>, RlLstmError> {
        checkpoint::encode(&Record {
            config: self.config.clone(),
            spec: SpecRecord {
                n_actions: self.spec.n_actions as u64,
                n_categories: self.spec.n_categories as u64,
                vector_len: self.spec.vector_len as u64,
                seed: self.spec.seed,
            },
            weights: self.net.weights(),
        })
    }

    /// Replaces configuration and weights with a checkpoint's. The checkpoint must be for the
    /// same problem shape (n_actions, n_categories, vector_len) as this learner's spec.
    /// Resets the episode state.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), RlLstmError> {
        let rec = checkpoint::decode(bytes)?;
        rec.config.validate()?;
        for (field, expected, got) in [
            ("n_actions", self.spec.n_actions, rec.spec.n_actions),
            (
                "n_categories",
                self.spec.n_categories,
                rec.spec.n_categories,
            ),
            ("vector_len", self.spec.vector_len, rec.spec.vector_len),
        ] {
            if expected as u64 != got {
                return Err(RlLstmError::Mismatch {
                    field,
                    expected,
                    got: got as usize,
                });
            }
        }
        let spec = LearnerSpec {
            seed: rec.spec.seed,
            ..self.spec.clone()
        };
        let mut fresh = Self::with_config(&spec, rec.config)?;
        if rec.weights.len() != fresh.net.n_weights() {
            return Err(RlLstmError::Mismatch {
                field: "weight count",
                expected: fresh.net.n_weights(),
                got: rec.weights.len(),
            });
        }
        fresh.net.set_weights(&rec.weights);
        *self = fresh;
        Ok(())
    }
}

impl Learner for RlLstm {
    fn new(spec: &LearnerSpec, config: &str) -> Result<Self, String> {
        Self::from_toml(spec, config).map_err(|e| e.to_string())
    }

    fn begin_episode(&mut self) {
        self.reset();
    }

    fn action_values(
        &mut self,
        observation: &Observation<'_>,
        _feasible: u32,
        values: &mut [f32],
    ) -> Result<(), String> {
        self.values(observation, values).map_err(|e| e.to_string())
    }

    fn learn(&mut self, transition: &Transition<'_>, values: &mut [f32]) -> Result<f32, String> {
        self.step(transition, values).map_err(|e| e.to_string())
    }

    fn save(&self) -> Result<Vec<u8>, String> {
        self.to_bytes().map_err(|e| e.to_string())
    }

    fn load(&mut self, checkpoint: &[u8]) -> Result<(), String> {
        self.restore(checkpoint).map_err(|e| e.to_string())
    }
}
