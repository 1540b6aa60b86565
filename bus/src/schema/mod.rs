//! ROS 2 message definitions (`ros2msg`) and CDR encoding of engram's message types, shared by
//! the recorder and replay.
//!
//! - [`registry`]: every topic declared once — [`Channel`], its [`TopicSpec`], the [`Topic`]
//!   trait of its bus type, [`Message`] (a decoded message of any topic).
//! - [`fields`]: the recorded fields of each bus type, listed once ([`Fields`]).
//! - [`cdr`]: the CDR codec, driven by those lists.
//! - `msg/*.msg`: the ROS 2 message definitions, as recorded; a test checks them against the
//!   field lists.
//! - [`view`]: a message as named field values (the JSON view).
//! - [`text`]: a message as YAML text, as `ros2 topic echo` prints it (`engram echo`).
//!
//! A recorded session is an MCAP file with the ROS 2 profile: every channel carries one of the
//! [`Channel`]s, its schema is the `ros2msg` text of [`Channel::schema_text`] (the `.msg` file
//! with the `builtin_interfaces/Time` dependency appended after a `====` separator, as ROS 2
//! writes its MCAP files), and every message is CDR: little-endian, the 4-byte encapsulation
//! header `00 01 00 00`, then the fields with XCDR1 alignment.
//!
//! | bus topic | MCAP topic | schema |
//! |---|---|---|
//! | `sensors` | `/sensors` | `engram_msgs/msg/SensorFrame` |
//! | `odometry` | `/odometry` | `engram_msgs/msg/Odometry` |
//! | `events` | `/events` | `engram_msgs/msg/Event` |
//! | `actions` | `/actions` | `engram_msgs/msg/ActionValues` |
//! | `motor` | `/motor` | `engram_msgs/msg/MotorCommand` |
//! | `episode` | `/episode` | `engram_msgs/msg/EpisodeEvent` |
//! | `true_pose` | `/true_pose` | `engram_msgs/msg/TruePose` (simulator only) |
//!
//! Every message starts with `builtin_interfaces/Time stamp` (the bus's `stamp_ns` split into
//! seconds and nanoseconds), then `uint64 seq` and `uint32 episode`. The `_reserved` padding
//! fields of the bus types are not recorded and decode as 0. `ActionValues::values` records its
//! first `n_actions` entries only.
//!
//! Adding a field: the struct field (`messages.rs`), one line in its [`Fields`] list, one line in
//! its `.msg` file (the tests check the two agree and that every topic round-trips).
//!
//! ```
//! use engram_bus::schema::{self, Channel, Message};
//! use engram_bus::SensorHeader;
//!
//! let header = SensorHeader { seq: 3, stamp_ns: 1_500_000_000, episode: 0, len: 2 };
//! let mut bytes = Vec::new();
//! schema::encode(&header, &[0.25, 1.0], &mut bytes).unwrap();
//! assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
//! let back = Message::decode(Channel::Sensors, &bytes).unwrap();
//! assert_eq!(back, Message::Sensors { header, values: vec![0.25, 1.0] });
//! ```

pub mod cdr;
mod error;
pub mod fields;
pub mod registry;
pub mod text;
pub mod view;

pub use cdr::{decode, encode, stamp_to_time, CDR_LE_HEADER};
pub use error::SchemaError;
pub use fields::{Fields, Slot, Visitor};
pub use registry::{Channel, Message, MessageFn, Topic, TopicFn, TopicSpec};
pub use view::FieldValue;

/// MCAP profile of a recorded session.
pub const PROFILE: &str = "ros2";
/// MCAP message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "cdr";
/// MCAP schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "ros2msg";

#[cfg(test)]
mod tests;
