//! The topic registry: every topic of a pipeline declared once (`topics!` below: its name,
//! bus type, ROS 2 message file and whether it carries one message per frame), the [`Topic`]
//! trait tying each bus type to its [`Channel`], and [`Message`], a decoded message of any topic.
//!
//! Code that handles "any topic" is written once, generic over [`Topic`], and reaches the
//! concrete type through [`Channel::dispatch`] (a topic named at run time) or [`Message::with`]
//! (a message in hand): the recorder's subscriptions, replay's publishers, `engram echo`, the CDR
//! codec and the JSON view all work this way, so none of them lists the topics.

use iceoryx2::prelude::ZeroCopySend;

use crate::messages::{
    ActionValues, EpisodeEvent, EpisodeKind, EventHeader, MotorCommand, Odometry, SensorHeader,
    TruePose,
};
use crate::schema::fields::Fields;
use crate::schema::{cdr, SchemaError};

/// The separator line ROS 2 puts between a message definition and each dependency.
pub(crate) const SEPARATOR: &str =
    "================================================================================";

/// The `builtin_interfaces/Time` dependency every schema text ends with (after [`SEPARATOR`]),
/// as ROS 2 writes it into its MCAP files. A macro because `concat!` takes literals only.
macro_rules! time_dependency {
    () => {
        concat!(
            "================================================================================\n",
            "MSG: builtin_interfaces/Time\n",
            "# Time since the start of the session's clock (simulated or wall clock).\n",
            "int32 sec\n",
            "uint32 nanosec\n",
        )
    };
}

// The macro spells the separator out (concat! needs literals); keep the two in step.
const _: () = assert!(SEPARATOR.len() == 80);

/// What the registry knows of one topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicSpec {
    /// Bus topic name (`engram/<pipeline>/<name>` on iceoryx2).
    pub name: &'static str,
    /// MCAP channel topic: the name with a leading `/`, as ROS 2 names topics.
    pub mcap_topic: &'static str,
    /// ROS 2 type name of the schema.
    pub schema_name: &'static str,
    /// The `.msg` file of the type (`schema/msg/<Type>.msg`).
    pub msg_definition: &'static str,
    /// The `ros2msg` schema text recorded: the definition, then its dependencies.
    pub schema_text: &'static str,
    /// One message per sensor frame, so a jump in `seq` is a lost message.
    pub one_per_frame: bool,
}

macro_rules! count {
    () => { 0 };
    ($x:ident $($rest:ident)*) => { 1 + count!($($rest)*) };
}

/// Declares the topics: the [`Channel`] enum, its [`TopicSpec`]s and [`Channel::dispatch`].
macro_rules! topics {
    ($(
        $(#[$doc:meta])*
        $variant:ident = $name:literal, $ty:ty, $msg:literal, one_per_frame: $dense:literal;
    )*) => {
        /// One of engram's topics: on the bus, and as an MCAP channel of a recording.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Channel {
            $( $(#[$doc])* $variant, )*
        }

        const SPECS: [TopicSpec; count!($($variant)*)] = [$(
            TopicSpec {
                name: $name,
                mcap_topic: concat!("/", $name),
                schema_name: concat!("engram_msgs/msg/", $msg),
                msg_definition: include_str!(concat!("msg/", $msg, ".msg")),
                schema_text: concat!(include_str!(concat!("msg/", $msg, ".msg")), time_dependency!()),
                one_per_frame: $dense,
            },
        )*];

        impl Channel {
            /// Every topic, in pipeline order.
            pub const ALL: [Channel; count!($($variant)*)] = [$(Channel::$variant),*];

            /// Calls `f` with the bus type of this topic.
            pub fn dispatch<F: TopicFn>(self, f: F) -> F::Output {
                match self {
                    $( Channel::$variant => f.call::<$ty>(), )*
                }
            }
        }
    };
}

topics! {
    /// `sensors`: [`SensorHeader`] + `[f32]`.
    Sensors = "sensors", SensorHeader, "SensorFrame", one_per_frame: true;
    /// `odometry`: [`Odometry`].
    Odometry = "odometry", Odometry, "Odometry", one_per_frame: true;
    /// `events`: [`EventHeader`] + `[f32]`.
    Events = "events", EventHeader, "Event", one_per_frame: true;
    /// `actions`: [`ActionValues`].
    Actions = "actions", ActionValues, "ActionValues", one_per_frame: false;
    /// `motor`: [`MotorCommand`].
    Motor = "motor", MotorCommand, "MotorCommand", one_per_frame: true;
    /// `episode`: [`EpisodeEvent`].
    Episode = "episode", EpisodeEvent, "EpisodeEvent", one_per_frame: false;
    /// `true_pose`: [`TruePose`] (simulated sources only).
    TruePose = "true_pose", TruePose, "TruePose", one_per_frame: true;
}

impl Channel {
    /// What the registry knows of this topic.
    pub const fn spec(self) -> &'static TopicSpec {
        &SPECS[self as usize]
    }
    /// The bus topic name (`engram/<pipeline>/<name>` on iceoryx2).
    pub const fn name(self) -> &'static str {
        self.spec().name
    }
    /// The MCAP channel topic: the bus name with a leading `/`, as ROS 2 names topics.
    pub const fn mcap_topic(self) -> &'static str {
        self.spec().mcap_topic
    }
    /// The ROS 2 type name of the channel's schema.
    pub const fn schema_name(self) -> &'static str {
        self.spec().schema_name
    }
    /// The `ros2msg` schema text, dependencies included.
    pub const fn schema_text(self) -> &'static str {
        self.spec().schema_text
    }
    /// The message definition alone, without the appended dependencies (what a ROS 2 `.msg`
    /// file of the type holds; `rosbags` registers types from this).
    pub const fn msg_definition(self) -> &'static str {
        self.spec().msg_definition
    }
    /// One message per sensor frame (a jump in `seq` is a lost message).
    pub const fn one_per_frame(self) -> bool {
        self.spec().one_per_frame
    }
    /// Whether the topic travels as an `[f32]` slice behind its bus type (a header).
    pub fn is_slice(self) -> bool {
        struct IsSlice;
        impl TopicFn for IsSlice {
            type Output = bool;
            fn call<T: Topic>(self) -> bool {
                T::PAYLOAD.is_some()
            }
        }
        self.dispatch(IsSlice)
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

impl std::str::FromStr for Channel {
    type Err = SchemaError;
    fn from_str(s: &str) -> Result<Self, SchemaError> {
        Channel::from_name(s)
    }
}

/// A generic function over the topics' bus types, called by [`Channel::dispatch`].
pub trait TopicFn {
    /// What the call returns.
    type Output;
    /// Called with the bus type of the topic.
    fn call<T: Topic>(self) -> Self::Output;
}

/// A generic function over a message of any topic, called by [`Message::with`].
pub trait MessageFn {
    /// What the call returns.
    type Output;
    /// Called with the message's bus type and payload (empty for a fixed topic).
    fn call<T: Topic>(self, msg: &T, payload: &[f32]) -> Self::Output;
}

/// The bus type of one topic: a `#[repr(C)]` message (fixed topics) or the header in front of
/// an `[f32]` payload (slice topics), with its recorded fields ([`Fields`]).
pub trait Topic:
    Fields + Copy + std::fmt::Debug + Default + PartialEq + ZeroCopySend + 'static
{
    /// The topic this type travels on.
    const CHANNEL: Channel;
    /// For a slice topic, the name of the `float32[]` field the payload is recorded as (after
    /// the fields); `None` for a fixed topic.
    const PAYLOAD: Option<&'static str> = None;
    /// Frame number the message answers.
    fn seq(&self) -> u64;
    /// Stamp of that frame, ns.
    fn stamp_ns(&self) -> u64;
    /// Episode of that frame.
    fn episode(&self) -> u32;
    /// The frame fields, to shift them (seq, stamp_ns, episode).
    fn frame_mut(&mut self) -> (&mut u64, &mut u64, &mut u32);
    /// A slice header's payload length (0 for a fixed topic).
    fn payload_len(&self) -> u32 {
        0
    }
    /// Sets a slice header's payload length (nothing for a fixed topic).
    fn set_payload_len(&mut self, _len: u32) {}
    /// The kind of an `episode` message (`None` on every other topic): the recorder orders a
    /// frame's messages by it.
    fn episode_kind(&self) -> Option<EpisodeKind> {
        None
    }
    /// The owned [`Message`] of this and its payload.
    fn into_message(self, payload: Vec<f32>) -> Message;
    /// This type and the payload inside `m`, if `m` is of this topic.
    fn view(m: &Message) -> Option<(&Self, &[f32])>;
}

macro_rules! frame_accessors {
    () => {
        fn seq(&self) -> u64 {
            self.seq
        }
        fn stamp_ns(&self) -> u64 {
            self.stamp_ns
        }
        fn episode(&self) -> u32 {
            self.episode
        }
        fn frame_mut(&mut self) -> (&mut u64, &mut u64, &mut u32) {
            (&mut self.seq, &mut self.stamp_ns, &mut self.episode)
        }
    };
}

impl Topic for SensorHeader {
    const CHANNEL: Channel = Channel::Sensors;
    const PAYLOAD: Option<&'static str> = Some("values");
    frame_accessors!();
    fn payload_len(&self) -> u32 {
        self.len
    }
    fn set_payload_len(&mut self, len: u32) {
        self.len = len;
    }
    fn into_message(self, values: Vec<f32>) -> Message {
        Message::Sensors {
            header: self,
            values,
        }
    }
    fn view(m: &Message) -> Option<(&Self, &[f32])> {
        match m {
            Message::Sensors { header, values } => Some((header, values)),
            _ => None,
        }
    }
}

impl Topic for Odometry {
    const CHANNEL: Channel = Channel::Odometry;
    frame_accessors!();
    fn into_message(self, _: Vec<f32>) -> Message {
        Message::Odometry(self)
    }
    fn view(m: &Message) -> Option<(&Self, &[f32])> {
        match m {
            Message::Odometry(x) => Some((x, &[])),
            _ => None,
        }
    }
}

impl Topic for EventHeader {
    const CHANNEL: Channel = Channel::Events;
    const PAYLOAD: Option<&'static str> = Some("model_vector");
    frame_accessors!();
    fn payload_len(&self) -> u32 {
        self.len
    }
    fn set_payload_len(&mut self, len: u32) {
        self.len = len;
    }
    fn into_message(self, model_vector: Vec<f32>) -> Message {
        Message::Events {
            header: self,
            model_vector,
        }
    }
    fn view(m: &Message) -> Option<(&Self, &[f32])> {
        match m {
            Message::Events {
                header,
                model_vector,
            } => Some((header, model_vector)),
            _ => None,
        }
    }
}

impl Topic for ActionValues {
    const CHANNEL: Channel = Channel::Actions;
    frame_accessors!();
    fn into_message(self, _: Vec<f32>) -> Message {
        Message::Actions(self)
    }
    fn view(m: &Message) -> Option<(&Self, &[f32])> {
        match m {
            Message::Actions(x) => Some((x, &[])),
            _ => None,
        }
    }
}

impl Topic for MotorCommand {
    const CHANNEL: Channel = Channel::Motor;
    frame_accessors!();
    fn into_message(self, _: Vec<f32>) -> Message {
        Message::Motor(self)
    }
    fn view(m: &Message) -> Option<(&Self, &[f32])> {
        match m {
            Message::Motor(x) => Some((x, &[])),
            _ => None,
        }
    }
}

impl Topic for EpisodeEvent {
    const CHANNEL: Channel = Channel::Episode;
    frame_accessors!();
    fn episode_kind(&self) -> Option<EpisodeKind> {
        self.kind()
    }
    fn into_message(self, _: Vec<f32>) -> Message {
        Message::Episode(self)
    }
    fn view(m: &Message) -> Option<(&Self, &[f32])> {
        match m {
            Message::Episode(x) => Some((x, &[])),
            _ => None,
        }
    }
}

impl Topic for TruePose {
    const CHANNEL: Channel = Channel::TruePose;
    frame_accessors!();
    fn into_message(self, _: Vec<f32>) -> Message {
        Message::TruePose(self)
    }
    fn view(m: &Message) -> Option<(&Self, &[f32])> {
        match m {
            Message::TruePose(x) => Some((x, &[])),
            _ => None,
        }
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
    /// A `true_pose`.
    TruePose(TruePose),
}

impl Message {
    /// Calls `f` with this message's bus type and payload.
    pub fn with<F: MessageFn>(&self, f: F) -> F::Output {
        match self {
            Message::Sensors { header, values } => f.call(header, values),
            Message::Odometry(m) => f.call(m, &[]),
            Message::Events {
                header,
                model_vector,
            } => f.call(header, model_vector),
            Message::Actions(m) => f.call(m, &[]),
            Message::Motor(m) => f.call(m, &[]),
            Message::Episode(m) => f.call(m, &[]),
            Message::TruePose(m) => f.call(m, &[]),
        }
    }

    /// The frame fields of this message (seq, stamp_ns, episode), to shift them.
    pub fn frame_mut(&mut self) -> (&mut u64, &mut u64, &mut u32) {
        match self {
            Message::Sensors { header, .. } => header.frame_mut(),
            Message::Odometry(m) => m.frame_mut(),
            Message::Events { header, .. } => header.frame_mut(),
            Message::Actions(m) => m.frame_mut(),
            Message::Motor(m) => m.frame_mut(),
            Message::Episode(m) => m.frame_mut(),
            Message::TruePose(m) => m.frame_mut(),
        }
    }

    /// The topic of this message.
    pub fn topic(&self) -> Channel {
        self.with(Get(|c, _| c))
    }

    /// The frame number this message answers.
    pub fn seq(&self) -> u64 {
        self.with(Get(|_, f| f.0))
    }

    /// The stamp of the frame this message answers, ns.
    pub fn stamp_ns(&self) -> u64 {
        self.with(Get(|_, f| f.1))
    }

    /// The episode of the frame this message answers.
    pub fn episode(&self) -> u32 {
        self.with(Get(|_, f| f.2))
    }

    /// Appends the CDR encoding of this message to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) -> Result<(), SchemaError> {
        struct Encode<'a>(&'a mut Vec<u8>);
        impl MessageFn for Encode<'_> {
            type Output = Result<(), SchemaError>;
            fn call<T: Topic>(self, msg: &T, payload: &[f32]) -> Self::Output {
                cdr::encode(msg, payload, self.0)
            }
        }
        self.with(Encode(out))
    }

    /// Decodes a CDR message of `topic`.
    pub fn decode(topic: Channel, bytes: &[u8]) -> Result<Message, SchemaError> {
        struct Decode<'a>(&'a [u8]);
        impl TopicFn for Decode<'_> {
            type Output = Result<Message, SchemaError>;
            fn call<T: Topic>(self) -> Self::Output {
                let (msg, payload) = cdr::decode::<T>(self.0)?;
                Ok(msg.into_message(payload))
            }
        }
        topic.dispatch(Decode(bytes))
    }

    /// The message on one line: the bus type's `Debug`, then the payload's for a slice topic.
    pub fn debug_line(&self) -> String {
        struct Line;
        impl MessageFn for Line {
            type Output = String;
            fn call<T: Topic>(self, msg: &T, payload: &[f32]) -> String {
                match T::PAYLOAD {
                    Some(_) => format!("{msg:?} {payload:?}"),
                    None => format!("{msg:?}"),
                }
            }
        }
        self.with(Line)
    }
}

/// Reads the channel and frame fields of a message.
struct Get<R>(fn(Channel, (u64, u64, u32)) -> R);

impl<R> MessageFn for Get<R> {
    type Output = R;
    fn call<T: Topic>(self, msg: &T, _: &[f32]) -> R {
        (self.0)(T::CHANNEL, (msg.seq(), msg.stamp_ns(), msg.episode()))
    }
}
