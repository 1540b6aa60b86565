//! Loader test fixture: right handshake, but the vtable is truncated (`struct_size` 16, as if
//! built from a header that lacks the description and functions). The host must refuse it
//! without reading past `struct_size`.
#![deny(missing_docs)]

use engram_plugin::abi::{EngramPluginVTable, ABI_VERSION};

/// Only the first fields of a vtable.
#[repr(C)]
pub struct Truncated {
    struct_size: usize,
    abi_version: u32,
    max_actions: u32,
}

static TRUNCATED: Truncated = Truncated {
    struct_size: std::mem::size_of::<Truncated>(),
    abi_version: ABI_VERSION,
    max_actions: 4,
};

/// The right ABI version.
#[unsafe(no_mangle)]
pub extern "C" fn engram_plugin_abi_version() -> u32 {
    ABI_VERSION
}

/// A pointer to the truncated table, typed as the full one as the ABI demands.
#[unsafe(no_mangle)]
pub extern "C" fn engram_plugin_entry() -> *const EngramPluginVTable {
    std::ptr::addr_of!(TRUNCATED).cast()
}
