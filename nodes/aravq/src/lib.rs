//! ARAVQ event extraction: Adaptive Resource Allocation Vector Quantization (Linåker &
//! Niklasson 2000) as used by Bakker et al. 2003 (§II, eq. 1–3) to turn a stream of sensor
//! frames into a short sequence of *events* for the reinforcement learner.
//!
//! A pure library (no bus): the extractor node wraps it.
//!
//! - [`AravqConfig`]: δ, ε, n, β (defaults: the paper's .3, .8, 10, .001), the novelty measure
//!   ([`Novelty`]), the declared input scaling ([`InputScale`]), frozen or adapting, a cap.
//! - [`Aravq`]: the extractor. [`Aravq::step`] takes one raw frame and returns a [`Step`]:
//!   the winning model vector, whether this frame is an event (a change of winner), whether the
//!   buffer was stable, whether a model vector was allocated, and d_x / d_M.
//! - [`ModelSet`]: the model vectors, contiguous in memory, saved to and loaded from JSON so a
//!   session, a checkpoint and a later pipeline share the same categories.
//! - `node` (feature `node`): [`node::ExtractorStage`], one `sensors` message in, one `events`
//!   message out, and [`node::run`], the extractor node loop around it.
//! - `plot` (feature `plot`, on by default): [`plot::plot_fig5`] draws a PNG like the paper's
//!   Fig. 5.
//!
//! The rules, per frame t once the buffer of the last n scaled frames is full:
//! x̄(t) is their mean; d_x(t) the mean distance of the n frames to x̄(t) (stability);
//! d_M(t) the distance from x̄(t) to the nearest model vector (novelty, ∞ with none).
//! Eq. 1: allocate x̄(t) when d_x ≤ min(ε, d_M − δ). Eq. 2: when stable (d_x ≤ ε) the winner
//! is the nearest model vector (an allocated x̄ is its own nearest); an event is a change of
//! winner; while unstable the previous winner is kept. Eq. 3: when ‖x̄ − m_win‖ < ε/2, move
//! m_win by β(x̄ − m_win). Frames before the buffer fills produce nothing.
//!
//! # Example
//! A two-regime signal gives two model vectors and an event at the switch:
//! ```
//! use engram_aravq::{Aravq, AravqConfig};
//!
//! // Scaled 2-d input; a tighter ε than the paper's so the 10-frame crossover between the
//! // regimes is never "stable" and allocates nothing in between.
//! let config = AravqConfig { epsilon: 0.2, ..AravqConfig::default() };
//! let mut aravq = Aravq::new(config, 2)?;
//! let mut events = Vec::new();
//! for t in 0..100 {
//!     let noise = ((t * 37 % 11) as f32 - 5.0) * 0.002;
//!     let frame = if t < 50 { [0.0 + noise, 1.0] } else { [1.0, 0.0 + noise] };
//!     let step = aravq.step(&frame)?;
//!     if step.is_event {
//!         events.push((t, step.winner.unwrap()));
//!     }
//! }
//! assert_eq!(aravq.model_count(), 2);
//! // The first winner of the episode (once 10 frames are buffered), then the switch.
//! assert_eq!(events, vec![(9, 0), (59, 1)]);
//! let m1 = aravq.models().get(1).unwrap();
//! assert!((m1[0] - 1.0).abs() < 0.01 && m1[1].abs() < 0.01);
//! # Ok::<(), engram_aravq::AravqError>(())
//! ```
#![deny(missing_docs)]

mod aravq;
mod columns;
mod config;
mod error;
mod models;
#[cfg(feature = "node")]
pub mod node;
#[cfg(feature = "plot")]
pub mod plot;
pub mod reference;
#[cfg(feature = "node")]
mod stage;

pub use aravq::{sq_dist, Aravq, Step};
pub use config::{AravqConfig, InputScale, Novelty, DEFAULT_MAX_MODELS};
pub use error::AravqError;
pub use models::{ModelSet, MODELS_FORMAT, MODELS_VERSION};
