//! engram-view: the live pipeline for Foxglove. A [`View`] joins a running pipeline's bus as one
//! more subscriber of every topic and serves what it receives over the Foxglove WebSocket
//! protocol (`foxglove.websocket.v1`), so Foxglove's "Open connection → Foxglove WebSocket →
//! `ws://localhost:8765`" shows the topics live, decoded from the same CDR and `ros2msg`
//! schemas a recording carries.
//!
//! - [`protocol`]: the protocol's server side, sans-io (advertise, subscribe, `messageData`).
//! - [`View`]: the server — [`View::bind`], then [`View::serve`] until shutdown or the end of
//!   the pipeline's `engram run`; a
//!   [`ViewSummary`] of what it received, sent and dropped.
//!
//! The pipeline never waits for a viewer: the bus hands the view its samples like any
//! subscriber (a full buffer overwrites the oldest, counted as `bus_lost`), and each client has
//! a bounded queue ([`ViewOptions::queue`]); what a slow or stalled client cannot take is dropped
//! and counted, never waited for. A client that goes away is forgotten.
//!
//! Why not the `foxglove` SDK crate (0.30.3): its WebSocket server, even with only the
//! `websocket` feature, builds 110 crates (tokio, prost, serde_with, …; 3 min 47 s, 283 MB of
//! release target on this machine) and does not report what it drops for a slow client. The
//! server side engram needs is five messages; this crate speaks it over `tungstenite` (sync,
//! about ten crates) with threads, and counts every drop.
//!
//! ```no_run
//! use engram_view::{View, ViewOptions};
//! # fn main() -> Result<(), engram_view::ViewError> {
//! engram_bus::shutdown::install_handler();
//! let view = View::bind(ViewOptions { pipeline: "tmaze".into(), ..ViewOptions::default() })?;
//! println!("Foxglove: ws://{}", view.local_addr());
//! let summary = view.serve()?; // until Ctrl-C or the run's end
//! println!("{} messages sent, {} dropped", summary.sent, summary.dropped);
//! # Ok(())
//! # }
//! ```
#![deny(missing_docs)]

pub mod protocol;
mod server;

pub use server::{TopicSummary, View, ViewOptions, ViewSummary};

/// What went wrong serving a pipeline. Messages name the address, topic or request.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The bus could not be joined or read.
    #[error(transparent)]
    Bus(#[from] engram_bus::BusError),
    /// The address could not be listened on.
    #[error("cannot listen on {addr}: {source}")]
    Listen {
        /// The address.
        addr: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// Waiting on the bus failed.
    #[error("the view's wait on the bus failed: {0}")]
    WaitSet(String),
    /// A message from the bus could not be encoded.
    #[error(transparent)]
    Schema(#[from] engram_bus::schema::SchemaError),
    /// A client sent a request the server does not understand.
    #[error("bad request {request:?}: {reason}")]
    BadRequest {
        /// The request (its first 200 characters).
        request: String,
        /// What is wrong with it.
        reason: String,
    },
}
