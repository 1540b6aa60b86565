//! The robot emulator: the built-in T-maze [`World`] behind the wire protocol, served on a
//! pseudo-terminal ([`Pty`]) or a TCP port, so the hardware path runs end to end without a
//! robot. [`EmulatedRobot`] is the robot's logic without any I/O (tested in-process);
//! [`serve`] puts it on a link.
//!
//! It behaves as the paper's robot with its experimenter *not* automated:
//! - it streams a sensor frame every `1 / sim.rate_hz` s of robot time (robot time runs
//!   `speed` times faster than the wall clock; stamps are robot time) once a host connected;
//! - **watchdog**: when no motor command came for `watchdog` (wall time, default 500 ms), the
//!   motors stop until the next command — the same rule as the C reference;
//! - when the robot reaches a goal (or the world's timeout), it stops there and prints one line
//!   on its output, `goal episode=E outcome=correct|wrong|timeout reward=R frames=F` — what a
//!   person watching would see. It never ends an episode by itself: the episode ends when the
//!   host sends an `episode` message (after `engram reward … --end-episode`), which stands for
//!   the person carrying the robot back to the start; the robot answers `episode_ack`, after
//!   which every frame is the new episode's (a repeated request is acknowledged again).
//!
//! [`run_onboard`] is the other way to run it: the policy on the robot ([`OnboardPolicy`], e.g.
//! a policy exported to C) and no host at all. [`serve_onboard`] puts that robot on a link: it
//! drives itself with its policy, and a host that connects only records (every frame is
//! followed by the robot's `decision`) and begins episodes; the host's motor commands and
//! stops are ignored (counted), and a host that goes away does not stop it.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use engram_sim::{EpisodeEnd, SimConfig, World, SENSOR_NAMES};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::decoder::DecodeCounters;
use crate::protocol::{Hello, Message, SensorFrame, SensorSpec, WireOdometry};
use crate::SerialError;

mod faults;
pub mod hostile;
mod onboard;
mod serve;

pub use faults::fault_burst;
pub use hostile::{Hostile, HostileReport};
pub use onboard::{run_onboard, OnboardPolicy, OnboardReport, OnboardStep};
pub use serve::{serve, serve_onboard, Serve};

/// The emulated robot's sensor layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IrLayout {
    /// The simulator's: 4 side IR (left front, left rear, right front, right rear) + light.
    Four,
    /// The four side IR, 4 more IR beams of the same model (front-left and front-right at 45°,
    /// front, rear), then the light: 8 IR + light = 9 values, the light last (channel 8), as on
    /// a robot whose layout is not the simulator's. The four extra beams are ray-cast in the
    /// same maze with the same distance response and Gaussian noise (no spikes or bursts).
    Eight,
}

impl IrLayout {
    /// The layout with `n` IR sensors (4 or 8).
    pub fn with_ir_sensors(n: usize) -> Result<Self, SerialError> {
        match n {
            4 => Ok(Self::Four),
            8 => Ok(Self::Eight),
            _ => Err(SerialError::InvalidConfig {
                key: "--ir-sensors".into(),
                reason: format!("the emulator has layouts of 4 or 8 IR sensors, got {n}"),
            }),
        }
    }

    /// The layout whose frames hold `n` sensor values (5 or 9: the IR sensors and the light),
    /// e.g. a policy's input width; `what` names where `n` came from in the error.
    pub fn with_sensor_values(n: usize, what: &str) -> Result<Self, SerialError> {
        match n {
            5 => Ok(Self::Four),
            9 => Ok(Self::Eight),
            _ => Err(SerialError::InvalidConfig {
                key: what.into(),
                reason: format!(
                    "the emulator's layouts send 5 or 9 sensor values (4 or 8 IR and the \
                     light), got {n}"
                ),
            }),
        }
    }

    /// Its IR sensors.
    pub fn ir_sensors(self) -> usize {
        match self {
            Self::Four => 4,
            Self::Eight => 8,
        }
    }
}

/// Extra beams of [`IrLayout::Eight`]: name, angle from forward (rad, + left).
const EXTRA_BEAMS: [(&str, f64); 4] = [
    ("ir_front_left", std::f64::consts::FRAC_PI_4),
    ("ir_front_right", -std::f64::consts::FRAC_PI_4),
    ("ir_front", 0.0),
    ("ir_rear", std::f64::consts::PI),
];

/// How the emulated robot behaves.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatorOptions {
    /// Motors stop when no command came for this long (wall time). Default 500 ms.
    pub watchdog: Duration,
    /// The sensor layout it announces. Default [`IrLayout::Four`].
    pub layout: IrLayout,
    /// Seed of the world's randomness. Default 1.
    pub seed: u64,
    /// Robot time per wall time (1 = real time). Default 1.
    pub speed: f64,
    /// Robot time waits for the host: the next frame goes out as soon as the motor command for
    /// the last one came back (or the watchdog expired), so the world moves exactly one frame
    /// per command, as fast as the host answers. At a goal, and before a host connects, frames
    /// are paced by `speed`. For tests and evaluations at machine speed; a real robot does not
    /// wait. Default false.
    pub lockstep: bool,
    /// For testing a host: after every this many frames, send one of each fault — line
    /// noise, a frame with a bad CRC, a short frame, a frame of a later protocol version and a frame
    /// with another sensor count ([`fault_burst`]). Default: never.
    pub faults_every: Option<u32>,
    /// For testing a host: on each episode reset, first send this many frames of the episode
    /// before (as a robot whose frames were already on their way), then the acknowledgement.
    /// Default 0.
    pub stale_frames: u32,
    /// For testing a host: the hostile cycle of [`hostile`] — frames of NaN, ±inf and
    /// out-of-range values, a burst at thousands of times the announced rate, a silence —
    /// over and over. Realtime only (not with `lockstep`). Default false.
    pub hostile: bool,
    /// With `hostile`: this many cycles, then only frames as sensed. Default: without end.
    pub hostile_cycles: Option<u64>,
}

impl Default for EmulatorOptions {
    fn default() -> Self {
        Self {
            watchdog: Duration::from_millis(500),
            layout: IrLayout::Four,
            seed: 1,
            speed: 1.0,
            lockstep: false,
            faults_every: None,
            stale_frames: 0,
            hostile: false,
            hostile_cycles: None,
        }
    }
}

/// A goal (or timeout) reached: what the person sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalReached {
    /// Episode.
    pub episode: u32,
    /// correct, wrong or timeout.
    pub outcome: EpisodeEnd,
    /// The reward the simulator would give.
    pub reward: f32,
    /// Frames in the episode.
    pub frames: u32,
}

/// The outcomes' names on a goal line.
const OUTCOME_NAMES: [(EpisodeEnd, &str); 3] = [
    (EpisodeEnd::Correct, "correct"),
    (EpisodeEnd::Wrong, "wrong"),
    (EpisodeEnd::Timeout, "timeout"),
];

impl GoalReached {
    /// The goal a line of the emulator's output tells of (what [`Display`](std::fmt::Display)
    /// writes: `goal episode=E outcome=O reward=R frames=F`); `None` for any other line, or a
    /// goal line with a field missing, unparsable or not finite.
    pub fn parse_line(line: &str) -> Option<Self> {
        let rest = line.trim().strip_prefix("goal ")?;
        let (mut episode, mut outcome, mut reward, mut frames) = (None, None, None, None);
        for field in rest.split_whitespace() {
            match field.split_once('=')? {
                ("episode", v) => episode = v.parse().ok(),
                ("outcome", v) => {
                    outcome = OUTCOME_NAMES.iter().find(|(_, n)| *n == v).map(|(o, _)| *o)
                }
                ("reward", v) => reward = v.parse::<f32>().ok().filter(|r| r.is_finite()),
                ("frames", v) => frames = v.parse().ok(),
                _ => {}
            }
        }
        Some(Self {
            episode: episode?,
            outcome: outcome?,
            reward: reward?,
            frames: frames?,
        })
    }

    /// The outcome's name on a goal line: correct, wrong or timeout.
    pub fn outcome_name(&self) -> &'static str {
        OUTCOME_NAMES
            .iter()
            .find(|(o, _)| *o == self.outcome)
            .map_or("timeout", |(_, n)| n)
    }
}

impl std::fmt::Display for GoalReached {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let o = self.outcome_name();
        write!(
            f,
            "goal episode={} outcome={o} reward={} frames={}",
            self.episode, self.reward, self.frames
        )
    }
}

/// What the emulator did, printed as JSON when it stops.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EmulatorReport {
    /// Frames sent.
    pub frames_sent: u64,
    /// Frames dropped because nobody read the link (its buffer was full).
    pub frames_dropped: u64,
    /// Motor commands taken.
    pub commands: u64,
    /// Times the watchdog stopped the motors.
    pub watchdog_stops: u64,
    /// Hosts that connected (connect messages).
    pub connects: u64,
    /// Episodes begun by the host.
    pub episodes_begun: u64,
    /// Goals (or timeouts) reached.
    pub goals: u64,
    /// What the decoder skipped.
    pub decode: DecodeCounters,
    /// Frame sent → its motor command back, wall µs: median.
    pub latency_median_us: Option<f64>,
    /// … and 99th percentile.
    pub latency_p99_us: Option<f64>,
    /// Frames whose command came back.
    pub latency_samples: usize,
    /// Frames its own policy stepped (a robot that drives itself, [`serve_onboard`]).
    pub onboard_steps: u64,
    /// Onboard policy resets (`engram_policy_reset()`): one per episode begun, and the first.
    pub policy_resets: u64,
    /// Motor commands and stops from a host that a self-driving robot ignored.
    pub ignored_commands: u64,
    /// What the hostile cycle sent ([`EmulatorOptions::hostile`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hostile: Option<HostileReport>,
}

/// The robot's logic, without I/O: messages and clock ticks in, messages out.
#[derive(Debug)]
pub struct EmulatedRobot {
    world: World,
    options: EmulatorOptions,
    rng: ChaCha8Rng,
    seq: u32,
    speeds: (f32, f32),
    last_command: Option<Instant>,
    stopped_by_watchdog: bool,
    /// At a goal, waiting for the host to begin the next episode.
    waiting: bool,
    started: bool,
    sent_at: VecDeque<(u32, Instant)>,
    /// The last frame sent whose motor command has not come back.
    unanswered: Option<u32>,
    latencies: Vec<f64>,
    report: EmulatorReport,
    /// The episode of the last reset the host asked for (a repeat is acknowledged again, the
    /// robot not moved).
    reset_to: Option<u32>,
    /// It drives itself ([`EmulatedRobot::drive`]): a host's motor commands and stops are
    /// ignored, and only its own policy feeds the watchdog.
    self_driving: bool,
}

impl EmulatedRobot {
    /// A robot in `config`'s maze, in episode 0 at the start.
    pub fn new(config: SimConfig, options: EmulatorOptions) -> Self {
        let mut world = World::new(config, options.seed);
        world.begin_episode(0);
        Self {
            world,
            rng: ChaCha8Rng::seed_from_u64(options.seed ^ 0x8_1e5),
            options,
            seq: 0,
            speeds: (0.0, 0.0),
            last_command: None,
            stopped_by_watchdog: false,
            waiting: false,
            started: false,
            sent_at: VecDeque::new(),
            unanswered: None,
            latencies: Vec::new(),
            report: EmulatorReport::default(),
            reset_to: None,
            self_driving: false,
        }
    }

    /// The robot drives itself from now on: motor commands and stops from a host are ignored
    /// (counted as `ignored_commands`), its own policy's steps ([`EmulatedRobot::drive`]) set
    /// the wheels and feed the watchdog.
    pub fn self_driving(mut self) -> Self {
        self.self_driving = true;
        self
    }

    /// Its own policy's step at wall time `now`: the wheel speeds until the next frame. The
    /// watchdog's rule holds as for a host's command: no step for the watchdog period (a
    /// stalled policy) stops the motors.
    pub fn drive(&mut self, step: &OnboardStep, now: Instant) {
        self.report.onboard_steps += 1;
        self.speeds = (step.left, step.right);
        self.last_command = Some(now);
        self.stopped_by_watchdog = false;
    }

    /// The announcement.
    pub fn hello(&self) -> Hello {
        let s = |name: &str| SensorSpec {
            name: name.to_string(),
            min: 0.0,
            max: 1.0,
        };
        let mut sensors: Vec<SensorSpec> = SENSOR_NAMES.iter().map(|n| s(n)).collect();
        if self.options.layout == IrLayout::Eight {
            let light = sensors.pop().expect("the simulator's light");
            sensors.extend(EXTRA_BEAMS.iter().map(|(n, _)| s(n)));
            sensors.push(light);
        }
        Hello {
            rate_hz: self.world.config().rate_hz as f32,
            sensors,
        }
    }

    /// The robot-time period between frames.
    pub fn frame_period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / self.world.config().rate_hz)
    }

    /// Wall time between frames.
    pub fn wall_period(&self) -> Duration {
        self.frame_period().div_f64(self.options.speed)
    }

    /// A host connected (sent a connect) at least once: frames flow.
    pub fn streaming(&self) -> bool {
        self.started
    }

    /// At a goal, waiting for the host to begin the next episode.
    pub fn at_goal(&self) -> bool {
        self.waiting
    }

    /// The motor command for the last frame sent came back (or no frame is out).
    pub fn answered(&self) -> bool {
        self.unanswered.is_none()
    }

    /// The wheel speeds in force.
    pub fn speeds(&self) -> (f32, f32) {
        self.speeds
    }

    /// Takes one message from the host at wall time `now`; returns the answers.
    pub fn handle(&mut self, msg: Message, now: Instant) -> Vec<Message> {
        match msg {
            Message::Connect => {
                self.started = true;
                self.report.connects += 1;
                if self.self_driving {
                    // It outlives its hosts: a host that connects (a new run begins at its
                    // episode 0) gets its next request taken as a new episode, not a repeat.
                    // A host that only reconnected and asks again resets it once more, from
                    // the start: the frames before the ack are not counted either way.
                    self.reset_to = None;
                }
                return vec![Message::Hello(self.hello())];
            }
            Message::Motor(_) | Message::Stop if self.self_driving => {
                self.report.ignored_commands += 1;
            }
            Message::Motor(m) => {
                self.report.commands += 1;
                self.speeds = (m.left, m.right);
                self.last_command = Some(now);
                self.stopped_by_watchdog = false;
                if self
                    .unanswered
                    .is_some_and(|s| m.seq.wrapping_sub(s) < u32::MAX / 2)
                {
                    self.unanswered = None;
                }
                if let Some(i) = self.sent_at.iter().position(|(s, _)| *s == m.seq) {
                    let (_, t) = self.sent_at.remove(i).expect("found");
                    self.latencies
                        .push(now.duration_since(t).as_secs_f64() * 1e6);
                }
            }
            Message::Stop => self.speeds = (0.0, 0.0),
            // The host sends it again until acknowledged: a repeat only gets the ack again.
            Message::Episode { episode } if self.reset_to == Some(episode) => {
                return vec![Message::EpisodeAck { episode }];
            }
            Message::Episode { episode } => {
                let mut out = Vec::new();
                for _ in 0..self.options.stale_frames {
                    let (frame, _) = self.tick(now);
                    out.push(Message::Sensors(frame));
                }
                self.world.begin_episode(episode);
                self.waiting = false;
                self.speeds = (0.0, 0.0);
                self.report.episodes_begun += 1;
                self.reset_to = Some(episode);
                // Every frame after this one is the new episode's.
                out.push(Message::EpisodeAck { episode });
                return out;
            }
            // A robot ignores what only robots send.
            Message::Hello(_)
            | Message::Sensors(_)
            | Message::EpisodeAck { .. }
            | Message::Decision(_) => {}
        }
        Vec::new()
    }

    /// Applies the watchdog at wall time `now`: motors off when the last command is too old.
    pub fn watchdog(&mut self, now: Instant) {
        let stale = self
            .last_command
            .is_some_and(|t| now.duration_since(t) > self.options.watchdog);
        if stale && !self.stopped_by_watchdog {
            self.speeds = (0.0, 0.0);
            self.stopped_by_watchdog = true;
            self.report.watchdog_stops += 1;
        }
    }

    /// One frame at wall time `now`: moves the world one frame with the speeds in force
    /// (unless it waits at a goal), then senses. Gives the frame, and the goal when this step
    /// reached one.
    pub fn tick(&mut self, now: Instant) -> (SensorFrame, Option<GoalReached>) {
        self.watchdog(now);
        let mut goal = None;
        if !self.waiting && self.seq > 0 {
            let step = self.world.step(self.speeds.0 as f64, self.speeds.1 as f64);
            if let Some((outcome, reward)) = step.end {
                self.waiting = true;
                self.speeds = (0.0, 0.0);
                self.report.goals += 1;
                goal = Some(GoalReached {
                    episode: self.world.episode(),
                    outcome,
                    reward,
                    frames: self.world.frames_in_episode(),
                });
            }
        }
        let mut five = [0.0f32; engram_sim::SENSOR_LEN];
        self.world.sense(&mut five);
        let mut values = five.to_vec();
        if self.options.layout == IrLayout::Eight {
            let light = values.pop().expect("the simulator's light");
            let p = self.world.pose();
            let s = self.world.config().sensors.clone();
            for (_, angle) in EXTRA_BEAMS {
                let a = p.theta + angle;
                let d = self.world.ray_distance_from((p.x, p.y), (a.cos(), a.sin()));
                let d =
                    (d - self.world.config().robot.radius).clamp(s.ir_min_range, s.ir_max_range);
                let clean = (1.0 / d - 1.0 / s.ir_max_range)
                    / (1.0 / s.ir_min_range - 1.0 / s.ir_max_range);
                let noise = s.ir_noise * gaussian(&mut self.rng);
                values.push((clean + noise).clamp(0.0, 1.0) as f32);
            }
            values.push(light);
        }
        let o = self.world.odometry();
        let frame = SensorFrame {
            seq: self.seq,
            stamp_us: self.seq as u64 * self.frame_period().as_micros() as u64,
            values,
            odometry: WireOdometry {
                x: o.x as f32,
                y: o.y as f32,
                theta: o.theta as f32,
                v: o.v as f32,
                omega: o.omega as f32,
            },
        };
        self.seq = self.seq.wrapping_add(1);
        (frame, goal)
    }

    /// Notes that frame `seq` went out at `now` (to time its command's return).
    pub fn sent(&mut self, seq: u32, now: Instant) {
        self.report.frames_sent += 1;
        self.unanswered = Some(seq);
        self.sent_at.push_back((seq, now));
        if self.sent_at.len() > 64 {
            self.sent_at.pop_front();
        }
    }

    /// The report so far, with the latency figures.
    pub fn report(&self, decode: DecodeCounters) -> EmulatorReport {
        let mut r = self.report.clone();
        r.decode = decode;
        let mut l = self.latencies.clone();
        l.sort_by(|a, b| a.total_cmp(b));
        r.latency_samples = l.len();
        if !l.is_empty() {
            r.latency_median_us = Some(l[l.len() / 2]);
            r.latency_p99_us = Some(l[((l.len() as f64 * 0.99) as usize).min(l.len() - 1)]);
        }
        r
    }
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-12);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::MotorCommand;

    fn fast() -> SimConfig {
        let mut c = SimConfig::default();
        c.episode.timeout_frames = 20;
        c
    }

    #[test]
    fn a_connect_is_answered_with_the_layout_and_frames_follow() {
        let mut r = EmulatedRobot::new(fast(), EmulatorOptions::default());
        assert!(!r.streaming());
        let a = r.handle(Message::Connect, Instant::now());
        let Message::Hello(h) = &a[0] else {
            panic!("{a:?}")
        };
        assert_eq!(h.len(), 5);
        assert_eq!(h.sensors[4].name, "light");
        assert!(r.streaming());
        let (f, _) = r.tick(Instant::now());
        assert_eq!((f.seq, f.values.len()), (0, 5));
    }

    #[test]
    fn a_goal_line_reads_back_what_it_wrote_and_nothing_else() {
        for outcome in [EpisodeEnd::Correct, EpisodeEnd::Wrong, EpisodeEnd::Timeout] {
            let g = GoalReached {
                episode: 3,
                outcome,
                reward: -0.5,
                frames: 120,
            };
            assert_eq!(GoalReached::parse_line(&g.to_string()), Some(g));
        }
        for line in [
            "serving on /tmp/p -> /dev/pts/3",
            "goal episode=x outcome=correct reward=1 frames=3",
            "goal episode=1 outcome=correct reward=NaN frames=3",
            "goal episode=1 outcome=lost reward=1 frames=3",
            "goal episode=1 outcome=correct reward=1",
        ] {
            assert_eq!(GoalReached::parse_line(line), None, "{line}");
        }
    }

    #[test]
    fn eight_ir_sensors_announce_and_send_nine_values() {
        let o = EmulatorOptions {
            layout: IrLayout::Eight,
            ..Default::default()
        };
        let mut r = EmulatedRobot::new(fast(), o);
        let h = r.hello();
        assert_eq!(h.len(), 9);
        let names: Vec<&str> = h.sensors.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names[..4], SENSOR_NAMES[..4]);
        assert_eq!(names[8], "light", "the light last: {names:?}");
        let (f, _) = r.tick(Instant::now());
        assert_eq!(f.values.len(), 9);
        // At the start, in the stem facing up: the rear beam sees the start wall close by.
        assert!(
            f.values[7] > f.values[6],
            "rear {} front {}",
            f.values[7],
            f.values[6]
        );
        // The lamp is near the start: the light reads above ambient.
        let mut five = [0.0f32; engram_sim::SENSOR_LEN];
        r.world.sense(&mut five);
        assert!((f.values[8] - five[4]).abs() < 0.2, "light {}", f.values[8]);
        assert!(IrLayout::with_ir_sensors(6).is_err());
    }

    #[test]
    fn the_watchdog_stops_the_motors_when_commands_stop() {
        let mut r = EmulatedRobot::new(fast(), EmulatorOptions::default());
        let t0 = Instant::now();
        r.handle(
            Message::Motor(MotorCommand {
                seq: 0,
                behavior: 0,
                left: 0.1,
                right: 0.1,
            }),
            t0,
        );
        r.watchdog(t0 + Duration::from_millis(400));
        assert_eq!(r.speeds(), (0.1, 0.1));
        r.watchdog(t0 + Duration::from_millis(501));
        assert_eq!(r.speeds(), (0.0, 0.0));
        r.watchdog(t0 + Duration::from_millis(900));
        let rep = r.report(DecodeCounters::default());
        assert_eq!(rep.watchdog_stops, 1, "one stop per silence");
    }

    #[test]
    fn a_self_driving_robot_ignores_a_hosts_commands_and_its_stalled_policy_stops_the_motors() {
        let mut r = EmulatedRobot::new(fast(), EmulatorOptions::default()).self_driving();
        let t0 = Instant::now();
        let step = OnboardStep {
            left: 0.1,
            right: 0.1,
            ..Default::default()
        };
        r.drive(&step, t0);
        r.handle(Message::Motor(MotorCommand::off(0)), t0);
        r.handle(Message::Stop, t0);
        assert_eq!(r.speeds(), (0.1, 0.1), "a host does not drive it");
        // Steps every 200 ms keep it driving, host or no host.
        for k in 1..=5 {
            r.drive(&step, t0 + Duration::from_millis(200 * k));
            r.watchdog(t0 + Duration::from_millis(200 * k + 100));
            assert_eq!(r.speeds(), (0.1, 0.1));
        }
        // The policy stalls: no step for longer than the watchdog period.
        r.watchdog(t0 + Duration::from_millis(1000 + 501));
        assert_eq!(r.speeds(), (0.0, 0.0));
        let rep = r.report(DecodeCounters::default());
        assert_eq!(
            (rep.watchdog_stops, rep.ignored_commands, rep.commands),
            (1, 2, 0)
        );
        assert_eq!(rep.onboard_steps, 6);
    }

    #[test]
    fn at_a_goal_the_robot_waits_for_the_host_to_begin_the_next_episode() {
        let mut r = EmulatedRobot::new(fast(), EmulatorOptions::default());
        let now = Instant::now();
        let mut goal = None;
        for _ in 0..30 {
            if let (_, Some(g)) = r.tick(now) {
                goal = Some(g);
                break;
            }
        }
        let g = goal.expect("the 20-frame timeout");
        assert_eq!((g.episode, g.outcome), (0, EpisodeEnd::Timeout));
        assert!(g.to_string().starts_with("goal episode=0 outcome=timeout"));
        for _ in 0..50 {
            assert!(r.tick(now).1.is_none(), "waits, never ends another episode");
        }
        assert_eq!(
            r.handle(Message::Episode { episode: 1 }, now),
            vec![Message::EpisodeAck { episode: 1 }]
        );
        assert_eq!(
            r.handle(Message::Episode { episode: 1 }, now),
            vec![Message::EpisodeAck { episode: 1 }],
            "a repeat is acknowledged again"
        );
        assert_eq!(r.report(DecodeCounters::default()).episodes_begun, 1);
        let mut again = None;
        for _ in 0..30 {
            if let (_, Some(g)) = r.tick(now) {
                again = Some(g);
                break;
            }
        }
        assert_eq!(again.map(|g| g.episode), Some(1));
    }

    #[test]
    fn stale_frames_go_before_the_ack_and_are_the_episode_befores() {
        let o = EmulatorOptions {
            stale_frames: 3,
            ..Default::default()
        };
        let mut r = EmulatedRobot::new(fast(), o);
        let now = Instant::now();
        r.handle(
            Message::Motor(MotorCommand {
                seq: 0,
                behavior: 0,
                left: 0.2,
                right: 0.2,
            }),
            now,
        );
        for _ in 0..10 {
            r.tick(now);
        }
        let out = r.handle(Message::Episode { episode: 1 }, now);
        assert_eq!(out.len(), 4, "{out:?}");
        for m in &out[..3] {
            let Message::Sensors(f) = m else {
                panic!("{m:?}")
            };
            assert!(f.odometry.x > 0.01, "moved in episode 0: {:?}", f.odometry);
        }
        assert_eq!(out[3], Message::EpisodeAck { episode: 1 });
        let (f, _) = r.tick(now);
        assert!(f.odometry.x.abs() < 1e-6, "at the start: {:?}", f.odometry);
    }
}
