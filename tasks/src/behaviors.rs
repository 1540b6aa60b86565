//! [`BehaviorSet`]: the actions a task's policy chooses among, and the two facts about them the
//! generic layers need — which one runs when nothing was decided, and which ones, once begun,
//! complete whatever a later event says.

use serde::{Deserialize, Serialize};

/// One behavior of a task's set.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BehaviorSpec {
    /// Its name, as printed and documented (`forward`).
    pub name: String,
    /// Once begun it completes: an event in the middle of it is not acted on (the corridor
    /// robot's 90° turns). A decision that starts one is a *switch*.
    pub commits: bool,
}

/// A task's behaviors, by action index (the index is the action number on the bus).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BehaviorSet {
    /// The behaviors, by action index.
    pub behaviors: Vec<BehaviorSpec>,
    /// The action that runs at an episode's start and whenever nothing else was chosen.
    pub default: u32,
}

impl BehaviorSet {
    /// Number of behaviors (the learner's action count).
    pub fn len(&self) -> usize {
        self.behaviors.len()
    }

    /// True when the set is empty (never for a valid task).
    pub fn is_empty(&self) -> bool {
        self.behaviors.is_empty()
    }

    /// The name of action `a`, or `action a` for an index the set does not have.
    pub fn name(&self, a: u32) -> String {
        self.behaviors
            .get(a as usize)
            .map_or_else(|| format!("action {a}"), |b| b.name.clone())
    }

    /// The names, by action index.
    pub fn names(&self) -> Vec<String> {
        self.behaviors.iter().map(|b| b.name.clone()).collect()
    }

    /// True when action `a` completes once begun ([`BehaviorSpec::commits`]).
    pub fn commits(&self, a: u32) -> bool {
        self.behaviors.get(a as usize).is_some_and(|b| b.commits)
    }

    /// True when going from behavior `before` to `now` starts a switch: `now` is not the
    /// default and differs from what ran before.
    pub fn is_switch(&self, before: u32, now: u32) -> bool {
        now != self.default && now != before
    }

    /// The behavior to run for action values `values` given feasibility `mask`: the feasible one
    /// with the highest value (ties: lowest index; a non-finite value counts as −∞); `None` when
    /// nothing is feasible.
    pub fn best_feasible(&self, values: &[f32], mask: u32) -> Option<u32> {
        best_feasible(values.get(..self.len()).unwrap_or(values), mask)
    }
}

/// The feasible action with the highest of `values` (ties: lowest index; a non-finite value
/// counts as −∞); `None` when no action of `values` is feasible in `mask`.
pub fn best_feasible(values: &[f32], mask: u32) -> Option<u32> {
    let mut best: Option<(usize, f32)> = None;
    for (i, v) in values.iter().enumerate().take(32) {
        if mask & (1 << i) == 0 {
            continue;
        }
        let v = if v.is_finite() { *v } else { f32::NEG_INFINITY };
        if best.is_none_or(|(_, b)| v > b) {
            best = Some((i, v));
        }
    }
    best.map(|(i, _)| i as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set() -> BehaviorSet {
        BehaviorSet {
            behaviors: ["go", "left", "right"]
                .iter()
                .map(|n| BehaviorSpec {
                    name: n.to_string(),
                    commits: *n != "go",
                })
                .collect(),
            default: 0,
        }
    }

    #[test]
    fn a_switch_is_a_change_to_a_behavior_other_than_the_default() {
        let s = set();
        assert!(s.is_switch(0, 1));
        assert!(!s.is_switch(1, 1), "carrying on is no new switch");
        assert!(!s.is_switch(1, 0), "back to the default is no switch");
        assert!(s.is_switch(1, 2));
    }

    #[test]
    fn best_feasible_ignores_masked_and_nan_values() {
        let s = set();
        assert_eq!(s.best_feasible(&[0.9, 0.1, 0.5], 0b110), Some(2));
        assert_eq!(s.best_feasible(&[f32::NAN, 0.1, f32::NAN], 0b111), Some(1));
        assert_eq!(
            s.best_feasible(&[0.2, 0.2, 0.2], 0b111),
            Some(0),
            "ties: lowest"
        );
        assert_eq!(s.best_feasible(&[0.2, 0.2, 0.2], 0), None);
        assert_eq!(s.name(7), "action 7");
        assert!(s.commits(1) && !s.commits(0) && !s.commits(9));
    }
}
