//! The hardware source node: a [`Robot`] on the bus, in place of the simulator.
//!
//! Per robot frame it publishes `odometry` and `sensors` (its own session seq, monotonic across
//! reconnects; stamps are the host's monotonic clock since the node started, so they never go
//! back when the robot restarts), then waits for the executor's `motor` answer to that seq — at
//! most `motor_wait` — and sends it to the robot. The robot paces the pipeline: the clock is
//! realtime.
//!
//! **A robot that drives itself** (`robot_drives`: its policy on board, e.g. `engram export
//! --c`): the node publishes the robot's own decision at each frame (the wire's `decision`,
//! right after the frame) on `motor` — the same topic and fields a host-driven session has,
//! so `engram inspect` and `engram train` read it alike — and sends no motor command and no
//! stop: no executor or policy node runs, the host only records and begins episodes. A frame
//! the robot decided nothing at (it waits at a goal: behavior 255) has no `motor` message.
//!
//! Episodes: the first frame begins episode 0. A robot does not know when an episode ends — a
//! person does: an `End` on `episode` (from `engram reward --end-episode`) ends it; the node
//! then tells the robot (`episode` wire message: the robot was put back at the start, sent again
//! until the robot's `episode_ack`) and the first frame after the acknowledgement begins the
//! next episode: frames before it are the episode before's, counted (`before_ack`) and never
//! published. After the configured episodes the node stops the motors
//! and exits. Link losses, reconnects and every skipped frame are counted into the report.
//!
//! Frames a robot cannot mean are not passed on as they are:
//! - **rate** ([`crate::rate`]): frames faster than the hello's `rate_hz` are counted
//!   (`fast_frames`), warned about once, and dropped unless `fast_frames = pass`; late frames
//!   and gaps of silence are counted (`late_frames`, `gaps`, `longest_gap_ms`);
//! - **values** ([`engram_bus::guard`], in [`SourcePorts::send_sensors`]): NaN, ±inf and values
//!   beyond the announced `[min, max]` by more than 10 % hold the channel's last good value,
//!   counted per channel (`faults.<sensor>.<kind>`, `held_frames`, `held_values`).

use std::time::{Duration, Instant};

use engram_bus::source::{SourcePorts, SourceSpec};
use engram_bus::{
    shutdown, topics, Bus, BusError, EpisodeEvent, EpisodeKind, MotorCommand, NodeReport, Odometry,
    Outcome, SensorHeader,
};

use crate::link::Endpoint;
use crate::protocol::{Hello, Message};
use crate::rate::{FastFrames, RateWatch, Verdict};
use crate::robot::{LinkEvent, Robot, RobotOptions};
use crate::SerialError;

/// How the hardware source runs.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceOptions {
    /// Where the robot is.
    pub endpoint: Endpoint,
    /// Connect, hello and reconnect timing.
    pub robot: RobotOptions,
    /// The layout the pipeline was started with (`engram run` asks the robot first); `None`:
    /// the first hello's.
    pub layout: Option<Hello>,
    /// Episodes to run, then exit; `None` runs until shutdown.
    pub episodes: Option<u32>,
    /// Subscribers per topic to wait for before the first frame.
    pub wait_for: Vec<(String, usize)>,
    /// Longest wait for those subscribers.
    pub peer_timeout: Duration,
    /// Longest wait for the executor's answer to a frame before reading the next.
    pub motor_wait: Duration,
    /// The first episode's number and the first frame's seq: where a run resumes (`engram run`
    /// after a rejoin or a peer's handover); (0, 0) for a fresh one. A first episode > 0 is
    /// sent to the robot (and acknowledged) before the first frame is taken.
    pub resume: (u32, u64),
    /// Frames faster than the announced rate: dropped (default) or passed on; counted either
    /// way ([`crate::rate`]).
    pub fast_frames: FastFrames,
    /// The robot drives itself: publish its decisions on `motor`, send it no motor command
    /// and no stop (module docs). Default false.
    pub robot_drives: bool,
}

/// The topics the robot source subscribes to: the executor's wheel commands and episode
/// ends and rewards given by a person (`engram reward`).
pub const SUBSCRIBES: &[engram_bus::schema::Channel] = &[
    engram_bus::schema::Channel::Motor,
    engram_bus::schema::Channel::Episode,
];

/// Runs the robot source on `bus` until its episodes are done or shutdown is requested.
pub fn run(bus: &Bus, options: &SourceOptions) -> Result<NodeReport, SerialError> {
    let mut robot = Robot::new(
        options.endpoint.clone(),
        options.robot.clone(),
        options.layout.clone(),
    );
    if options.robot_drives {
        robot.drives_itself();
    }
    // Before the first open, for the node's life: no other pipeline takes the robot, not even
    // while this one reconnects.
    robot.claim(&format!("pipeline {}", bus.pipeline()))?;
    // The publisher's slice length: the expected layout's, else the largest a robot can have.
    let dim = options
        .layout
        .as_ref()
        .map_or(crate::MAX_SENSORS, |h| h.len());
    let spec = SourceSpec {
        dim,
        // A robot does not know its true pose.
        true_pose: false,
        // A person's ends and rewards (`engram reward`).
        episode_in: true,
        // Realtime: the robot paces the pipeline; the recorder never gates it.
        recorder_gate: false,
    };
    let mut ports = SourcePorts::open(bus, &spec)?;
    // A self-driving robot's decisions, where a host-driven pipeline's executor publishes.
    let decisions = if options.robot_drives {
        Some(bus.topic::<MotorCommand>(topics::MOTOR)?.publisher()?)
    } else {
        None
    };
    let (mut decided, mut no_decision, mut idle) = (0u64, 0u64, 0u64);
    let episode_in = ports.episode_in.take().expect("opened with episode_in");
    ports.wait_for_peers(&options.wait_for, options.peer_timeout)?;
    // The values' check needs the announced ranges, the rate's the announced rate: from the
    // layout the pipeline was started with, else the first hello.
    let mut names: Vec<String> = Vec::new();
    if let Some(h) = &options.layout {
        ports.set_ranges(h.ranges());
        names = h.sensors.iter().map(|s| s.name.clone()).collect();
    }
    let mut rate = RateWatch::new(
        options.layout.as_ref().map_or(0.0, |h| h.rate_hz),
        options.fast_frames,
    );

    let mut report = NodeReport::new("robot");
    let t0 = Instant::now();
    let mut seq: u64 = options.resume.1;
    let mut book = Episodes::new(options.episodes);
    book.episode = options.resume.0;
    if book.episode > 0 {
        robot.begin_episode(book.episode);
    }
    let mut unanswered = 0u64;
    // Frames already read when an end came: the episode before's (with `before_ack`).
    let mut stale = 0u64;
    // A frame read while the last episode's end came: never published.
    let mut after_end = 0u64;
    // Ends and rewards from a person (or anyone) on `episode`; false once the episodes are done.
    let take_episode_messages =
        |book: &mut Episodes, robot: &mut Robot| -> Result<bool, SerialError> {
            while let Some(e) = episode_in.try_recv()? {
                if let Some(next) = book.take(&e) {
                    // The person carried the robot back to the start; the robot acknowledges.
                    robot.begin_episode(next);
                }
            }
            Ok(!book.done())
        };
    'run: while !shutdown::requested() {
        if !take_episode_messages(&mut book, &mut robot)? {
            break;
        }
        let frame = robot.next_frame(Duration::from_millis(100));
        for ev in robot.take_events() {
            if let LinkEvent::Connected(h) = &ev {
                // A new connection: the rate check starts afresh at the rate it announces.
                rate.set_rate(h.rate_hz);
                if names.is_empty() {
                    if let Some(layout) = robot.layout() {
                        ports.set_ranges(layout.ranges());
                        names = layout.sensors.iter().map(|s| s.name.clone()).collect();
                    }
                }
            }
            say(&robot, &ev);
        }
        let Some(frame) = frame else { continue };
        let verdict = rate.frame(Instant::now());
        if rate.take_warning() {
            let what = match rate.mode() {
                FastFrames::Drop => "frames beyond it are dropped",
                FastFrames::Pass => "they are passed on (fast_frames = \"pass\")",
            };
            tracing::warn!(
                "robot on {}: frames come faster than its announced {:.3} Hz; {what} and \
                 counted as fast_frames in the report",
                robot.endpoint(),
                1.0 / rate.period().as_secs_f64()
            );
        }
        if verdict == Verdict::Drop {
            continue;
        }
        // Again: an end that came while the frame was awaited must not get another frame.
        if !take_episode_messages(&mut book, &mut robot)? {
            after_end += 1;
            break;
        }
        if robot.resetting() {
            // Sent before the reset it just asked for: never the new episode's. Answered with
            // the motors off (a robot that waits for each answer goes on at once).
            stale += 1;
            if !options.robot_drives {
                robot.command(crate::protocol::MotorCommand::off(frame.seq));
            }
            continue;
        }
        let episode = book.episode;
        let stamp_ns = t0.elapsed().as_nanos() as u64;
        if !book.in_episode {
            let start = EpisodeEvent {
                seq,
                stamp_ns,
                episode,
                kind: EpisodeKind::Start as u32,
                outcome: Outcome::None as u32,
                // The robot's cue is not known to the host.
                cue: u32::MAX,
                reward: 0.0,
                frames: 0,
            };
            ports.episodes.send(&start)?;
            report.count(topics::EPISODE, &start, &[]);
            book.in_episode = true;
        }
        let o = frame.odometry;
        let odo = Odometry {
            seq,
            stamp_ns,
            episode,
            _reserved: 0,
            x: o.x as f64,
            y: o.y as f64,
            theta: o.theta as f64,
            v: o.v as f64,
            omega: o.omega as f64,
        };
        ports.odometry.send(&odo)?;
        report.count(topics::ODOMETRY, &odo, &[]);
        let header = SensorHeader {
            seq,
            stamp_ns,
            episode,
            len: frame.values.len() as u32,
        };
        let values = ports.send_sensors(&header, &frame.values)?;
        report.count(topics::SENSORS, &header, values);

        if let Some(publisher) = &decisions {
            // The robot's own decision at this frame, right behind it on the link.
            match robot.decision_for(frame.seq, options.motor_wait) {
                Some(d) if d.behavior == crate::protocol::MotorCommand::NO_BEHAVIOR => idle += 1,
                Some(d) => {
                    let m = MotorCommand {
                        seq,
                        stamp_ns,
                        episode,
                        behavior: d.behavior as u32,
                        feasible_mask: d.feasible,
                        decision: d.decision as u32,
                        left: d.left,
                        right: d.right,
                    };
                    publisher.send(&m)?;
                    report.count(topics::MOTOR, &m, &[]);
                    decided += 1;
                }
                None => no_decision += 1,
            }
            seq += 1;
            continue;
        }

        // The executor's answer to this frame, as soon as it comes.
        match ports.await_motor(seq, options.motor_wait) {
            Ok(m) => {
                robot.command(crate::protocol::MotorCommand {
                    seq: frame.seq,
                    behavior: m.behavior.min(255) as u8,
                    left: m.left,
                    right: m.right,
                });
            }
            Err(BusError::Timeout { .. }) => unanswered += 1,
            Err(BusError::Shutdown) => break 'run,
            Err(e) => return Err(e.into()),
        }
        seq += 1;
    }
    if !options.robot_drives {
        robot.send(&Message::Stop);
    }
    let (link, decode) = robot.counters();
    report.rejected = decode.skipped() + link.layout_mismatch;
    for (k, v) in [
        ("episodes", book.ended as u64),
        ("frames", link.frames),
        ("unanswered", unanswered),
        ("rewards", book.rewards),
        ("connects", link.connects),
        ("disconnects", link.disconnects),
        ("failed_attempts", link.failed_attempts),
        ("layout_changes", link.layout_changes),
        ("layout_mismatch", link.layout_mismatch),
        ("before_hello", link.before_hello),
        ("before_ack", link.before_ack + stale),
        ("after_end", after_end),
        ("acks", link.acks),
        ("decisions", decided),
        ("no_decision", no_decision),
        ("idle_frames", idle),
        ("decisions_skipped", link.decisions_skipped),
        ("garbage_bytes", decode.garbage_bytes),
        ("bad_crc", decode.bad_crc),
        ("bad_cobs", decode.bad_cobs),
        ("short", decode.short),
        ("wrong_version", decode.wrong_version),
        ("unknown_type", decode.unknown_type),
        ("invalid", decode.invalid),
        ("oversized", decode.oversized),
    ] {
        report.note(k, v);
    }
    let r = rate.counters();
    for (k, v) in [
        ("fast_frames", r.fast_frames),
        ("dropped_fast", r.dropped_fast),
        ("late_frames", r.late_frames),
        ("gaps", r.gaps),
        ("longest_gap_ms", r.longest_gap_ms),
    ] {
        report.note(k, v);
    }
    ports.guard().note(&mut report, &names);
    Ok(report)
}

/// The episode bookkeeping of a robot source: a person's `End` for the running episode ends
/// it, the next frame begins the next one.
#[derive(Debug, Clone, PartialEq)]
struct Episodes {
    limit: Option<u32>,
    /// The running episode, or the next to begin.
    episode: u32,
    in_episode: bool,
    ended: u32,
    rewards: u64,
}

impl Episodes {
    fn new(limit: Option<u32>) -> Self {
        Self {
            limit,
            episode: 0,
            in_episode: false,
            ended: 0,
            rewards: 0,
        }
    }

    /// Takes an `episode` message; gives the episode that begins next when it ended the
    /// running one (and more are to run).
    fn take(&mut self, e: &EpisodeEvent) -> Option<u32> {
        match e.kind() {
            Some(EpisodeKind::End) if self.in_episode && e.episode == self.episode => {
                self.in_episode = false;
                self.ended += 1;
                if self.done() {
                    return None;
                }
                self.episode += 1;
                Some(self.episode)
            }
            Some(EpisodeKind::Reward) if e.episode == self.episode => {
                self.rewards += 1;
                None
            }
            // Our own Start, an end of an episode already over, a stranger's message.
            _ => None,
        }
    }

    fn done(&self) -> bool {
        self.limit.is_some_and(|n| self.ended >= n)
    }
}

fn say(robot: &Robot, ev: &LinkEvent) {
    let at = robot.endpoint();
    match ev {
        LinkEvent::Connected(h) => eprintln!(
            "engram: robot on {at}: connected, {} sensors at {} Hz",
            h.len(),
            h.rate_hz
        ),
        LinkEvent::Lost(why) => eprintln!("engram: robot on {at}: link lost ({why}); reconnecting"),
        LinkEvent::RetryIn(why, wait) => eprintln!(
            "engram: robot on {at}: {why}; next attempt in {} ms",
            wait.as_millis()
        ),
        LinkEvent::LayoutChanged(why) => {
            eprintln!(
                "engram: {why}; its frames are skipped until it announces the pipeline's layout"
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(kind: EpisodeKind, episode: u32) -> EpisodeEvent {
        EpisodeEvent {
            episode,
            kind: kind as u32,
            ..Default::default()
        }
    }

    #[test]
    fn only_an_end_of_the_running_episode_ends_it() {
        let mut b = Episodes::new(Some(2));
        b.in_episode = true;
        assert_eq!(b.take(&msg(EpisodeKind::Start, 0)), None);
        assert_eq!(b.take(&msg(EpisodeKind::End, 5)), None, "not ours");
        assert_eq!(b.take(&msg(EpisodeKind::Reward, 0)), None);
        assert_eq!(b.rewards, 1);
        assert_eq!(b.take(&msg(EpisodeKind::End, 0)), Some(1));
        assert!(!b.in_episode && !b.done());
        assert_eq!(
            b.take(&msg(EpisodeKind::End, 1)),
            None,
            "not begun yet: a double end"
        );
        b.in_episode = true;
        assert_eq!(b.take(&msg(EpisodeKind::End, 1)), None, "the last");
        assert!(b.done());
        assert_eq!(b.ended, 2);
    }
}
