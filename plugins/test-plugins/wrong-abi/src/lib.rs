//! Loader test fixture: a plugin built for a future ABI version (the host must refuse it
//! without calling anything but the handshake).
#![deny(missing_docs)]

/// Claims ABI version 999.
#[unsafe(no_mangle)]
pub extern "C" fn engram_plugin_abi_version() -> u32 {
    999
}

/// Never called by a correct host: it must stop at the version mismatch.
#[unsafe(no_mangle)]
pub extern "C" fn engram_plugin_entry() -> *const engram_plugin::abi::EngramPluginVTable {
    panic!("the host called engram_plugin_entry despite the ABI mismatch")
}
