//! The learning curve's measure (paper Fig. 6): the estimated average reward per episode *if
//! the network were in control of the robot*, computed from the recorded data alone.
//!
//! **Estimator.** The network reads each recorded episode's events in order and, at each event,
//! would choose as the executor does: the highest value among the feasible actions (ties: the
//! lowest index). An episode is *consistent* with the network when every choice it would have
//! made there is what the robot did:
//! - at an event the executor acted on ([`Step::decided`]), the greedy feasible action equals
//!   the behavior started at the event ([`Step::started`]);
//! - when a fallback changed the behavior later in the step (the executor's stall fallback:
//!   the next-best feasible behavior by the event's values), the greedy action under the mask
//!   at that moment ([`Step::action_feasible`]) equals the executed action;
//! - an event in the middle of a turn constrains nothing (the turn completes regardless).
//!
//! The estimate is the mean reward of the consistent episodes: rejection sampling of the
//! exploration episodes by the greedy policy. With exploration that takes every action in every
//! situation (engram's balanced explorer turns both ways with the lamp on and off), the
//! consistent episodes are a sample of what the greedy policy would do. [`Estimate::coverage`]
//! says how many episodes agreed; an estimate over no episode is 0.
//!
//! The optimum is the highest reward of any recorded episode: the estimate of a policy that
//! agrees only with the best episodes.

use engram_plugin::{LoadedLearner, Observation};
use engram_replay::Step;
use serde::Serialize;

use crate::{Dataset, TrainError};

/// The estimate of one network on one dataset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// Estimated average reward per episode with the network in control.
    pub reward: f32,
    /// Fraction of the recorded episodes consistent with the network's choices.
    pub coverage: f32,
}

/// The executor's choice: the feasible action with the highest value (ties: lowest index;
/// non-finite values lose); `None` when no action is feasible.
pub fn greedy_feasible(values: &[f32], mask: u32) -> Option<u32> {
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

/// Whether the network's values at `step` give what the robot did there (module docs).
pub fn consistent(values: &[f32], step: &Step) -> bool {
    if !step.decided {
        return true;
    }
    // Nothing feasible at the event: the executor carried on with what ran.
    let at_event = greedy_feasible(values, step.feasible).unwrap_or(step.started);
    if at_event != step.started {
        return false;
    }
    step.action == step.started
        || greedy_feasible(values, step.action_feasible).unwrap_or(step.action) == step.action
}

/// The highest reward of any episode of `data`: what [`estimate`] gives a network that agrees
/// with the best episodes only.
pub fn optimum(data: &Dataset) -> f32 {
    data.episodes
        .iter()
        .map(|e| e.reward)
        .fold(f32::NEG_INFINITY, f32::max)
}

/// Estimates `learner`'s average reward on `data` (module docs). Runs the learner's
/// `action_values` (no learning), resetting it at each episode.
pub fn estimate(learner: &mut LoadedLearner, data: &Dataset) -> Result<Estimate, TrainError> {
    let n = learner.spec().n_actions;
    let mut values = vec![0.0f32; n];
    let (mut total, mut agreed) = (0.0f64, 0usize);
    for episode in &data.episodes {
        learner.begin_episode()?;
        let mut ok = true;
        for step in &episode.steps {
            let observation = Observation {
                category: step.category,
                vector: &step.vector,
            };
            learner.action_values(&observation, step.feasible, &mut values)?;
            if !consistent(&values, step) {
                ok = false;
                break;
            }
        }
        if ok {
            total += episode.reward as f64;
            agreed += 1;
        }
    }
    Ok(Estimate {
        reward: if agreed == 0 {
            0.0
        } else {
            (total / agreed as f64) as f32
        },
        coverage: agreed as f32 / data.episodes.len().max(1) as f32,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(feasible: u32, started: u32, action: u32, action_feasible: u32) -> Step {
        Step {
            seq: 0,
            category: 0,
            vector: vec![],
            feasible,
            action,
            started,
            action_feasible,
            decided: true,
            chosen: None,
            reward: 0.0,
            terminal: false,
        }
    }

    #[test]
    fn greedy_takes_the_best_feasible_and_the_lowest_index_on_ties() {
        assert_eq!(greedy_feasible(&[0.9, 0.1, 0.5], 0b110), Some(2));
        assert_eq!(greedy_feasible(&[0.5, 0.5, 0.5], 0b111), Some(0));
        assert_eq!(greedy_feasible(&[f32::NAN, 0.1, 0.5], 0b011), Some(1));
        assert_eq!(greedy_feasible(&[1.0, 2.0, 3.0], 0), None);
    }

    #[test]
    fn a_choice_at_the_junction_must_match_the_turn_taken() {
        let junction = step(0b110, 2, 2, 0b110);
        assert!(consistent(&[0.0, 0.1, 0.9], &junction));
        assert!(!consistent(&[0.0, 0.9, 0.1], &junction));
        // In a corridor only forward can run: any values agree.
        let corridor = step(0b001, 0, 0, 0b001);
        assert!(consistent(&[0.0, 0.9, 0.1], &corridor));
    }

    #[test]
    fn a_stall_fallback_is_judged_by_the_mask_when_it_fired() {
        // Forward at the event, then the stall fallback turned left at the junction.
        let stalled = step(0b001, 0, 1, 0b110);
        assert!(consistent(&[0.0, 0.9, 0.1], &stalled));
        assert!(!consistent(&[0.0, 0.1, 0.9], &stalled));
    }

    #[test]
    fn an_event_during_a_turn_constrains_nothing() {
        let mut mid = step(0b110, 2, 2, 0b110);
        mid.decided = false;
        assert!(consistent(&[0.0, 0.9, 0.1], &mid));
    }
}
