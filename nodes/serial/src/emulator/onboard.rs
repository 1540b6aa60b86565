//! The robot drives itself: [`run_onboard`] runs the emulated robot with a policy on the robot
//! side ([`OnboardPolicy`], e.g. the C that `engram export --c` wrote, built as a shared
//! library) and no host at all — no link, no policy node. The emulator plays the person too: at
//! a goal (or the world's timeout) it prints the goal line, carries the robot back to the start
//! and resets the policy (`engram_policy_reset()`), as a person would with the robot's reset
//! button.
//!
//! Each frame is what the robot would send on the wire (the values, odometry as `f32`); the
//! policy's wheel speeds drive the world for the next frame, exactly as a host's motor command
//! would. The watchdog keeps its rule: a policy that gives no command for the watchdog period
//! (it cannot here: one per frame) would stop the motors.

use std::io::Write;
use std::time::Instant;

use engram_sim::{EpisodeEnd, SimConfig};
use serde::Serialize;

use super::{EmulatedRobot, EmulatorOptions, GoalReached};
use crate::protocol::SensorFrame;
use crate::SerialError;

/// A policy running on the robot: frames in, wheel speeds out.
pub trait OnboardPolicy {
    /// An episode begins: the robot is at the start, odometry at 0.
    fn reset(&mut self);
    /// One frame as the robot senses it: what to drive with until the next frame.
    fn step(&mut self, frame: &SensorFrame) -> OnboardStep;
}

/// What an onboard policy decided at one frame (what a self-driving robot reports to a host
/// that records it: the wire's `decision`, [`crate::protocol::RobotDecision`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OnboardStep {
    /// Left wheel speed, m/s.
    pub left: f32,
    /// Right wheel speed, m/s.
    pub right: f32,
    /// The behavior running (its index).
    pub behavior: u32,
    /// Bit k set when behavior k was feasible at this frame.
    pub feasible: u32,
    /// The frame was an event at which the policy (re)chose a behavior.
    pub decision: bool,
}

impl OnboardStep {
    /// The step as the wire's decision for robot frame `seq`.
    pub fn decision(&self, seq: u32) -> crate::protocol::RobotDecision {
        crate::protocol::RobotDecision {
            seq,
            behavior: self.behavior.min(u8::MAX as u32) as u8,
            decision: self.decision,
            feasible: self.feasible,
            left: self.left,
            right: self.right,
        }
    }
}

/// What an onboard run did.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct OnboardReport {
    /// Episodes run to a goal or timeout.
    pub episodes: u32,
    /// Correct goals.
    pub correct: u32,
    /// Wrong goals.
    pub wrong: u32,
    /// Timeouts.
    pub timeout: u32,
    /// Frames the policy stepped.
    pub frames: u64,
    /// Every episode's end, in order.
    #[serde(skip)]
    pub goals: Vec<GoalReached>,
}

/// Runs `episodes` episodes of `config`'s world with `policy` on the robot, as fast as the
/// machine allows (robot time is the frame count; `options.speed` and the link options do not
/// apply), printing one goal line per episode on `out`; stops early when `stop()` says so.
pub fn run_onboard(
    config: SimConfig,
    options: EmulatorOptions,
    policy: &mut dyn OnboardPolicy,
    episodes: u32,
    out: &mut dyn Write,
    stop: &dyn Fn() -> bool,
) -> Result<OnboardReport, SerialError> {
    let mut robot = EmulatedRobot::new(config, options);
    robot.started = true;
    let mut report = OnboardReport::default();
    if episodes == 0 {
        return Ok(report);
    }
    policy.reset();
    while !stop() {
        let now = Instant::now();
        let (frame, goal) = robot.tick(now);
        if let Some(g) = goal {
            let _ = writeln!(out, "{g}");
            report.episodes += 1;
            match g.outcome {
                EpisodeEnd::Correct => report.correct += 1,
                EpisodeEnd::Wrong => report.wrong += 1,
                EpisodeEnd::Timeout => report.timeout += 1,
            }
            report.goals.push(g);
            if report.episodes == episodes {
                break;
            }
            // The person carries the robot back and presses reset: the frame sensed at the goal
            // belongs to no episode, and the next one is sensed at the start, unmoved.
            robot.world.begin_episode(g.episode + 1);
            robot.waiting = false;
            robot.speeds = (0.0, 0.0);
            robot.seq = 0;
            robot.report.episodes_begun += 1;
            policy.reset();
            continue;
        }
        let step = policy.step(&frame);
        report.frames += 1;
        robot.drive(&step, now);
    }
    Ok(report)
}
