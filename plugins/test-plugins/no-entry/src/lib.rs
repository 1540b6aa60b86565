//! Loader test fixture: the handshake is there, the entry symbol is missing.
#![deny(missing_docs)]

/// The right ABI version, but nothing to go with it.
#[unsafe(no_mangle)]
pub extern "C" fn engram_plugin_abi_version() -> u32 {
    engram_plugin::abi::ABI_VERSION
}
