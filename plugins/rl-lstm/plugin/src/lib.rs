//! The rl-lstm learner as a plugin library: `libengram_rl_lstm_plugin.so` exports the vtable of
//! [`engram_rl_lstm`] (the crate that `engram` links in as a built-in) under the plugin ABI's
//! two symbols, for hosts that load learners from files (`--learner ./libengram_rl_lstm_plugin.so`,
//! or by name from a plugin directory when no built-in has that name).
//!
//! ```text
//! engram plugins target/release    # lists it beside the built-in of the same name (shadowed)
//! ```

engram_plugin::export_vtable!(engram_rl_lstm::engram_learner_vtable);
