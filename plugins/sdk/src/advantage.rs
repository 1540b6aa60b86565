//! Advantage(λ) learning's target, shared by learners (Bakker et al. 2003, eq. 9; Harmon &
//! Baird's advantage learning): the TD error, the value of a state under a feasibility mask,
//! and the half of a step's update that waits for the next observation.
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
