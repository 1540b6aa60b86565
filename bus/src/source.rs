//! What every source node (the simulator, a replayed session, a robot) opens and does around its
//! frames: the publishers of a frame, the startup barrier, the lockstep wait for the executor's
//! answer and the recorder's acknowledgement. The source's own work (a world, a file, a link)
//! stays in its crate; the bus side is written once, here — including the sensor guard: every
//! frame goes out through [`SourcePorts::send_sensors`], which applies the one rule for values a
//! sensor cannot have ([`crate::guard`]) and tells the recorder the counts.
//!
//! ```no_run
//! # fn main() -> Result<(), engram_bus::BusError> {
//! use std::time::Duration;
//! use engram_bus::source::{SourcePorts, SourceSpec};
//! use engram_bus::{Bus, SensorHeader};
//!
//! let bus = Bus::open("tmaze", "sim")?;
//! let mut ports = SourcePorts::open(&bus, &SourceSpec { dim: 5, ..Default::default() })?;
//! ports.wait_for_peers(&[("sensors".into(), 1)], Duration::from_secs(10))?;
//! let header = SensorHeader { seq: 0, stamp_ns: 0, episode: 0, len: 5 };
//! ports.send_sensors(&header, &[0.0; 5])?;
//! let answer = ports.await_motor(0, Duration::from_secs(10))?;
//! ports.await_recorder(0, Duration::from_secs(10))?;
//! # let _ = answer;
//! # Ok(()) }
//! ```

use std::time::{Duration, Instant};

use crate::guard::{FaultTally, SensorGuard, SensorRange};
use crate::schema::Channel;
use crate::{
    topics, Bus, BusError, EpisodeEvent, MotorCommand, Odometry, Publisher, RecorderGate,
    SensorHeader, SlicePublisher, Subscriber, TruePose,
};

/// Which ports a source opens.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SourceSpec {
    /// Most values per sensor frame (the publisher's slice length).
    pub dim: usize,
    /// It publishes `true_pose` (a simulator, a replayed simulator session; a robot cannot).
    pub true_pose: bool,
    /// It reads `episode` too (a robot: a person's ends and rewards).
    pub episode_in: bool,
    /// In lockstep a recorder is part of the pipeline: wait for its acknowledgements
    /// ([`RecorderGate`]).
    pub recorder_gate: bool,
}

impl Default for SourceSpec {
    fn default() -> Self {
        Self {
            dim: 1,
            true_pose: true,
            episode_in: false,
            recorder_gate: false,
        }
    }
}

/// A source's ports on the bus.
pub struct SourcePorts<'b> {
    bus: &'b Bus,
    /// `sensors`. Send through [`SourcePorts::send_sensors`], which guards the values.
    pub sensors: SlicePublisher<SensorHeader>,
    /// `odometry`.
    pub odometry: Publisher<Odometry>,
    /// `true_pose`, when [`SourceSpec::true_pose`].
    pub true_pose: Option<Publisher<TruePose>>,
    /// `episode`: starts and ends.
    pub episodes: Publisher<EpisodeEvent>,
    /// `episode` read back, when [`SourceSpec::episode_in`].
    pub episode_in: Option<Subscriber<EpisodeEvent>>,
    motor: Subscriber<MotorCommand>,
    gate: Option<RecorderGate>,
    true_pose_counted: bool,
    guard: SensorGuard,
    faults: Publisher<FaultTally>,
    /// `held_frames` of the last tally published.
    tallied: Option<u64>,
    guarded: Vec<f32>,
}

impl<'b> SourcePorts<'b> {
    /// Opens the ports `spec` asks for on `bus`.
    pub fn open(bus: &'b Bus, spec: &SourceSpec) -> Result<Self, BusError> {
        let episode = bus.topic::<EpisodeEvent>(topics::EPISODE)?;
        Ok(Self {
            bus,
            sensors: bus
                .slice_topic::<SensorHeader>(topics::SENSORS)?
                .publisher(spec.dim)?,
            odometry: bus.topic::<Odometry>(topics::ODOMETRY)?.publisher()?,
            true_pose: spec
                .true_pose
                .then(|| bus.topic::<TruePose>(topics::TRUE_POSE)?.publisher())
                .transpose()?,
            episodes: episode.publisher()?,
            episode_in: spec.episode_in.then(|| episode.subscriber()).transpose()?,
            motor: bus.topic::<MotorCommand>(topics::MOTOR)?.subscriber()?,
            gate: spec
                .recorder_gate
                .then(|| RecorderGate::open(bus))
                .transpose()?,
            true_pose_counted: spec.true_pose,
            guard: SensorGuard::finite_only(),
            faults: bus
                .topic::<FaultTally>(topics::SENSOR_FAULTS)?
                .publisher()?,
            tallied: None,
            guarded: Vec::with_capacity(spec.dim),
        })
    }

    /// Sets the channels' announced ranges for the guard (a robot's hello, the simulator's
    /// `[0, 1]`, a recorded robot's layout); until then it refuses non-finite values only.
    pub fn set_ranges(&mut self, ranges: Vec<SensorRange>) {
        self.guard.set_ranges(ranges);
    }

    /// The guard and its counts (note them into the source's report with
    /// [`SensorGuard::note`]).
    pub fn guard(&self) -> &SensorGuard {
        &self.guard
    }

    /// Publishes frame `header` on `sensors` with `values` guarded ([`crate::guard`]: a value a
    /// sensor cannot have is replaced by its channel's last good one and counted); returns the
    /// values as published (count those into the report). After the first frame and after
    /// every frame with a held value, the cumulative counts go to `sensor_faults`.
    pub fn send_sensors(
        &mut self,
        header: &SensorHeader,
        values: &[f32],
    ) -> Result<&[f32], BusError> {
        self.guarded.clear();
        self.guarded.extend_from_slice(values);
        self.guard.apply(&mut self.guarded);
        self.sensors.send(header, &self.guarded)?;
        publish_tally(&self.faults, &mut self.tallied, &self.guard)?;
        Ok(&self.guarded)
    }

    /// Publishes frame `header` on `sensors` with `values` that the source's own `guard`
    /// already passed (the simulator guards inside its stage, so the in-process runner is
    /// guarded too), and the guard's counts as [`SourcePorts::send_sensors`] does.
    pub fn send_guarded(
        &mut self,
        header: &SensorHeader,
        values: &[f32],
        guard: &SensorGuard,
    ) -> Result<(), BusError> {
        debug_assert!(
            values.iter().all(|v| v.is_finite()),
            "unguarded: {values:?}"
        );
        self.sensors.send(header, values)?;
        publish_tally(&self.faults, &mut self.tallied, guard)
    }

    /// Startup barrier: returns once every `(topic, wanted)` has that many subscribers, so no
    /// peer misses the first frame ([`crate::wait_for_subscribers`]). A topic the source does
    /// not publish or read is not waited for.
    pub fn wait_for_peers(
        &self,
        wanted: &[(String, usize)],
        timeout: Duration,
    ) -> Result<(), BusError> {
        crate::wait_for_subscribers(wanted, timeout, |topic| {
            let channel = Channel::from_name(topic).ok()?;
            if channel == Channel::TruePose && !self.true_pose_counted {
                return None;
            }
            crate::subscriber_count(self.bus, channel).ok()
        })
    }

    /// Lockstep: the executor's answer to frame `seq` (answers to older frames are stale and
    /// skipped). [`BusError::Timeout`] after `timeout`, [`BusError::Shutdown`] on Ctrl-C.
    pub fn await_motor(&self, seq: u64, timeout: Duration) -> Result<MotorCommand, BusError> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let m = self.motor.recv(Some(left))?;
            if m.seq == seq {
                return Ok(m);
            }
        }
    }

    /// Realtime: the newest motor command of `episode` that came since the last look, if any.
    pub fn newest_motor(&self, episode: u32) -> Result<Option<MotorCommand>, BusError> {
        let mut newest = None;
        while let Some(m) = self.motor.try_recv()? {
            if m.episode == episode {
                newest = Some(m);
            }
        }
        Ok(newest)
    }

    /// With a recorder gate: returns once the recorder may take frame `seq` without a loss
    /// ([`RecorderGate::wait`]); at once without one.
    pub fn await_recorder(&mut self, seq: u64, timeout: Duration) -> Result<(), BusError> {
        match self.gate.as_mut() {
            Some(gate) => gate.wait(seq, timeout),
            None => Ok(()),
        }
    }
}

/// Sends `guard`'s tally when it changed since the last one sent (or none was).
fn publish_tally(
    publisher: &Publisher<FaultTally>,
    tallied: &mut Option<u64>,
    guard: &SensorGuard,
) -> Result<(), BusError> {
    if *tallied != Some(guard.held_frames()) {
        publisher.send(&guard.tally())?;
        *tallied = Some(guard.held_frames());
    }
    Ok(())
}
