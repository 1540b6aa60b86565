//! Advantage(λ) learning's target, shared by learners (Bakker et al. 2003, eq. 9; Harmon &
//! Baird's advantage learning): the TD error, the value of a state under a feasibility mask,
//! the half of a step's update that waits for the next observation, and the whole step over a
//! learner's weights ([`Episode::learn`] on [`Traces`]).
//!
//! ```
//! use engram_plugin::advantage::{max_feasible, td_error, PendingUpdate};
//!
//! let values = [0.5, 2.0, 1.0];
//! let v = max_feasible(&values, 0b101).unwrap(); // action 1 is not feasible
//! assert_eq!(v, 1.0);
//! let pending = PendingUpdate { v, a: values[0], reward: 0.0 };
//! // Next observation's value 3.0: E = V + (r + γ V' − V) / κ − A.
//! assert_eq!(pending.complete(0.9, 1.0, 3.0), td_error(1.0, 0.5, 0.0, 0.9, 3.0, 1.0));
//! ```

use crate::{StepError, Transition};

/// The Advantage-learning TD error of eq. 9:
/// `E = V(s_t) + (r_{t+1} + γ V(s_{t+1}) − V(s_t)) / κ − A(s_t, a_t)`.
///
/// With κ = 1 it is Q-learning's `r + γ V(s_{t+1}) − A(s_t, a_t)`. For a terminal step pass
/// `v_next = 0`.
pub fn td_error(v: f32, a: f32, reward: f32, gamma: f32, v_next: f32, kappa: f32) -> f32 {
    v + (reward + gamma * v_next - v) / kappa - a
}

/// V(s) = the largest of `values` among the actions whose bit is set in `feasible`, or `None`
/// when no bit below `values.len()` (and below 32) is set.
pub fn max_feasible(values: &[f32], feasible: u32) -> Option<f32> {
    values
        .iter()
        .enumerate()
        .filter(|&(k, _)| k < 32 && feasible & (1 << k) != 0)
        .map(|(_, &v)| v)
        .reduce(f32::max)
}

/// The half of a step's update that waits for the next observation: V(s_t), A(s_t, a_t) and
/// r_{t+1}, known at step t; V(s_{t+1}) comes with the next step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PendingUpdate {
    /// V(s_t).
    pub v: f32,
    /// A(s_t, a_t).
    pub a: f32,
    /// r_{t+1}.
    pub reward: f32,
}

impl PendingUpdate {
    /// The TD error of this step once V(s_{t+1}) = `v_next` is known.
    pub fn complete(self, gamma: f32, kappa: f32, v_next: f32) -> f32 {
        td_error(self.v, self.a, self.reward, gamma, v_next, kappa)
    }
}

/// What a learner's weights do in an Advantage(λ) step (eq. 10–11), for [`Episode::learn`].
pub trait Traces {
    /// `w += step · e`, with `step` = α E (eq. 10).
    fn apply_update(&mut self, step: f32);
    /// `e = decay · e + ∂A(s_t, a_t)/∂w` with `decay` = γλ (eq. 11): this step's gradient
    /// joins the decayed traces.
    fn accumulate_traces(&mut self, decay: f32);
}

/// Advantage(λ)'s learning parameters: rate α, discount γ, trace decay λ, scaling κ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Learning rate α (eq. 10).
    pub alpha: f32,
    /// Discount factor γ (eq. 9).
    pub gamma: f32,
    /// Trace decay λ (eq. 11).
    pub lambda: f32,
    /// Advantage scaling κ (eq. 9); 1 is Q-learning.
    pub kappa: f32,
}

impl Params {
    /// The parameters in the paper's order: α, γ, λ, κ.
    pub const fn new(alpha: f32, gamma: f32, lambda: f32, kappa: f32) -> Self {
        Params {
            alpha,
            gamma,
            lambda,
            kappa,
        }
    }
}

/// One episode of Advantage(λ) learning: the update that waits for the next observation, and
/// whether a terminal step ended the episode. What a learner keeps between
/// [`Learner::begin_episode`](crate::Learner::begin_episode) and the terminal step.
///
/// ```
/// use engram_plugin::advantage::{td_error, Episode, Params, Traces};
/// use engram_plugin::{StepError, Transition};
///
/// /// One weight, its trace and its gradient 1: a table of one entry.
/// struct One { w: f32, e: f32 }
/// impl Traces for One {
///     fn apply_update(&mut self, step: f32) { self.w += step * self.e; }
///     fn accumulate_traces(&mut self, decay: f32) { self.e = decay * self.e + 1.0; }
/// }
///
/// let p = Params::new(0.5, 0.9, 0.8, 1.0);
/// let mut one = One { w: 0.0, e: 0.0 };
/// let mut episode = Episode::default();
/// // Step 0: nothing completes, the update waits for V(s_1).
/// assert_eq!(episode.learn(&mut one, p, 0.0, 0.0, &Transition::of_category(0, 1, 0, 1.0, false)), 0.0);
/// // Step 1 (terminal): step 0's update completes with V(s_1) = 0, then step 1's own.
/// let td = episode.learn(&mut one, p, 0.0, 0.0, &Transition::of_category(0, 1, 0, 2.0, true));
/// assert_eq!(td, td_error(0.0, 0.0, 2.0, 0.9, 0.0, 1.0));
/// assert_eq!(episode.check_running(), Err(StepError::AfterTerminal));
/// episode.begin();
/// assert!(episode.check_running().is_ok());
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Episode {
    pending: Option<PendingUpdate>,
    terminated: bool,
}

impl Episode {
    /// A new episode: nothing pending, not ended.
    pub fn begin(&mut self) {
        *self = Episode::default();
    }

    /// [`StepError::AfterTerminal`] once a terminal step ended the episode.
    pub fn check_running(&self) -> Result<(), StepError> {
        if self.terminated {
            return Err(StepError::AfterTerminal);
        }
        Ok(())
    }

    /// Drops the pending update: acting (`action_values`) moved the state on without learning.
    pub fn drop_pending(&mut self) {
        self.pending = None;
    }

    /// The update waiting for the next observation, if any.
    pub fn pending(&self) -> Option<PendingUpdate> {
        self.pending
    }

    /// Learns from step t, where the learner's values gave V(s_t) = `v` (the best feasible)
    /// and A(s_t, a_t) = `a`, and `weights` hold ∂A(s_t, a_t)/∂w for [`Traces::accumulate_traces`]:
    /// completes the previous step's update with V(s_t) (`w += α E e`), then `e = γλ e + ∂A/∂w`;
    /// a terminal step also completes its own update at once with V(s_{t+1}) = 0 and ends the
    /// episode, any other one waits for the next step. Returns the TD error of the update this
    /// call completed last, or 0 when none did.
    pub fn learn<T: Traces + ?Sized>(
        &mut self,
        weights: &mut T,
        params: Params,
        v: f32,
        a: f32,
        transition: &Transition<'_>,
    ) -> f32 {
        let Params {
            alpha,
            gamma,
            lambda,
            kappa,
        } = params;
        let mut completed = 0.0;
        if let Some(p) = self.pending.take() {
            completed = p.complete(gamma, kappa, v);
            weights.apply_update(alpha * completed);
        }
        weights.accumulate_traces(gamma * lambda);
        if transition.terminal {
            completed = td_error(v, a, transition.reward, gamma, 0.0, kappa);
            weights.apply_update(alpha * completed);
            self.terminated = true;
        } else {
            self.pending = Some(PendingUpdate {
                v,
                a,
                reward: transition.reward,
            });
        }
        completed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn td_error_matches_eq_9_by_hand() {
        // V=2, A=1.5, r=1, γ=0.9, V'=3, κ=0.2: 2 + (1 + 2.7 − 2)/0.2 − 1.5 = 9.
        assert!((td_error(2.0, 1.5, 1.0, 0.9, 3.0, 0.2) - 9.0).abs() < 1e-5);
        // Terminal: V' = 0. 2 + (−0.5 − 2)/0.5 − 2 = −5.
        assert!((td_error(2.0, 2.0, -0.5, 0.9, 0.0, 0.5) - -5.0).abs() < 1e-5);
    }

    #[test]
    fn the_value_is_the_best_feasible_action() {
        assert_eq!(max_feasible(&[1.0, 5.0, 3.0], 0b101), Some(3.0));
        assert_eq!(max_feasible(&[1.0, 5.0], 0b100), None);
        assert_eq!(max_feasible(&[], u32::MAX), None);
    }

    proptest! {
        #[test]
        fn with_kappa_one_it_is_q_learning(
            v in -10f32..10.0, a in -10f32..10.0, r in -1f32..1.0, g in 0f32..1.0,
            vn in -10f32..10.0,
        ) {
            let q = r + g * vn - a;
            prop_assert!((td_error(v, a, r, g, vn, 1.0) - q).abs() < 1e-4);
        }

        #[test]
        fn advantage_error_scales_the_value_gap_by_one_over_kappa(
            v in -10f32..10.0, a in -10f32..10.0, r in -5f32..5.0, g in 0f32..1.0,
            vn in -10f32..10.0, k in 0.05f32..1.0,
        ) {
            // E − (V − A) = (r + γV' − V)/κ, eq. 9 rearranged.
            let lhs = td_error(v, a, r, g, vn, k) - (v - a);
            prop_assert!((lhs * k - (r + g * vn - v)).abs() < 1e-2);
        }

        #[test]
        fn a_pending_update_completes_to_the_td_error(
            v in -10f32..10.0, a in -10f32..10.0, r in -1f32..1.0, g in 0f32..1.0,
            k in 0.05f32..1.0, vn in -10f32..10.0,
        ) {
            let p = PendingUpdate { v, a, reward: r };
            prop_assert_eq!(p.complete(g, k, vn), td_error(v, a, r, g, vn, k));
        }
    }
}
