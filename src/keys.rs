//! Keyboard rewards while `engram run` drives a robot in the foreground: the person watching
//! presses `+` (the goal the cue pointed at: `sim.episode.reward_correct`, episode ends
//! correct), `-` (the other goal: `reward_wrong`, wrong) or `0` (no goal: reward 0, aborted),
//! as with `engram reward … --end-episode` from a second terminal.

use std::sync::mpsc::{channel, Receiver};

use anyhow::Result;
use engram_bus::{
    topics, Bus, EpisodeEvent, EpisodeKind, Outcome, Publisher, SensorHeader, SliceSubscriber,
};

use engram_pipeline::PipelineConfig;

/// What a key means: the reward and the outcome, or nothing.
pub fn meaning(key: u8, config: &PipelineConfig) -> Option<(f32, Outcome)> {
    let e = &config.sim.episode;
    match key {
        b'+' => Some((e.reward_correct, Outcome::Correct)),
        b'-' => Some((e.reward_wrong, Outcome::Wrong)),
        b'0' => Some((0.0, Outcome::Aborted)),
        _ => None,
    }
}

/// The terminal in "a key at a time, no echo" mode, restored on drop; keys arrive from a thread.
struct Keys {
    rx: Receiver<u8>,
    saved: libc::termios,
}

impl Keys {
    /// `None` when standard input is not a terminal.
    fn start() -> Option<Keys> {
        // SAFETY: isatty/tcgetattr/tcsetattr on fd 0 with a termios they fill or we filled.
        let saved = unsafe {
            if libc::isatty(0) != 1 {
                return None;
            }
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(0, &mut t) != 0 {
                return None;
            }
            let saved = t;
            // ISIG stays: Ctrl-C still stops the run.
            t.c_lflag &= !(libc::ICANON | libc::ECHO);
            t.c_cc[libc::VMIN] = 1;
            t.c_cc[libc::VTIME] = 0;
            if libc::tcsetattr(0, libc::TCSANOW, &t) != 0 {
                return None;
            }
            saved
        };
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            use std::io::Read;
            let mut b = [0u8; 1];
            while let Ok(1) = std::io::stdin().read(&mut b) {
                if tx.send(b[0]).is_err() {
                    break;
                }
            }
        });
        Some(Keys { rx, saved })
    }
}

impl Drop for Keys {
    fn drop(&mut self) {
        // SAFETY: restores the settings read at start.
        unsafe { libc::tcsetattr(0, libc::TCSANOW, &self.saved) };
    }
}

/// The person at the keyboard: turns keys into `episode` ends at the newest frame.
pub struct Person {
    keys: Keys,
    sensors: SliceSubscriber<SensorHeader>,
    episode: Publisher<EpisodeEvent>,
    newest: Option<SensorHeader>,
    /// (episode, seq of its first frame) of the running episode.
    started: Option<(u32, u64)>,
    config: PipelineConfig,
}

impl Person {
    /// A person at the keyboard of `bus`'s pipeline; `None` when stdin is not a terminal.
    pub fn join(bus: &Bus, config: &PipelineConfig) -> Result<Option<Person>> {
        let Some(keys) = Keys::start() else {
            return Ok(None);
        };
        eprintln!(
            "engram: keys: + correct (reward {}), - wrong (reward {}), 0 no goal (reward 0) — \
             each ends the episode",
            config.sim.episode.reward_correct, config.sim.episode.reward_wrong
        );
        Ok(Some(Person {
            keys,
            sensors: bus
                .slice_topic::<SensorHeader>(topics::SENSORS)?
                .subscriber()?,
            episode: bus.topic::<EpisodeEvent>(topics::EPISODE)?.publisher()?,
            newest: None,
            started: None,
            config: config.clone(),
        }))
    }

    /// Takes an `episode` message the launcher received.
    pub fn saw(&mut self, msg: &EpisodeEvent) {
        match msg.kind() {
            Some(EpisodeKind::Start) => self.started = Some((msg.episode, msg.seq)),
            Some(EpisodeKind::End) => self.started = None,
            _ => {}
        }
    }

    /// Takes the frames and keys that arrived; publishes an end per meaningful key.
    pub fn poll(&mut self) -> Result<()> {
        while let Some(f) = self.sensors.try_recv()? {
            self.newest = Some(*f.header());
        }
        while let Ok(key) = self.keys.rx.try_recv() {
            let (Some((reward, outcome)), Some(frame), Some((episode, first))) =
                (meaning(key, &self.config), self.newest, self.started)
            else {
                continue;
            };
            if frame.episode != episode {
                continue;
            }
            self.episode.send(&EpisodeEvent {
                seq: frame.seq,
                stamp_ns: frame.stamp_ns,
                episode,
                kind: EpisodeKind::End as u32,
                outcome: outcome as u32,
                cue: u32::MAX,
                reward,
                frames: (frame.seq - first + 1) as u32,
            })?;
            self.started = None;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_mean_the_simulators_rewards() {
        let c = PipelineConfig::default();
        assert_eq!(meaning(b'+', &c), Some((1.0, Outcome::Correct)));
        assert_eq!(meaning(b'-', &c), Some((-0.5, Outcome::Wrong)));
        assert_eq!(meaning(b'0', &c), Some((0.0, Outcome::Aborted)));
        assert_eq!(meaning(b'x', &c), None);
    }
}
