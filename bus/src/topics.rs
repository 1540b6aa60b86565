//! Topic names of a pipeline and what each carries.
//!
//! The data topics are declared once, in the registry ([`crate::schema::Channel`]); these are
//! their names, and who publishes and takes each.

use crate::schema::Channel;

/// `sensors`: [`crate::SensorHeader`] + `[f32]` values, source → aravq, executor, policy
/// (the feasibility mask at each event), recorder.
pub const SENSORS: &str = Channel::Sensors.name();
/// `odometry`: [`crate::Odometry`], source → executor, recorder.
pub const ODOMETRY: &str = Channel::Odometry.name();
/// `events`: [`crate::EventHeader`] + model vector, aravq → policy, executor, recorder.
pub const EVENTS: &str = Channel::Events.name();
/// `actions`: [`crate::ActionValues`], policy → executor, recorder.
pub const ACTIONS: &str = Channel::Actions.name();
/// `motor`: [`crate::MotorCommand`], executor → source, recorder.
pub const MOTOR: &str = Channel::Motor.name();
/// `episode`: [`crate::EpisodeEvent`], source (or `engram reward`) → all.
pub const EPISODE: &str = Channel::Episode.name();
/// `true_pose`: [`crate::TruePose`], a simulated source → recorder, view (scenes and evaluation;
/// no learning node reads it).
pub const TRUE_POSE: &str = Channel::TruePose.name();

/// `recorded`: [`crate::RecordedUpTo`], recorder → source, in lockstep only (the recorder's part
/// of the frame protocol; not itself recorded).
pub const RECORDED: &str = "recorded";

/// `sensor_faults`: [`crate::guard::FaultTally`], source → recorder: the source's cumulative
/// counts of the sensor values its guard held (not itself recorded: the recorder writes the
/// newest into the recording's metadata).
pub const SENSOR_FAULTS: &str = "sensor_faults";

/// Every data topic of a pipeline, in flow order (the names of [`Channel::ALL`]).
pub const ALL: [&str; Channel::ALL.len()] = {
    let mut names = [""; Channel::ALL.len()];
    let mut i = 0;
    while i < names.len() {
        names[i] = Channel::ALL[i].name();
        i += 1;
    }
    names
};

/// True for topics whose payload is an `[f32]` slice with a header.
pub fn is_slice(topic: &str) -> bool {
    Channel::from_name(topic).is_ok_and(Channel::is_slice)
}

/// A topic found on the bus.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// Full service name, `engram/<pipeline>/<topic>`.
    pub service: String,
    /// The messaging pattern (`publish-subscribe` or `event`).
    pub pattern: String,
}

/// Lists the services of `pipeline` that exist now.
pub fn list(pipeline: &str) -> Result<Vec<TopicInfo>, crate::BusError> {
    use iceoryx2::prelude::*;
    let config = crate::channel::iceoryx2_config(pipeline)?;
    let mut found = Vec::new();
    let result = crate::Ipc::list(&config, |details| {
        let name = details.static_details.name().to_string();
        let pattern = match details.static_details.messaging_pattern() {
            iceoryx2::service::static_config::messaging_pattern::MessagingPattern::PublishSubscribe(_) => {
                "publish-subscribe"
            }
            iceoryx2::service::static_config::messaging_pattern::MessagingPattern::Event(_) => "event",
            _ => "other",
        };
        found.push(TopicInfo {
            service: name,
            pattern: pattern.to_string(),
        });
        CallbackProgression::Continue
    });
    result.map_err(|e| crate::BusError::Open {
        topic: format!("engram/{pipeline}/*"),
        what: "service list",
        source: e.into(),
    })?;
    found.sort_by(|a, b| (&a.service, &a.pattern).cmp(&(&b.service, &b.pattern)));
    Ok(found)
}
