//! The policy node loop shared by the explorer and hosted learners: one `actions` answer per
//! ARAVQ event. The work is [`PolicyStage`]; this loop only receives, waits and sends.

use std::time::{Duration, Instant};

use engram_bus::{
    topics, ActionValues, Bus, BusError, ClockMode, EpisodeEvent, EventHeader, MotorCommand,
    NodeReport, SensorHeader,
};
use engram_plugin::PluginError;
use engram_task::{BehaviorSet, FeasibilityFilter};

pub use crate::stage::PolicyStage;

/// What a policy sees at an event.
#[derive(Debug, Clone, Copy)]
pub struct EventContext<'a> {
    /// The event entry.
    pub event: &'a EventHeader,
    /// The winning model vector.
    pub vector: &'a [f32],
    /// Feasibility mask at the event's own frame: bit k set when behavior k can run there. It is
    /// the mask the executor decides with at that frame (and publishes on `motor` with the same
    /// seq), computed by [`PolicyStage`] from the same `sensors` frames with the task's
    /// [`FeasibilityFilter`].
    pub feasible: u32,
    /// The behavior the executor ran on the frame before the event (its newest `motor`).
    pub running: u32,
    /// Switches the executor started in this episode before the event (from its `motor`
    /// commands: the running behavior changed to one other than the task's default).
    pub switches: u32,
}

/// A policy hosted by the node loop.
pub trait Policy {
    /// A new episode begins (recurrent state resets here).
    fn begin_episode(&mut self, episode: u32);
    /// Action values for an event; returns the chosen action.
    fn act(&mut self, ctx: &EventContext<'_>, values: &mut [f32]) -> Result<u32, PluginError>;
    /// The episode ended (or a reward was given) — online learners learn here.
    fn reward(&mut self, _msg: &EpisodeEvent) -> Result<(), PluginError> {
        Ok(())
    }
    /// Number of actions.
    fn n_actions(&self) -> usize;
    /// Called once at exit, for notes in the report.
    fn finish(&mut self, _report: &mut NodeReport) {}
    /// The node kind this policy runs as, which names its report. Default `policy`.
    fn name(&self) -> &str {
        "policy"
    }
}

/// Errors of the policy node.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// A bus operation failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The learner failed while the node ran.
    #[error("learner")]
    Learner(#[source] PluginError),
    /// A plugin could not be loaded or created.
    #[error(transparent)]
    Plugin(#[from] engram_plugin::PluginError),
}

/// The topics the policy node subscribes to (a source waits for these subscribers): the
/// feasibility mask comes from `sensors`, the switches started from `motor`.
pub const SUBSCRIBES: &[engram_bus::schema::Channel] = &[
    engram_bus::schema::Channel::Sensors,
    engram_bus::schema::Channel::Events,
    engram_bus::schema::Channel::Motor,
    engram_bus::schema::Channel::Episode,
];

/// Runs `policy` on `bus` until shutdown: every event entry with `is_event` gets an `actions`
/// answer with the same seq. `feasibility` is the task's filter (built from the pipeline's
/// executor config) and `behaviors` its behavior set; in lockstep the loop waits for the event's
/// `sensors` frame at most `peer_timeout`.
///
/// In realtime an answer that took longer than `frame_period` (the source's frame period) is an
/// overrun: the executor went on with the running behavior for at least one frame. The report
/// notes `overruns` and `slowest_event_us`, whatever the learner is written in.
pub fn run(
    bus: &Bus,
    policy: &mut dyn Policy,
    feasibility: Box<dyn FeasibilityFilter>,
    behaviors: &BehaviorSet,
    clock: ClockMode,
    peer_timeout: Duration,
    frame_period: Duration,
) -> Result<NodeReport, PolicyError> {
    let events = bus
        .slice_topic::<EventHeader>(topics::EVENTS)?
        .subscriber()?;
    let sensors = bus
        .slice_topic::<SensorHeader>(topics::SENSORS)?
        .subscriber()?;
    let episodes = bus.topic::<EpisodeEvent>(topics::EPISODE)?.subscriber()?;
    let motor = bus.topic::<MotorCommand>(topics::MOTOR)?.subscriber()?;
    let actions = bus.topic::<ActionValues>(topics::ACTIONS)?.publisher()?;
    let mut stage = PolicyStage::new(policy, feasibility, behaviors);
    let mut overruns = Overruns::default();
    'frames: loop {
        let sample = match events.recv(None) {
            Ok(s) => s,
            Err(BusError::Shutdown) => break,
            Err(e) => return Err(e.into()),
        };
        let ev = *sample.header();
        // The source sends `sensors` k before ARAVQ can answer it, so it is here by now; in
        // lockstep wait for it all the same rather than ever use another frame's mask.
        while let Some(s) = sensors.try_recv()? {
            stage.sensors(s.header(), s.values());
        }
        while clock == ClockMode::Lockstep && !stage.has_frame(ev.seq) {
            match sensors.recv(Some(peer_timeout)) {
                Ok(s) => stage.sensors(s.header(), s.values()),
                Err(BusError::Shutdown) => break 'frames,
                Err(e) => return Err(e.into()),
            }
        }
        // Episode messages precede the frames they concern, so they are all here by now; so is
        // `motor` k−1 (the source sent frame k only after it).
        while let Some(msg) = episodes.try_recv()? {
            stage.episode_message(&msg)?;
        }
        while let Some(m) = motor.try_recv()? {
            stage.motor(&m);
        }
        let started = Instant::now();
        if let Some(msg) = stage.event(&ev, sample.values())? {
            drop(sample);
            actions.send(&msg)?;
            overruns.answered(started.elapsed(), frame_period);
        }
    }
    while let Some(msg) = episodes.try_recv()? {
        stage.episode_message(&msg)?;
    }
    let mut report = stage.finish();
    if clock == ClockMode::Realtime {
        report.note("overruns", overruns.count);
        report.note("slowest_event_us", overruns.slowest.as_micros() as u64);
    }
    Ok(report)
}

/// Answers slower than the frame period, and the slowest one.
#[derive(Debug, Default)]
struct Overruns {
    count: u64,
    slowest: Duration,
}

impl Overruns {
    fn answered(&mut self, took: Duration, frame_period: Duration) {
        self.slowest = self.slowest.max(took);
        if took > frame_period {
            self.count += 1;
        }
    }
}

/// The explorer as a [`Policy`].
impl Policy for crate::Explorer {
    fn begin_episode(&mut self, _episode: u32) {}
    fn act(&mut self, ctx: &EventContext<'_>, values: &mut [f32]) -> Result<u32, PluginError> {
        let v = crate::Explorer::values(self, ctx.event.episode, ctx.switches);
        let n = values.len().min(v.len());
        values[..n].copy_from_slice(&v[..n]);
        Ok(crate::best_feasible(&v, ctx.feasible))
    }
    fn n_actions(&self) -> usize {
        crate::Explorer::n_actions(self)
    }
    fn name(&self) -> &str {
        "explore"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_answer_slower_than_the_frame_period_is_an_overrun() {
        let mut o = Overruns::default();
        let period = Duration::from_millis(200);
        o.answered(Duration::from_millis(3), period);
        o.answered(Duration::from_millis(200), period);
        o.answered(Duration::from_millis(450), period);
        o.answered(Duration::from_millis(10), period);
        assert_eq!(o.count, 1);
        assert_eq!(o.slowest, Duration::from_millis(450));
    }
}
