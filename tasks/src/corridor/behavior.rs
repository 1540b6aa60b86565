//! The corridor robot's three hand-coded behaviors (paper §V), their feasibility, and the wheel
//! commands they give.

use serde::{Deserialize, Serialize};

use super::Feasibility;
use crate::{Controller, OdometryPose, TaskError, WheelCommand};

/// A behavior the policy can choose. The index is the action number on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Behavior {
    /// Follow the corridor, centred on the IR readings; at a junction, advance to its middle.
    Forward = 0,
    /// Turn 90° to the left on the spot, then follow the new corridor.
    TurnLeft = 1,
    /// Turn 90° to the right on the spot, then follow the new corridor.
    TurnRight = 2,
}

/// Number of behaviors (actions).
pub const N_BEHAVIORS: usize = 3;

impl Behavior {
    /// All behaviors, by action index.
    pub const ALL: [Behavior; N_BEHAVIORS] =
        [Behavior::Forward, Behavior::TurnLeft, Behavior::TurnRight];

    /// The behavior with action index `i`.
    pub fn from_index(i: usize) -> Option<Self> {
        Self::ALL.get(i).copied()
    }

    /// Its action index.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Its name, as printed and documented.
    pub fn name(self) -> &'static str {
        match self {
            Behavior::Forward => "forward",
            Behavior::TurnLeft => "turn-left",
            Behavior::TurnRight => "turn-right",
        }
    }
}

/// Tuning of the behaviors. Defaults suit the default simulated T-maze and the Pele robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExecutorConfig {
    /// Forward speed. Default 0.15 m/s.
    pub forward_speed: f64,
    /// Largest turn rate on the spot. Default 1.0 rad/s.
    pub turn_rate: f64,
    /// IR proximity below which a side counts as open (both sensors of the side). Default 0.12.
    pub open_threshold: f32,
    /// Steering per unit of left−right proximity imbalance. Default 1.0 rad/s.
    pub centering_gain: f64,
    /// Steering per radian of heading error. Default 1.5 /s.
    pub heading_gain: f64,
    /// How far a turn drives on after its side opened, to rotate in the opening's middle:
    /// corridor_width/2 − IR forward offset, less the median filter's delay. Default 0.16 m.
    pub junction_advance: f64,
    /// Distance between the wheels (must match the robot). Default 0.15 m.
    pub wheel_base: f64,
    /// Sensor frame period, for turning without overshoot. Default 0.2 s.
    pub frame_period: f64,
    /// Frames in the median filter that feasibility reads (spikes and dropouts). Default 3.
    pub filter_frames: usize,
    /// Frames a blocked behavior waits for an event before the next-best feasible one by the
    /// last action values runs. Default 15 (3 s at 5 Hz).
    pub stall_frames: u32,
    /// What a turn chosen again at an event, after its rotation is done, does: `false` carries
    /// on following the new corridor (a running behavior chosen again carries on, as forward
    /// does); `true` starts another 90° turn. With `true`, a policy that still prefers the turn
    /// at the events after it (nothing in the recorded data tells it otherwise: those events'
    /// decisions were ignored while rotating, and forward was chosen after) turns 180° or 270°
    /// and misses the goal — about 1,400 of 3,500 failures over 10 seeds (issue #10). Default false.
    pub turn_again_restarts: bool,
}

impl Default for ExecutorConfig {
    fn default() -> Self {
        Self {
            forward_speed: 0.15,
            turn_rate: 1.0,
            open_threshold: 0.12,
            centering_gain: 1.0,
            heading_gain: 1.5,
            junction_advance: 0.16,
            wheel_base: 0.15,
            frame_period: 0.2,
            filter_frames: 3,
            stall_frames: 15,
            turn_again_restarts: false,
        }
    }
}

impl ExecutorConfig {
    /// Checks ranges; returns the bad key (below `executor`) and why.
    pub fn validate(&self) -> Result<(), TaskError> {
        let bad = |key: &str, reason: String| TaskError::InvalidConfig {
            key: key.to_string(),
            reason,
        };
        // Every value has a stated range: (lo, hi], or [lo, hi] for `within`.
        let pos = |k: &str, v: f64, hi: f64| {
            if v.is_finite() && v > 0.0 && v <= hi {
                Ok(())
            } else {
                Err(bad(k, format!("must be a number in (0, {hi}], got {v}")))
            }
        };
        let within = |k: &str, v: f64, hi: f64| {
            if v.is_finite() && (0.0..=hi).contains(&v) {
                Ok(())
            } else {
                Err(bad(k, format!("must be a number in [0, {hi}], got {v}")))
            }
        };
        pos("forward_speed", self.forward_speed, 10.0)?;
        pos("turn_rate", self.turn_rate, 100.0)?;
        pos("wheel_base", self.wheel_base, 10.0)?;
        pos("frame_period", self.frame_period, 3600.0)?;
        within("centering_gain", self.centering_gain, 1000.0)?;
        within("heading_gain", self.heading_gain, 1000.0)?;
        if !(0.0..1.0).contains(&self.open_threshold) {
            return Err(bad(
                "open_threshold",
                format!("must be in [0, 1), got {}", self.open_threshold),
            ));
        }
        within("junction_advance", self.junction_advance, 100.0)?;
        if !(1..=1_000_000).contains(&self.stall_frames) {
            return Err(bad(
                "stall_frames",
                format!("must be 1..=1000000, got {}", self.stall_frames),
            ));
        }
        if self.filter_frames == 0 || self.filter_frames > 15 {
            return Err(bad(
                "filter_frames",
                format!("must be 1..=15, got {}", self.filter_frames),
            ));
        }
        Ok(())
    }
}

/// What the executor does this frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Left wheel speed, m/s.
    pub left: f64,
    /// Right wheel speed, m/s.
    pub right: f64,
    /// The behavior running.
    pub behavior: Behavior,
    /// Bit k set when behavior k is feasible now.
    pub feasible: u32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// A turn's first part: drive on until the opening's middle.
    Approaching {
        heading: f64,
        target: f64,
    },
    Rotating {
        target: f64,
    },
    Driving {
        heading: f64,
    },
}

/// Runs the behaviors: feed it each frame's sensors and odometry, tell it the action values at
/// each event, and it gives the wheel speeds. Pure: no bus, no clock.
#[derive(Debug, Clone)]
pub struct Executor {
    config: ExecutorConfig,
    feasibility: Feasibility,
    theta: f64,
    position: (f64, f64),
    behavior: Behavior,
    phase: Phase,
    values: [f32; N_BEHAVIORS],
    /// Odometry positions where the left / right side opened (None while it is closed).
    left_open_at: Option<(f64, f64)>,
    right_open_at: Option<(f64, f64)>,
    /// Frames the running behavior has been blocked (forward at a junction) with no decision.
    stalled: u32,
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut a = a % t;
    if a > std::f64::consts::PI {
        a -= t;
    } else if a < -std::f64::consts::PI {
        a += t;
    }
    a
}

fn snap(theta: f64) -> f64 {
    let q = std::f64::consts::FRAC_PI_2;
    (theta / q).round() * q
}

impl Executor {
    /// An executor with `config`, reading the IR values at frame indices 0–3; starts each
    /// episode driving forward.
    pub fn new(config: ExecutorConfig) -> Self {
        Self::with_channels(config, [0, 1, 2, 3])
    }

    /// As [`Executor::new`], reading the left-front, left-rear, right-front and right-rear IR
    /// values at frame indices `channels`.
    pub fn with_channels(config: ExecutorConfig, channels: [usize; 4]) -> Self {
        let mut e = Self {
            feasibility: Feasibility::with_channels(&config, channels),
            config,
            theta: 0.0,
            position: (0.0, 0.0),
            behavior: Behavior::Forward,
            phase: Phase::Driving { heading: 0.0 },
            values: [1.0, 0.0, 0.0],
            left_open_at: None,
            right_open_at: None,
            stalled: 0,
        };
        e.begin_episode();
        e
    }

    /// Resets to the start of an episode: forward, heading 0 (odometry restarts at 0).
    pub fn begin_episode(&mut self) {
        self.feasibility.reset();
        self.theta = 0.0;
        self.position = (0.0, 0.0);
        self.behavior = Behavior::Forward;
        self.phase = Phase::Driving { heading: 0.0 };
        self.values = [1.0, 0.0, 0.0];
        self.left_open_at = None;
        self.right_open_at = None;
        self.stalled = 0;
    }

    /// Takes this frame's sensor values (the IR readings at the executor's channels) and
    /// odometry pose.
    pub fn observe(&mut self, frame: &[f32], x: f64, y: f64, theta: f64) {
        self.feasibility.observe(frame);
        self.theta = theta;
        self.position = (x, y);
        let (lo, ro) = (self.left_open(), self.right_open());
        let here = Some(self.position);
        self.left_open_at = if lo { self.left_open_at.or(here) } else { None };
        self.right_open_at = if ro {
            self.right_open_at.or(here)
        } else {
            None
        };
    }

    fn left_open(&self) -> bool {
        self.feasibility.left_open()
    }

    fn right_open(&self) -> bool {
        self.feasibility.right_open()
    }

    /// True when the robot has gone `junction_advance` past where the opening began.
    fn advanced(&self, opened_at: Option<(f64, f64)>) -> bool {
        match opened_at {
            Some((x, y)) => {
                let (px, py) = self.position;
                ((px - x).powi(2) + (py - y).powi(2)).sqrt() >= self.config.junction_advance
            }
            None => false,
        }
    }

    /// The feasibility mask now: bit k set when behavior k can run (see [`Feasibility`]).
    pub fn feasible(&self) -> u32 {
        self.feasibility.mask()
    }

    /// The median filter and mask this executor decides with.
    pub fn feasibility(&self) -> &Feasibility {
        &self.feasibility
    }

    /// The behavior to run for action values `values` given feasibility `mask`: the feasible one
    /// with the highest value (ties: lowest index); `None` when nothing is feasible.
    pub fn best_feasible(values: &[f32], mask: u32) -> Option<Behavior> {
        let values = values.get(..N_BEHAVIORS).unwrap_or(values);
        crate::best_feasible(values, mask).and_then(|i| Behavior::from_index(i as usize))
    }

    /// At an event: chooses the best feasible behavior by `values` and starts it (a running
    /// behavior chosen again carries on). Returns the behavior now running.
    pub fn decide(&mut self, values: &[f32]) -> Behavior {
        for (i, v) in values.iter().take(N_BEHAVIORS).enumerate() {
            self.values[i] = *v;
        }
        // A turn, once begun, completes its 90°: half a turn leaves the robot facing a wall.
        if matches!(
            self.phase,
            Phase::Rotating { .. } | Phase::Approaching { .. }
        ) {
            return self.behavior;
        }
        let mask = self.feasible();
        let Some(chosen) = Self::best_feasible(values, mask) else {
            return self.behavior;
        };
        self.start(chosen);
        chosen
    }

    fn start(&mut self, b: Behavior) {
        // A running behavior chosen again carries on (a turn whose rotation is done follows
        // its new corridor), unless configured to restart turns.
        if b == self.behavior && (b == Behavior::Forward || !self.config.turn_again_restarts) {
            return;
        }
        self.behavior = b;
        let base = snap(self.theta);
        self.stalled = 0;
        self.phase = match b {
            Behavior::Forward => Phase::Driving { heading: base },
            Behavior::TurnLeft => Phase::Approaching {
                heading: base,
                target: base + std::f64::consts::FRAC_PI_2,
            },
            Behavior::TurnRight => Phase::Approaching {
                heading: base,
                target: base - std::f64::consts::FRAC_PI_2,
            },
        };
    }

    /// The wheel command for this frame.
    pub fn command(&mut self) -> Command {
        let c = self.config.clone();
        if let Phase::Approaching { heading, target } = self.phase {
            let opening = if target > heading {
                self.left_open_at
            } else {
                self.right_open_at
            };
            // Rotate once in the opening's middle (at once where no opening is seen).
            if opening.is_none() || self.advanced(opening) {
                self.phase = Phase::Rotating { target };
            }
        }
        let (v, w) = match self.phase {
            Phase::Approaching { heading, .. } => (c.forward_speed, self.hold(heading)),
            Phase::Rotating { target } => {
                let err = wrap(target - self.theta);
                if err.abs() < 0.03 {
                    self.phase = Phase::Driving { heading: target };
                    self.drive(target)
                } else {
                    // Never more than ~60% of the remaining angle in one frame: no overshoot.
                    let w = (0.6 * err / c.frame_period).clamp(-c.turn_rate, c.turn_rate);
                    (0.0, w)
                }
            }
            Phase::Driving { heading } => self.drive(heading),
        };
        let feasible = self.feasible();
        // Blocked (forward at a junction) and no event came to choose again: after
        // `stall_frames` the next-best feasible behavior by the last values runs.
        if self.behavior == Behavior::Forward && feasible & 1 == 0 && v == 0.0 {
            self.stalled += 1;
            if self.stalled >= c.stall_frames {
                let values = self.values;
                if let Some(b) = Self::best_feasible(&values, feasible) {
                    self.start(b);
                }
            }
        }
        let half = w * c.wheel_base / 2.0;
        Command {
            left: v - half,
            right: v + half,
            behavior: self.behavior,
            feasible,
        }
    }

    fn hold(&self, heading: f64) -> f64 {
        let c = &self.config;
        (c.heading_gain * wrap(heading - self.theta)).clamp(-c.turn_rate / 2.0, c.turn_rate / 2.0)
    }

    fn drive(&mut self, heading: f64) -> (f64, f64) {
        let c = &self.config;
        let (lo, ro) = (self.left_open(), self.right_open());
        if lo && ro {
            // A junction: stop and wait for the policy to choose a turn.
            return (0.0, 0.0);
        }
        let mut w = c.heading_gain * wrap(heading - self.theta);
        if !lo && !ro {
            let f = self.feasibility.filtered();
            let left = (f[0] + f[1]) as f64 / 2.0;
            let right = (f[2] + f[3]) as f64 / 2.0;
            // Closer to the left wall (higher proximity) → steer right.
            w -= c.centering_gain * (left - right);
        }
        (
            c.forward_speed,
            w.clamp(-c.turn_rate / 2.0, c.turn_rate / 2.0),
        )
    }

    /// The behavior running.
    pub fn behavior(&self) -> Behavior {
        self.behavior
    }

    /// True while a turn is under way (approaching the opening's middle or rotating): a
    /// decision now is ignored.
    pub fn turning(&self) -> bool {
        matches!(
            self.phase,
            Phase::Rotating { .. } | Phase::Approaching { .. }
        )
    }
}

impl Controller for Executor {
    fn begin_episode(&mut self) {
        Executor::begin_episode(self)
    }
    fn observe(&mut self, sensors: &[f32], pose: OdometryPose) {
        Executor::observe(self, sensors, pose.x, pose.y, pose.theta)
    }
    fn decide(&mut self, values: &[f32]) -> u32 {
        Executor::decide(self, values).index() as u32
    }
    fn command(&mut self) -> WheelCommand {
        let c = Executor::command(self);
        WheelCommand {
            left: c.left,
            right: c.right,
            behavior: c.behavior.index() as u32,
            feasible: c.feasible,
        }
    }
    fn feasible(&self) -> u32 {
        Executor::feasible(self)
    }
    fn behavior(&self) -> u32 {
        Executor::behavior(self).index() as u32
    }
    fn boxed_clone(&self) -> Box<dyn Controller> {
        Box::new(self.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corridor() -> [f32; 4] {
        [0.5, 0.5, 0.5, 0.5]
    }

    #[test]
    fn every_speed_gain_and_count_has_a_bound() {
        let cases: [(&str, ExecutorConfig); 4] = [
            (
                "forward_speed",
                ExecutorConfig {
                    forward_speed: 1e9,
                    ..Default::default()
                },
            ),
            (
                "centering_gain",
                ExecutorConfig {
                    centering_gain: f64::NAN,
                    ..Default::default()
                },
            ),
            (
                "junction_advance",
                ExecutorConfig {
                    junction_advance: 1e6,
                    ..Default::default()
                },
            ),
            (
                "stall_frames",
                ExecutorConfig {
                    stall_frames: 0,
                    ..Default::default()
                },
            ),
        ];
        for (key, c) in cases {
            match c.validate() {
                Err(TaskError::InvalidConfig { key: k, .. }) => assert_eq!(k, key),
                other => panic!("{key}: {other:?}"),
            }
        }
        ExecutorConfig::default().validate().unwrap();
    }

    #[test]
    fn in_a_corridor_only_forward_is_feasible() {
        let mut e = Executor::new(ExecutorConfig::default());
        e.observe(&corridor(), 0.0, 0.0, 0.0);
        assert_eq!(e.feasible(), 0b001);
    }

    #[test]
    fn an_infeasible_choice_falls_back_to_the_next_best_value() {
        let mut e = Executor::new(ExecutorConfig::default());
        e.observe(&corridor(), 0.0, 0.0, 0.0);
        // The policy prefers turning left, but there is a wall: forward (next best) runs.
        assert_eq!(e.decide(&[0.2, 0.9, 0.5]), Behavior::Forward);
    }

    #[test]
    fn forward_stops_at_a_junction_where_only_turns_remain() {
        let mut e = Executor::new(ExecutorConfig::default());
        for _ in 0..3 {
            e.observe(&[0.0f32; 4], 1.0, 0.0, 0.0);
        }
        let c = e.command();
        assert_eq!((c.left, c.right), (0.0, 0.0));
        assert_eq!(c.feasible, 0b110);
    }

    #[test]
    fn a_turn_drives_to_the_openings_middle_before_rotating() {
        let mut e = Executor::new(ExecutorConfig::default());
        for _ in 0..3 {
            e.observe(&[0.0f32; 4], 0.0, 0.0, 0.0);
        }
        assert_eq!(e.decide(&[0.0, 1.0, 0.5]), Behavior::TurnLeft);
        let c = e.command();
        assert!(
            c.left > 0.0 && (c.left - c.right).abs() < 0.05,
            "approaching: {c:?}"
        );
        e.observe(&[0.0f32; 4], 0.2, 0.0, 0.0);
        let c = e.command();
        assert!(c.right > 0.0 && c.left < 0.0, "rotating ccw: {c:?}");
    }

    #[test]
    fn a_stalled_forward_falls_back_to_the_next_best_turn() {
        let mut e = Executor::new(ExecutorConfig::default());
        e.observe(&[0.5f32; 4], 0.0, 0.0, 0.0);
        e.decide(&[1.0, 0.2, 0.6]);
        for _ in 0..3 {
            e.observe(&[0.0f32; 4], 0.5, 0.0, 0.0);
        }
        for _ in 0..20 {
            e.command();
        }
        assert_eq!(e.behavior(), Behavior::TurnRight);
    }

    /// Runs `frames` frames in an open junction with odometry following the commands.
    fn drive(e: &mut Executor, frames: usize, pose: &mut (f64, f64, f64)) {
        for _ in 0..frames {
            let c = e.command();
            let (v, w) = ((c.left + c.right) / 2.0, (c.right - c.left) / 0.15);
            pose.2 += w * 0.2;
            pose.0 += v * 0.2 * pose.2.cos();
            pose.1 += v * 0.2 * pose.2.sin();
            e.observe(&[0.0f32; 4], pose.0, pose.1, pose.2);
        }
    }

    #[test]
    fn a_turn_chosen_again_after_its_rotation_carries_on() {
        for restarts in [false, true] {
            let mut e = Executor::new(ExecutorConfig {
                turn_again_restarts: restarts,
                ..ExecutorConfig::default()
            });
            let mut pose = (0.0, 0.0, 0.0);
            e.observe(&[0.0f32; 4], 0.0, 0.0, 0.0);
            e.decide(&[0.0, 0.2, 1.0]);
            drive(&mut e, 40, &mut pose);
            assert!(!e.turning(), "rotation done");
            assert!(
                (pose.2 + std::f64::consts::FRAC_PI_2).abs() < 0.05,
                "{pose:?}"
            );
            // Turn-right chosen again at the next event (its side still open).
            e.decide(&[0.0, 0.2, 1.0]);
            assert_eq!(e.turning(), restarts, "restarts only when configured");
        }
    }

    #[test]
    fn a_single_spike_does_not_change_feasibility() {
        let mut e = Executor::new(ExecutorConfig::default());
        for _ in 0..3 {
            e.observe(&corridor(), 0.0, 0.0, 0.0);
        }
        e.observe(&[0.0, 0.0, 0.5, 0.5], 0.0, 0.0, 0.0);
        assert_eq!(e.feasible(), 0b001);
    }

    #[test]
    fn best_feasible_ignores_masked_and_nan_values() {
        assert_eq!(
            Executor::best_feasible(&[f32::NAN, 0.1, 0.3], 0b111),
            Some(Behavior::TurnRight)
        );
        assert_eq!(
            Executor::best_feasible(&[1.0, 0.1, 0.3], 0b010),
            Some(Behavior::TurnLeft)
        );
        assert_eq!(Executor::best_feasible(&[1.0, 0.1, 0.3], 0), None);
    }
}
