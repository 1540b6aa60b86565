//! The learning curve's measure (paper Fig. 6): the estimated average reward per episode *if
//! the network were in control of the robot*, computed from the recorded data alone.
//!
//! Every estimator reads only what a robot knows: the recorded events, the behaviors executed,
//! the feasibility masks, and the rewards and episode ends a person gave. None reads the cue
//! (lamp), the goal, the true pose or the simulator's config: a selection that needs the
//! simulator's truth would learn nothing on a robot (issue #19; docs/selection.md measures them).
//!
//! Two estimators ([`Estimator`]):
//!
//! **First turn** (the default): the network reads each episode's events and, as the executor
//! does, takes the best feasible action at each event; the first time that is not forward
//! (action 0) — or the recorded robot turned by the stall fallback, when the better turn by this
//! event's values counts — the turn decides the episode. The episode counts only when the
//! network's first turn is the one the recorded robot made there: then what the network would
//! have got is what the robot got, the episode's recorded reward. This is importance sampling
//! on the one decision that decides the episode: episode i weighs w_i = 1/π̂(turn_i), π̂ the
//! share of judged episodes whose first turn was turn_i (the explorer's turn frequency; ½ each
//! for the balanced explorer), and the estimate is Σ w_i R_i / Σ w_i over the matching
//! episodes. [`Estimate::coverage`] is Σ w_i / N (≈ 1 for a network that turns, whichever way;
//! 0 for one that never turns, whose estimate is 0). An episode in which the recorded robot
//! made no turn a step shows says nothing about where a turn leads and is left out (N counts
//! the others): on the robot path a turn can begin and end between two events of a perturbed
//! copy, and such a rare class, weighed by 1/π̂, once outweighed everything else. Judged over
//! the recorded episodes and fixed perturbed copies of them ([`crate::Augmentation`]), this is
//! the estimate that predicts what the policy does live ([`matched_turns`]).
//!
//! **Consistency** (generic, for tasks without one decisive turn):
//!
//! **The policy judged** is the one that drives the robot: at each event the network's values,
//! with the actions the data never took in that situation lowered ([`Support::constrain`]),
//! and the executor's choice on them — the highest value among the feasible actions (ties: the
//! lowest index).
//!
//! **Consistency.** An episode is *consistent* with the network when every choice it would
//! have made there is what the robot did:
//! - at an event the executor acted on ([`Step::decided`]), the choice equals the behavior
//!   started at the event ([`Step::started`]);
//! - when a fallback changed the behavior later in the step (the executor's stall fallback:
//!   the next-best feasible behavior by the event's values), the choice under the mask at that
//!   moment ([`Step::action_feasible`]) equals the executed action;
//! - an event in the middle of a turn constrains nothing (the turn completes regardless).
//!
//! **Estimate.** Weighted importance sampling over the consistent episodes: episode i weighs
//! w_i = Π 1/π̂(a_t | situation_t) over its choices, π̂ the frequency with which the data took
//! that action in that situation ([`Support::behavior_probability`]), and the estimate is
//! Σ w_i R_i / Σ w_i. [`Estimate::coverage`] is Σ w_i / N, which is ≈ 1 for a policy the
//! data covers (each of its choices was taken in the data about as often as π̂ says) and small
//! for one that goes where the data has little to say; an estimate over no episode is 0.
//!
//! The optimum is the highest reward of any recorded episode: the estimate of a policy that
//! agrees only with the best episodes.

use engram_plugin::{LoadedLearner, Observation};
use engram_policy::Support;
use engram_replay::Step;
use serde::Serialize;

use crate::{Dataset, Episode, TrainError};

/// Which estimator the learning curve uses (module docs). The task says which its episodes
/// call for ([`engram_task::Task::estimator`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Estimator {
    /// The first switch (a behavior other than the task's default) decides; judged by the
    /// recorded episodes that made the same first switch. [`Estimator::Switches`] of 1.
    FirstTurn,
    /// The first `n` switches decide (an episode of `n` decisions); judged by the recorded
    /// episodes that made the same `n` switches in the same order.
    Switches(u32),
    /// Weighted importance sampling over the episodes consistent with the network.
    Consistency,
}

impl Estimator {
    /// The estimator a task asks for.
    pub fn of(task: &dyn engram_task::Task) -> Self {
        match task.estimator() {
            engram_task::EstimatorKind::FirstSwitch => Estimator::FirstTurn,
            engram_task::EstimatorKind::Switches(n) => Estimator::Switches(n),
            engram_task::EstimatorKind::Consistency => Estimator::Consistency,
        }
    }
}

/// The first `n` switches the recorded robot made in `episode`: the actions other than the
/// task's `default` it executed, a run of steps with one such action being one switch.
pub fn recorded_switches(episode: &Episode, default: u32, n: usize) -> Vec<u32> {
    let mut switches = Vec::with_capacity(n);
    let mut previous = default;
    for a in episode.steps.iter().map(|s| s.action) {
        if switches.len() == n {
            break;
        }
        if a != default && a != previous {
            switches.push(a);
        }
        previous = a;
    }
    switches
}

/// Runs the network over `episode`'s events and hands `visit` its choice at each decided
/// event, as the executor makes it: the best feasible action; when the recorded robot took the
/// default there and the stall fallback then switched, the better switch by these values among
/// those feasible when it fired. Stops at the first `Some` from `visit`.
fn decided_choices<R>(
    learner: &mut LoadedLearner,
    episode: &Episode,
    support: Option<&Support>,
    default: u32,
    values: &mut [f32],
    mut visit: impl FnMut(u32) -> Option<R>,
) -> Result<Option<R>, TrainError> {
    learner.begin_episode()?;
    let mut previous = None;
    for step in &episode.steps {
        let observation = Observation {
            category: step.category,
            vector: &step.vector,
        };
        learner.action_values(&observation, step.feasible, values)?;
        if let Some(s) = support {
            s.constrain(previous, step.category, values);
        }
        previous = Some(step.category);
        if !step.decided {
            continue;
        }
        let mut choice = greedy_feasible(values, step.feasible).unwrap_or(default);
        if choice == default && step.action != default {
            let others = !(1u32 << default);
            let switches = step.action_feasible & others;
            choice = greedy_feasible(values, if switches == 0 { others } else { switches })
                .unwrap_or(default);
        }
        if let Some(r) = visit(choice) {
            return Ok(Some(r));
        }
    }
    Ok(None)
}

/// Whether the network, reading `episode`'s events, makes the `recorded` switches in order
/// ([`decided_choices`]); a switch it still prefers at the next decided event is the same
/// switch (the turn under way).
fn makes_switches(
    learner: &mut LoadedLearner,
    episode: &Episode,
    support: Option<&Support>,
    default: u32,
    recorded: &[u32],
    values: &mut [f32],
) -> Result<bool, TrainError> {
    let (mut made, mut last) = (0, default);
    let verdict = decided_choices(learner, episode, support, default, values, |choice| {
        if choice != default && choice != last {
            if choice != recorded[made] {
                return Some(false);
            }
            made += 1;
            if made == recorded.len() {
                return Some(true);
            }
        }
        last = choice;
        None
    })?;
    Ok(verdict.unwrap_or(false))
}

/// The first action other than the task's `default` the recorded robot executed in `episode`
/// (`None`: it never switched).
pub fn recorded_first_turn(episode: &Episode, default: u32) -> Option<u32> {
    episode
        .steps
        .iter()
        .map(|s| s.action)
        .find(|a| *a != default)
}

/// The network's first turn in one episode ([`decided_choices`]), or `None` when it never
/// turns.
fn first_turn(
    learner: &mut LoadedLearner,
    episode: &Episode,
    support: Option<&Support>,
    default: u32,
    values: &mut [f32],
) -> Result<Option<u32>, TrainError> {
    decided_choices(learner, episode, support, default, values, |choice| {
        (choice != default).then_some(choice)
    })
}

/// Estimates `learner` on `episodes` of a task whose default behavior is `default` with
/// `estimator` (module docs); `support`, when given, constrains the network's choices as it
/// will live.
pub fn estimate_on(
    learner: &mut LoadedLearner,
    episodes: &[Episode],
    support: Option<&Support>,
    estimator: Estimator,
    default: u32,
) -> Result<Estimate, TrainError> {
    match estimator {
        Estimator::Consistency => {
            consistency(learner, episodes, support.unwrap_or(&Support::default()))
        }
        Estimator::FirstTurn => {
            let mut values = vec![0.0f32; learner.spec().n_actions];
            let mut judged = Vec::with_capacity(episodes.len());
            for e in episodes {
                // Only episodes in which the robot switched say where a switch leads.
                if let Some(recorded) = recorded_first_turn(e, default) {
                    let chosen = first_turn(learner, e, support, default, &mut values)?;
                    judged.push((recorded, chosen, e.reward));
                }
            }
            Ok(matched_turns(&judged))
        }
        Estimator::Switches(n) => {
            let n = n.max(1) as usize;
            let mut values = vec![0.0f32; learner.spec().n_actions];
            let mut judged = Vec::with_capacity(episodes.len());
            for e in episodes {
                // Only episodes that made all n switches say where the n lead.
                let recorded = recorded_switches(e, default, n);
                if recorded.len() == n {
                    let made =
                        makes_switches(learner, e, support, default, &recorded, &mut values)?;
                    judged.push((recorded, made, e.reward));
                }
            }
            Ok(matched_switches(&judged))
        }
    }
}

/// The n-switch estimate of (recorded switches, whether the network made them, reward) per
/// judged episode: weighted importance sampling over the episodes whose switches the network
/// makes, each weighing 1/π̂ of its recorded sequence (the explorer's share of it: 1/4 each
/// for two balanced binary decisions). For one switch it is [`matched_turns`].
pub fn matched_switches(judged: &[(Vec<u32>, bool, f32)]) -> Estimate {
    let mut share = std::collections::BTreeMap::<&[u32], f64>::new();
    for (recorded, _, _) in judged {
        *share.entry(recorded.as_slice()).or_default() += 1.0;
    }
    let n = judged.len().max(1) as f64;
    let (mut weighted, mut weights, mut matched) = (0.0f64, 0.0f64, 0u32);
    for (recorded, made, reward) in judged {
        if *made {
            let w = n / share[recorded.as_slice()];
            weighted += w * f64::from(*reward);
            weights += w;
            matched += 1;
        }
    }
    Estimate {
        reward: if matched == 0 {
            0.0
        } else {
            (weighted / weights) as f32
        },
        coverage: (weights / n) as f32,
        consistent: matched,
    }
}

/// The first-turn estimate of (recorded first turn, the network's first turn, reward) per
/// judged episode (module docs): weighted importance sampling over the episodes whose turns
/// match, each weighing 1/π̂ of its recorded turn.
pub fn matched_turns(judged: &[(u32, Option<u32>, f32)]) -> Estimate {
    let as_switches: Vec<_> = judged
        .iter()
        .map(|(recorded, chosen, reward)| (vec![*recorded], *chosen == Some(*recorded), *reward))
        .collect();
    matched_switches(&as_switches)
}

/// The estimate of one network on one dataset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// Estimated average reward per episode with the network in control.
    pub reward: f32,
    /// Σ w_i / N over the episodes that counted: ≈ 1 when the data covers the network's choices,
    /// small when it goes where the data has little to say.
    pub coverage: f32,
    /// Episodes that counted (the same first turn; consistent).
    pub consistent: u32,
}

/// The executor's choice: the feasible action with the highest value (ties: lowest index;
/// non-finite values lose); `None` when no action is feasible. The task boundary's one rule.
pub use engram_task::best_feasible as greedy_feasible;

/// Whether the network's (constrained) values at `step` give what the robot did there
/// (module docs).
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

/// The importance weight of one choice: 1/π̂ of what the robot did in the situation.
fn weight(support: &Support, previous: Option<u32>, step: &Step) -> f64 {
    let mut w = 1.0f64;
    if step.decided {
        let p = support
            .behavior_probability(previous, step.category, step.started)
            .unwrap_or(1.0);
        w /= f64::from(p.max(1e-3));
        if step.action != step.started {
            let q = support
                .behavior_probability(previous, step.category, step.action)
                .unwrap_or(1.0);
            w /= f64::from(q.max(1e-3));
        }
    }
    w
}

/// Estimates `learner`'s average reward on `data` with its task's estimator, unconstrained
/// (module docs). Runs the learner's `action_values` (no learning), resetting it at each
/// episode.
pub fn estimate(learner: &mut LoadedLearner, data: &Dataset) -> Result<Estimate, TrainError> {
    let task = data.task.as_ref();
    estimate_on(
        learner,
        &data.episodes,
        None,
        Estimator::of(task),
        task.behaviors().default,
    )
}

/// The consistency estimate (module docs).
fn consistency(
    learner: &mut LoadedLearner,
    episodes: &[Episode],
    support: &Support,
) -> Result<Estimate, TrainError> {
    let n = learner.spec().n_actions;
    let mut values = vec![0.0f32; n];
    let (mut weighted, mut weights, mut agreed) = (0.0f64, 0.0f64, 0u32);
    for episode in episodes {
        learner.begin_episode()?;
        let mut ok = true;
        let mut w = 1.0f64;
        let mut previous = None;
        for step in &episode.steps {
            let observation = Observation {
                category: step.category,
                vector: &step.vector,
            };
            learner.action_values(&observation, step.feasible, &mut values)?;
            support.constrain(previous, step.category, &mut values);
            if !consistent(&values, step) {
                ok = false;
                break;
            }
            w *= weight(support, previous, step);
            previous = Some(step.category);
        }
        if ok {
            weighted += w * f64::from(episode.reward);
            weights += w;
            agreed += 1;
        }
    }
    Ok(Estimate {
        reward: if agreed == 0 {
            0.0
        } else {
            (weighted / weights) as f32
        },
        coverage: (weights / episodes.len().max(1) as f64) as f32,
        consistent: agreed,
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
    fn a_turn_counts_only_where_the_robot_made_it_and_weighs_by_how_rarely() {
        // Balanced data: left (1) and right (2), each half right (+1) and half wrong (−0.5).
        let data = [(1, 1.0), (1, -0.5), (2, 1.0), (2, -0.5)];
        let judge = |policy: &dyn Fn(usize) -> Option<u32>| {
            let j: Vec<_> = data
                .iter()
                .enumerate()
                .map(|(i, (t, r))| (*t, policy(i), *r))
                .collect();
            matched_turns(&j)
        };
        // Right every time (it knows the cue): the correct episodes only.
        let perfect = judge(&|i| {
            Some(if i == 1 {
                2
            } else if i == 3 {
                1
            } else {
                data[i].0
            })
        });
        assert_eq!((perfect.reward, perfect.coverage), (1.0, 1.0));
        // Always left: the left episodes, a chance policy's 0.25.
        let left = judge(&|_| Some(1));
        assert_eq!(
            (left.reward, left.coverage, left.consistent),
            (0.25, 1.0, 2)
        );
        // Wrong every time: the recorded turn where it was wrong, the other one elsewhere.
        let wrong = judge(&|i| Some(if i % 2 == 1 { data[i].0 } else { 3 - data[i].0 }));
        assert_eq!(wrong.reward, -0.5);
        // A turn the data never shows from here counts nothing.
        assert_eq!(judge(&|i| Some(3 - data[i].0)).consistent, 0);
        // Never turns: nothing to judge it by, and never kept.
        let never = judge(&|_| None);
        assert_eq!((never.reward, never.coverage), (0.0, 0.0));
        // An explorer that turned left 3 times out of 4: a right turn weighs 3× a left one.
        let skewed = matched_turns(&[
            (1, Some(1), 1.0),
            (1, Some(1), 1.0),
            (1, Some(1), 1.0),
            (2, Some(2), -0.5),
        ]);
        assert!((skewed.reward - 0.25).abs() < 1e-6, "{skewed:?}");
        assert!((skewed.coverage - 2.0).abs() < 1e-6);
    }

    #[test]
    fn the_recorded_switches_are_the_runs_of_non_default_actions_in_order() {
        let episode = |actions: &[u32]| Episode {
            session: 0,
            index: 0,
            outcome: engram_bus::Outcome::Correct,
            reward: 1.0,
            steps: actions.iter().map(|a| step(0b111, *a, *a, 0b111)).collect(),
        };
        // Forward, a right turn over two events, forward, a left turn.
        let e = episode(&[0, 0, 2, 2, 0, 1, 0]);
        assert_eq!(recorded_switches(&e, 0, 2), [2, 1]);
        assert_eq!(recorded_switches(&e, 0, 1), [2]);
        // The same turn again after forward is a second switch.
        assert_eq!(recorded_switches(&episode(&[2, 0, 2]), 0, 3), [2, 2]);
        assert!(recorded_switches(&episode(&[0, 0]), 0, 2).is_empty());
    }

    #[test]
    fn two_decisions_weigh_each_recorded_sequence_by_its_share() {
        // Balanced over four paths (first, second switch), cue states making one correct each.
        let paths = [vec![1, 1], vec![1, 2], vec![2, 1], vec![2, 2]];
        let mut judged = Vec::new();
        for correct in 0..4 {
            for (k, p) in paths.iter().enumerate() {
                let reward = if k == correct { 1.0 } else { -0.5 };
                // A network that knows both bits makes the correct path, whatever the cue.
                judged.push((p.clone(), k == correct, reward));
            }
        }
        let perfect = matched_switches(&judged);
        assert_eq!((perfect.reward, perfect.coverage), (1.0, 1.0));
        // One that always takes the first path: a chance policy's (1 − 3 × 0.5) / 4.
        let fixed: Vec<_> = judged
            .iter()
            .map(|(p, _, r)| (p.clone(), *p == paths[0], *r))
            .collect();
        let e = matched_switches(&fixed);
        assert!((e.reward - (-0.125)).abs() < 1e-6, "{e:?}");
        assert_eq!(e.coverage, 1.0);
        // The one-switch case is the first-turn estimate.
        let one = [
            (vec![1], true, 1.0),
            (vec![2], false, -0.5),
            (vec![1], false, -0.5),
        ];
        let turns = [(1, Some(1), 1.0), (2, None, -0.5), (1, Some(2), -0.5)];
        assert_eq!(matched_switches(&one), matched_turns(&turns));
    }

    #[test]
    fn an_event_during_a_turn_constrains_nothing() {
        let mut mid = step(0b110, 2, 2, 0b110);
        mid.decided = false;
        assert!(consistent(&[0.0, 0.9, 0.1], &mid));
    }
}
