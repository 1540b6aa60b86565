//! engram-bridge: a pipeline split over two hosts. Each half runs `engram node bridge`, which
//! forwards chosen topics between the half's local iceoryx2 bus and Zenoh key expressions
//! `engram/<pipeline>/<topic>`.
//!
//! - Payloads are the CDR of the recordings (`engram_bus::schema`), so any Zenoh subscriber
//!   can decode them from the `ros2msg` schemas; the attachment names the ROS 2 type and the
//!   SHA-256 of its schema text ([`envelope`]). A sample of another type, another schema
//!   version, or garbage is counted and dropped with a warning.
//! - Lockstep holds across the link: the bridge republishes in publication order and joins the
//!   startup barrier of its half; a lost peer (its Zenoh liveliness token gone, or nothing heard
//!   for the link lease) stops the half within the lease, and with `rejoin_ms` its nodes start
//!   again and wait for the peer to come back ([`node`]); a fresh run of a half that died gets
//!   the survivor's episode count ([`handover`]).
//! - [`registry`] is the only module that knows engram's topics, types and ports.
//! - `examples/across.rs` (run by `examples/across.sh` between two network namespaces): the
//!   bridge's round trip beside Zenoh's own ping-pong, in one run (BENCHMARKS.md, "issue 24:
//!   across hosts").
//!
//! ```
//! use engram_bridge::envelope::{accept, key_expr, Attachment};
//! use engram_bridge::registry::{encode, Channel, Message};
//! use engram_bus::MotorCommand;
//!
//! let msg = Message::Motor(MotorCommand { seq: 4, left: 0.1, right: 0.1, ..Default::default() });
//! let mut payload = Vec::new();
//! encode(&msg, &mut payload).unwrap();
//! let attachment = Attachment::of(Channel::Motor).encode();
//! assert_eq!(key_expr("tmaze", "motor"), "engram/tmaze/motor");
//! assert_eq!(accept(Channel::Motor, Some(&attachment), &payload), Ok(msg));
//! assert!(accept(Channel::Sensors, Some(&attachment), &payload).is_err());
//! ```
#![deny(missing_docs)]

mod config;
pub mod envelope;
mod error;
pub mod handover;
pub mod node;
pub mod registry;

pub use config::{BridgeConfig, Mode};
pub use error::BridgeError;
pub use handover::Progress;
pub use node::{run, BridgeOptions};
