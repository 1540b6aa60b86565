//! engram-bus: the message types of an engram pipeline and the typed iceoryx2 channels that
//! carry them between processes, with the clock and the shutdown flag every node shares.
//!
//! - [`Bus`] — one process's connection to a pipeline; topics are iceoryx2 services named
//!   `engram/<pipeline>/<topic>` ([`topics`]).
//! - [`Publisher`] / [`Subscriber`] for fixed-size `#[repr(C)]` messages, [`SlicePublisher`] /
//!   [`SliceSubscriber`] for `[f32]` payloads with a header ([`SensorHeader`], [`EventHeader`]).
//!   Samples are written in place into shared memory; a receive spins briefly, then blocks on an
//!   iceoryx2 event (no busy polling). Both kinds are one generic code ([`TopicOf`],
//!   [`PublisherOf`], [`SubscriberOf`] over a [`TopicKind`]: [`Fixed`] or [`Slice`]).
//! - [`ClockMode`]: lockstep (deterministic) or realtime; [`shutdown`]: Ctrl-C / SIGTERM;
//!   [`lockstep`]: the recorder's part of the frame protocol; [`guard`]: the one rule for
//!   sensor values a sensor cannot have (NaN, ±inf, out of range), applied by every source.
//! - [`schema`]: the topic registry (every topic declared once), the CDR codec and the ROS 2
//!   message definitions of recordings; [`AnySubscriber`] / [`AnyPublisher`] for a topic chosen
//!   at run time.
//! - [`runtime`]: the per-user runtime directory, the pipeline lock (one owner per name), and
//!   removing a pipeline's files once nothing of it runs; [`iox2`]: an `iceoryx2.toml` so
//!   iceoryx2's own CLI sees a pipeline; [`hop`]: one-hop latency against bare iceoryx2.
//!
//! ```no_run
//! use engram_bus::{topics, Bus, SensorHeader};
//! # fn main() -> Result<(), engram_bus::BusError> {
//! let bus = Bus::open("demo", "source")?;
//! let sensors = bus.slice_topic::<SensorHeader>(topics::SENSORS)?.publisher(5)?;
//! let reader = bus.slice_topic::<SensorHeader>(topics::SENSORS)?.subscriber()?;
//! let header = SensorHeader { seq: 0, stamp_ns: 0, episode: 0, len: 5 };
//! sensors.send(&header, &[0.1, 0.2, 0.3, 0.4, 1.0])?;
//! let sample = reader.recv(Some(std::time::Duration::from_secs(1)))?;
//! assert_eq!(sample.values()[4], 1.0);
//! # Ok(())
//! # }
//! ```
#![deny(missing_docs)]

pub mod channel;
pub mod clock;
mod error;
pub mod guard;
pub mod hop;
pub mod iox2;
pub mod lockstep;
pub mod messages;
pub mod ports;
pub mod report;
pub mod runtime;
pub mod schema;
pub mod shutdown;
pub mod source;
pub mod topics;

pub use channel::{
    file_prefix, iceoryx2_config, validate_pipeline_name, wait_for_subscribers, Bus, BusOptions,
    Fixed, Ipc, Publisher, PublisherOf, Slice, SlicePublisher, SliceSample, SliceSubscriber,
    SliceTopic, SliceWire, Subscriber, SubscriberOf, Topic, TopicKind, TopicOf, Wire, YieldPhase,
};
pub use clock::{ClockMode, Ticker};
pub use error::{BusError, Iceoryx2Error};
pub use iox2::iceoryx2_toml;
pub use lockstep::{RecorderAck, RecorderGate};
pub use messages::*;
pub use ports::{subscriber_count, AnyPublisher, AnySubscriber, Encoded};
pub use report::{NodeReport, RecordedCount, TopicCount};
