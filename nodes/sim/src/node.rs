//! The simulator source node: puts the [`World`] on the bus.
//!
//! Per frame k it publishes `odometry` and `sensors` (seq k), then — in lockstep — waits for the
//! executor's `motor` for seq k and steps the world with it; in realtime it steps with the newest
//! motor command at its frame rate. Episode starts and ends go out on `episode`.

use std::time::Duration;

use engram_bus::{
    shutdown, topics, Bus, BusError, ClockMode, EpisodeEvent, EpisodeKind, MotorCommand,
    NodeReport, Odometry, Outcome, SensorHeader, Ticker,
};

use crate::{EpisodeEnd, SimConfig, SimError, World, SENSOR_LEN};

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
}

fn outcome(end: EpisodeEnd) -> Outcome {
    match end {
        EpisodeEnd::Correct => Outcome::Correct,
        EpisodeEnd::Wrong => Outcome::Wrong,
        EpisodeEnd::Timeout => Outcome::Timeout,
    }
}

/// Runs the simulator on `bus` until the episodes are done or shutdown is requested.
pub fn run(bus: &Bus, config: &SimConfig, options: &SourceOptions) -> Result<NodeReport, SimError> {
    let sensors_topic = bus.slice_topic::<SensorHeader>(topics::SENSORS)?;
    let sensors = sensors_topic.publisher(SENSOR_LEN)?;
    let odometry_topic = bus.topic::<Odometry>(topics::ODOMETRY)?;
    let odometry = odometry_topic.publisher()?;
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
            topics::EPISODE => episode_topic.subscriber_count(),
            topics::EVENTS => events_topic.subscriber_count(),
            topics::ACTIONS => actions_topic.subscriber_count(),
            topics::MOTOR => motor_topic.subscriber_count(),
            _ => return None,
        })
    })?;

    let mut world = World::new(config.clone(), options.seed);
    let mut report = NodeReport::new("sim");
    let frame_ns = (1e9 / config.rate_hz) as u64;
    let mut ticker = Ticker::new(Duration::from_nanos(frame_ns));
    let mut seq: u64 = 0;
    let mut episode: u32 = 0;
    let mut frame = [0.0f32; SENSOR_LEN];
    let mut results = (0u32, 0u32, 0u32);
    'episodes: while options.episodes.is_none_or(|n| episode < n) {
        world.begin_episode(episode);
        let cue = world.light_on() as u32;
        let start_msg = EpisodeEvent {
            seq,
            stamp_ns: seq * frame_ns,
            episode,
            kind: EpisodeKind::Start as u32,
            outcome: Outcome::None as u32,
            cue,
            reward: 0.0,
            frames: 0,
        };
        episodes.send(&start_msg)?;
        report.count(topics::EPISODE, &start_msg, &[]);
        let mut last_motor = MotorCommand::default();
        loop {
            if shutdown::requested() {
                break 'episodes;
            }
            if options.clock == ClockMode::Realtime {
                ticker.wait();
            }
            let stamp_ns = seq * frame_ns;
            world.sense(&mut frame);
            let o = world.odometry();
            let odo = Odometry {
                seq,
                stamp_ns,
                episode,
                _reserved: 0,
                x: o.x,
                y: o.y,
                theta: o.theta,
                v: o.v,
                omega: o.omega,
            };
            odometry.send(&odo)?;
            report.count(topics::ODOMETRY, &odo, &[]);
            let header = SensorHeader {
                seq,
                stamp_ns,
                episode,
                len: SENSOR_LEN as u32,
            };
            sensors.send(&header, &frame)?;
            report.count(topics::SENSORS, &header, &frame);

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
                match gate.wait(seq, options.peer_timeout) {
                    Err(BusError::Shutdown) => break 'episodes,
                    r => r?,
                }
            }
            let step = world.step(command.left as f64, command.right as f64);
            seq += 1;
            if let Some((end, reward)) = step.end {
                match end {
                    EpisodeEnd::Correct => results.0 += 1,
                    EpisodeEnd::Wrong => results.1 += 1,
                    EpisodeEnd::Timeout => results.2 += 1,
                }
                let end_msg = EpisodeEvent {
                    seq: seq - 1,
                    stamp_ns,
                    episode,
                    kind: EpisodeKind::End as u32,
                    outcome: outcome(end) as u32,
                    cue,
                    reward,
                    frames: world.frames_in_episode(),
                };
                episodes.send(&end_msg)?;
                report.count(topics::EPISODE, &end_msg, &[]);
                break;
            }
        }
        episode += 1;
    }
    report.note("episodes", episode);
    report.note("correct", results.0);
    report.note("wrong", results.1);
    report.note("timeout", results.2);
    report.note("collisions", world.collisions());
    report.note("overruns", ticker.overruns);
    Ok(report)
}
