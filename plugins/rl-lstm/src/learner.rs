//! [`RlLstm`]: Advantage(λ) learning (eq. 9–11) with the [`Lstm`] as function approximator.

use engram_plugin::advantage::{max_feasible, Episode, Params};
use engram_plugin::{LearnerSpec, Observation, Transition, TypedLearner};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::checkpoint::{self, Record, SpecRecord};
use crate::network::{Group, Lstm};
use crate::{Encoding, RlLstmConfig, RlLstmError};

/// The paper's learner: an LSTM with forget gates whose outputs are the advantage values
/// A(s, a_k), trained by Advantage(λ) learning over truncated-RTRL gradients.
///
/// Per [`Learner::learn`] call (one iteration): forward pass on the observation, CEC partials,
/// completion of the previous step's update with V(s_t) = max over the feasible actions
/// (`w += α E_TD e`), then `e = γλ e + ∂A(s_t, a_t)/∂w` ([`Episode::learn`]). A terminal step
/// also completes its own update at once, with V(s_{t+1}) = 0 (target r_{t+1} only), and
/// returns that error (the previous step's completes first, unreported). After a terminal step
/// the next call must be [`Learner::begin_episode`]. [`Learner::action_values`] advances the
/// state (activations and CEC partials) without learning and drops a pending update, so acting
/// and learning do not mix within one episode: online learning needs the values of o_t before
/// a_t is chosen, which the trait's `learn` (o_t and a_t together) cannot give without
/// advancing the state twice.
///
/// [`Learner::learn`]: engram_plugin::Learner::learn
/// [`Learner::begin_episode`]: engram_plugin::Learner::begin_episode
/// [`Learner::action_values`]: engram_plugin::Learner::action_values
#[derive(Debug, Clone)]
pub struct RlLstm {
    config: RlLstmConfig,
    spec: LearnerSpec,
    net: Lstm,
    episode: Episode,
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
            episode: Episode::default(),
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
        self.episode.begin();
    }

    /// Encodes `obs` into the input and runs the forward pass and the partials.
    fn advance(&mut self, obs: &Observation<'_>) -> Result<(), RlLstmError> {
        self.episode.check_running()?;
        match self.config.encoding {
            Encoding::OneHot => {
                self.spec.check_category(obs.category)?;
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
}

/// The learner's methods, with [`RlLstmError`]; [`engram_plugin::Learner`] comes from it.
impl TypedLearner for RlLstm {
    type Error = RlLstmError;

    fn new(spec: &LearnerSpec, config: &str) -> Result<Self, RlLstmError> {
        Self::from_toml(spec, config)
    }

    fn begin_episode(&mut self) {
        self.reset();
    }

    fn action_values(
        &mut self,
        observation: &Observation<'_>,
        _feasible: u32,
        values: &mut [f32],
    ) -> Result<(), RlLstmError> {
        self.spec.check_values(values)?;
        self.advance(observation)?;
        self.episode.drop_pending();
        values.copy_from_slice(self.net.outputs());
        Ok(())
    }

    fn learn(&mut self, tr: &Transition<'_>, values: &mut [f32]) -> Result<f32, RlLstmError> {
        self.spec.check_values(values)?;
        self.spec.check_action(tr.action)?;
        self.spec.check_feasible(tr.feasible)?;
        self.advance(&tr.observation)?;
        let c = &self.config;
        let params = Params::new(c.alpha, c.gamma, c.lambda, c.kappa);
        let out = self.net.outputs();
        values.copy_from_slice(out);
        let v_t = max_feasible(out, tr.feasible).expect("mask checked above");
        let a_t = out[tr.action as usize];
        // ∂A(s_t, a_t)/∂w with the weights that produced A(s_t, ·), before they move.
        self.net.prepare_gradient(tr.action as usize);
        Ok(self.episode.learn(&mut self.net, params, v_t, a_t, tr))
    }

    /// Checkpoint bytes: magic, version, then config, spec and weights (bincode 2).
    fn save(&self) -> Result<Vec<u8>, RlLstmError> {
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
    fn load(&mut self, bytes: &[u8]) -> Result<(), RlLstmError> {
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
    /// The forward pass and the weights as C99, bit for bit the values of
    /// [`TypedLearner::action_values`] (see `export_c.rs`).
    fn export_c(&self) -> Option<Result<engram_plugin::CExport, RlLstmError>> {
        Some(Ok(crate::export_c::export(&self.net, self.config.encoding)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tmaze::TMaze;
    use proptest::prelude::*;

    fn learner(config: &str) -> RlLstm {
        RlLstm::from_toml(&TMaze::spec(3), config).unwrap()
    }

    /// Runs two steps and checks the returned errors against eq. 9 on the values the learner
    /// reported, and the weight change against α E e.
    fn check_two_steps(kappa: f32) {
        let cfg = format!("kappa = {kappa}\ngamma = 0.9\nalpha = 0.01\ninit_range = 0.5");
        let mut l = learner(&cfg);
        l.begin_episode();
        let mut v0 = [0.0; 3];
        assert_eq!(
            l.learn(&Transition::of_category(0, 0b011, 1, 0.7, false), &mut v0)
                .unwrap(),
            0.0
        );
        let g0 = l.network().gradient(); // ∂A(s_0, a_0)/∂w: the trace after step 0
        let w0 = l.network().weights();
        let mut v1 = [0.0; 3];
        let td = l
            .learn(&Transition::of_category(2, 0b101, 0, 0.0, false), &mut v1)
            .unwrap();
        let v_s0 = v0[0].max(v0[1]);
        let v_s1 = v1[0].max(v1[2]);
        let want = v_s0 + (0.7 + 0.9 * v_s1 - v_s0) / kappa - v0[1];
        assert!((td - want).abs() < 1e-5, "td {td}, eq. 9 gives {want}");
        if kappa == 1.0 {
            let q = 0.7 + 0.9 * v_s1 - v0[1];
            assert!((td - q).abs() < 1e-5, "κ = 1: td {td}, Q-learning {q}");
        }
        let w1 = l.network().weights();
        for i in 0..w0.len() {
            let dw = w1[i] - w0[i];
            assert!((dw - 0.01 * td * g0[i]).abs() < 1e-6, "weight {i}: {dw}");
        }
    }

    #[test]
    fn learn_completes_the_previous_step_with_eq_9() {
        check_two_steps(0.2);
    }

    #[test]
    fn kappa_one_gives_q_learnings_error() {
        check_two_steps(1.0);
    }

    #[test]
    fn a_terminal_step_completes_with_its_reward_only() {
        let mut l = learner("kappa = 0.5\nalpha = 0.0");
        l.begin_episode();
        let mut v = [0.0; 3];
        l.learn(&Transition::of_category(0, 0b001, 0, 0.0, false), &mut v)
            .unwrap();
        let td = l
            .learn(&Transition::of_category(3, 0b110, 2, 4.0, true), &mut v)
            .unwrap();
        let vs = v[1].max(v[2]);
        let want = vs + (4.0 - vs) / 0.5 - v[2];
        assert!((td - want).abs() < 1e-5, "td {td}, want {want}");
        let e = l
            .learn(&Transition::of_category(0, 0b001, 0, 0.0, false), &mut v)
            .unwrap_err();
        assert!(e.to_string().contains("begin_episode"), "{e}");
        l.begin_episode();
        l.learn(&Transition::of_category(0, 0b001, 0, 0.0, false), &mut v)
            .unwrap();
    }

    #[test]
    fn action_values_advance_the_state_without_learning() {
        let mut l = learner("init_range = 0.5");
        let w = l.network().weights();
        l.begin_episode();
        let mut a = [0.0; 3];
        let mut b = [0.0; 3];
        l.action_values(&Observation::of_category(0), 0b1, &mut a)
            .unwrap();
        l.action_values(&Observation::of_category(2), 0b1, &mut b)
            .unwrap();
        assert_eq!(l.network().weights(), w);
        // The cue is remembered: the corridor's values depend on what came before.
        l.begin_episode();
        let mut c = [0.0; 3];
        l.action_values(&Observation::of_category(1), 0b1, &mut c)
            .unwrap();
        l.action_values(&Observation::of_category(2), 0b1, &mut c)
            .unwrap();
        assert_ne!(b, c);
    }

    #[test]
    fn bad_inputs_are_named_errors() {
        let mut l = learner("");
        l.begin_episode();
        let mut v = [0.0; 3];
        let msg = |r: Result<f32, RlLstmError>| r.unwrap_err().to_string();
        assert!(
            msg(l.learn(&Transition::of_category(9, 1, 0, 0.0, false), &mut v))
                .contains("category 9")
        );
        assert!(
            msg(l.learn(&Transition::of_category(0, 1, 3, 0.0, false), &mut v))
                .contains("action 3")
        );
        assert!(
            msg(l.learn(&Transition::of_category(0, 0b1000, 0, 0.0, false), &mut v))
                .contains("no feasible")
        );
        assert!(
            msg(l.learn(&Transition::of_category(0, 1, 0, 0.0, false), &mut [0.0; 2]))
                .contains("n_actions 3")
        );
        let mut vl = learner("encoding = \"vector\"");
        vl.begin_episode();
        let e = vl.action_values(
            &Observation {
                category: 0,
                vector: &[1.0],
            },
            1,
            &mut v,
        );
        assert!(e.unwrap_err().to_string().contains("expected vector_len 3"));
        let spec = LearnerSpec {
            n_actions: 33,
            ..TMaze::spec(0)
        };
        assert!(RlLstm::new(&spec, "")
            .unwrap_err()
            .to_string()
            .contains("n_actions"));
    }

    #[test]
    fn the_seed_decides_the_initial_weights() {
        let a = RlLstm::new(&TMaze::spec(1), "").unwrap();
        let b = RlLstm::new(&TMaze::spec(1), "").unwrap();
        let c = RlLstm::new(&TMaze::spec(2), "").unwrap();
        assert_eq!(a.network().weights(), b.network().weights());
        assert_ne!(a.network().weights(), c.network().weights());
    }

    #[test]
    fn checkpoints_round_trip_and_continue_identically() {
        let maze = TMaze::new(4);
        let mut a = learner("cells = 3\nhidden = 2");
        for i in 0..30 {
            maze.train_episode(&mut a, i % 2, 1 + (i / 2) % 2).unwrap();
        }
        let bytes = a.save().unwrap();
        assert_eq!(&bytes[..8], &crate::MAGIC);
        let mut b = learner(""); // different shape: the checkpoint's config wins
        b.load(&bytes).unwrap();
        assert_eq!(b.config(), a.config());
        assert_eq!(b.network().weights(), a.network().weights());
        maze.train_episode(&mut a, 1, 2).unwrap();
        maze.train_episode(&mut b, 1, 2).unwrap();
        assert_eq!(b.network().weights(), a.network().weights());
    }

    #[test]
    fn bad_checkpoints_give_clear_errors() {
        let a = learner("");
        let bytes = a.save().unwrap();
        let mut b = learner("");
        let err = |b: &mut RlLstm, bytes: &[u8]| b.load(bytes).unwrap_err().to_string();
        assert!(err(&mut b, b"").contains("bad magic"));
        assert!(err(&mut b, b"ENGRMEML\x01\0\0\0").contains("bad magic"));
        assert!(err(&mut b, &bytes[..10]).contains("truncated header"));
        let mut v = bytes.clone();
        v[8] = 2;
        assert!(err(&mut b, &v).contains("format version 2"));
        assert!(err(&mut b, &bytes[..bytes.len() - 1]).contains("does not decode"));
        let mut long = bytes.clone();
        long.push(0);
        assert!(err(&mut b, &long).contains("trailing"));
        let other = LearnerSpec {
            n_actions: 4,
            ..TMaze::spec(3)
        };
        let mut c = RlLstm::new(&other, "").unwrap();
        let e = err(&mut c, &bytes);
        assert!(e.contains("n_actions") && e.contains("expected 4"), "{e}");
        // A failed load leaves the learner as it was.
        assert_eq!(b.network().weights(), learner("").network().weights());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]

        #[test]
        fn any_seed_and_shape_checkpoint_round_trips(
            seed in 0u64..1000, cells in 1usize..6, hidden in 0usize..4,
        ) {
            let spec = TMaze::spec(seed);
            let cfg = format!("cells = {cells}\nhidden = {hidden}");
            let a = RlLstm::new(&spec, &cfg).unwrap();
            let mut b = RlLstm::new(&spec, "").unwrap();
            b.load(&a.save().unwrap()).unwrap();
            prop_assert_eq!(b.network().weights(), a.network().weights());
            prop_assert_eq!(b.config(), a.config());
        }
    }
}
