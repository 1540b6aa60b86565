//! Everything the bridge knows about engram's topics, in one place: which topics exist, their
//! ROS 2 type names and `ros2msg` schema texts, their CDR encoding (the recordings' own,
//! [`engram_bus::schema`]), and the typed iceoryx2 ports that carry them on the local bus.
//!
//! The rest of the crate sees only [`Channel`], [`Message`] and the two port types here, so a
//! change to the bus's topic registry is a change to this file alone.

use engram_bus::schema::SchemaError;
pub use engram_bus::schema::{Channel, Message};
use engram_bus::{
    topics, ActionValues, Bus, BusError, EpisodeEvent, EpisodeKind, EventHeader, MotorCommand,
    NodeReport, Odometry, SensorHeader,
};
use iceoryx2::port::listener::Listener;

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
        Message::Odometry(_) => 1,
        Message::Sensors { .. } => 2,
        Message::Events { .. } => 3,
        Message::Actions(_) => 4,
        Message::Motor(_) => 5,
        Message::Episode(e) if e.kind() == Some(EpisodeKind::End) => 7,
        Message::Episode(_) => 6,
    };
    (msg.seq(), rank)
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
    }
}

/// A subscriber on the local bus that yields any topic's samples as [`Message`]s.
pub enum LocalSubscriber {
    /// `sensors`.
    Sensors(engram_bus::SliceSubscriber<SensorHeader>),
    /// `odometry`.
    Odometry(engram_bus::Subscriber<Odometry>),
    /// `events`.
    Events(engram_bus::SliceSubscriber<EventHeader>),
    /// `actions`.
    Actions(engram_bus::Subscriber<ActionValues>),
    /// `motor`.
    Motor(engram_bus::Subscriber<MotorCommand>),
    /// `episode`.
    Episode(engram_bus::Subscriber<EpisodeEvent>),
}

impl LocalSubscriber {
    /// Subscribes to `channel` on `bus`.
    pub fn open(bus: &Bus, channel: Channel) -> Result<Self, BusError> {
        Ok(match channel {
            Channel::Sensors => Self::Sensors(
                bus.slice_topic::<SensorHeader>(topics::SENSORS)?
                    .subscriber()?,
            ),
            Channel::Odometry => Self::Odometry(bus.topic(topics::ODOMETRY)?.subscriber()?),
            Channel::Events => Self::Events(
                bus.slice_topic::<EventHeader>(topics::EVENTS)?
                    .subscriber()?,
            ),
            Channel::Actions => Self::Actions(bus.topic(topics::ACTIONS)?.subscriber()?),
            Channel::Motor => Self::Motor(bus.topic(topics::MOTOR)?.subscriber()?),
            Channel::Episode => Self::Episode(bus.topic(topics::EPISODE)?.subscriber()?),
        })
    }

    /// The next sample, if one is waiting; never blocks.
    pub fn try_recv(&self) -> Result<Option<Message>, BusError> {
        Ok(match self {
            Self::Sensors(s) => s.try_recv()?.map(|x| Message::Sensors {
                header: *x.header(),
                values: x.values().to_vec(),
            }),
            Self::Odometry(s) => s.try_recv()?.map(Message::Odometry),
            Self::Events(s) => s.try_recv()?.map(|x| Message::Events {
                header: *x.header(),
                model_vector: x.values().to_vec(),
            }),
            Self::Actions(s) => s.try_recv()?.map(Message::Actions),
            Self::Motor(s) => s.try_recv()?.map(Message::Motor),
            Self::Episode(s) => s.try_recv()?.map(Message::Episode),
        })
    }

    /// The wake-up listener, for a WaitSet.
    pub fn listener(&self) -> &Listener<engram_bus::Ipc> {
        match self {
            Self::Sensors(s) => s.listener(),
            Self::Odometry(s) => s.listener(),
            Self::Events(s) => s.listener(),
            Self::Actions(s) => s.listener(),
            Self::Motor(s) => s.listener(),
            Self::Episode(s) => s.listener(),
        }
    }

    /// Samples lost on the local bus before the bridge took them.
    pub fn lost(&self) -> u64 {
        match self {
            Self::Sensors(s) => s.lost(),
            Self::Odometry(s) => s.lost(),
            Self::Events(s) => s.lost(),
            Self::Actions(s) => s.lost(),
            Self::Motor(s) => s.lost(),
            Self::Episode(s) => s.lost(),
        }
    }
}

/// A publisher on the local bus for one topic's [`Message`]s.
pub enum LocalPublisher {
    /// `sensors`.
    Sensors(engram_bus::SlicePublisher<SensorHeader>),
    /// `odometry`.
    Odometry(engram_bus::Publisher<Odometry>),
    /// `events`.
    Events(engram_bus::SlicePublisher<EventHeader>),
    /// `actions`.
    Actions(engram_bus::Publisher<ActionValues>),
    /// `motor`.
    Motor(engram_bus::Publisher<MotorCommand>),
    /// `episode`.
    Episode(engram_bus::Publisher<EpisodeEvent>),
}

impl LocalPublisher {
    /// A publisher of `channel` on `bus`; slices carry at most `max_values` values.
    pub fn open(bus: &Bus, channel: Channel, max_values: usize) -> Result<Self, BusError> {
        Ok(match channel {
            Channel::Sensors => Self::Sensors(
                bus.slice_topic::<SensorHeader>(topics::SENSORS)?
                    .publisher(max_values)?,
            ),
            Channel::Odometry => Self::Odometry(bus.topic(topics::ODOMETRY)?.publisher()?),
            Channel::Events => Self::Events(
                bus.slice_topic::<EventHeader>(topics::EVENTS)?
                    .publisher(max_values)?,
            ),
            Channel::Actions => Self::Actions(bus.topic(topics::ACTIONS)?.publisher()?),
            Channel::Motor => Self::Motor(bus.topic(topics::MOTOR)?.publisher()?),
            Channel::Episode => Self::Episode(bus.topic(topics::EPISODE)?.publisher()?),
        })
    }

    /// Publishes `msg`, which must be of this publisher's topic (else a `BusError::Send`).
    pub fn send(&self, msg: &Message) -> Result<(), BusError> {
        match (self, msg) {
            (Self::Sensors(p), Message::Sensors { header, values }) => {
                p.send(header, values)?;
            }
            (Self::Odometry(p), Message::Odometry(m)) => {
                p.send(m)?;
            }
            (
                Self::Events(p),
                Message::Events {
                    header,
                    model_vector,
                },
            ) => {
                p.send(header, model_vector)?;
            }
            (Self::Actions(p), Message::Actions(m)) => {
                p.send(m)?;
            }
            (Self::Motor(p), Message::Motor(m)) => {
                p.send(m)?;
            }
            (Self::Episode(p), Message::Episode(m)) => {
                p.send(m)?;
            }
            (_, m) => {
                return Err(BusError::Send {
                    topic: m.topic().name().to_string(),
                    reason: "a message of another topic given to this publisher".into(),
                })
            }
        }
        Ok(())
    }
}

/// How many subscribers `channel` has on `bus` now.
pub fn subscriber_count(bus: &Bus, channel: Channel) -> Result<usize, BusError> {
    Ok(match channel {
        Channel::Sensors => bus
            .slice_topic::<SensorHeader>(topics::SENSORS)?
            .subscriber_count(),
        Channel::Odometry => bus.topic::<Odometry>(topics::ODOMETRY)?.subscriber_count(),
        Channel::Events => bus
            .slice_topic::<EventHeader>(topics::EVENTS)?
            .subscriber_count(),
        Channel::Actions => bus
            .topic::<ActionValues>(topics::ACTIONS)?
            .subscriber_count(),
        Channel::Motor => bus.topic::<MotorCommand>(topics::MOTOR)?.subscriber_count(),
        Channel::Episode => bus
            .topic::<EpisodeEvent>(topics::EPISODE)?
            .subscriber_count(),
    })
}
