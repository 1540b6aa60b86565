//! The memoryless control learner as a plugin library: `libengram_memoryless_plugin.so` exports
//! the vtable of [`engram_memoryless`] (the crate that `engram` links in as a built-in) under the
//! plugin ABI's two symbols, for hosts that load learners from files.
//!
//! ```text
//! engram plugins target/release    # lists it beside the built-in of the same name (shadowed)
//! ```

engram_plugin::export_vtable!(engram_memoryless::engram_learner_vtable);
