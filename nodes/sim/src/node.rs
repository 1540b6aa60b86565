//! The simulator source node: puts the [`World`](crate::World) on the bus.
//!
//! Per frame k it publishes `odometry`, `true_pose` and `sensors` (seq k), then — in lockstep — waits for the
//! executor's `motor` for seq k and steps the world with it; in realtime it steps with the newest
//! motor command at its frame rate. Episode starts and ends go out on `episode`. The world and
//! its bookkeeping are [`SourceStage`]; this loop only paces, waits and sends.

use std::time::Duration;

use engram_bus::{
    shutdown, topics, Bus, BusError, ClockMode, EpisodeEvent, MotorCommand, NodeReport, Odometry,
    SensorHeader, Ticker, TruePose,
};

pub use crate::stage::{SourceFrame, SourceStage};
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
    let sensors_topic = bus.slice_topic::<SensorHeader>(topics::SENSORS)?;
    let sensors = sensors_topic.publisher(SENSOR_LEN)?;
    let odometry_topic = bus.topic::<Odometry>(topics::ODOMETRY)?;
    let odometry = odometry_topic.publisher()?;
    let true_pose_topic = bus.topic::<TruePose>(topics::TRUE_POSE)?;
    let true_pose = true_pose_topic.publisher()?;
    let episode_topic = bus.topic::<EpisodeEvent>(topics::EPISODE)?;
    let episodes = episode_topic.publisher()?;
    let events_topic = bus.slice_topic::<engram_bus::EventHeader>(topics::EVENTS)?;
    let actions_topic = bus.topic::<engram_bus::ActionValues>(topics::ACTIONS)?;
    let motor_topic = bus.topic::<MotorCommand>(topics::MOTOR)?;
    let motor = motor_topic.subscriber()?;
    let mut gate = (options.recorder && options.clock == ClockMode::Lockstep)
        .then(|| engram_bus::RecorderGate::open(bus))
        .transpose()?;

    // Startup barrier: the first frame goes out only once every peer listens.
    engram_bus::wait_for_subscribers(&options.wait_for, options.peer_timeout, |topic| {
        Some(match topic {
            topics::SENSORS => sensors_topic.subscriber_count(),
            topics::ODOMETRY => odometry_topic.subscriber_count(),
            topics::TRUE_POSE => true_pose_topic.subscriber_count(),
            topics::EPISODE => episode_topic.subscriber_count(),
            topics::EVENTS => events_topic.subscriber_count(),
            topics::ACTIONS => actions_topic.subscriber_count(),
            topics::MOTOR => motor_topic.subscriber_count(),
            _ => return None,
        })
    })?;

    let (episode, seq) = options.resume;
    let mut stage = SourceStage::resume(config, options.seed, options.episodes, episode, seq);
    let mut ticker = Ticker::new(Duration::from_nanos(stage.frame_ns()));
    'episodes: while let Some(start) = stage.begin_episode() {
        episodes.send(&start)?;
        let mut last_motor = MotorCommand::default();
        loop {
            if shutdown::requested() {
                break 'episodes;
            }
            if options.clock == ClockMode::Realtime {
                ticker.wait();
            }
            let frame = stage.sense();
            odometry.send(&frame.odometry)?;
            true_pose.send(&frame.true_pose)?;
            sensors.send(&frame.header, &frame.values)?;

            let (seq, episode) = (frame.header.seq, frame.header.episode);
            let command = match options.clock {
                ClockMode::Lockstep => loop {
                    match motor.recv(Some(options.peer_timeout)) {
                        Ok(m) if m.seq == seq => break m,
                        Ok(_) => continue, // an answer to an older frame: stale
                        Err(BusError::Shutdown) => break 'episodes,
                        Err(e) => return Err(e.into()),
                    }
                },
                ClockMode::Realtime => {
                    while let Some(m) = motor.try_recv()? {
                        if m.episode == episode {
                            last_motor = m;
                        }
                    }
                    last_motor
                }
            };
            if let Some(gate) = gate.as_mut() {
                match gate.wait(stage.seq(), options.peer_timeout) {
                    Err(BusError::Shutdown) => break 'episodes,
                    r => r?,
                }
            }
            if let Some(end) = stage.step(&command) {
                episodes.send(&end)?;
                break;
            }
        }
    }
    let mut report = stage.finish();
    report.note("overruns", ticker.overruns);
    Ok(report)
}
