//! [`PolicyStage`]: the policy node's work, from bus messages (`episode`, `sensors`, `events`)
//! to the `actions` message, with no transport in it. The live node and the in-process runner
//! both drive this type over the same [`Policy`], so their answers cannot differ.

use std::collections::VecDeque;

use engram_bus::{
    topics, ActionValues, EpisodeEvent, EventHeader, MotorCommand, NodeReport, SensorHeader,
    MAX_ACTIONS,
};
use engram_task::{BehaviorSet, FeasibilityFilter};

use crate::node::{EventContext, Policy, PolicyError};

/// Frames whose feasibility mask the stage remembers. In lockstep only the newest is ever
/// asked for; in realtime `sensors` can run some frames ahead of `events`, and 64 frames are
/// 13 s at 5 Hz.
const MASK_HISTORY: usize = 64;

/// A hosted [`Policy`] with the node's bookkeeping: episode messages go to the policy (rewards,
/// online learning), a new episode resets it, and each ARAVQ event is answered with the action
/// values and the chosen action. The feasibility mask given to the policy at an event is the
/// executor's mask at the event's own frame: the stage runs the task's [`FeasibilityFilter`] over
/// the same `sensors` frames and remembers the mask per frame. Counts every `actions` message it
/// makes into its report.
pub struct PolicyStage<'p> {
    policy: &'p mut dyn Policy,
    n_actions: usize,
    /// Episode of the events seen; `u32::MAX` before the first.
    episode: u32,
    feasibility: Box<dyn FeasibilityFilter>,
    /// The task's default behavior: a change to any other is a switch.
    default: u32,
    /// Episode of the sensor frames seen; `u32::MAX` before the first.
    sensor_episode: u32,
    /// (episode, seq, mask) of the newest frames, oldest first.
    masks: VecDeque<(u32, u64, u32)>,
    /// (episode, running behavior, switches started) from the executor's `motor` commands.
    motor: (u32, u32, u32),
    /// Inputs with a non-finite number that were cleaned before the policy saw them.
    non_finite: u64,
    /// Scratch for a cleaned model vector.
    clean: Vec<f32>,
    report: NodeReport,
}

impl std::fmt::Debug for PolicyStage<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolicyStage")
            .field("policy", &self.report.node)
            .field("episode", &self.episode)
            .field("feasibility", &self.feasibility)
            .finish_non_exhaustive()
    }
}

impl<'p> PolicyStage<'p> {
    /// A stage hosting `policy` of a task with `behaviors`, computing feasibility with
    /// `feasibility` (the task's filter built from the pipeline's executor config, so it is the
    /// executor's own). Its report is named after [`Policy::name`].
    pub fn new(
        policy: &'p mut dyn Policy,
        feasibility: Box<dyn FeasibilityFilter>,
        behaviors: &BehaviorSet,
    ) -> Self {
        let n_actions = policy.n_actions().min(MAX_ACTIONS);
        let report = NodeReport::new(policy.name());
        Self {
            policy,
            n_actions,
            episode: u32::MAX,
            feasibility,
            default: behaviors.default,
            sensor_episode: u32::MAX,
            masks: VecDeque::with_capacity(MASK_HISTORY),
            motor: (u32::MAX, 0, 0),
            non_finite: 0,
            clean: Vec::new(),
            report,
        }
    }

    /// An `episode` message (start, end, reward): online learners learn here. A non-finite
    /// reward (anyone may publish on `episode`) reaches the policy as 0 and is counted
    /// (`non_finite_inputs`): a learner never sees a non-finite number.
    pub fn episode_message(&mut self, msg: &EpisodeEvent) -> Result<(), PolicyError> {
        if msg.reward.is_finite() {
            return self.policy.reward(msg).map_err(PolicyError::Learner);
        }
        self.non_finite += 1;
        let clean = EpisodeEvent {
            reward: 0.0,
            ..*msg
        };
        self.policy.reward(&clean).map_err(PolicyError::Learner)
    }

    /// A `sensors` frame: updates the feasibility filter exactly as the executor does (emptied
    /// when the episode changes) and remembers the frame's mask.
    pub fn sensors(&mut self, header: &SensorHeader, values: &[f32]) {
        if header.episode != self.sensor_episode {
            self.feasibility.reset();
            self.sensor_episode = header.episode;
        }
        self.feasibility.observe(values);
        if self.masks.len() == MASK_HISTORY {
            self.masks.pop_front();
        }
        self.masks
            .push_back((header.episode, header.seq, self.feasibility.mask()));
    }

    /// Takes the executor's `motor` command of a frame: the behavior running and the switches
    /// started so far this episode, which the policy sees at the next event
    /// ([`EventContext::running`], [`EventContext::switches`]).
    pub fn motor(&mut self, m: &MotorCommand) {
        let (episode, running, switches) = &mut self.motor;
        if m.episode != *episode {
            (*episode, *running, *switches) = (m.episode, self.default, 0);
        }
        // A change to a behavior other than the default is a switch started.
        if m.behavior != self.default && m.behavior != *running {
            *switches += 1;
        }
        *running = m.behavior;
    }

    /// True once frame `seq` (or a later one: seq grows over a session) has been given to
    /// [`PolicyStage::sensors`]: in lockstep the node waits for it before answering the event.
    pub fn has_frame(&self, seq: u64) -> bool {
        self.masks.back().is_some_and(|&(_, s, _)| s >= seq)
    }

    /// The feasibility mask at frame `seq` of `episode`: the executor's mask at that frame. When
    /// that frame was never seen (dropped in realtime) the newest earlier frame of the episode
    /// stands in; with none, every action counts as feasible.
    pub fn feasible_at(&self, episode: u32, seq: u64) -> u32 {
        self.masks
            .iter()
            .rev()
            .find(|&&(e, s, _)| e == episode && s <= seq)
            .map_or(u32::MAX, |&(_, _, m)| m)
    }

    /// The answer to one `events` entry: `None` unless it is an event with a winner, else the
    /// `actions` message with the same seq — the chosen action and the value per action. An
    /// entry of a new episode first resets the policy.
    pub fn event(
        &mut self,
        event: &EventHeader,
        vector: &[f32],
    ) -> Result<Option<ActionValues>, PolicyError> {
        if event.episode != self.episode {
            self.episode = event.episode;
            self.policy.begin_episode(event.episode);
        }
        if event.is_event == 0 || event.winner < 0 {
            return Ok(None);
        }
        let mut values = [0.0f32; MAX_ACTIONS];
        let (motor_episode, running, switches) = self.motor;
        let fresh = motor_episode != event.episode;
        // Defence in depth: ARAVQ's model vectors are finite; should a non-finite number come
        // all the same, the policy sees 0 in its place (counted) — and still answers, so
        // nobody waits for this event.
        let vector = if vector.iter().all(|x| x.is_finite()) {
            vector
        } else {
            self.non_finite += 1;
            self.clean.clear();
            self.clean
                .extend(vector.iter().map(|&x| if x.is_finite() { x } else { 0.0 }));
            &self.clean
        };
        let ctx = EventContext {
            event,
            vector,
            feasible: self.feasible_at(event.episode, event.seq),
            running: if fresh { self.default } else { running },
            switches: if fresh { 0 } else { switches },
        };
        let action = self
            .policy
            .act(&ctx, &mut values[..self.n_actions])
            .map_err(PolicyError::Learner)?;
        let msg = ActionValues {
            seq: event.seq,
            stamp_ns: event.stamp_ns,
            episode: event.episode,
            action,
            n_actions: self.n_actions as u32,
            _reserved: 0,
            values,
        };
        self.report.count(topics::ACTIONS, &msg, &[]);
        Ok(Some(msg))
    }

    /// The report: the `actions` messages made and the policy's notes (it may save itself here).
    pub fn finish(self) -> NodeReport {
        let mut report = self.report;
        report.note("non_finite_inputs", self.non_finite);
        self.policy.finish(&mut report);
        report
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use engram_bus::EpisodeKind;
    use engram_plugin::PluginError;
    use engram_task::corridor::{self, Executor, ExecutorConfig, Feasibility};

    /// A policy that records what it was given.
    #[derive(Default)]
    struct Probe {
        vectors: Vec<Vec<f32>>,
        masks: Vec<u32>,
        begun: Vec<u32>,
        rewards: Vec<f32>,
        finished: bool,
    }

    impl Policy for Probe {
        fn begin_episode(&mut self, episode: u32) {
            self.begun.push(episode);
        }
        fn act(&mut self, ctx: &EventContext<'_>, values: &mut [f32]) -> Result<u32, PluginError> {
            self.masks.push(ctx.feasible);
            self.vectors.push(ctx.vector.to_vec());
            values.copy_from_slice(&[1.0, 0.5, 0.25]);
            Ok(crate::best_feasible(values, ctx.feasible))
        }
        fn reward(&mut self, msg: &EpisodeEvent) -> Result<(), PluginError> {
            self.rewards.push(msg.reward);
            Ok(())
        }
        fn n_actions(&self) -> usize {
            3
        }
        fn finish(&mut self, report: &mut NodeReport) {
            self.finished = true;
            report.note("probe", 1);
        }
    }

    fn sensors(seq: u64, episode: u32) -> SensorHeader {
        SensorHeader {
            seq,
            stamp_ns: seq,
            episode,
            len: 5,
        }
    }

    fn event(seq: u64, episode: u32, is_event: bool) -> EventHeader {
        EventHeader {
            seq,
            stamp_ns: seq,
            episode,
            winner: 0,
            is_event: is_event as u8,
            len: 2,
            ..Default::default()
        }
    }

    fn feasibility() -> Box<dyn FeasibilityFilter> {
        Box::new(Feasibility::new(&ExecutorConfig::default()))
    }

    /// IR frames from a corridor into a junction, with spikes the median filter must see alike.
    fn frames() -> Vec<[f32; 5]> {
        let mut f = vec![[0.5, 0.5, 0.5, 0.5, 0.9]; 4];
        f.push([0.0, 0.5, 0.5, 0.5, 0.9]);
        f.extend([[0.0, 0.0, 0.5, 0.5, 0.9]; 2]);
        f.push([0.0, 0.0, 0.9, 0.0, 0.1]);
        f.extend([[0.0, 0.0, 0.0, 0.0, 0.1]; 3]);
        f.push([f32::NAN, 0.0, 0.5, 0.5, 0.1]);
        f
    }

    #[test]
    fn the_mask_at_each_event_is_the_executors_mask_at_that_frame() {
        let mut probe = Probe::default();
        let mut stage = PolicyStage::new(&mut probe, feasibility(), &corridor::behavior_set());
        let mut executor = Executor::new(ExecutorConfig::default());
        let mut expected = Vec::new();
        for (seq, v) in frames().iter().enumerate() {
            let seq = seq as u64;
            executor.observe(v, 0.0, 0.0, 0.0);
            stage.sensors(&sensors(seq, 0), v);
            assert!(stage.has_frame(seq));
            assert_eq!(
                stage.feasible_at(0, seq),
                executor.feasible(),
                "frame {seq}"
            );
            assert!(stage
                .event(&event(seq, 0, true), &[0.0, 1.0])
                .unwrap()
                .is_some());
            expected.push(executor.feasible());
        }
        drop(stage);
        assert_eq!(probe.masks, expected);
        assert!(expected.contains(&0b110) && expected.contains(&0b011));
    }

    #[test]
    fn an_earlier_frames_mask_is_remembered_for_a_late_event() {
        let mut probe = Probe::default();
        let mut stage = PolicyStage::new(&mut probe, feasibility(), &corridor::behavior_set());
        let all = frames();
        for (seq, v) in all.iter().enumerate() {
            stage.sensors(&sensors(seq as u64, 0), v);
        }
        // Realtime: sensors ran ahead; the event of frame 3 (corridor) still gets frame 3's mask.
        let a = stage
            .event(&event(3, 0, true), &[0.0, 1.0])
            .unwrap()
            .unwrap();
        assert_eq!(a.action, 0);
        drop(stage);
        assert_eq!(probe.masks, vec![0b001]);
    }

    #[test]
    fn a_frame_not_yet_seen_is_waited_for_and_a_new_episode_empties_the_filter() {
        let mut probe = Probe::default();
        let mut stage = PolicyStage::new(&mut probe, feasibility(), &corridor::behavior_set());
        assert!(!stage.has_frame(0));
        assert_eq!(
            stage.feasible_at(0, 0),
            u32::MAX,
            "nothing seen: all feasible"
        );
        for seq in 0..3 {
            stage.sensors(&sensors(seq, 0), &[0.0; 5]);
        }
        assert!(!stage.has_frame(3));
        assert_eq!(stage.feasible_at(0, 2), 0b110);
        stage.sensors(&sensors(3, 1), &[0.5; 5]);
        assert!(stage.has_frame(3));
        assert_eq!(
            stage.feasible_at(1, 3),
            0b001,
            "the junction was last episode's"
        );
        assert_eq!(stage.feasible_at(0, 2), 0b110);
    }

    #[test]
    fn only_events_with_a_winner_are_answered_with_their_seq() {
        let mut probe = Probe::default();
        let mut stage = PolicyStage::new(&mut probe, feasibility(), &corridor::behavior_set());
        stage.sensors(&sensors(5, 0), &[0.5; 5]);
        assert!(stage.event(&event(5, 0, false), &[]).unwrap().is_none());
        let mut no_winner = event(5, 0, true);
        no_winner.winner = EventHeader::NO_WINNER;
        assert!(stage.event(&no_winner, &[]).unwrap().is_none());
        let a = stage
            .event(&event(5, 0, true), &[0.0, 1.0])
            .unwrap()
            .unwrap();
        assert_eq!((a.seq, a.stamp_ns, a.episode, a.n_actions), (5, 5, 0, 3));
        assert_eq!(&a.values[..4], &[1.0, 0.5, 0.25, 0.0]);
        let report = stage.finish();
        assert_eq!(report.published.len(), 1);
        assert_eq!(report.published[0].count, 1);
        assert_eq!(report.node, "policy");
        assert!(probe.finished);
    }

    #[test]
    fn episode_messages_reach_the_policy_and_a_new_episode_resets_it() {
        let mut probe = Probe::default();
        let mut stage = PolicyStage::new(&mut probe, feasibility(), &corridor::behavior_set());
        stage.event(&event(0, 0, false), &[]).unwrap();
        stage.event(&event(1, 0, false), &[]).unwrap();
        let end = EpisodeEvent {
            kind: EpisodeKind::End as u32,
            reward: 1.0,
            ..Default::default()
        };
        stage.episode_message(&end).unwrap();
        stage.event(&event(2, 1, false), &[]).unwrap();
        drop(stage);
        assert_eq!(probe.begun, vec![0, 1]);
        assert_eq!(probe.rewards, vec![1.0]);
    }

    #[test]
    fn a_non_finite_vector_or_reward_never_reaches_the_policy() {
        let mut probe = Probe::default();
        let mut stage = PolicyStage::new(&mut probe, feasibility(), &corridor::behavior_set());
        let answer = stage
            .event(&event(0, 0, true), &[0.5, f32::NAN, f32::INFINITY])
            .unwrap();
        assert!(answer.is_some(), "still answered");
        stage
            .episode_message(&EpisodeEvent {
                kind: EpisodeKind::Reward as u32,
                reward: f32::NAN,
                ..Default::default()
            })
            .unwrap();
        let report = stage.finish();
        assert!(report
            .notes
            .contains(&("non_finite_inputs".into(), "2".into())));
        assert_eq!(probe.vectors, vec![vec![0.5, 0.0, 0.0]]);
        assert_eq!(probe.rewards, vec![0.0]);
    }
}
