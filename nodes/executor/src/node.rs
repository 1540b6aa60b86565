//! The executor node: sensors + odometry + events (+ actions at events) → `motor`.
//!
//! In lockstep it answers every frame k once it has the `events` entry of seq k and, when that is
//! an event, the policy's `actions` of seq k. In realtime it answers each sensor frame with what
//! has arrived so far.

use std::time::Duration;

use engram_bus::{
    topics, ActionValues, Bus, BusError, ClockMode, EventHeader, MotorCommand, NodeReport,
    Odometry, SensorHeader,
};

use crate::{Executor, ExecutorConfig, ExecutorError};

/// Runs the executor on `bus` until shutdown. `peer_timeout` bounds each lockstep wait.
pub fn run(
    bus: &Bus,
    config: &ExecutorConfig,
    clock: ClockMode,
    peer_timeout: Duration,
) -> Result<NodeReport, ExecutorError> {
    let sensors = bus
        .slice_topic::<SensorHeader>(topics::SENSORS)?
        .subscriber()?;
    let odometry = bus.topic::<Odometry>(topics::ODOMETRY)?.subscriber()?;
    let events = bus
        .slice_topic::<EventHeader>(topics::EVENTS)?
        .subscriber()?;
    let actions = bus.topic::<ActionValues>(topics::ACTIONS)?.subscriber()?;
    let motor = bus.topic::<MotorCommand>(topics::MOTOR)?.publisher()?;
    let mut executor = Executor::new(config.clone());
    let mut report = NodeReport::new("executor");
    let mut episode = u32::MAX;
    let mut pose = Odometry::default();
    let mut decisions = 0u64;
    let deadline = Some(peer_timeout);
    loop {
        let frame = match sensors.recv(None) {
            Ok(f) => f,
            Err(BusError::Shutdown) => break,
            Err(e) => return Err(e.into()),
        };
        let h = *frame.header();
        if h.episode != episode {
            executor.begin_episode();
            episode = h.episode;
        }
        // Odometry of frame k is published just before its sensors.
        while pose.seq < h.seq || pose.episode != h.episode {
            match odometry.try_recv()? {
                Some(o) => pose = o,
                None if clock == ClockMode::Lockstep => match odometry.recv(deadline) {
                    Ok(o) => pose = o,
                    Err(BusError::Shutdown) => return Ok(report),
                    Err(e) => return Err(e.into()),
                },
                None => break,
            }
        }
        executor.observe(frame.values(), pose.x, pose.y, pose.theta);
        drop(frame);

        let mut decision = false;
        let answer = |ev: &EventHeader| -> Result<Option<ActionValues>, BusError> {
            if ev.is_event == 0 {
                return Ok(None);
            }
            loop {
                let a = match clock {
                    ClockMode::Lockstep => actions.recv(deadline)?,
                    ClockMode::Realtime => match actions.try_recv()? {
                        Some(a) => a,
                        None => return Ok(None),
                    },
                };
                if a.seq >= ev.seq {
                    return Ok(Some(a));
                }
            }
        };
        let mut chosen: Option<ActionValues> = None;
        match clock {
            ClockMode::Lockstep => loop {
                let ev = match events.recv(deadline) {
                    Ok(e) => *e.header(),
                    Err(BusError::Shutdown) => return Ok(report),
                    Err(e) => return Err(e.into()),
                };
                if ev.seq < h.seq {
                    continue;
                }
                match answer(&ev) {
                    Ok(a) => chosen = a,
                    Err(BusError::Shutdown) => return Ok(report),
                    Err(e) => return Err(e.into()),
                }
                break;
            },
            ClockMode::Realtime => {
                while let Some(e) = events.try_recv()? {
                    let ev = *e.header();
                    if let Some(a) = answer(&ev)? {
                        chosen = Some(a);
                    }
                }
                while let Some(a) = actions.try_recv()? {
                    chosen = Some(a);
                }
            }
        }
        if let Some(a) = chosen {
            if a.episode == episode {
                let n = (a.n_actions as usize).min(a.values.len());
                executor.decide(&a.values[..n]);
                decision = true;
                decisions += 1;
            }
        }
        let c = executor.command();
        let msg = MotorCommand {
            seq: h.seq,
            stamp_ns: h.stamp_ns,
            episode,
            behavior: c.behavior.index() as u32,
            feasible_mask: c.feasible,
            decision: decision as u32,
            left: c.left as f32,
            right: c.right as f32,
        };
        motor.send(&msg)?;
        report.count(topics::MOTOR, &msg, &[]);
    }
    report.note("decisions", decisions);
    Ok(report)
}
