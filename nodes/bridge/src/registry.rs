//! Everything the bridge knows about engram's topics, in one place: which topics exist, their
//! ROS 2 type names and `ros2msg` schema texts, their CDR encoding (the recordings' own,
//! [`engram_bus::schema`]), and the typed iceoryx2 ports that carry them on the local bus.
//!
//! The rest of the crate sees only [`Channel`], [`Message`] and the two port types here, so a
//! change to the bus's topic registry is a change to this file alone.

use engram_bus::schema::SchemaError;
pub use engram_bus::schema::{Channel, Message};
use engram_bus::{EpisodeKind, NodeReport};

/// The channel of bus topic `name` (`sensors`, …); only engram's data topics are bridged.
pub fn channel(name: &str) -> Option<Channel> {
    Channel::ALL.into_iter().find(|c| c.name() == name)
}

/// Names of every topic that can be bridged, for error messages.
pub fn topic_names() -> Vec<&'static str> {
    Channel::ALL.iter().map(|c| c.name()).collect()
}

/// The ROS 2 type name of `channel` (`engram_msgs/msg/SensorFrame`).
pub fn type_name(channel: Channel) -> &'static str {
    channel.schema_name()
}

/// The `ros2msg` schema text of `channel`, dependencies included, as recordings carry it.
pub fn schema_text(channel: Channel) -> &'static str {
    channel.schema_text()
}

/// CDR of `msg`, exactly as a recording holds it.
pub fn encode(msg: &Message, out: &mut Vec<u8>) -> Result<(), SchemaError> {
    out.clear();
    msg.encode(out)
}

/// The message of `channel` in CDR `bytes`; any garbage is an error, never a panic.
pub fn decode(channel: Channel, bytes: &[u8]) -> Result<Message, SchemaError> {
    Message::decode(channel, bytes)
}

/// Where `msg` falls in lockstep order: (frame seq, rank within the frame). Within a frame the
/// source publishes an episode start, `odometry`, `sensors`; then come `events`, `actions`,
/// `motor`, and last a reward or the episode's end. In lockstep every message is published
/// after every message with a smaller key, so sorting by it restores publication order.
pub fn order_key(msg: &Message) -> (u64, u8) {
    let rank = match msg {
        Message::Episode(e) if e.kind() == Some(EpisodeKind::Start) => 0,
        // Published between the two; no node waits on it, so its place beside odometry is enough.
        Message::Odometry(_) | Message::TruePose(_) => 1,
        Message::Sensors { .. } => 2,
        Message::Events { .. } => 3,
        Message::Actions(_) => 4,
        Message::Motor(_) => 5,
        Message::Episode(e) if e.kind() == Some(EpisodeKind::End) => 7,
        Message::Episode(_) => 6,
    };
    (msg.seq(), rank)
}

/// True for the topics a source publishes unprompted (`sensors`, `odometry`, `episode`,
/// `true_pose`); the others answer them. The bridge subscribes to these only once the peer is there, so the
/// source's startup barrier (which counts the bridge) holds its first frame until then.
pub fn from_source(channel: Channel) -> bool {
    matches!(
        channel,
        Channel::Sensors | Channel::Odometry | Channel::Episode | Channel::TruePose
    )
}

/// True for an episode's end.
pub fn is_episode_end(msg: &Message) -> bool {
    matches!(msg, Message::Episode(e) if e.kind() == Some(EpisodeKind::End))
}

/// True for a `motor` command (the end of a lockstep frame).
pub fn is_motor(msg: &Message) -> bool {
    matches!(msg, Message::Motor(_))
}

/// Counts `msg` into `report` as a node publishing it would (same bytes, same digest).
pub fn count(report: &mut NodeReport, msg: &Message) {
    let topic = msg.topic().name();
    match msg {
        Message::Sensors { header, values } => report.count(topic, header, values),
        Message::Odometry(m) => report.count(topic, m, &[]),
        Message::Events {
            header,
            model_vector,
        } => report.count(topic, header, model_vector),
        Message::Actions(m) => report.count(topic, m, &[]),
        Message::Motor(m) => report.count(topic, m, &[]),
        Message::Episode(m) => report.count(topic, m, &[]),
        Message::TruePose(m) => report.count(topic, m, &[]),
    }
}
