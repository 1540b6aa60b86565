//! ROS 2 message definitions (`ros2msg`) and CDR encoding of engram's message types, defined
//! once here and shared by the recorder and replay.
//!
//! A recorded session is an MCAP file with the ROS 2 profile: every channel carries one of the
//! [`Channel`]s below, its schema is the `ros2msg` text of [`Channel::schema_text`] (with the
//! `builtin_interfaces/Time` dependency appended after a `====` separator, as ROS 2 writes its
//! MCAP files), and every message is CDR: little-endian, the 4-byte encapsulation header
//! `00 01 00 00`, then the fields with XCDR1 alignment (a primitive of size n starts at an offset
//! that is a multiple of n, counted from the end of the encapsulation header; a sequence is a
//! `uint32` element count followed by the elements).
//!
//! | bus topic | MCAP topic | schema |
//! |---|---|---|
//! | `sensors` | `/sensors` | `engram_msgs/msg/SensorFrame` |
//! | `odometry` | `/odometry` | `engram_msgs/msg/Odometry` |
//! | `events` | `/events` | `engram_msgs/msg/Event` |
//! | `actions` | `/actions` | `engram_msgs/msg/ActionValues` |
//! | `motor` | `/motor` | `engram_msgs/msg/MotorCommand` |
//! | `episode` | `/episode` | `engram_msgs/msg/EpisodeEvent` |
//!
//! Every message starts with `builtin_interfaces/Time stamp` (the bus's `stamp_ns` split into
//! seconds and nanoseconds), then `uint64 seq` and `uint32 episode`. The `_reserved` padding
//! fields of the bus types are not recorded and decode as 0. `ActionValues::values` records its
//! first `n_actions` entries only.
//!
//! ```
//! use engram_bus::schema::{Channel, Message};
//! use engram_bus::SensorHeader;
//!
//! let header = SensorHeader { seq: 3, stamp_ns: 1_500_000_000, episode: 0, len: 2 };
//! let mut bytes = Vec::new();
//! engram_bus::schema::encode_sensors(&header, &[0.25, 1.0], &mut bytes).unwrap();
//! assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
//! let back = Message::decode(Channel::Sensors, &bytes).unwrap();
//! assert_eq!(back, Message::Sensors { header, values: vec![0.25, 1.0] });
//! ```

use crate::messages::{
    ActionValues, EpisodeEvent, EventHeader, MotorCommand, Odometry, SensorHeader, MAX_ACTIONS,
};
use crate::topics;

/// MCAP profile of a recorded session.
pub const PROFILE: &str = "ros2";
/// MCAP message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "cdr";
/// MCAP schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// The CDR encapsulation header: CDR, little-endian, no options.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

const NS_PER_SEC: u64 = 1_000_000_000;

/// The separator line ROS 2 puts between a message definition and each dependency.
const SEPARATOR: &str =
    "================================================================================";

macro_rules! with_time {
    ($body:expr) => {
        concat!(
            $body,
            "================================================================================\n",
            "MSG: builtin_interfaces/Time\n",
            "# Time since the start of the session's clock (simulated or wall clock).\n",
            "int32 sec\n",
            "uint32 nanosec\n",
        )
    };
}

const SENSOR_FRAME_MSG: &str = with_time!(
    "# One sensor frame of an engram source (topic `sensors`).\n\
builtin_interfaces/Time stamp\n\
# Frame number, counting from 0 over the whole session.\n\
uint64 seq\n\
# Episode this frame belongs to, counting from 0.\n\
uint32 episode\n\
# Sensor values; in the T-maze: ir_left_front, ir_left_rear, ir_right_front, ir_right_rear, light.\n\
float32[] values\n"
);

const ODOMETRY_MSG: &str = with_time!(
    "# Pose estimate from wheel encoders (topic `odometry`).\n\
builtin_interfaces/Time stamp\n\
uint64 seq\n\
uint32 episode\n\
# Position in the odometry frame, m (reset at each episode start).\n\
float64 x\n\
float64 y\n\
# Heading, rad, counter-clockwise from the start heading.\n\
float64 theta\n\
# Forward speed, m/s.\n\
float64 v\n\
# Turn rate, rad/s.\n\
float64 omega\n"
);

const EVENT_MSG: &str = with_time!(
    "# ARAVQ's output for one sensor frame (topic `events`).\n\
builtin_interfaces/Time stamp\n\
uint64 seq\n\
uint32 episode\n\
# Index of the winning model vector, -1 when there is none.\n\
int32 winner\n\
# Number of model vectors after this frame.\n\
uint32 model_count\n\
# The winner changed at this frame.\n\
bool is_event\n\
# The input buffer was stable at this frame.\n\
bool stable\n\
# A model vector was allocated at this frame.\n\
bool allocated\n\
# The winning model vector (empty when there is no winner).\n\
float32[] model_vector\n"
);

const ACTION_VALUES_MSG: &str = with_time!(
    "# The policy's answer to an event (topic `actions`).\n\
builtin_interfaces/Time stamp\n\
uint64 seq\n\
uint32 episode\n\
# The chosen behavior (index).\n\
uint32 action\n\
# Advantage value per behavior.\n\
float32[] values\n"
);

const MOTOR_COMMAND_MSG: &str = with_time!(
    "# A wheel command from the executor (topic `motor`).\n\
builtin_interfaces/Time stamp\n\
uint64 seq\n\
uint32 episode\n\
# Behavior actually running (index).\n\
uint32 behavior\n\
# Bit k set when behavior k was feasible at this frame.\n\
uint32 feasible_mask\n\
# This frame was an event at which a behavior was (re)chosen.\n\
bool decision\n\
# Wheel speeds, m/s.\n\
float32 left\n\
float32 right\n"
);

const EPISODE_EVENT_MSG: &str = with_time!(
    "# Episode boundaries and rewards (topic `episode`).\n\
uint8 KIND_START=0\n\
uint8 KIND_END=1\n\
uint8 KIND_REWARD=2\n\
uint8 OUTCOME_NONE=0\n\
uint8 OUTCOME_CORRECT=1\n\
uint8 OUTCOME_WRONG=2\n\
uint8 OUTCOME_TIMEOUT=3\n\
uint8 OUTCOME_ABORTED=4\n\
builtin_interfaces/Time stamp\n\
uint64 seq\n\
uint32 episode\n\
uint8 kind\n\
uint8 outcome\n\
# 1 when the cue (lamp) was on, 0 when off, 4294967295 when unknown.\n\
uint32 cue\n\
float32 reward\n\
# Frames in the episode so far.\n\
uint32 frames\n"
);

// The macro spells the separator out (concat! needs literals); keep the two in step.
const _: () = assert!(SEPARATOR.len() == 80);

/// Errors of CDR encoding and decoding.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SchemaError {
    /// A stamp too large for `builtin_interfaces/Time` (`int32` seconds).
    #[error("{topic} seq {seq}: stamp {stamp_ns} ns does not fit builtin_interfaces/Time (int32 seconds)")]
    StampOutOfRange {
        /// Bus topic.
        topic: &'static str,
        /// Sequence number of the message.
        seq: u64,
        /// The stamp.
        stamp_ns: u64,
    },
    /// A header's `len` disagrees with its payload.
    #[error("{topic} seq {seq}: header says {header_len} values but the payload has {got}")]
    LengthMismatch {
        /// Bus topic.
        topic: &'static str,
        /// Sequence number of the message.
        seq: u64,
        /// `len` of the header.
        header_len: u32,
        /// Length of the payload.
        got: usize,
    },
    /// A field holds a value its recorded type cannot carry.
    #[error(
        "{topic} seq {seq}: field {field} = {value} does not fit the recorded type (max {max})"
    )]
    FieldOutOfRange {
        /// Bus topic.
        topic: &'static str,
        /// Sequence number of the message.
        seq: u64,
        /// Field name.
        field: &'static str,
        /// Its value.
        value: u64,
        /// Largest value the field can carry.
        max: u64,
    },
    /// The encapsulation header is not little-endian plain CDR.
    #[error("{topic}: CDR encapsulation header {got:02x?}, expected 00 01 (CDR little-endian)")]
    BadEncapsulation {
        /// Bus topic.
        topic: &'static str,
        /// The first bytes found.
        got: Vec<u8>,
    },
    /// The message ends before its fields do.
    #[error("{topic}: CDR message ends at byte {len} while reading {field} (needs {needed} bytes from offset {offset})")]
    Truncated {
        /// Bus topic.
        topic: &'static str,
        /// Field being read.
        field: &'static str,
        /// Offset of the field in the message.
        offset: usize,
        /// Bytes the field needs.
        needed: usize,
        /// Length of the message.
        len: usize,
    },
    /// A decoded value is not valid for its field.
    #[error("{topic}: field {field} holds invalid value {value}")]
    InvalidValue {
        /// Bus topic.
        topic: &'static str,
        /// Field name.
        field: &'static str,
        /// The value.
        value: u64,
    },
    /// Bytes left over after the last field.
    #[error("{topic}: {extra} bytes after the last field (message is {len} bytes)")]
    TrailingBytes {
        /// Bus topic.
        topic: &'static str,
        /// Number of extra bytes.
        extra: usize,
        /// Length of the message.
        len: usize,
    },
    /// A topic or schema name engram does not know.
    #[error(
        "unknown topic or schema {0:?} (known: sensors, odometry, events, actions, motor, episode)"
    )]
    UnknownTopic(String),
}

/// One of engram's topics as an MCAP channel of a recording: its topic name and schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    /// `sensors`: [`SensorHeader`] + `[f32]`.
    Sensors,
    /// `odometry`: [`Odometry`].
    Odometry,
    /// `events`: [`EventHeader`] + `[f32]`.
    Events,
    /// `actions`: [`ActionValues`].
    Actions,
    /// `motor`: [`MotorCommand`].
    Motor,
    /// `episode`: [`EpisodeEvent`].
    Episode,
}

impl Channel {
    /// Every topic, in pipeline order.
    pub const ALL: [Channel; 6] = [
        Channel::Sensors,
        Channel::Odometry,
        Channel::Events,
        Channel::Actions,
        Channel::Motor,
        Channel::Episode,
    ];

    /// The bus topic name (`engram/<pipeline>/<name>` on iceoryx2).
    pub fn name(self) -> &'static str {
        match self {
            Channel::Sensors => topics::SENSORS,
            Channel::Odometry => topics::ODOMETRY,
            Channel::Events => topics::EVENTS,
            Channel::Actions => topics::ACTIONS,
            Channel::Motor => topics::MOTOR,
            Channel::Episode => topics::EPISODE,
        }
    }

    /// The MCAP channel topic: the bus name with a leading `/`, as ROS 2 names topics.
    pub fn mcap_topic(self) -> &'static str {
        match self {
            Channel::Sensors => "/sensors",
            Channel::Odometry => "/odometry",
            Channel::Events => "/events",
            Channel::Actions => "/actions",
            Channel::Motor => "/motor",
            Channel::Episode => "/episode",
        }
    }

    /// The ROS 2 type name of the channel's schema.
    pub fn schema_name(self) -> &'static str {
        match self {
            Channel::Sensors => "engram_msgs/msg/SensorFrame",
            Channel::Odometry => "engram_msgs/msg/Odometry",
            Channel::Events => "engram_msgs/msg/Event",
            Channel::Actions => "engram_msgs/msg/ActionValues",
            Channel::Motor => "engram_msgs/msg/MotorCommand",
            Channel::Episode => "engram_msgs/msg/EpisodeEvent",
        }
    }

    /// The `ros2msg` schema text, dependencies included.
    pub fn schema_text(self) -> &'static str {
        match self {
            Channel::Sensors => SENSOR_FRAME_MSG,
            Channel::Odometry => ODOMETRY_MSG,
            Channel::Events => EVENT_MSG,
            Channel::Actions => ACTION_VALUES_MSG,
            Channel::Motor => MOTOR_COMMAND_MSG,
            Channel::Episode => EPISODE_EVENT_MSG,
        }
    }

    /// The message definition alone, without the appended dependencies (what a ROS 2 `.msg`
    /// file of the type holds; `rosbags` registers types from this).
    pub fn msg_definition(self) -> &'static str {
        let text = self.schema_text();
        match text.find(SEPARATOR) {
            Some(at) => &text[..at],
            None => text,
        }
    }

    /// The topic named `name`: a bus name (`sensors`), an MCAP topic (`/sensors`) or a full bus
    /// service name (`engram/<pipeline>/sensors`).
    pub fn from_name(name: &str) -> Result<Channel, SchemaError> {
        let last = name.rsplit('/').next().unwrap_or(name);
        Channel::ALL
            .into_iter()
            .find(|t| t.name() == last)
            .ok_or_else(|| SchemaError::UnknownTopic(name.to_string()))
    }

    /// The topic whose schema is named `schema_name`.
    pub fn from_schema_name(schema_name: &str) -> Result<Channel, SchemaError> {
        Channel::ALL
            .into_iter()
            .find(|t| t.schema_name() == schema_name)
            .ok_or_else(|| SchemaError::UnknownTopic(schema_name.to_string()))
    }
}

impl std::fmt::Display for Channel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A decoded message of any topic, owning its payload.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// A `sensors` frame.
    Sensors {
        /// Header (`len` equals `values.len()`).
        header: SensorHeader,
        /// Sensor values.
        values: Vec<f32>,
    },
    /// An `odometry` estimate.
    Odometry(Odometry),
    /// An `events` entry.
    Events {
        /// Header (`len` equals `model_vector.len()`).
        header: EventHeader,
        /// The winning model vector (empty when there is none).
        model_vector: Vec<f32>,
    },
    /// An `actions` answer.
    Actions(ActionValues),
    /// A `motor` command.
    Motor(MotorCommand),
    /// An `episode` message.
    Episode(EpisodeEvent),
}

impl Message {
    /// The topic of this message.
    pub fn topic(&self) -> Channel {
        match self {
            Message::Sensors { .. } => Channel::Sensors,
            Message::Odometry(_) => Channel::Odometry,
            Message::Events { .. } => Channel::Events,
            Message::Actions(_) => Channel::Actions,
            Message::Motor(_) => Channel::Motor,
            Message::Episode(_) => Channel::Episode,
        }
    }

    /// The frame number this message answers.
    pub fn seq(&self) -> u64 {
        match self {
            Message::Sensors { header, .. } => header.seq,
            Message::Odometry(m) => m.seq,
            Message::Events { header, .. } => header.seq,
            Message::Actions(m) => m.seq,
            Message::Motor(m) => m.seq,
            Message::Episode(m) => m.seq,
        }
    }

    /// The stamp of the frame this message answers, ns.
    pub fn stamp_ns(&self) -> u64 {
        match self {
            Message::Sensors { header, .. } => header.stamp_ns,
            Message::Odometry(m) => m.stamp_ns,
            Message::Events { header, .. } => header.stamp_ns,
            Message::Actions(m) => m.stamp_ns,
            Message::Motor(m) => m.stamp_ns,
            Message::Episode(m) => m.stamp_ns,
        }
    }

    /// The episode of the frame this message answers.
    pub fn episode(&self) -> u32 {
        match self {
            Message::Sensors { header, .. } => header.episode,
            Message::Odometry(m) => m.episode,
            Message::Events { header, .. } => header.episode,
            Message::Actions(m) => m.episode,
            Message::Motor(m) => m.episode,
            Message::Episode(m) => m.episode,
        }
    }

    /// Appends the CDR encoding of this message to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) -> Result<(), SchemaError> {
        match self {
            Message::Sensors { header, values } => encode_sensors(header, values, out),
            Message::Odometry(m) => encode_odometry(m, out),
            Message::Events {
                header,
                model_vector,
            } => encode_event(header, model_vector, out),
            Message::Actions(m) => encode_actions(m, out),
            Message::Motor(m) => encode_motor(m, out),
            Message::Episode(m) => encode_episode(m, out),
        }
    }

    /// Decodes a CDR message of `topic`.
    pub fn decode(topic: Channel, bytes: &[u8]) -> Result<Message, SchemaError> {
        let mut r = CdrReader::new(topic.name(), bytes)?;
        let msg = match topic {
            Channel::Sensors => {
                let (stamp_ns, seq, episode) = r.prefix()?;
                let values = r.f32_seq("values")?;
                Message::Sensors {
                    header: SensorHeader {
                        seq,
                        stamp_ns,
                        episode,
                        len: values.len() as u32,
                    },
                    values,
                }
            }
            Channel::Odometry => {
                let (stamp_ns, seq, episode) = r.prefix()?;
                Message::Odometry(Odometry {
                    seq,
                    stamp_ns,
                    episode,
                    _reserved: 0,
                    x: r.f64("x")?,
                    y: r.f64("y")?,
                    theta: r.f64("theta")?,
                    v: r.f64("v")?,
                    omega: r.f64("omega")?,
                })
            }
            Channel::Events => {
                let (stamp_ns, seq, episode) = r.prefix()?;
                let winner = r.u32("winner")? as i32;
                let model_count = r.u32("model_count")?;
                let is_event = r.bool("is_event")?;
                let stable = r.bool("stable")?;
                let allocated = r.bool("allocated")?;
                let model_vector = r.f32_seq("model_vector")?;
                Message::Events {
                    header: EventHeader {
                        seq,
                        stamp_ns,
                        episode,
                        winner,
                        model_count,
                        is_event,
                        stable,
                        allocated,
                        _reserved: 0,
                        len: model_vector.len() as u32,
                        _reserved2: 0,
                    },
                    model_vector,
                }
            }
            Channel::Actions => {
                let (stamp_ns, seq, episode) = r.prefix()?;
                let action = r.u32("action")?;
                let list = r.f32_seq("values")?;
                if list.len() > MAX_ACTIONS {
                    return Err(SchemaError::InvalidValue {
                        topic: topic.name(),
                        field: "values (length, max MAX_ACTIONS = 8)",
                        value: list.len() as u64,
                    });
                }
                let mut values = [0.0; MAX_ACTIONS];
                values[..list.len()].copy_from_slice(&list);
                Message::Actions(ActionValues {
                    seq,
                    stamp_ns,
                    episode,
                    action,
                    n_actions: list.len() as u32,
                    _reserved: 0,
                    values,
                })
            }
            Channel::Motor => {
                let (stamp_ns, seq, episode) = r.prefix()?;
                Message::Motor(MotorCommand {
                    seq,
                    stamp_ns,
                    episode,
                    behavior: r.u32("behavior")?,
                    feasible_mask: r.u32("feasible_mask")?,
                    decision: r.bool("decision")? as u32,
                    left: r.f32("left")?,
                    right: r.f32("right")?,
                })
            }
            Channel::Episode => {
                let (stamp_ns, seq, episode) = r.prefix()?;
                Message::Episode(EpisodeEvent {
                    seq,
                    stamp_ns,
                    episode,
                    kind: r.u8("kind")? as u32,
                    outcome: r.u8("outcome")? as u32,
                    cue: r.u32("cue")?,
                    reward: r.f32("reward")?,
                    frames: r.u32("frames")?,
                })
            }
        };
        r.finish()?;
        Ok(msg)
    }
}

/// Appends the CDR encoding of a `sensors` frame to `out`.
pub fn encode_sensors(
    header: &SensorHeader,
    values: &[f32],
    out: &mut Vec<u8>,
) -> Result<(), SchemaError> {
    check_len(Channel::Sensors, header.seq, header.len, values.len())?;
    let mut w = CdrWriter::new(out, 24 + 4 * values.len());
    w.prefix(
        Channel::Sensors,
        header.stamp_ns,
        header.seq,
        header.episode,
    )?;
    w.f32_seq(values);
    Ok(())
}

/// Appends the CDR encoding of an `odometry` estimate to `out`.
pub fn encode_odometry(m: &Odometry, out: &mut Vec<u8>) -> Result<(), SchemaError> {
    let mut w = CdrWriter::new(out, 64);
    w.prefix(Channel::Odometry, m.stamp_ns, m.seq, m.episode)?;
    for v in [m.x, m.y, m.theta, m.v, m.omega] {
        w.f64(v);
    }
    Ok(())
}

/// Appends the CDR encoding of an `events` entry to `out`.
pub fn encode_event(
    header: &EventHeader,
    model_vector: &[f32],
    out: &mut Vec<u8>,
) -> Result<(), SchemaError> {
    check_len(Channel::Events, header.seq, header.len, model_vector.len())?;
    let mut w = CdrWriter::new(out, 32 + 4 * model_vector.len());
    w.prefix(Channel::Events, header.stamp_ns, header.seq, header.episode)?;
    w.u32(header.winner as u32);
    w.u32(header.model_count);
    w.u8((header.is_event != 0) as u8);
    w.u8((header.stable != 0) as u8);
    w.u8((header.allocated != 0) as u8);
    w.f32_seq(model_vector);
    Ok(())
}

/// Appends the CDR encoding of an `actions` answer to `out` (the first `n_actions` values).
pub fn encode_actions(m: &ActionValues, out: &mut Vec<u8>) -> Result<(), SchemaError> {
    let n = m.n_actions as usize;
    if n > MAX_ACTIONS {
        return Err(SchemaError::FieldOutOfRange {
            topic: Channel::Actions.name(),
            seq: m.seq,
            field: "n_actions",
            value: n as u64,
            max: MAX_ACTIONS as u64,
        });
    }
    let mut w = CdrWriter::new(out, 24 + 4 * n);
    w.prefix(Channel::Actions, m.stamp_ns, m.seq, m.episode)?;
    w.u32(m.action);
    w.f32_seq(&m.values[..n]);
    Ok(())
}

/// Appends the CDR encoding of a `motor` command to `out`.
pub fn encode_motor(m: &MotorCommand, out: &mut Vec<u8>) -> Result<(), SchemaError> {
    let mut w = CdrWriter::new(out, 40);
    w.prefix(Channel::Motor, m.stamp_ns, m.seq, m.episode)?;
    w.u32(m.behavior);
    w.u32(m.feasible_mask);
    w.u8((m.decision != 0) as u8);
    w.f32(m.left);
    w.f32(m.right);
    Ok(())
}

/// Appends the CDR encoding of an `episode` message to `out`.
pub fn encode_episode(m: &EpisodeEvent, out: &mut Vec<u8>) -> Result<(), SchemaError> {
    for (field, value) in [("kind", m.kind), ("outcome", m.outcome)] {
        if value > u8::MAX as u32 {
            return Err(SchemaError::FieldOutOfRange {
                topic: Channel::Episode.name(),
                seq: m.seq,
                field,
                value: value as u64,
                max: u8::MAX as u64,
            });
        }
    }
    let mut w = CdrWriter::new(out, 40);
    w.prefix(Channel::Episode, m.stamp_ns, m.seq, m.episode)?;
    w.u8(m.kind as u8);
    w.u8(m.outcome as u8);
    w.u32(m.cue);
    w.f32(m.reward);
    w.u32(m.frames);
    Ok(())
}

fn check_len(topic: Channel, seq: u64, header_len: u32, got: usize) -> Result<(), SchemaError> {
    if header_len as usize != got {
        return Err(SchemaError::LengthMismatch {
            topic: topic.name(),
            seq,
            header_len,
            got,
        });
    }
    Ok(())
}

/// Splits a stamp into `builtin_interfaces/Time` (`sec`, `nanosec`).
pub fn stamp_to_time(stamp_ns: u64) -> Option<(i32, u32)> {
    let sec = i32::try_from(stamp_ns / NS_PER_SEC).ok()?;
    Some((sec, (stamp_ns % NS_PER_SEC) as u32))
}

/// Appends CDR to a buffer; offsets for alignment count from the end of the encapsulation header.
struct CdrWriter<'a> {
    out: &'a mut Vec<u8>,
    origin: usize,
}

impl<'a> CdrWriter<'a> {
    fn new(out: &'a mut Vec<u8>, size_hint: usize) -> Self {
        out.reserve(4 + size_hint);
        out.extend_from_slice(&CDR_LE_HEADER);
        let origin = out.len();
        CdrWriter { out, origin }
    }

    fn align(&mut self, n: usize) {
        let pos = self.out.len() - self.origin;
        let pad = (n - pos % n) % n;
        self.out.extend(std::iter::repeat_n(0u8, pad));
    }

    /// stamp (Time), seq, episode: the fields every engram message starts with.
    fn prefix(
        &mut self,
        topic: Channel,
        stamp_ns: u64,
        seq: u64,
        episode: u32,
    ) -> Result<(), SchemaError> {
        let (sec, nanosec) = stamp_to_time(stamp_ns).ok_or(SchemaError::StampOutOfRange {
            topic: topic.name(),
            seq,
            stamp_ns,
        })?;
        self.u32(sec as u32);
        self.u32(nanosec);
        self.u64(seq);
        self.u32(episode);
        Ok(())
    }

    fn u8(&mut self, v: u8) {
        self.out.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.align(8);
        self.out.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn f32_seq(&mut self, values: &[f32]) {
        self.u32(values.len() as u32);
        if cfg!(target_endian = "little") {
            // The in-memory bytes already are the wire bytes: one copy for the whole slice.
            let bytes: &[u8] = unsafe {
                // SAFETY: f32 has no padding and any byte pattern is a valid u8; the slice covers
                // exactly the values' memory.
                std::slice::from_raw_parts(
                    values.as_ptr().cast::<u8>(),
                    std::mem::size_of_val(values),
                )
            };
            self.out.extend_from_slice(bytes);
        } else {
            for v in values {
                self.out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
}

/// Reads CDR with bounds checks on every field; never panics on any input.
struct CdrReader<'a> {
    topic: &'static str,
    body: &'a [u8],
    pos: usize,
}

impl<'a> CdrReader<'a> {
    fn new(topic: &'static str, bytes: &'a [u8]) -> Result<Self, SchemaError> {
        if bytes.len() < 4 || bytes[0] != 0x00 || bytes[1] != 0x01 {
            return Err(SchemaError::BadEncapsulation {
                topic,
                got: bytes[..bytes.len().min(4)].to_vec(),
            });
        }
        Ok(CdrReader {
            topic,
            body: &bytes[4..],
            pos: 0,
        })
    }

    fn take(
        &mut self,
        field: &'static str,
        align: usize,
        n: usize,
    ) -> Result<&'a [u8], SchemaError> {
        let start = self.pos + (align - self.pos % align) % align;
        let end = start.checked_add(n).filter(|&e| e <= self.body.len());
        let Some(end) = end else {
            return Err(SchemaError::Truncated {
                topic: self.topic,
                field,
                offset: start + 4,
                needed: n,
                len: self.body.len() + 4,
            });
        };
        self.pos = end;
        Ok(&self.body[start..end])
    }

    fn u8(&mut self, field: &'static str) -> Result<u8, SchemaError> {
        Ok(self.take(field, 1, 1)?[0])
    }
    fn bool(&mut self, field: &'static str) -> Result<u8, SchemaError> {
        match self.u8(field)? {
            v @ (0 | 1) => Ok(v),
            v => Err(SchemaError::InvalidValue {
                topic: self.topic,
                field,
                value: v as u64,
            }),
        }
    }
    fn u32(&mut self, field: &'static str) -> Result<u32, SchemaError> {
        let b = self.take(field, 4, 4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self, field: &'static str) -> Result<u64, SchemaError> {
        let b = self.take(field, 8, 8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    fn f32(&mut self, field: &'static str) -> Result<f32, SchemaError> {
        Ok(f32::from_bits(self.u32(field)?))
    }
    fn f64(&mut self, field: &'static str) -> Result<f64, SchemaError> {
        Ok(f64::from_bits(self.u64(field)?))
    }
    fn f32_seq(&mut self, field: &'static str) -> Result<Vec<f32>, SchemaError> {
        let n = self.u32(field)? as usize;
        // Checked against the remaining bytes before allocating: a corrupt count must not
        // allocate gigabytes.
        let bytes = self.take(field, 4, n.saturating_mul(4))?;
        Ok(bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect())
    }

    fn prefix(&mut self) -> Result<(u64, u64, u32), SchemaError> {
        let sec = self.u32("stamp.sec")?;
        let nanosec = self.u32("stamp.nanosec")?;
        if sec > i32::MAX as u32 {
            return Err(SchemaError::InvalidValue {
                topic: self.topic,
                field: "stamp.sec (negative)",
                value: sec as u64,
            });
        }
        if nanosec as u64 >= NS_PER_SEC {
            return Err(SchemaError::InvalidValue {
                topic: self.topic,
                field: "stamp.nanosec",
                value: nanosec as u64,
            });
        }
        let stamp_ns = sec as u64 * NS_PER_SEC + nanosec as u64;
        let seq = self.u64("seq")?;
        let episode = self.u32("episode")?;
        Ok((stamp_ns, seq, episode))
    }

    fn finish(self) -> Result<(), SchemaError> {
        // CDR serializers may pad the message to a multiple of 4; allow up to 3 zero bytes.
        let extra = self.body.len() - self.pos;
        if extra > 3 || self.body[self.pos..].iter().any(|&b| b != 0) {
            return Err(SchemaError::TrailingBytes {
                topic: self.topic,
                extra,
                len: self.body.len() + 4,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensors(seq: u64, values: &[f32]) -> Message {
        Message::Sensors {
            header: SensorHeader {
                seq,
                stamp_ns: seq * 200_000_000 + 7,
                episode: 2,
                len: values.len() as u32,
            },
            values: values.to_vec(),
        }
    }

    #[test]
    fn sensors_encode_to_the_documented_bytes() {
        let mut out = Vec::new();
        sensors(1, &[1.0, -2.0]).encode(&mut out).unwrap();
        let mut expected = vec![0, 1, 0, 0];
        expected.extend_from_slice(&0i32.to_le_bytes()); // sec
        expected.extend_from_slice(&200_000_007u32.to_le_bytes()); // nanosec
        expected.extend_from_slice(&1u64.to_le_bytes()); // seq at offset 8: aligned, no pad
        expected.extend_from_slice(&2u32.to_le_bytes()); // episode
        expected.extend_from_slice(&2u32.to_le_bytes()); // sequence length
        expected.extend_from_slice(&1.0f32.to_le_bytes());
        expected.extend_from_slice(&(-2.0f32).to_le_bytes());
        assert_eq!(out, expected);
    }

    #[test]
    fn motor_pads_before_the_floats_after_a_bool() {
        let m = MotorCommand {
            seq: 9,
            stamp_ns: 3 * NS_PER_SEC,
            episode: 1,
            behavior: 2,
            feasible_mask: 0b101,
            decision: 1,
            left: 0.5,
            right: -0.5,
        };
        let mut out = Vec::new();
        encode_motor(&m, &mut out).unwrap();
        // body: 4+4 stamp, 8 seq, 4 episode, 4 behavior, 4 mask, 1 bool, 3 pad, 4 + 4 floats
        assert_eq!(out.len(), 4 + 40);
        assert_eq!(out[4 + 28], 1);
        assert_eq!(&out[4 + 29..4 + 32], &[0, 0, 0]);
        assert_eq!(
            Message::decode(Channel::Motor, &out).unwrap(),
            Message::Motor(m)
        );
    }

    #[test]
    fn every_topic_round_trips() {
        let msgs = vec![
            sensors(4, &[0.1, 0.2, 0.3, 0.4, 1.0]),
            Message::Odometry(Odometry {
                seq: 4,
                stamp_ns: 5,
                episode: 1,
                _reserved: 0,
                x: 1.5,
                y: -2.0,
                theta: 3.0,
                v: 0.1,
                omega: -0.2,
            }),
            Message::Events {
                header: EventHeader {
                    seq: 4,
                    stamp_ns: 5,
                    episode: 1,
                    winner: -1,
                    model_count: 3,
                    is_event: 1,
                    stable: 0,
                    allocated: 1,
                    _reserved: 0,
                    len: 2,
                    _reserved2: 0,
                },
                model_vector: vec![0.5, 0.25],
            },
            Message::Actions(ActionValues {
                seq: 4,
                stamp_ns: 5,
                episode: 1,
                action: 2,
                n_actions: 3,
                _reserved: 0,
                values: [0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0],
            }),
            Message::Episode(EpisodeEvent {
                seq: 4,
                stamp_ns: 5,
                episode: 1,
                kind: 1,
                outcome: 2,
                cue: u32::MAX,
                reward: -0.5,
                frames: 40,
            }),
        ];
        for m in msgs {
            let mut out = Vec::new();
            m.encode(&mut out).unwrap();
            assert_eq!(
                Message::decode(m.topic(), &out).unwrap(),
                m,
                "{}",
                m.topic()
            );
        }
    }

    #[test]
    fn a_length_mismatch_is_refused() {
        let h = SensorHeader {
            seq: 1,
            stamp_ns: 0,
            episode: 0,
            len: 3,
        };
        let err = encode_sensors(&h, &[1.0], &mut Vec::new()).unwrap_err();
        assert!(
            err.to_string()
                .contains("header says 3 values but the payload has 1"),
            "{err}"
        );
    }

    #[test]
    fn a_stamp_past_int32_seconds_is_refused() {
        let h = SensorHeader {
            seq: 1,
            stamp_ns: (i32::MAX as u64 + 1) * NS_PER_SEC,
            episode: 0,
            len: 0,
        };
        assert!(matches!(
            encode_sensors(&h, &[], &mut Vec::new()),
            Err(SchemaError::StampOutOfRange { .. })
        ));
    }

    #[test]
    fn truncated_and_garbage_input_gives_errors() {
        let mut out = Vec::new();
        sensors(1, &[1.0, 2.0, 3.0]).encode(&mut out).unwrap();
        for cut in 0..out.len() {
            assert!(
                Message::decode(Channel::Sensors, &out[..cut]).is_err(),
                "cut at {cut}"
            );
        }
        // A huge element count must fail on the bounds check, not allocate.
        let mut huge = out.clone();
        huge[24..28].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(
            Message::decode(Channel::Sensors, &huge),
            Err(SchemaError::Truncated { .. })
        ));
        assert!(matches!(
            Message::decode(Channel::Sensors, &[1, 0, 0, 0, 0]),
            Err(SchemaError::BadEncapsulation { .. })
        ));
    }

    #[test]
    fn schema_texts_carry_the_time_dependency_once() {
        for t in Channel::ALL {
            let text = t.schema_text();
            assert_eq!(text.matches(SEPARATOR).count(), 1, "{t}");
            assert!(text.contains("\nMSG: builtin_interfaces/Time\n"), "{t}");
            assert!(t.msg_definition().starts_with('#'));
            assert!(!t.msg_definition().contains("MSG:"));
            assert!(t
                .msg_definition()
                .contains("builtin_interfaces/Time stamp\n"));
            assert_eq!(Channel::from_schema_name(t.schema_name()).unwrap(), t);
            assert_eq!(Channel::from_name(t.mcap_topic()).unwrap(), t);
            assert_eq!(
                Channel::from_name(&format!("engram/p1/{}", t.name())).unwrap(),
                t
            );
        }
        assert!(Channel::from_name("lidar").is_err());
    }
}
