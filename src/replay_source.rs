//! `source.kind = "replay"`: a recorded session as the pipeline's source. ARAVQ, the policy
//! and the executor run on the recorded sensors; the executor's motor commands go nowhere (the
//! robot in the file already moved), but in lockstep the source still waits for them so every
//! stage answers every frame.

use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use engram_bus::{
    shutdown, topics, Bus, BusError, ClockMode, EpisodeEvent, EpisodeKind, MotorCommand,
    NodeReport, Odometry, SensorHeader, TruePose,
};

use crate::config::ReplaySection;

/// The topics the replay source subscribes to: the executor's wheel commands (lockstep).
pub const SUBSCRIBES: &[engram_bus::schema::Channel] = &[engram_bus::schema::Channel::Motor];

/// `config` with the sensor layout `replay.file` was recorded with, when it was recorded on
/// a robot (its config holds `source.layout`): the length and, unless `aravq.scale` is set,
/// ARAVQ's scaling from the robot's announced ranges. A simulated session gets `aravq.weights`
/// by the simulator's sensor names.
pub fn with_session_layout(
    config: &crate::config::PipelineConfig,
) -> Result<crate::config::PipelineConfig> {
    let Some(file) = &config.replay.file else {
        return Ok(config.clone());
    };
    let recorded = crate::config::PipelineConfig::of_session(file, &[])
        .with_context(|| format!("reading the config {} was recorded with", file.display()))?;
    let mut c = config.clone();
    let Some(layout) = recorded.source.layout else {
        // A simulated session: the simulator's sensors.
        let names = engram_sim::SENSOR_NAMES.map(String::from).to_vec();
        c.resolve_layout(&names, "(replay config)")?;
        return Ok(c);
    };
    if c.aravq.scale.is_identity() {
        // The scale the session's events were made with (its weights folded in already).
        c.aravq.scale = recorded.aravq.scale;
        c.aravq.weights.clear();
    }
    c.executor.frame_period = recorded.executor.frame_period;
    c.source.layout = Some(layout);
    let names = c.sensor_names().expect("the layout is set");
    c.resolve_layout(
        &names,
        &format!("{} (the layout it was recorded with)", file.display()),
    )?;
    Ok(c)
}

/// Publishes the session's frames until its end (or shutdown).
pub fn run(
    bus: &Bus,
    section: &ReplaySection,
    clock: ClockMode,
    wait_for: &[(String, usize)],
    peer_timeout: Duration,
    recorder: bool,
    dim: Option<usize>,
) -> Result<NodeReport> {
    let file = section
        .file
        .as_ref()
        .context("source.kind = \"replay\" needs replay.file")?;
    let mut source = engram_replay::ReplaySource::open(file, section.looping)
        .with_context(|| format!("opening the session {}", file.display()))?;
    if let Some(d) = source.damage() {
        eprintln!(
            "engram: {}: replaying the whole part of a damaged file: {d}",
            file.display()
        );
    }
    let mut report = NodeReport::new("replay");
    crate::launcher::note_replay_gaps(&mut report, file, &source);
    // The session's own length when it was recorded on a robot; the publisher grows for longer.
    let dim = dim.unwrap_or(engram_sim::SENSOR_LEN);
    let sensors_topic = bus.slice_topic::<SensorHeader>(topics::SENSORS)?;
    let sensors = sensors_topic.publisher(dim)?;
    let odometry_topic = bus.topic::<Odometry>(topics::ODOMETRY)?;
    let odometry = odometry_topic.publisher()?;
    let true_pose_topic = bus.topic::<TruePose>(topics::TRUE_POSE)?;
    let true_pose = true_pose_topic.publisher()?;
    let episode_topic = bus.topic::<EpisodeEvent>(topics::EPISODE)?;
    let episodes = episode_topic.publisher()?;
    let events_topic = bus.slice_topic::<engram_bus::EventHeader>(topics::EVENTS)?;
    let motor_topic = bus.topic::<MotorCommand>(topics::MOTOR)?;
    let motor = motor_topic.subscriber()?;
    let mut gate = (recorder && clock == ClockMode::Lockstep)
        .then(|| engram_bus::RecorderGate::open(bus))
        .transpose()?;

    engram_bus::wait_for_subscribers(wait_for, peer_timeout, |topic| {
        Some(match topic {
            topics::SENSORS => sensors_topic.subscriber_count(),
            topics::ODOMETRY => odometry_topic.subscriber_count(),
            topics::TRUE_POSE => true_pose_topic.subscriber_count(),
            topics::EPISODE => episode_topic.subscriber_count(),
            topics::EVENTS => events_topic.subscriber_count(),
            _ => return None,
        })
    })?;

    let t0 = Instant::now();
    let mut first_stamp: Option<u64> = None;
    while let Some(frame) = source.next_frame() {
        if shutdown::requested() {
            break;
        }
        let h = frame.sensors;
        if clock == ClockMode::Realtime {
            let first = *first_stamp.get_or_insert(h.stamp_ns);
            let due = Duration::from_nanos(
                ((h.stamp_ns.saturating_sub(first)) as f64 / section.rate.max(1e-6)) as u64,
            );
            if let Some(wait) = due.checked_sub(t0.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        let (ends, starts): (Vec<_>, Vec<_>) = frame
            .episode
            .iter()
            .partition(|e| e.kind() == Some(EpisodeKind::End));
        for e in starts {
            episodes.send(e)?;
            report.count(topics::EPISODE, e, &[]);
        }
        if let Some(o) = &frame.odometry {
            odometry.send(o)?;
            report.count(topics::ODOMETRY, o, &[]);
        }
        if let Some(p) = &frame.true_pose {
            true_pose.send(p)?;
            report.count(topics::TRUE_POSE, p, &[]);
        }
        sensors.send(&h, &frame.values)?;
        report.count(topics::SENSORS, &h, &frame.values);
        if clock == ClockMode::Lockstep {
            loop {
                match motor.recv(Some(peer_timeout)) {
                    Ok(m) if m.seq >= h.seq => break,
                    Ok(_) => continue,
                    Err(BusError::Shutdown) => return Ok(report),
                    Err(e) => return Err(e.into()),
                }
            }
            if let Some(gate) = gate.as_mut() {
                match gate.wait(h.seq, peer_timeout) {
                    Err(BusError::Shutdown) => return Ok(report),
                    r => r?,
                }
            }
        }
        for e in ends {
            episodes.send(e)?;
            report.count(topics::EPISODE, e, &[]);
        }
    }
    Ok(report)
}
