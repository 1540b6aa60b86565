//! engram's learner plugins: the C ABI, the safe [`Learner`] trait and [`export_learner!`]
//! macro for authors, and the safe loader for hosts.
//!
//! A learner (the paper's RL-LSTM, a memoryless baseline, yours) is a shared library (`cdylib`)
//! with a small C ABI. The host (`engram train`, the `policy` node, `engram plugins`) loads it at
//! run time, so a learner is built, versioned and shipped apart from engram, in Rust or in C.
//! The built-in learners are loaded through the same path as a third party's.
//!
//! # Key types
//!
//! - [`Learner`] with [`LearnerSpec`], [`Observation`], [`Transition`]: what an author
//!   implements, in safe Rust. [`export_learner!`] turns it into a plugin. A learner with its
//!   own error type implements [`TypedLearner`] instead and gets [`Learner`] from it.
//! - [`LearnerPlugin`]: a loaded, checked plugin ([`LearnerPlugin::load`], [`resolve`] by name
//!   or path, [`discover`] over a [`search_path`]); [`PluginInfo`] is its description.
//! - [`LoadedLearner`]: a learner living in a plugin, with the [`Learner`] operations returning
//!   [`PluginError`]s.
//! - [`abi`]: the `#[repr(C)]` types and constants, mirrored by the C header
//!   `plugins/sdk/include/engram_plugin.h` for C/C++ authors.
//! - For learner authors: [`advantage`] (Advantage(λ)'s TD error and pending update) and, with
//!   the `checkpoint` feature, `checkpoint` (magic + version + bincode framing), with the
//!   `config` feature, `config` (TOML over named presets) — what the built-in learners share.
//!
//! # The contract
//!
//! The host calls `engram_plugin_abi_version()` first and refuses anything but
//! [`abi::ABI_VERSION`] with an error naming both versions; then `engram_plugin_entry()` gives
//! an append-only vtable: the description (name, version, description, `max_actions`) and the
//! functions `create`, `destroy`, `begin_episode`, `action_values`, `learn`, `save`, `load`,
//! `free_error`, `free_buffer`, and — optional, appended in SDK 0.3 — `export_c` (the acting
//! half as C99 for a microcontroller, [`CExport`]; `engram export --c`). Every function returns 0 or an error code with a message.
//! Panics are caught at every export (a learner that panicked refuses further calls); memory is
//! freed on the side that allocated it (checkpoint bytes and messages go back to the plugin);
//! libraries are never unloaded. See [`abi`] for the layout.
//!
//! # Example: a learner, exported and driven through the ABI
//!
//! In a real plugin the [`export_learner!`] line is all you add; the host would then
//! [`LearnerPlugin::load`] the built `.so`. Here the host side uses the vtable in-process so
//! the example runs as it stands.
//!
//! ```
//! use engram_plugin::{Learner, LearnerError, LearnerPlugin, LearnerSpec, Observation, Transition};
//!
//! /// Remembers the last reward of each action (a bandit, not a good learner).
//! pub struct LastReward(Vec<f32>);
//!
//! impl Learner for LastReward {
//!     fn new(spec: &LearnerSpec, _config: &str) -> Result<Self, LearnerError> {
//!         Ok(LastReward(vec![0.0; spec.n_actions]))
//!     }
//!     fn begin_episode(&mut self) {}
//!     fn action_values(&mut self, _: &Observation<'_>, _: u32, values: &mut [f32])
//!         -> Result<(), LearnerError> {
//!         values.copy_from_slice(&self.0);
//!         Ok(())
//!     }
//!     fn learn(&mut self, t: &Transition<'_>, values: &mut [f32]) -> Result<f32, LearnerError> {
//!         values.copy_from_slice(&self.0);
//!         let td = t.reward - self.0[t.action as usize];
//!         self.0[t.action as usize] = t.reward;
//!         Ok(td)
//!     }
//!     fn save(&self) -> Result<Vec<u8>, LearnerError> {
//!         Ok(self.0.iter().flat_map(|v| v.to_le_bytes()).collect())
//!     }
//!     fn load(&mut self, bytes: &[u8]) -> Result<(), LearnerError> {
//!         if bytes.len() != 4 * self.0.len() {
//!             let expected = 4 * self.0.len();
//!             return Err(format!("expected {expected} bytes, got {}", bytes.len()).into());
//!         }
//!         for (v, b) in self.0.iter_mut().zip(bytes.chunks_exact(4)) {
//!             *v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
//!         }
//!         Ok(())
//!     }
//! }
//!
//! engram_plugin::export_learner!(
//!     LastReward,
//!     name = "last-reward",
//!     version = "0.1.0",
//!     description = "remembers the last reward of each action",
//!     max_actions = 8,
//! );
//!
//! # fn main() -> Result<(), engram_plugin::PluginError> {
//! // SAFETY: the vtable is a static of this program.
//! let plugin = unsafe {
//!     LearnerPlugin::from_vtable(engram_plugin_entry(), std::path::Path::new("(built in)"))?
//! };
//! assert_eq!(plugin.info().name, "last-reward");
//! let spec = LearnerSpec { n_actions: 2, n_categories: 1, vector_len: 0, seed: 0 };
//! let mut learner = plugin.create(&spec, "")?;
//! learner.begin_episode()?;
//! let observation = Observation { category: 0, vector: &[] };
//! let step = Transition { observation, feasible: 0b11, action: 1, reward: 2.0, terminal: true };
//! let mut values = [0.0; 2];
//! assert_eq!(learner.learn(&step, &mut values)?, 2.0);
//! learner.action_values(&observation, 0b11, &mut values)?;
//! assert_eq!(values, [0.0, 2.0]);
//! # Ok(())
//! # }
//! ```
//!
//! # Example: a host
//!
//! ```no_run
//! use engram_plugin::{resolve, search_path, LearnerSpec};
//! use std::path::PathBuf;
//!
//! # fn main() -> Result<(), engram_plugin::PluginError> {
//! // `--plugin-path` dirs, then ENGRAM_PLUGIN_PATH, then next to the executable.
//! let dirs = search_path(&[PathBuf::from("/opt/engram/plugins")]);
//! let plugin = resolve("rl-lstm", &dirs)?; // or a path to a .so
//! println!("{} {} (ABI {})", plugin.info().name, plugin.info().version, plugin.info().abi_version);
//! let spec = LearnerSpec { n_actions: 4, n_categories: 8, vector_len: 6, seed: 1 };
//! let mut learner = plugin.create(&spec, "")?;
//! learner.begin_episode()?;
//! let checkpoint = learner.save()?;
//! # let _ = checkpoint;
//! # Ok(())
//! # }
//! ```
//!
//! # How to write, build and load a learner plugin
//!
//! `examples/third-party-learner/` is a complete plugin written from these docs alone
//! (tabular Q-learning on the event category); copy it to start.
//!
//! 1. **Write.** A crate with `crate-type = ["cdylib"]` (add `"rlib"` to unit-test it) that
//!    depends on `engram-plugin`. Implement [`Learner`] for your type:
//!    - `new(spec, config)`: `spec` gives the number of actions (at most 32: the feasibility
//!      mask is a `u32`), of event categories and the model-vector length; `config` is the text
//!      the user gave (your format; empty means defaults). Seed every random choice from
//!      `spec.seed`.
//!    - `begin_episode`: reset the recurrent state and traces.
//!    - `action_values`: advance by one observation, write one value per action; no learning.
//!    - `learn`: advance by the transition's observation, write the values computed there, and
//!      learn; return the TD error of the update that completed.
//!    - `save`/`load`: everything needed to continue, as bytes in your format.
//!
//!    Return `Err(message)` for anything the user can fix (the host shows it with the learner's
//!    name and the call); a panic is caught too, but poisons the learner. A learner with its own
//!    error enum implements [`TypedLearner`] instead (the same methods with `Self::Error`) and
//!    gets [`Learner`] from it. Then invoke, once:
//!    `engram_plugin::export_learner!(MyLearner, name = "my-learner", version = "0.1.0",
//!    description = "...", max_actions = 32);`.
//! 2. **Build.** `cargo build --release` (for the example:
//!    `cargo build --release --manifest-path examples/third-party-learner/Cargo.toml`). Keep the
//!    default `panic = "unwind"`. The library is `target/release/lib<crate>.so`; name the crate
//!    `engram-<something>` so the file is `libengram_<something>.so`.
//! 3. **Load.** `engram plugins PATH` loads and describes it (name, version, ABI, max actions);
//!    put its directory in `ENGRAM_PLUGIN_PATH` or `--plugin-path` and use its name
//!    (`engram train F.mcap --learner my-learner`), or pass the path itself. Then
//!    `engram eval --policy out/train/policy.bundle --plugin-path DIR` measures it live.
//!
//! # How the host calls a learner
//!
//! **Offline** (`engram train`, the `engram_train::Trainer`): one learner is created with the
//! sessions' shape (`n_categories` = the frozen model vectors, `vector_len` = their length,
//! `n_actions` = 3 behaviors) and your config text; then, over and over, for every recorded
//! episode: `begin_episode`, then `learn` once per event step, in order, with the action the
//! robot executed, the reward that followed and `terminal` on the last step. Every
//! `--eval-interval` iterations the host calls `save`, `load`s the bytes into a second learner of
//! the same plugin and drives that one with `begin_episode` + `action_values` over the episodes
//! to estimate the curve; the kept network's `save` bytes go into the policy bundle. So `save`
//! followed by `load` must give a learner that acts the same.
//!
//! **Online** (the `policy` node of `engram run --policy BUNDLE` / `engram eval`): a learner is
//! created with the bundle's spec and config and `load`s its checkpoint; at each episode start
//! `begin_episode`; at every ARAVQ event `action_values` with the event's observation and the
//! feasibility mask at that frame (no learning). The host then lowers the values of actions the
//! training data never took in that situation and the executor runs the best feasible one. With
//! `learner.online = true` the node, after an episode's end, calls `begin_episode` and `learn`
//! over that episode's steps (episodic fine-tuning).
//!
//! Calls on one learner never overlap; different learners may live on different threads
//! (`engram train --seeds K` trains K at once), so keep no global mutable state.
//!
//! A C or C++ learner includes `plugins/sdk/include/engram_plugin.h`, fills an
//! `EngramPluginVTable` and exports the two functions; `plugins/sdk/tests/c/c_plugin.c` is a
//! complete one.
//!
//! # Versions
//!
//! Two numbers, each checked by CI. The crate version follows semantic versioning for the Rust
//! API (0.y.z: a breaking change bumps y, an addition bumps z; `CHANGELOG.md` says what each
//! changed): `.ci/run` runs `cargo semver-checks` against the last release, whose commit is in
//! `plugins/sdk/SEMVER_BASELINE`. The C ABI has its own [`abi::ABI_VERSION`], which the header
//! states as `ENGRAM_PLUGIN_ABI_VERSION` (a test compares the two) and which the host checks
//! before anything else.
#![deny(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn)]

pub mod abi;
pub mod advantage;
#[cfg(feature = "checkpoint")]
pub mod checkpoint;
#[cfg(feature = "config")]
pub mod config;
mod error;
pub mod export;
mod learner;
mod loader;

pub use error::PluginError;
pub use learner::{
    error_message, CExport, Learner, LearnerError, LearnerSpec, Observation, StepError, Transition,
    TypedLearner,
};
pub use loader::{
    builtins, discover, register_builtin, resolve, search_path, search_path_from, Discovery,
    LearnerPlugin, LoadedLearner, PluginInfo, Rejected, BUILTIN_ORIGIN, PLUGIN_PATH_ENV,
};
