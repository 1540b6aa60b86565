//! engram-serial: a real robot as the pipeline's source, on a serial line or a TCP socket.
//!
//! - [`protocol`] — the versioned wire protocol (`PROTOCOL.md`): [`Message`] (connect, hello,
//!   sensor frame with odometry, motor command, stop, episode, a self-driving robot's
//!   decision), COBS framing, CRC-32.
//! - [`Decoder`] — sans-io: bytes in, messages out; garbage, bad CRCs, short frames, other
//!   versions are skipped and counted ([`DecodeCounters`]). No byte stream panics it.
//! - [`Link`] / [`Endpoint`] — the byte pipe (the `serialport` crate, or TCP); [`Robot`] — the
//!   host side over it: hello, frames, commands, reconnect with backoff, layout check;
//!   [`RateWatch`] — holds it to its announced frame rate and counts fast, late and missing
//!   frames.
//! - [`PortLock`] — one pipeline per robot: an flock held across reconnects.
//! - [`node`] (feature `node`) — the source node on the bus; [`emulator`] (feature
//!   `emulator`) — the T-maze simulator behind the protocol on a pty or TCP port.
//!
//! The robot side in C for a microcontroller is in `robot-c/` (encode/decode and the motor
//! watchdog; no hardware dependency), tested against this crate.
//!
//! ```
//! use engram_serial::{Decoder, Message, MotorCommand};
//! let cmd = Message::Motor(MotorCommand { seq: 7, behavior: 1, left: 0.1, right: -0.1 });
//! let mut wire = b"line noise".to_vec();          // garbage before a frame…
//! wire.push(0);
//! cmd.encode(&mut wire);                          // …then COBS(payload + CRC) 0x00
//! let mut decoder = Decoder::new();
//! let mut out = Vec::new();
//! decoder.push(&wire, &mut out);
//! assert_eq!(out, vec![cmd]);
//! assert_eq!(decoder.counters().garbage_bytes, 10);
//! ```
#![deny(missing_docs)]

pub mod cobs;
pub mod decoder;
mod error;
pub mod link;
pub mod lock;
pub mod protocol;
pub mod rate;
pub mod robot;

#[cfg(feature = "emulator")]
pub mod emulator;
#[cfg(feature = "node")]
pub mod node;
#[cfg(feature = "emulator")]
pub mod pty;

pub use decoder::{DecodeCounters, Decoder};
pub use error::SerialError;
pub use link::{Endpoint, Link};
pub use lock::PortLock;
pub use protocol::{
    Hello, Message, MotorCommand, RobotDecision, SensorFrame, SensorSpec, WireOdometry,
    MAX_SENSORS, PROTOCOL_VERSION,
};
pub use rate::{FastFrames, RateCounters, RateWatch};
pub use robot::{LinkCounters, LinkEvent, Robot, RobotOptions};
