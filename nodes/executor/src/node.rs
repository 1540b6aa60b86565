//! The executor node: sensors + odometry + events (+ actions at events) → `motor`.
//!
//! In lockstep it answers every frame k once it has the `events` entry of seq k and, when that is
//! an event, the policy's `actions` of seq k. In realtime it answers each sensor frame with what
//! has arrived so far. The frame's work itself is [`ExecutorStage`]; this loop only receives,
//! waits and sends.

use std::time::Duration;

use engram_bus::{
    topics, ActionValues, Bus, BusError, ClockMode, EventHeader, MotorCommand, NodeReport,
    Odometry, SensorHeader,
};

pub use crate::stage::ExecutorStage;
use crate::ExecutorError;
use engram_task::Controller;

/// The topics the executor node subscribes to (a source waits for these subscribers).
pub const SUBSCRIBES: &[engram_bus::schema::Channel] = &[
    engram_bus::schema::Channel::Sensors,
    engram_bus::schema::Channel::Odometry,
    engram_bus::schema::Channel::Events,
    engram_bus::schema::Channel::Actions,
];

/// Runs the task's behaviors through `controller` on `bus` until shutdown. `peer_timeout`
/// bounds each lockstep wait.
pub fn run(
    bus: &Bus,
    controller: Box<dyn Controller>,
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
    let mut stage = ExecutorStage::new(controller);
    let mut pose = Odometry::default();
    let deadline = Some(peer_timeout);
    loop {
        let frame = match sensors.recv(None) {
            Ok(f) => f,
            Err(BusError::Shutdown) => break,
            Err(e) => return Err(e.into()),
        };
        let h = *frame.header();
        // Odometry of frame k is published just before its sensors.
        while pose.seq < h.seq || pose.episode != h.episode {
            match odometry.try_recv()? {
                Some(o) => pose = o,
                None if clock == ClockMode::Lockstep => match odometry.recv(deadline) {
                    Ok(o) => pose = o,
                    Err(BusError::Shutdown) => return Ok(stage.finish()),
                    Err(e) => return Err(e.into()),
                },
                None => break,
            }
        }
        stage.observe(&h, frame.values(), &pose);
        drop(frame);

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
                    Err(BusError::Shutdown) => return Ok(stage.finish()),
                    Err(e) => return Err(e.into()),
                };
                if ev.seq < h.seq {
                    continue;
                }
                match answer(&ev) {
                    Ok(a) => chosen = a,
                    Err(BusError::Shutdown) => return Ok(stage.finish()),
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
        let msg = stage.command(chosen.as_ref());
        motor.send(&msg)?;
    }
    Ok(stage.finish())
}
