//! Sessions → episodes: what the offline trainer learns from.

use std::collections::BTreeMap;
use std::path::Path;

use engram_bus::schema::Message;
use engram_bus::{
    ActionValues, EpisodeEvent, EpisodeKind, EventHeader, MotorCommand, Outcome, SensorHeader,
};
use serde::Serialize;

use crate::reader::{Ending, Item, SessionReader};
use crate::ReplayError;

/// One decision point of an episode: an ARAVQ event and what was done about it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Step {
    /// Frame of the event.
    pub seq: u64,
    /// Its stamp, ns.
    pub stamp_ns: u64,
    /// Observation: the winning model vector's index (−1: none).
    pub winner: i32,
    /// Observation: the winning model vector.
    pub model_vector: Vec<f32>,
    /// Model vectors ARAVQ held at this frame.
    pub model_count: u32,
    /// Behavior executed from this frame (the motor command's `behavior`), if recorded.
    pub action: Option<u32>,
    /// Behaviors feasible at this frame (bit k: behavior k), if recorded.
    pub feasible_mask: Option<u32>,
    /// Behavior the policy chose (before the feasibility fallback), if recorded.
    pub chosen: Option<u32>,
    /// The policy's advantage values, if recorded.
    pub values: Option<Vec<f32>>,
    /// Reward received after this step and up to the next one (the episode's `End` reward lands
    /// on its last step; rewards before the first step are dropped).
    pub reward: f32,
}

/// A raw sensor frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Frame {
    /// Frame number.
    pub seq: u64,
    /// Stamp, ns.
    pub stamp_ns: u64,
    /// Sensor values.
    pub values: Vec<f32>,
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
    /// Whether the cue (lamp) was on, when known.
    pub cue: Option<bool>,
    /// The decision points, in order.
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

/// Builds the episodes from decoded messages (any order; grouped by their `episode` field).
pub fn episodes_from_messages<'a>(messages: impl IntoIterator<Item = &'a Message>) -> Vec<Episode> {
    let mut by_episode: BTreeMap<u32, Gather> = BTreeMap::new();
    for m in messages {
        let g = by_episode.entry(m.episode()).or_default();
        match m {
            Message::Sensors { header, values } => g.frames.push((*header, values.clone())),
            Message::Events {
                header,
                model_vector,
            } => {
                if header.is_event != 0 {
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
            Message::Odometry(_) => {}
        }
    }
    by_episode
        .into_iter()
        .map(|(index, mut g)| {
            g.frames.sort_by_key(|(h, _)| h.seq);
            g.events.sort_by_key(|(h, _)| h.seq);
            let mut steps: Vec<Step> = g
                .events
                .iter()
                .map(|(h, v)| {
                    let motor = g.motor.get(&h.seq);
                    let act = g.actions.get(&h.seq);
                    Step {
                        seq: h.seq,
                        stamp_ns: h.stamp_ns,
                        winner: h.winner,
                        model_vector: v.clone(),
                        model_count: h.model_count,
                        action: motor.map(|m| m.behavior),
                        feasible_mask: motor.map(|m| m.feasible_mask),
                        chosen: act.map(|a| a.action),
                        values: act.map(|a| a.values[..(a.n_actions as usize).min(8)].to_vec()),
                        reward: 0.0,
                    }
                })
                .collect();
            let end = g.ends.last().copied();
            let mut total = 0.0;
            for r in g.rewards.iter().chain(end.iter()) {
                total += r.reward;
                // The last step at or before the reward's frame gets it.
                if let Some(step) = steps.iter_mut().rev().find(|s| s.seq <= r.seq) {
                    step.reward += r.reward;
                }
            }
            let cue = g.starts.first().or(end.as_ref()).and_then(|e| match e.cue {
                0 => Some(false),
                1 => Some(true),
                _ => None,
            });
            Episode {
                index,
                outcome: end.and_then(|e| e.outcome()),
                reward: total,
                cue,
                steps,
                frames: g
                    .frames
                    .into_iter()
                    .map(|(h, values)| Frame {
                        seq: h.seq,
                        stamp_ns: h.stamp_ns,
                        values,
                    })
                    .collect(),
            }
        })
        .collect()
}

/// Decodes every engram message of a session file (as far as it is whole), with how reading
/// ended. Messages that do not decode are counted, not returned.
pub fn read_messages(path: &Path) -> Result<(Vec<Message>, Ending, u64), ReplayError> {
    let mut reader = SessionReader::open(path)?;
    let mut out = Vec::new();
    let mut bad = 0u64;
    for item in reader.by_ref() {
        if let Item::Message(m) = item? {
            if let Some(ch) = m.channel.engram {
                match Message::decode(ch, &m.data) {
                    Ok(msg) => out.push(msg),
                    Err(_) => bad += 1,
                }
            }
        }
    }
    let ending = reader.ending().cloned().unwrap_or(Ending::Complete);
    Ok((out, ending, bad))
}

/// The episodes of a session file. A damaged file gives the episodes of its whole part (the last
/// one incomplete, see [`Episode::is_complete`]) unless `strict`, which refuses it.
pub fn read_episodes(path: &Path, strict: bool) -> Result<Vec<Episode>, ReplayError> {
    let (messages, ending, _) = read_messages(path)?;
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
    Ok(episodes_from_messages(&messages))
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
    fn steps_pair_events_with_the_motor_command_and_reward_lands_on_the_last_step() {
        let msgs = vec![
            ep(0, 0, 0, 0.0),
            event(0, 0, 1),
            motor(0, 0),
            event(1, 0, 0),
            motor(1, 0),
            event(2, 1, 1),
            motor(2, 2),
            event(3, 1, 0),
            motor(3, 2),
            ep(3, 0, 1, 1.0),
        ];
        let eps = episodes_from_messages(&msgs);
        assert_eq!(eps.len(), 1);
        let e = &eps[0];
        assert_eq!(e.outcome, Some(Outcome::Correct));
        assert_eq!(e.cue, Some(true));
        assert_eq!(e.steps.len(), 2);
        assert_eq!(e.steps[0].action, Some(0));
        assert_eq!(e.steps[1].action, Some(2));
        assert_eq!(e.steps[1].feasible_mask, Some(0b011));
        assert_eq!(e.steps[1].model_vector, vec![1.0]);
        assert_eq!((e.steps[0].reward, e.steps[1].reward), (0.0, 1.0));
        assert_eq!(e.reward, 1.0);
    }

    #[test]
    fn an_episode_without_end_is_incomplete() {
        let msgs = vec![ep(0, 0, 0, 0.0), event(0, 0, 1)];
        let eps = episodes_from_messages(&msgs);
        assert_eq!(eps.len(), 1);
        assert!(!eps[0].is_complete());
        assert_eq!(eps[0].steps[0].action, None);
    }
}
