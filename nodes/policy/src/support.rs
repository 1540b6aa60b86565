//! [`Support`]: which actions the training data took in which situation, so a greedy policy
//! learned offline chooses only among those (a batch-constrained policy, after Fujimoto et al.
//! 2019, BCQ).
//!
//! Offline RL's known failure: the values of actions the data never took in a situation were
//! never trained, and a greedy policy picks them when they happen to be high — a turn back out
//! of an arm where the exploration always drove on. The support records, per *situation*, the
//! actions the robot started there, and how often; at decision time the feasible actions are
//! narrowed to the supported ones.
//!
//! A situation is the pair (previous event category, event category) — the event with one
//! event of context — and, where that pair never occurred in the data, the category alone. When
//! no supported action is feasible, every feasible action stays allowed (the data cannot
//! help there, and the robot must move).
//!
//! ```
//! use engram_policy::Support;
//! let mut s = Support::default();
//! s.record(Some(0), 1, 0); // after category 0, at category 1, the robot drove forward
//! s.record(Some(1), 2, 1); // at the junction it turned left …
//! s.record(Some(1), 2, 2); // … and right
//! assert_eq!(s.allowed(Some(0), 1, 0b111), 0b001);
//! assert_eq!(s.allowed(Some(1), 2, 0b110), 0b110);
//! assert_eq!(s.allowed(None, 9, 0b110), 0b110); // never seen: no constraint
//! assert_eq!(s.behavior_probability(Some(1), 2, 2), Some(0.5));
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Counts of the actions taken per situation.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "Vec<Situation>", from = "Vec<Situation>")]
pub struct Support {
    /// `(previous category or -1, category)` → count per action.
    pairs: BTreeMap<(i64, u32), BTreeMap<u32, u32>>,
    /// `category` → count per action.
    categories: BTreeMap<u32, BTreeMap<u32, u32>>,
}

/// One situation as stored (JSON: a list of these; the category-only counts are their sums).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Situation {
    /// The previous event's category (`None`: the episode's first event).
    pub previous: Option<u32>,
    /// The event's category.
    pub category: u32,
    /// `[action, count]` pairs.
    pub actions: Vec<[u32; 2]>,
}

impl From<Support> for Vec<Situation> {
    fn from(s: Support) -> Self {
        s.pairs
            .into_iter()
            .map(|((p, c), counts)| Situation {
                previous: u32::try_from(p).ok(),
                category: c,
                actions: counts.into_iter().map(|(a, n)| [a, n]).collect(),
            })
            .collect()
    }
}

impl From<Vec<Situation>> for Support {
    fn from(list: Vec<Situation>) -> Self {
        let mut s = Support::default();
        for sit in list {
            for [a, n] in sit.actions {
                let pair = s
                    .pairs
                    .entry((previous_key(sit.previous), sit.category))
                    .or_default();
                *pair.entry(a).or_default() += n;
                let cat = s.categories.entry(sit.category).or_default();
                *cat.entry(a).or_default() += n;
            }
        }
        s
    }
}

fn previous_key(previous: Option<u32>) -> i64 {
    previous.map_or(-1, i64::from)
}

fn mask_of(counts: &BTreeMap<u32, u32>) -> u32 {
    counts
        .keys()
        .filter(|a| **a < 32)
        .fold(0, |m, a| m | (1 << a))
}

impl Support {
    /// Records that `action` was started at an event of `category` after `previous`.
    pub fn record(&mut self, previous: Option<u32>, category: u32, action: u32) {
        *self
            .pairs
            .entry((previous_key(previous), category))
            .or_default()
            .entry(action)
            .or_default() += 1;
        *self
            .categories
            .entry(category)
            .or_default()
            .entry(action)
            .or_default() += 1;
    }

    /// The action counts of the situation: the pair if seen, else the category if seen.
    fn counts(&self, previous: Option<u32>, category: u32) -> Option<&BTreeMap<u32, u32>> {
        self.pairs
            .get(&(previous_key(previous), category))
            .or_else(|| self.categories.get(&category))
    }

    /// The supported actions of the situation as a mask (`None`: never seen).
    pub fn supported(&self, previous: Option<u32>, category: u32) -> Option<u32> {
        self.counts(previous, category).map(mask_of)
    }

    /// `feasible` narrowed to the supported actions; `feasible` itself when the situation was
    /// never seen or none of its actions is feasible.
    pub fn allowed(&self, previous: Option<u32>, category: u32, feasible: u32) -> u32 {
        match self.supported(previous, category) {
            Some(s) if s & feasible != 0 => s & feasible,
            _ => feasible,
        }
    }

    /// How often the data took `action` in the situation: the behavior policy's probability
    /// as estimated from the data (`None`: the situation was never seen).
    pub fn behavior_probability(
        &self,
        previous: Option<u32>,
        category: u32,
        action: u32,
    ) -> Option<f32> {
        let counts = self.counts(previous, category)?;
        let total: u32 = counts.values().sum();
        Some(counts.get(&action).copied().unwrap_or(0) as f32 / total.max(1) as f32)
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.categories.is_empty()
    }

    /// Writes `values` for the policy's answer: unsupported feasible actions get `f32::MIN`,
    /// so the executor (at the event and in its fallbacks) picks among the supported ones
    /// first. Does nothing in a situation never seen.
    pub fn constrain(&self, previous: Option<u32>, category: u32, values: &mut [f32]) {
        if let Some(s) = self.supported(previous, category) {
            for (a, v) in values.iter_mut().enumerate() {
                if a < 32 && s & (1 << a) == 0 {
                    *v = f32::MIN;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pair_never_seen_falls_back_to_the_category() {
        let mut s = Support::default();
        s.record(Some(3), 1, 0);
        s.record(Some(4), 1, 2);
        assert_eq!(s.supported(Some(3), 1), Some(0b001));
        assert_eq!(s.supported(Some(9), 1), Some(0b101));
        assert_eq!(s.supported(Some(9), 7), None);
    }

    #[test]
    fn when_no_supported_action_is_feasible_every_feasible_one_stays() {
        let mut s = Support::default();
        s.record(None, 0, 0);
        assert_eq!(s.allowed(None, 0, 0b110), 0b110);
        assert_eq!(s.allowed(None, 0, 0b111), 0b001);
    }

    #[test]
    fn constrain_lowers_only_unsupported_values() {
        let mut s = Support::default();
        s.record(None, 0, 1);
        let mut v = [0.5, 0.2, 0.9];
        s.constrain(None, 0, &mut v);
        assert_eq!(v, [f32::MIN, 0.2, f32::MIN]);
        let mut w = [0.5, 0.2, 0.9];
        s.constrain(None, 5, &mut w);
        assert_eq!(w, [0.5, 0.2, 0.9]);
    }

    #[test]
    fn it_round_trips_through_json() {
        let mut s = Support::default();
        s.record(Some(1), 2, 1);
        s.record(None, 0, 0);
        let text = serde_json::to_string(&s).unwrap();
        assert_eq!(serde_json::from_str::<Support>(&text).unwrap(), s);
    }
}
