//! Topic names of a pipeline and what each carries.

/// `sensors`: [`crate::SensorHeader`] + `[f32]` values, source → aravq, executor, policy
/// (the feasibility mask at each event), recorder.
pub const SENSORS: &str = "sensors";
/// `odometry`: [`crate::Odometry`], source → executor, recorder.
pub const ODOMETRY: &str = "odometry";
/// `events`: [`crate::EventHeader`] + model vector, aravq → policy, executor, recorder.
pub const EVENTS: &str = "events";
/// `actions`: [`crate::ActionValues`], policy → executor, recorder.
pub const ACTIONS: &str = "actions";
/// `motor`: [`crate::MotorCommand`], executor → source, recorder.
pub const MOTOR: &str = "motor";
/// `episode`: [`crate::EpisodeEvent`], source (or `engram reward`) → all.
pub const EPISODE: &str = "episode";

/// `recorded`: [`crate::RecordedUpTo`], recorder → source, in lockstep only (the recorder's part
/// of the frame protocol; not itself recorded).
pub const RECORDED: &str = "recorded";

/// Every data topic of a pipeline, in flow order.
pub const ALL: [&str; 6] = [SENSORS, ODOMETRY, EVENTS, ACTIONS, MOTOR, EPISODE];

/// True for topics whose payload is an `[f32]` slice with a header.
pub fn is_slice(topic: &str) -> bool {
    topic == SENSORS || topic == EVENTS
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
        reason: format!("{e:?}"),
    })?;
    found.sort_by(|a, b| (&a.service, &a.pattern).cmp(&(&b.service, &b.pattern)));
    Ok(found)
}
