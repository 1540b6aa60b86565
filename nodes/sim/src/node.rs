//! The simulator source node: puts the [`World`](crate::World) on the bus.
//!
//! Per frame k it publishes `odometry`, `true_pose` and `sensors` (seq k), then — in lockstep — waits for the
//! executor's `motor` for seq k and steps the world with it; in realtime it steps with the newest
//! motor command at its frame rate. Episode starts and ends go out on `episode`. The world and
//! its bookkeeping are [`SourceStage`]; this loop only paces, waits and sends.

use std::time::Duration;

use engram_bus::source::{SourcePorts, SourceSpec};
use engram_bus::{shutdown, Bus, BusError, ClockMode, MotorCommand, NodeReport, Ticker};

pub use crate::stage::{sensor_ranges, SourceFrame, SourceStage};
use crate::{SimConfig, SimError, SENSOR_LEN};

/// How the source node runs.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceOptions {
    /// Lockstep or realtime.
    pub clock: ClockMode,
    /// Seed of the world's randomness.
    pub seed: u64,
    /// Episodes to run, then exit; `None` runs until shutdown.
    pub episodes: Option<u32>,
    /// Subscribers per topic to wait for before the first frame, so nobody misses it.
    pub wait_for: Vec<(String, usize)>,
    /// Longest wait for those subscribers, and (lockstep) for each motor command.
    pub peer_timeout: Duration,
    /// A recorder is part of the pipeline: in lockstep, wait for its acknowledgement of each
    /// frame before the next ([`engram_bus::lockstep`]), so it never loses a message.
    pub recorder: bool,
    /// Where the session resumes: (first episode's number, first frame's seq); (0, 0) for a
    /// fresh one ([`SourceStage::resume`]).
    pub resume: (u32, u64),
}

/// The topics the simulator node subscribes to: the executor's wheel commands.
pub const SUBSCRIBES: &[engram_bus::schema::Channel] = &[engram_bus::schema::Channel::Motor];

/// Runs the simulator on `bus` until the episodes are done or shutdown is requested.
pub fn run(bus: &Bus, config: &SimConfig, options: &SourceOptions) -> Result<NodeReport, SimError> {
    let spec = SourceSpec {
        dim: SENSOR_LEN,
        true_pose: true,
        episode_in: false,
        recorder_gate: options.recorder && options.clock == ClockMode::Lockstep,
    };
    let mut ports = SourcePorts::open(bus, &spec)?;
    // Startup barrier: the first frame goes out only once every peer listens.
    ports.wait_for_peers(&options.wait_for, options.peer_timeout)?;

    let (episode, seq) = options.resume;
    let mut stage = SourceStage::resume(config, options.seed, options.episodes, episode, seq);
    let mut ticker = Ticker::new(Duration::from_nanos(stage.frame_ns()));
    'episodes: while let Some(start) = stage.begin_episode() {
        ports.episodes.send(&start)?;
        let mut last_motor = MotorCommand::default();
        loop {
            if shutdown::requested() {
                break 'episodes;
            }
            if options.clock == ClockMode::Realtime {
                ticker.wait();
            }
            let frame = stage.sense();
            ports.odometry.send(&frame.odometry)?;
            if let Some(p) = &ports.true_pose {
                p.send(&frame.true_pose)?;
            }
            ports.send_guarded(&frame.header, &frame.values, stage.guard())?;

            let (seq, episode) = (frame.header.seq, frame.header.episode);
            let command = match options.clock {
                ClockMode::Lockstep => match ports.await_motor(seq, options.peer_timeout) {
                    Ok(m) => m,
                    Err(BusError::Shutdown) => break 'episodes,
                    Err(e) => return Err(e.into()),
                },
                ClockMode::Realtime => {
                    if let Some(m) = ports.newest_motor(episode)? {
                        last_motor = m;
                    }
                    last_motor
                }
            };
            match ports.await_recorder(stage.seq(), options.peer_timeout) {
                Err(BusError::Shutdown) => break 'episodes,
                r => r?,
            }
            if let Some(end) = stage.step(&command) {
                ports.episodes.send(&end)?;
                break;
            }
        }
    }
    let mut report = stage.finish();
    report.note("overruns", ticker.overruns);
    Ok(report)
}
