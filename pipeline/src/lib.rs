//! A pipeline before it runs: its config, its topology and its resolution — everything the
//! `engram` binary, its nodes and its tests need to agree on about a pipeline, and nothing that
//! runs one.
//!
//! - [`PipelineConfig`]: one TOML document, a section per node, every value checked before any
//!   process starts; errors name the file, the line and the key ([`ConfigError`]). The configs
//!   engram ships are built in by name ([`BUILTIN_CONFIGS`], [`PipelineConfig::load`]).
//! - [`overrides`]: the one `--set KEY=VALUE` engine, for a pipeline config and for a learner's
//!   settings.
//! - [`topology`]: the nodes `engram run` starts on this host, in start order, and the
//!   subscribers a source waits for.
//! - [`resolve`]: what a robot announces or a session was recorded with, folded into the
//!   config every node reads; the recorder's options.
//!
//! ```
//! use engram_pipeline::{topology, PipelineConfig};
//!
//! let config = PipelineConfig::builtin("sim-tmaze", &["pipeline.episodes=3".into()])?;
//! assert_eq!(config.pipeline.episodes, 3);
//! let kinds = topology::pipeline_kinds(&config, false);
//! assert_eq!(kinds.last(), Some(&topology::NodeKind::Sim)); // the source starts last
//! let bad = PipelineConfig::builtin("sim-tmaze", &["bus.buffer=1".into()]).unwrap_err();
//! assert_eq!(bad.key, "bus.buffer");
//! # Ok::<(), engram_pipeline::ConfigError>(())
//! ```

mod config;
mod error;
pub mod overrides;
pub mod resolve;
pub mod topology;

pub use config::*;
pub use error::{ConfigError, PipelineError};
