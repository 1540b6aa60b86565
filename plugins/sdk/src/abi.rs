//! The learner C ABI: the `#[repr(C)]` types and constants a plugin and a host share.
//!
//! This module is the ABI; `include/engram_plugin.h` mirrors it for C/C++ authors (a test
//! compiles a C plugin against the header and compares every size and offset with these types).
//!
//! # Protocol
//!
//! A plugin is a shared library exporting two symbols:
//!
//! 1. `uint32_t engram_plugin_abi_version(void)`: the handshake, called first. The host refuses
//!    any value other than its own [`ABI_VERSION`] before touching anything else.
//! 2. `const EngramPluginVTable *engram_plugin_entry(void)`: a pointer to a vtable with static
//!    lifetime (the host never unloads the library).
//!
//! # Vtable layout (ABI version 1, 64-bit)
//!
//! ```text
//! offset  size  field
//!      0     8  struct_size      bytes of the vtable as the plugin built it
//!      8     4  abi_version      == engram_plugin_abi_version()
//!     12     4  max_actions      most actions a learner of this plugin supports (<= 32)
//!     16     8  name             NUL-terminated UTF-8, e.g. "rl-lstm"
//!     24     8  version          NUL-terminated UTF-8, e.g. "0.1.0"
//!     32     8  description      NUL-terminated UTF-8, one line
//!     40     8  create           fn pointers, see EngramPluginVTable
//!    ...   ...  ...              (9 function pointers)
//!    112        end of version 1; later versions only append fields
//!    112     8  export_c         optional (SDK 0.3): null, or the acting half as C99
//!    120        end of the vtable as this SDK builds it
//! ```
//!
//! A host reads `export_c` only when `struct_size` covers it (a plugin built before it has
//! `struct_size` 112) and it is non-null; either way it answers "this learner cannot be
//! exported", as it does for [`ENGRAM_ERR_UNSUPPORTED`].
//!
//! ```text
//! ```
//!
//! The vtable only grows by appending: a host reads `struct_size` and only uses the fields that
//! fit in it, so a newer plugin keeps working with an older host of the same ABI version.
//!
//! # Calls, memory and errors
//!
//! Every function returns an `int32_t`: [`ENGRAM_OK`] (0) on success, one of the `ENGRAM_ERR_*`
//! codes otherwise. On error the function may store a NUL-terminated message allocated by the
//! plugin in `*out_error`; the host copies it and hands it back to the plugin's `free_error`.
//! Checkpoint bytes from `save` are likewise allocated by the plugin and returned through its
//! `free_buffer`. Memory is always freed on the side that allocated it.
//!
//! A handle is used by one thread at a time, but may move between threads; different handles
//! may be used from different threads at the same time.

use std::ffi::{c_char, c_void};
use std::mem::{offset_of, size_of};

/// The ABI version this SDK speaks; a host loads only plugins reporting exactly this value.
pub const ABI_VERSION: u32 = 1;

/// Name of the handshake symbol, `uint32_t engram_plugin_abi_version(void)`.
pub const ABI_VERSION_SYMBOL: &str = "engram_plugin_abi_version";

/// Name of the entry symbol, `const EngramPluginVTable *engram_plugin_entry(void)`.
pub const ENTRY_SYMBOL: &str = "engram_plugin_entry";

/// Largest number of actions any learner can have: the feasibility mask is a `u32`.
pub const MAX_ACTIONS: u32 = 32;

/// Success.
pub const ENGRAM_OK: i32 = 0;
/// The learner itself reported an error (bad configuration, corrupt checkpoint, ...).
pub const ENGRAM_ERR_LEARNER: i32 = 1;
/// The learner panicked (Rust) or threw (C++); the message says where.
pub const ENGRAM_ERR_PANIC: i32 = 2;
/// An argument broke the ABI contract: a null pointer, a length that does not match the spec.
pub const ENGRAM_ERR_INVALID_ARGUMENT: i32 = 3;
/// The learner panicked in an earlier call and refuses further work; destroy it.
pub const ENGRAM_ERR_POISONED: i32 = 4;
/// The learner does not offer this optional operation (`export_c`).
pub const ENGRAM_ERR_UNSUPPORTED: i32 = 5;

/// The problem a learner is created for (C side of [`crate::LearnerSpec`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EngramLearnerSpec {
    /// Number of actions, `1..=max_actions` (and never above [`MAX_ACTIONS`]).
    pub n_actions: u32,
    /// Number of event categories an observation's `category` can take.
    pub n_categories: u32,
    /// Length of an observation's vector.
    pub vector_len: u32,
    /// Always 0; keeps `seed` 8-byte aligned on every platform.
    pub reserved: u32,
    /// Seed for every random choice of the learner.
    pub seed: u64,
}

/// One observation (C side of [`crate::Observation`]).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct EngramObservation {
    /// Index of the winning model vector, `0..n_categories`.
    pub category: u32,
    /// Number of values at `vector` (equals the spec's `vector_len`).
    pub vector_len: u32,
    /// The model vector; may be null only when `vector_len` is 0.
    pub vector: *const f32,
}

/// One step of an episode (C side of [`crate::Transition`]).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct EngramTransition {
    /// Observation o_t.
    pub observation: EngramObservation,
    /// Bit k set when action k was feasible at o_t.
    pub feasible: u32,
    /// Action a_t actually executed.
    pub action: u32,
    /// Reward r_{t+1} that followed a_t.
    pub reward: f32,
    /// 1 when the episode ended after this step, 0 otherwise.
    pub terminal: u32,
}

/// Bytes allocated by a plugin (a checkpoint), returned to the plugin's `free_buffer`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct EngramBuffer {
    /// First byte; null when `len` is 0.
    pub data: *mut u8,
    /// Number of bytes.
    pub len: usize,
}

impl EngramBuffer {
    /// The empty buffer (null data, zero length).
    pub const EMPTY: EngramBuffer = EngramBuffer {
        data: std::ptr::null_mut(),
        len: 0,
    };
}

/// `create(spec, config, config_len, out_handle, out_error)`: a new learner in `*out_handle`.
pub type CreateFn = unsafe extern "C" fn(
    *const EngramLearnerSpec,
    *const u8,
    usize,
    *mut *mut c_void,
    *mut *mut c_char,
) -> i32;
/// `destroy(handle)`: frees a learner; the handle is invalid afterwards.
pub type DestroyFn = unsafe extern "C" fn(*mut c_void);
/// `begin_episode(handle, out_error)`: resets the per-episode state.
pub type BeginEpisodeFn = unsafe extern "C" fn(*mut c_void, *mut *mut c_char) -> i32;
/// `action_values(handle, observation, feasible, values, n_values, out_error)`.
pub type ActionValuesFn = unsafe extern "C" fn(
    *mut c_void,
    *const EngramObservation,
    u32,
    *mut f32,
    usize,
    *mut *mut c_char,
) -> i32;
/// `learn(handle, transition, values, n_values, out_td_error, out_error)`.
pub type LearnFn = unsafe extern "C" fn(
    *mut c_void,
    *const EngramTransition,
    *mut f32,
    usize,
    *mut f32,
    *mut *mut c_char,
) -> i32;
/// `save(handle, out_buffer, out_error)`: the checkpoint in a plugin-allocated buffer.
pub type SaveFn = unsafe extern "C" fn(*mut c_void, *mut EngramBuffer, *mut *mut c_char) -> i32;
/// `load(handle, data, len, out_error)`: restores a checkpoint written by `save`.
pub type LoadFn = unsafe extern "C" fn(*mut c_void, *const u8, usize, *mut *mut c_char) -> i32;
/// `free_error(message)`: frees an error message the plugin stored in an `out_error`.
pub type FreeErrorFn = unsafe extern "C" fn(*mut c_char);
/// `free_buffer(buffer)`: frees a buffer the plugin returned from `save` or `export_c`.
pub type FreeBufferFn = unsafe extern "C" fn(EngramBuffer);

/// The four parts of a learner's C export (C side of [`crate::CExport`]), each UTF-8 text in a
/// plugin-allocated buffer freed with `free_buffer`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct EngramCExport {
    /// The weights header part: `#define`s and `static const` arrays.
    pub header: EngramBuffer,
    /// The source part: `engram_learner_reset`, `engram_learner_values` and helpers.
    pub source: EngramBuffer,
    /// The `<math.h>` functions the source calls, one per line (empty: none).
    pub libm: EngramBuffer,
    /// Where the C may differ from the Rust values, one line each (empty: bit for bit).
    pub notes: EngramBuffer,
}

impl EngramCExport {
    /// All four buffers empty.
    pub const EMPTY: EngramCExport = EngramCExport {
        header: EngramBuffer::EMPTY,
        source: EngramBuffer::EMPTY,
        libm: EngramBuffer::EMPTY,
        notes: EngramBuffer::EMPTY,
    };
}

/// `export_c(handle, out_export, out_error)`: the learner's acting half as C99 in four
/// plugin-allocated buffers ([`EngramCExport`]); [`ENGRAM_ERR_UNSUPPORTED`] when it has none.
pub type ExportCFn = unsafe extern "C" fn(*mut c_void, *mut EngramCExport, *mut *mut c_char) -> i32;

/// What `engram_plugin_entry` returns: the plugin's description and its functions.
///
/// Append-only: new fields go at the end, and `struct_size` tells the host how many the plugin
/// has. The function pointers are `Option`s so that a null pointer from a C plugin is a
/// detectable error instead of undefined behaviour; a valid plugin sets all of them.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct EngramPluginVTable {
    /// `sizeof(EngramPluginVTable)` as the plugin was compiled.
    pub struct_size: usize,
    /// Must equal the handshake's value.
    pub abi_version: u32,
    /// Most actions a learner of this plugin supports (at most [`MAX_ACTIONS`]).
    pub max_actions: u32,
    /// The learner's name, NUL-terminated UTF-8 (what `--learner NAME` matches).
    pub name: *const c_char,
    /// The learner's version, NUL-terminated UTF-8.
    pub version: *const c_char,
    /// One-line description, NUL-terminated UTF-8.
    pub description: *const c_char,
    /// See [`CreateFn`].
    pub create: Option<CreateFn>,
    /// See [`DestroyFn`].
    pub destroy: Option<DestroyFn>,
    /// See [`BeginEpisodeFn`].
    pub begin_episode: Option<BeginEpisodeFn>,
    /// See [`ActionValuesFn`].
    pub action_values: Option<ActionValuesFn>,
    /// See [`LearnFn`].
    pub learn: Option<LearnFn>,
    /// See [`SaveFn`].
    pub save: Option<SaveFn>,
    /// See [`LoadFn`].
    pub load: Option<LoadFn>,
    /// See [`FreeErrorFn`].
    pub free_error: Option<FreeErrorFn>,
    /// See [`FreeBufferFn`].
    pub free_buffer: Option<FreeBufferFn>,
    /// Optional (SDK 0.3; null: none): see [`ExportCFn`]. Read only when `struct_size` covers it.
    pub export_c: Option<ExportCFn>,
}

// SAFETY: the vtable is immutable and its pointers point at static, immutable data (strings
// and functions) for as long as the library is loaded, which is forever.
unsafe impl Sync for EngramPluginVTable {}
// SAFETY: as above; nothing in it is tied to a thread.
unsafe impl Send for EngramPluginVTable {}

const PTR: usize = size_of::<*const u8>();

const _: () = assert!(size_of::<EngramLearnerSpec>() == 24);
const _: () = assert!(offset_of!(EngramLearnerSpec, seed) == 16);
const _: () = assert!(size_of::<EngramObservation>() == 8 + PTR);
const _: () = assert!(offset_of!(EngramObservation, vector) == 8);
const _: () = assert!(size_of::<EngramTransition>() == size_of::<EngramObservation>() + 16);
const _: () =
    assert!(offset_of!(EngramTransition, terminal) == size_of::<EngramObservation>() + 12);
const _: () = assert!(size_of::<EngramBuffer>() == 2 * PTR);
const _: () = assert!(offset_of!(EngramPluginVTable, name) == 16);
const _: () = assert!(offset_of!(EngramPluginVTable, create) == 16 + 3 * PTR);
const _: () = assert!(size_of::<EngramPluginVTable>() == 16 + 13 * PTR);
const _: () = assert!(offset_of!(EngramPluginVTable, export_c) == 16 + 12 * PTR);
const _: () = assert!(size_of::<EngramCExport>() == 4 * size_of::<EngramBuffer>());
// `Option<fn>` must stay pointer-sized (the null-pointer optimisation the header relies on).
const _: () = assert!(size_of::<Option<CreateFn>>() == PTR);

/// Size of the version-1 vtable: the least `struct_size` this host accepts (a plugin built
/// before `export_c` was appended).
pub const VTABLE_V1_SIZE: usize = offset_of!(EngramPluginVTable, export_c);

/// The vtable up to and including `export_c`: a plugin whose `struct_size` is at least this
/// may have an exporter.
pub const VTABLE_EXPORT_C_SIZE: usize = offset_of!(EngramPluginVTable, export_c) + PTR;
