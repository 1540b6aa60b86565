//! The policy node loop shared by the explorer and hosted learners: one `actions` answer per
//! ARAVQ event.

use engram_bus::{
    topics, ActionValues, Bus, BusError, EpisodeEvent, EventHeader, MotorCommand, NodeReport,
    MAX_ACTIONS,
};

/// What a policy sees at an event.
#[derive(Debug, Clone, Copy)]
pub struct EventContext<'a> {
    /// The event entry.
    pub event: &'a EventHeader,
    /// The winning model vector.
    pub vector: &'a [f32],
    /// Feasibility mask of the newest motor command (the frame before the event).
    pub feasible: u32,
}

/// A policy hosted by the node loop.
pub trait Policy {
    /// A new episode begins (recurrent state resets here).
    fn begin_episode(&mut self, episode: u32);
    /// Action values for an event; returns the chosen action.
    fn act(&mut self, ctx: &EventContext<'_>, values: &mut [f32]) -> Result<u32, String>;
    /// The episode ended (or a reward was given) — online learners learn here.
    fn reward(&mut self, _msg: &EpisodeEvent) -> Result<(), String> {
        Ok(())
    }
    /// Number of actions.
    fn n_actions(&self) -> usize;
    /// Called once at exit, for notes in the report.
    fn finish(&mut self, _report: &mut NodeReport) {}
}

/// Errors of the policy node.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// A bus operation failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The learner failed.
    #[error("learner: {0}")]
    Learner(String),
    /// A plugin could not be loaded or created.
    #[error(transparent)]
    Plugin(#[from] engram_plugin::PluginError),
}

/// Runs `policy` on `bus` until shutdown: every event entry with `is_event` gets an `actions`
/// answer with the same seq.
pub fn run(bus: &Bus, policy: &mut dyn Policy, name: &str) -> Result<NodeReport, PolicyError> {
    let events = bus
        .slice_topic::<EventHeader>(topics::EVENTS)?
        .subscriber()?;
    let episodes = bus.topic::<EpisodeEvent>(topics::EPISODE)?.subscriber()?;
    let motor = bus.topic::<MotorCommand>(topics::MOTOR)?.subscriber()?;
    let actions = bus.topic::<ActionValues>(topics::ACTIONS)?.publisher()?;
    let mut report = NodeReport::new(name);
    let mut episode = u32::MAX;
    let mut feasible = u32::MAX;
    let n = policy.n_actions().min(MAX_ACTIONS);
    loop {
        let sample = match events.recv(None) {
            Ok(s) => s,
            Err(BusError::Shutdown) => break,
            Err(e) => return Err(e.into()),
        };
        while let Some(m) = motor.try_recv()? {
            feasible = m.feasible_mask;
        }
        // Episode messages precede the frames they concern, so they are all here by now.
        while let Some(msg) = episodes.try_recv()? {
            policy.reward(&msg).map_err(PolicyError::Learner)?;
        }
        let ev = *sample.header();
        if ev.episode != episode {
            episode = ev.episode;
            policy.begin_episode(episode);
            feasible = u32::MAX;
        }
        if ev.is_event == 0 || ev.winner < 0 {
            continue;
        }
        let mut values = [0.0f32; MAX_ACTIONS];
        let ctx = EventContext {
            event: &ev,
            vector: sample.values(),
            feasible,
        };
        let action = policy
            .act(&ctx, &mut values[..n])
            .map_err(PolicyError::Learner)?;
        drop(sample);
        let msg = ActionValues {
            seq: ev.seq,
            stamp_ns: ev.stamp_ns,
            episode: ev.episode,
            action,
            n_actions: n as u32,
            _reserved: 0,
            values,
        };
        actions.send(&msg)?;
        report.count(topics::ACTIONS, &msg, &[]);
    }
    while let Some(msg) = episodes.try_recv()? {
        policy.reward(&msg).map_err(PolicyError::Learner)?;
    }
    policy.finish(&mut report);
    Ok(report)
}

/// The explorer as a [`Policy`].
impl Policy for crate::Explorer {
    fn begin_episode(&mut self, _episode: u32) {}
    fn act(&mut self, ctx: &EventContext<'_>, values: &mut [f32]) -> Result<u32, String> {
        let v = crate::Explorer::values(self, ctx.event.episode);
        values[..3].copy_from_slice(&v);
        Ok(crate::best_feasible(&v, ctx.feasible))
    }
    fn n_actions(&self) -> usize {
        3
    }
}
