//! engram's RL-LSTM learner (paper §III): an LSTM with forget gates whose linear outputs are
//! the advantage values A(s, a_k) of the actions, trained by Advantage learning with
//! eligibility traces over LSTM's truncated-RTRL gradients — the paper's eq. 4–11, seeded and
//! reproducible.
//!
//! - [`RlLstm`] implements [`engram_plugin::Learner`]: the learner a host drives.
//! - [`RlLstmConfig`] its configuration (TOML, presets `"default"` and `"paper"`).
//! - [`Lstm`] the network itself, public so each phase of an iteration can be measured.
//! - [`tmaze`] the discrete T-maze of Bakker 2002, a benchmark for any learner.
//! - Its acting half exports to C99 (`engram export --c`, [`engram_plugin::Learner::export_c`]):
//!   the same forward pass, bit for bit, with no allocation and no `<math.h>`.
//!
//! # Example
//!
//! ```
//! use engram_plugin::{Learner, Observation, Transition};
//! use engram_rl_lstm::{tmaze::TMaze, RlLstm};
//!
//! let spec = TMaze::spec(7);
//! let mut learner = RlLstm::new(&spec, "preset = \"paper\"\ncells = 3").unwrap();
//! learner.begin_episode();
//! let mut values = [0.0; 3];
//! for (t, category) in [0u32, 2, 3].into_iter().enumerate() {
//!     let td = learner
//!         .learn(
//!             &Transition {
//!                 observation: Observation { category, vector: &[] },
//!                 feasible: if t < 2 { 0b001 } else { 0b110 },
//!                 action: if t < 2 { 0 } else { 1 },
//!                 reward: if t < 2 { 0.0 } else { 4.0 },
//!                 terminal: t == 2,
//!             },
//!             &mut values,
//!         )
//!         .unwrap();
//!     assert!(td.is_finite());
//! }
//! let bytes = learner.save().unwrap();
//! let mut copy = RlLstm::new(&spec, "").unwrap();
//! copy.load(&bytes).unwrap();
//! assert_eq!(copy.network().weights(), learner.network().weights());
//! ```
#![deny(missing_docs)]

mod checkpoint;
mod config;
mod error;
mod export_c;
mod learner;
mod network;
pub mod tmaze;

pub use checkpoint::{MAGIC, VERSION};
pub use config::{Encoding, RlLstmConfig};
pub use engram_plugin::advantage::{max_feasible, td_error};
pub use error::RlLstmError;
pub use learner::RlLstm;
pub use network::Lstm;

// The learner's vtable (engram-plugin's ABI): `engram` registers it as the built-in `rl-lstm`,
// and plugin/ exports it as a plugin library.
engram_plugin::learner_vtable!(
    RlLstm,
    name = "rl-lstm",
    version = env!("CARGO_PKG_VERSION"),
    description =
        "the paper's learner: LSTM with forget gates, Advantage(lambda) over truncated RTRL",
    max_actions = 32,
);
