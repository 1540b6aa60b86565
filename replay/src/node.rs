//! `source.kind = "replay"`: a recorded session as a pipeline's source node. ARAVQ, the policy
//! and the executor run on the recorded sensors; the executor's motor commands go nowhere (the
//! robot in the file already moved), but in lockstep the source still waits for them so every
//! stage answers every frame. The bus side is [`engram_bus::source`], as for every source.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use engram_bus::source::{SourcePorts, SourceSpec};
use engram_bus::{shutdown, topics, Bus, BusError, ClockMode, EpisodeKind, NodeReport};

use crate::{ReplayError, ReplaySource};

/// The topics the replay source subscribes to: the executor's wheel commands (lockstep).
pub const SUBSCRIBES: &[engram_bus::schema::Channel] = &[engram_bus::schema::Channel::Motor];

/// How the replay source runs.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayNodeOptions {
    /// The session.
    pub file: PathBuf,
    /// Start again at the end.
    pub looping: bool,
    /// Speed over the recorded timing, in realtime.
    pub rate: f64,
    /// Lockstep or realtime.
    pub clock: ClockMode,
    /// Subscribers per topic to wait for before the first frame.
    pub wait_for: Vec<(String, usize)>,
    /// Longest wait for those subscribers and (lockstep) for each answer.
    pub peer_timeout: Duration,
    /// A recorder is part of the pipeline (in lockstep the source waits for it).
    pub recorder: bool,
    /// Values per frame the session holds (the publisher grows for longer frames).
    pub dim: usize,
    /// The channels' announced ranges the session was recorded with (a robot's layout, the
    /// simulator's `[0, 1]`): the sensor guard holds values outside them, as it did live.
    pub ranges: Vec<engram_bus::guard::SensorRange>,
    /// The channels' names, for the guard's counts in the report.
    pub names: Vec<String>,
}

/// What a replay node's errors are.
#[derive(Debug, thiserror::Error)]
pub enum ReplayNodeError {
    /// The session.
    #[error("opening the session {}: {source}", file.display())]
    Open {
        /// The file.
        file: PathBuf,
        /// Why.
        source: ReplayError,
    },
    /// The bus.
    #[error(transparent)]
    Bus(#[from] BusError),
}

/// Notes in `report` (and says on stderr) what the session's reader left out of `file`.
pub fn note_gaps(report: &mut NodeReport, file: &std::path::Path, source: &ReplaySource) {
    if source.skipped_frames() > 0 {
        eprintln!(
            "engram: {}: {} frames without odometry left out",
            file.display(),
            source.skipped_frames()
        );
        report.note("skipped_frames", source.skipped_frames());
    }
    if source.closed_episodes() > 0 {
        eprintln!(
            "engram: {}: {} episodes without an end (the file is cut off or lost messages) end \
             as aborted",
            file.display(),
            source.closed_episodes()
        );
        report.note("aborted_episodes", source.closed_episodes());
    }
}

/// Publishes the session's frames on `bus` until its end (or shutdown).
pub fn run(bus: &Bus, options: &ReplayNodeOptions) -> Result<NodeReport, ReplayNodeError> {
    let file = &options.file;
    let mut source =
        ReplaySource::open(file, options.looping).map_err(|source| ReplayNodeError::Open {
            file: file.clone(),
            source,
        })?;
    if let Some(d) = source.damage() {
        eprintln!(
            "engram: {}: replaying the whole part of a damaged file: {d}",
            file.display()
        );
    }
    let mut report = NodeReport::new("replay");
    note_gaps(&mut report, file, &source);
    let lockstep = options.clock == ClockMode::Lockstep;
    let spec = SourceSpec {
        dim: options.dim,
        true_pose: true,
        episode_in: false,
        recorder_gate: options.recorder && lockstep,
    };
    let mut ports = SourcePorts::open(bus, &spec)?;
    // A session recorded before the guard, or by another tool, may hold values a sensor cannot
    // have: they are held as a live source holds them.
    ports.set_ranges(options.ranges.clone());
    ports.wait_for_peers(&options.wait_for, options.peer_timeout)?;

    let t0 = Instant::now();
    let mut first_stamp: Option<u64> = None;
    while let Some(frame) = source.next_frame() {
        if shutdown::requested() {
            break;
        }
        let h = frame.sensors;
        if !lockstep {
            let first = *first_stamp.get_or_insert(h.stamp_ns);
            let due = Duration::from_nanos(
                ((h.stamp_ns.saturating_sub(first)) as f64 / options.rate.max(1e-6)) as u64,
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
            ports.episodes.send(e)?;
            report.count(topics::EPISODE, e, &[]);
        }
        if let Some(o) = &frame.odometry {
            ports.odometry.send(o)?;
            report.count(topics::ODOMETRY, o, &[]);
        }
        if let (Some(p), Some(publisher)) = (&frame.true_pose, &ports.true_pose) {
            publisher.send(p)?;
            report.count(topics::TRUE_POSE, p, &[]);
        }
        let values = ports.send_sensors(&h, &frame.values)?;
        report.count(topics::SENSORS, &h, values);
        if lockstep {
            let answered = ports
                .await_motor(h.seq, options.peer_timeout)
                .and_then(|_| ports.await_recorder(h.seq, options.peer_timeout));
            match answered {
                Err(BusError::Shutdown) => break,
                r => r?,
            }
        }
        for e in ends {
            ports.episodes.send(e)?;
            report.count(topics::EPISODE, e, &[]);
        }
    }
    ports.guard().note(&mut report, &options.names);
    Ok(report)
}
