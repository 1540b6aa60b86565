//! Sessions → episodes of event steps: what the offline trainer learns from.
//!
//! [`Step`] is the workspace's one step type (the trainer's dataset and this reader share it),
//! and [`build_steps`] is the one place that cuts an episode's frames into steps, whether the
//! events are the ones recorded online or re-extracted offline with a frozen model-vector set.
//!
//! **The action of a step** is the behavior the executor ran on the step's *last* frame, the
//! frame before the next event (or the episode's end), as the `motor` command of that frame
//! records it. That is what was done during the step, after every fallback: a turn the policy
//! chose at the event, a next-best feasible behavior when its choice was infeasible, or the
//! turn the executor's stall fallback started when no event came. The policy's own choice at
//! the event (before any fallback) is kept beside it as [`Step::chosen`].

use std::collections::BTreeMap;
use std::path::Path;

use engram_bus::schema::Message;
use engram_bus::{
    ActionValues, EpisodeEvent, EpisodeKind, EventHeader, MotorCommand, Outcome, SensorHeader,
};
use engram_task::{BehaviorSet, Task};
use serde::Serialize;

use crate::reader::{Ending, Item, SessionReader};
use crate::ReplayError;

/// One decision point of an episode: an ARAVQ event and what was done about it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Step {
    /// Frame of the event.
    pub seq: u64,
    /// Observation: the winning model vector's index (the event category).
    pub category: u32,
    /// Observation: the winning model vector.
    pub vector: Vec<f32>,
    /// Behaviors feasible at the event's frame (bit k: behavior k), from its motor command.
    pub feasible: u32,
    /// The action executed during the step: the behavior on its last frame (module docs).
    pub action: u32,
    /// The behavior the executor ran at the event's frame (what it started for the event, or
    /// the turn it went on with, see `decided`).
    pub started: u32,
    /// The feasibility mask at the frame where `action` began within the step: `feasible` when
    /// it ran from the event, else the mask when a fallback started it.
    pub action_feasible: u32,
    /// Whether the executor acted on the event: false when the event came in the middle of a
    /// turn (the same turn ran on the frame before and at the event), which a turn completes
    /// whatever the values say.
    pub decided: bool,
    /// The policy's choice at the event, before any fallback, when `actions` was recorded.
    pub chosen: Option<u32>,
    /// Reward received after this step and up to the next one (the episode's `End` reward lands
    /// on its last step; rewards before the first step are dropped).
    pub reward: f32,
    /// The episode ended with this step (its last step, in an episode whose end is recorded).
    pub terminal: bool,
}

/// A raw sensor frame with what the executor did at it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Frame {
    /// Frame number.
    pub seq: u64,
    /// Stamp, ns.
    pub stamp_ns: u64,
    /// Sensor values.
    pub values: Vec<f32>,
    /// The behavior running at this frame (its `motor` command), if recorded.
    pub behavior: Option<u32>,
    /// The feasibility mask at this frame (its `motor` command), if recorded.
    pub feasible: Option<u32>,
}

/// A reward given during an episode (by the source at its end, or by a person).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Reward {
    /// Frame it was given at.
    pub seq: u64,
    /// Its value.
    pub reward: f32,
}

/// One episode of a session.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Episode {
    /// Episode number.
    pub index: u32,
    /// How it ended (`None` when the session stops before its `End`).
    #[serde(serialize_with = "ser_outcome")]
    pub outcome: Option<Outcome>,
    /// Sum of the rewards given in it.
    pub reward: f32,
    /// Every reward given in it, in order (the `End` reward last).
    pub rewards: Vec<Reward>,
    /// The episode's cue code (the task's: for the simulator's worlds the bitmask of cue lamps
    /// on), when known.
    pub cue: Option<u32>,
    /// The decision points, in order, cut by the events recorded online.
    pub steps: Vec<Step>,
    /// The raw sensor frames, in order.
    pub frames: Vec<Frame>,
}

fn ser_outcome<S: serde::Serializer>(o: &Option<Outcome>, s: S) -> Result<S::Ok, S::Error> {
    match o {
        Some(o) => s.serialize_some(o.name()),
        None => s.serialize_none(),
    }
}

impl Episode {
    /// True when the session holds the episode's end.
    pub fn is_complete(&self) -> bool {
        self.outcome.is_some()
    }

    /// True when every frame has its motor command (behavior and feasibility), which
    /// [`build_steps`] needs.
    pub fn has_motor(&self) -> bool {
        self.frames
            .iter()
            .all(|f| f.behavior.is_some() && f.feasible.is_some())
    }
}

/// An event at a frame of an episode, as [`build_steps`] takes it.
#[derive(Debug, Clone, PartialEq)]
pub struct EventAt {
    /// Index of the frame in the episode's `frames`.
    pub frame: usize,
    /// The winning model vector's index.
    pub category: u32,
    /// The winning model vector.
    pub vector: Vec<f32>,
}

/// Cuts an episode into steps at `events` (in frame order): step k runs from event k's frame
/// to the frame before event k+1 (the last to the episode's last frame). Feasibility is the
/// motor mask at the event's frame, the action the behavior on the step's last frame (module
/// docs), rewards land on the last step at or before their frame, and the last step is terminal
/// when the episode is complete. An event in the middle of a behavior that `behaviors` says
/// completes once begun is not [`Step::decided`]. Frames without a motor command count as the
/// default behavior with nothing feasible; callers that train check [`Episode::has_motor`] first.
pub fn build_steps(
    episode: &Episode,
    events: &[EventAt],
    chosen: &BTreeMap<u64, u32>,
    behaviors: &BehaviorSet,
) -> Vec<Step> {
    let frames = &episode.frames;
    let mut steps: Vec<Step> = events
        .iter()
        .enumerate()
        .filter(|(_, e)| e.frame < frames.len())
        .map(|(k, e)| {
            let end = events
                .get(k + 1)
                .map_or(frames.len(), |next| next.frame.min(frames.len()));
            let end = end.max(e.frame + 1);
            let behavior = |i: usize| frames[i].behavior.unwrap_or(behaviors.default);
            let action = behavior(end - 1);
            // Where the final behavior began: walk back from the step's last frame.
            let mut began = end - 1;
            while began > e.frame && behavior(began - 1) == action {
                began -= 1;
            }
            let started = behavior(e.frame);
            // A behavior that commits, once begun, completes: the event changed nothing.
            let mid_turn =
                e.frame > 0 && behaviors.commits(started) && behavior(e.frame - 1) == started;
            let seq = frames[e.frame].seq;
            Step {
                seq,
                category: e.category,
                vector: e.vector.clone(),
                feasible: frames[e.frame].feasible.unwrap_or(0),
                action,
                started,
                action_feasible: frames[began].feasible.unwrap_or(0),
                decided: !mid_turn,
                chosen: chosen.get(&seq).copied(),
                reward: 0.0,
                terminal: false,
            }
        })
        .collect();
    for r in &episode.rewards {
        if let Some(step) = steps.iter_mut().rev().find(|s| s.seq <= r.seq) {
            step.reward += r.reward;
        }
    }
    if episode.is_complete() {
        if let Some(last) = steps.last_mut() {
            last.terminal = true;
        }
    }
    steps
}

#[derive(Default)]
struct Gather {
    starts: Vec<EpisodeEvent>,
    ends: Vec<EpisodeEvent>,
    rewards: Vec<EpisodeEvent>,
    frames: Vec<(SensorHeader, Vec<f32>)>,
    events: Vec<(EventHeader, Vec<f32>)>,
    motor: BTreeMap<u64, MotorCommand>,
    actions: BTreeMap<u64, ActionValues>,
}

/// Builds the episodes from decoded messages (any order; grouped by their `episode` field), their
/// steps cut for a task with `behaviors`.
pub fn episodes_from_messages<'a>(
    messages: impl IntoIterator<Item = &'a Message>,
    behaviors: &BehaviorSet,
) -> Vec<Episode> {
    let mut by_episode: BTreeMap<u32, Gather> = BTreeMap::new();
    for m in messages {
        let g = by_episode.entry(m.episode()).or_default();
        match m {
            Message::Sensors { header, values } => g.frames.push((*header, values.clone())),
            Message::Events {
                header,
                model_vector,
            } => {
                if header.is_event != 0 && header.winner >= 0 {
                    g.events.push((*header, model_vector.clone()));
                }
            }
            Message::Motor(c) => {
                g.motor.insert(c.seq, *c);
            }
            Message::Actions(a) => {
                g.actions.insert(a.seq, *a);
            }
            Message::Episode(e) => match e.kind() {
                Some(EpisodeKind::Start) => g.starts.push(*e),
                Some(EpisodeKind::End) => g.ends.push(*e),
                Some(EpisodeKind::Reward) => g.rewards.push(*e),
                None => {}
            },
            Message::Odometry(_) | Message::TruePose(_) => {}
        }
    }
    by_episode
        .into_iter()
        .map(|(index, mut g)| {
            g.frames.sort_by_key(|(h, _)| h.seq);
            g.frames.dedup_by_key(|(h, _)| h.seq);
            g.events.sort_by_key(|(h, _)| h.seq);
            let end = g.ends.last().copied();
            let mut rewards: Vec<Reward> = g
                .rewards
                .iter()
                .chain(end.iter())
                .map(|r| Reward {
                    seq: r.seq,
                    reward: r.reward,
                })
                .collect();
            rewards.sort_by_key(|r| r.seq);
            let cue = g
                .starts
                .first()
                .or(end.as_ref())
                .and_then(|e| (e.cue != u32::MAX).then_some(e.cue));
            let frames: Vec<Frame> = g
                .frames
                .into_iter()
                .map(|(h, values)| {
                    let motor = g.motor.get(&h.seq);
                    Frame {
                        seq: h.seq,
                        stamp_ns: h.stamp_ns,
                        values,
                        behavior: motor.map(|m| m.behavior),
                        feasible: motor.map(|m| m.feasible_mask),
                    }
                })
                .collect();
            let position: BTreeMap<u64, usize> =
                frames.iter().enumerate().map(|(i, f)| (f.seq, i)).collect();
            let events: Vec<EventAt> = g
                .events
                .iter()
                .filter_map(|(h, v)| {
                    Some(EventAt {
                        frame: *position.get(&h.seq)?,
                        category: h.winner as u32,
                        vector: v.clone(),
                    })
                })
                .collect();
            let chosen: BTreeMap<u64, u32> =
                g.actions.iter().map(|(seq, a)| (*seq, a.action)).collect();
            let mut episode = Episode {
                index,
                outcome: end.and_then(|e| e.outcome()),
                reward: rewards.iter().map(|r| r.reward).sum(),
                rewards,
                cue,
                steps: Vec::new(),
                frames,
            };
            episode.steps = build_steps(&episode, &events, &chosen, behaviors);
            episode
        })
        .collect()
}

/// A session file read as far as it is whole.
#[derive(Debug, Clone)]
pub struct SessionData {
    /// Every engram message that decoded, in file order.
    pub messages: Vec<Message>,
    /// Metadata records, by name (`engram`: the session's pipeline, config text, ARAVQ
    /// parameters; `engram.recording`: the recorder's counts).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Topics that have a channel in the file (`/sensors`, …).
    pub topics: Vec<String>,
    /// How reading ended.
    pub ending: Ending,
    /// Messages on engram channels that did not decode.
    pub undecodable: u64,
}

impl SessionData {
    /// The name of the task the session ran: its metadata's `task`, else the recorded config's
    /// top-level `task` key, else the default task (sessions recorded before tasks had names).
    pub fn task_name(&self) -> String {
        task_name_of(&self.metadata)
    }

    /// The task the session ran ([`SessionData::task_name`]), built in.
    pub fn task(&self) -> Result<std::sync::Arc<dyn Task>, ReplayError> {
        Ok(engram_task::resolve(&self.task_name())?)
    }
}

/// The task a session's metadata records ([`SessionData::task_name`]).
pub fn task_name_of(metadata: &BTreeMap<String, BTreeMap<String, String>>) -> String {
    {
        let meta = metadata.get("engram");
        if let Some(t) = meta.and_then(|m| m.get("task")) {
            return t.clone();
        }
        meta.and_then(|m| m.get("config"))
            .and_then(|c| c.parse::<toml::Table>().ok())
            .and_then(|t| t.get("task").and_then(|v| v.as_str()).map(str::to_string))
            .unwrap_or_else(|| engram_task::DEFAULT_TASK.to_string())
    }
}

/// Reads a session file: its messages, metadata and channels (see [`SessionData`]).
pub fn read_session(path: &Path) -> Result<SessionData, ReplayError> {
    let mut reader = SessionReader::open(path)?;
    let mut messages = Vec::new();
    let mut metadata = BTreeMap::new();
    let mut topics = Vec::new();
    let mut undecodable = 0u64;
    for item in reader.by_ref() {
        match item? {
            Item::Message(m) => {
                if let Some(ch) = m.channel.engram {
                    match Message::decode(ch, &m.data) {
                        Ok(msg) => messages.push(msg),
                        Err(_) => undecodable += 1,
                    }
                }
            }
            Item::Channel(c) => {
                if !topics.contains(&c.topic) {
                    topics.push(c.topic.clone());
                }
            }
            Item::Metadata { name, map } => {
                metadata.insert(name, map);
            }
            Item::Header { .. } => {}
        }
    }
    let ending = reader.ending().cloned().unwrap_or(Ending::Complete);
    Ok(SessionData {
        messages,
        metadata,
        topics,
        ending,
        undecodable,
    })
}

/// Decodes every engram message of a session file (as far as it is whole), with how reading
/// ended. Messages that do not decode are counted, not returned.
pub fn read_messages(path: &Path) -> Result<(Vec<Message>, Ending, u64), ReplayError> {
    let s = read_session(path)?;
    Ok((s.messages, s.ending, s.undecodable))
}

/// The episodes of a session file, their steps cut for the task the session names
/// ([`SessionData::task`]). A damaged file gives the episodes of its whole part (the last one
/// incomplete, see [`Episode::is_complete`]) unless `strict`, which refuses it.
pub fn read_episodes(path: &Path, strict: bool) -> Result<Vec<Episode>, ReplayError> {
    let data = read_session(path)?;
    let task = data.task()?;
    let (messages, ending) = (data.messages, data.ending);
    if strict {
        if let Ending::Damaged {
            offset,
            error,
            truncated,
        } = ending
        {
            return Err(ReplayError::Damaged {
                path: path.display().to_string(),
                offset,
                error,
                truncated,
            });
        }
    }
    Ok(episodes_from_messages(&messages, task.behaviors()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(seq: u64, episode: u32, kind: u32, reward: f32) -> Message {
        Message::Episode(EpisodeEvent {
            seq,
            stamp_ns: seq,
            episode,
            kind,
            outcome: if kind == 1 { 1 } else { 0 },
            cue: 1,
            reward,
            frames: 0,
        })
    }

    fn event(seq: u64, winner: i32, is_event: u8) -> Message {
        Message::Events {
            header: EventHeader {
                seq,
                stamp_ns: seq,
                winner,
                is_event,
                len: 1,
                ..Default::default()
            },
            model_vector: vec![winner as f32],
        }
    }

    fn sensors(seq: u64, episode: u32) -> Message {
        Message::Sensors {
            header: SensorHeader {
                seq,
                stamp_ns: seq,
                episode,
                len: 1,
            },
            values: vec![0.5],
        }
    }

    fn motor(seq: u64, behavior: u32) -> Message {
        Message::Motor(MotorCommand {
            seq,
            stamp_ns: seq,
            behavior,
            feasible_mask: 0b011,
            ..Default::default()
        })
    }

    #[test]
    fn a_step_takes_the_mask_at_its_event_and_the_behavior_of_its_last_frame() {
        let msgs = vec![
            ep(0, 0, 0, 0.0),
            event(0, 0, 1),
            motor(0, 0),
            event(1, 0, 0),
            // The stall fallback turned right before the next event: that was done.
            motor(1, 2),
            event(2, 1, 1),
            motor(2, 2),
            event(3, 1, 0),
            motor(3, 2),
            ep(3, 0, 1, 1.0),
        ];
        let mut msgs = msgs;
        for seq in 0..4 {
            msgs.push(sensors(seq, 0));
        }
        let eps = episodes_from_messages(&msgs, &engram_task::corridor::behavior_set());
        assert_eq!(eps.len(), 1);
        let e = &eps[0];
        assert_eq!(e.outcome, Some(Outcome::Correct));
        assert_eq!(e.cue, Some(1));
        assert!(e.has_motor());
        assert_eq!(e.steps.len(), 2);
        assert_eq!(
            e.steps[0].action, 2,
            "the behavior on the step's last frame"
        );
        assert_eq!(e.steps[0].started, 0);
        assert!(e.steps[0].decided);
        assert!(!e.steps[1].decided, "the turn went on from frame 1");
        assert_eq!(e.steps[1].action, 2);
        assert_eq!(e.steps[1].feasible, 0b011);
        assert_eq!(e.steps[1].vector, vec![1.0]);
        assert_eq!((e.steps[0].reward, e.steps[1].reward), (0.0, 1.0));
        assert!(!e.steps[0].terminal && e.steps[1].terminal);
        assert_eq!(e.reward, 1.0);
    }

    #[test]
    fn a_reward_lands_on_the_last_step_at_or_before_its_frame() {
        let mut msgs = vec![ep(0, 0, 0, 0.0)];
        for seq in 0..6 {
            msgs.push(sensors(seq, 0));
            msgs.push(motor(seq, 0));
        }
        msgs.push(event(1, 0, 1));
        msgs.push(event(4, 1, 1));
        msgs.push(ep(2, 0, 2, 0.25)); // a person's reward at frame 2
        msgs.push(ep(5, 0, 1, 1.0));
        let e = &episodes_from_messages(&msgs, &engram_task::corridor::behavior_set())[0];
        assert_eq!(e.steps.len(), 2);
        assert_eq!((e.steps[0].reward, e.steps[1].reward), (0.25, 1.0));
        assert_eq!(e.reward, 1.25);
    }

    #[test]
    fn an_episode_without_end_is_incomplete() {
        let msgs = vec![ep(0, 0, 0, 0.0), event(0, 0, 1)];
        let msgs = [msgs, vec![sensors(0, 0)]].concat();
        let eps = episodes_from_messages(&msgs, &engram_task::corridor::behavior_set());
        assert_eq!(eps.len(), 1);
        assert!(!eps[0].is_complete());
        assert!(!eps[0].has_motor());
        assert!(!eps[0].steps[0].terminal);
    }
}
