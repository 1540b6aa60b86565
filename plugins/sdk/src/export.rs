//! The plugin side: [`export_learner!`](crate::export_learner) and the generic `extern "C"`
//! shims it instantiates for a [`Learner`].
//!
//! Each shim checks its pointers and lengths against the spec, runs the learner inside
//! [`std::panic::catch_unwind`], and turns an `Err` or a panic into an error code with a
//! message. A learner that panicked is *poisoned*: its state may be half-updated, so every
//! later call on it returns [`ENGRAM_ERR_POISONED`] until the host destroys it.
//!
//! Catching panics needs `panic = "unwind"` (Cargo's default) in the plugin's profile; with
//! `panic = "abort"` a panic ends the host process.

use std::ffi::{c_char, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::abi::{
    EngramBuffer, EngramCExport, EngramLearnerSpec, EngramObservation, EngramPluginVTable,
    EngramTransition, ABI_VERSION, ENGRAM_ERR_INVALID_ARGUMENT, ENGRAM_ERR_LEARNER,
    ENGRAM_ERR_PANIC, ENGRAM_ERR_POISONED, ENGRAM_ERR_UNSUPPORTED, ENGRAM_OK, MAX_ACTIONS,
};
use crate::learner::{error_message, Learner, LearnerSpec, Observation, Transition};

/// Exports a [`Learner`] type as an engram learner plugin.
///
/// ```text
/// engram_plugin::export_learner!(
///     MyLearner,                       // any type implementing engram_plugin::Learner
///     name = "my-learner",             // string literal: what `--learner NAME` matches
///     version = "0.1.0",               // string literal (or env!("CARGO_PKG_VERSION"))
///     description = "one line",        // string literal (or concat!/env!)
///     max_actions = 32,                // u32 constant expression, 1..=32
/// );
/// ```
///
/// Invoke it once per `cdylib`, at module level. It defines the two exported symbols
/// `engram_plugin_abi_version` and `engram_plugin_entry` and a static vtable whose functions
/// call your learner with every panic caught (see [`crate::export`]). The strings must not
/// contain NUL bytes (a compile-time error) and `max_actions` must be in `1..=32` (also checked
/// at compile time).
///
/// ```compile_fail
/// # use engram_plugin::{Learner, LearnerError, LearnerSpec, Observation, Transition};
/// # struct L;
/// # impl Learner for L {
/// #     fn new(_: &LearnerSpec, _: &str) -> Result<Self, LearnerError> { Ok(L) }
/// #     fn begin_episode(&mut self) {}
/// #     fn action_values(&mut self, _: &Observation<'_>, _: u32, _: &mut [f32])
/// #         -> Result<(), LearnerError> { Ok(()) }
/// #     fn learn(&mut self, _: &Transition<'_>, _: &mut [f32]) -> Result<f32, LearnerError> { Ok(0.0) }
/// #     fn save(&self) -> Result<Vec<u8>, LearnerError> { Ok(vec![]) }
/// #     fn load(&mut self, _: &[u8]) -> Result<(), LearnerError> { Ok(()) }
/// # }
/// // 33 actions do not fit the 32-bit feasibility mask: a compile-time error.
/// engram_plugin::export_learner!(L, name = "l", version = "0", description = "", max_actions = 33);
/// # fn main() { let _ = engram_plugin_entry(); }
/// ```
///
/// Because the symbols have fixed names, two crates that invoke it cannot be linked into one
/// binary; a learner crate that a host links in uses [`learner_vtable!`](crate::learner_vtable)
/// instead, and a thin `cdylib` crate exports it with [`export_vtable!`](crate::export_vtable).
#[macro_export]
macro_rules! export_learner {
    ($($arguments:tt)*) => {
        $crate::learner_vtable!($($arguments)*);
        $crate::export_vtable!(engram_learner_vtable);
    };
}

/// Defines `pub fn engram_learner_vtable() -> &'static EngramPluginVTable` for a [`Learner`]
/// type, with the same arguments as [`export_learner!`](crate::export_learner), and exports no
/// symbol.
///
/// For a learner crate that is linked into a host (a *built-in*: the host registers the vtable
/// with [`register_builtin`](crate::register_builtin)) and also built as a plugin by a thin
/// `cdylib` crate that calls [`export_vtable!`](crate::export_vtable) on it. Two crates that
/// each exported the fixed symbols could not be linked into one binary.
#[macro_export]
macro_rules! learner_vtable {
    (
        $learner:ty,
        name = $name:expr,
        version = $version:expr,
        description = $description:expr,
        max_actions = $max_actions:expr $(,)?
    ) => {
        /// This learner's engram plugin vtable (static; the same one its plugin library exports).
        pub fn engram_learner_vtable() -> &'static $crate::abi::EngramPluginVTable {
            static VTABLE: $crate::abi::EngramPluginVTable =
                $crate::export::vtable::<$learner, { $max_actions }>(
                    $crate::export::c_str(concat!($name, "\0")),
                    $crate::export::c_str(concat!($version, "\0")),
                    $crate::export::c_str(concat!($description, "\0")),
                );
            &VTABLE
        }
    };
}

/// Exports the plugin symbols `engram_plugin_abi_version` and `engram_plugin_entry` for the
/// vtable that `$vtable()` returns (a function made by [`learner_vtable!`](crate::learner_vtable)):
/// `engram_plugin::export_vtable!(my_learner::engram_learner_vtable);` is the whole `cdylib`.
#[macro_export]
macro_rules! export_vtable {
    ($vtable:path) => {
        /// The engram learner plugin handshake: the ABI version this plugin was built for.
        #[unsafe(no_mangle)]
        pub extern "C" fn engram_plugin_abi_version() -> u32 {
            $crate::abi::ABI_VERSION
        }

        /// The engram learner plugin entry: this plugin's static vtable.
        #[unsafe(no_mangle)]
        pub extern "C" fn engram_plugin_entry() -> *const $crate::abi::EngramPluginVTable {
            $vtable()
        }
    };
}

/// A `&'static CStr` from a literal ending in `"\0"`; fails compilation on an inner NUL.
///
/// Used by [`export_learner!`](crate::export_learner); not needed otherwise.
pub const fn c_str(with_nul: &'static str) -> &'static CStr {
    match CStr::from_bytes_with_nul(with_nul.as_bytes()) {
        Ok(s) => s,
        Err(_) => panic!("export_learner!: name, version and description must not contain NUL"),
    }
}

/// The vtable for learner type `T` supporting at most `MAX` actions.
///
/// Used by [`export_learner!`](crate::export_learner), which is the way to call it.
pub const fn vtable<T: Learner, const MAX: u32>(
    name: &'static CStr,
    version: &'static CStr,
    description: &'static CStr,
) -> EngramPluginVTable {
    assert!(
        MAX >= 1 && MAX <= MAX_ACTIONS,
        "export_learner!: max_actions must be in 1..=32"
    );
    EngramPluginVTable {
        struct_size: std::mem::size_of::<EngramPluginVTable>(),
        abi_version: ABI_VERSION,
        max_actions: MAX,
        name: name.as_ptr(),
        version: version.as_ptr(),
        description: description.as_ptr(),
        create: Some(create::<T, MAX>),
        destroy: Some(destroy::<T>),
        begin_episode: Some(begin_episode::<T>),
        action_values: Some(action_values::<T>),
        learn: Some(learn::<T>),
        save: Some(save::<T>),
        load: Some(load::<T>),
        free_error: Some(free_error),
        free_buffer: Some(free_buffer),
        export_c: Some(export_c::<T>),
    }
}

/// What a handle points at.
struct Instance<T> {
    learner: T,
    spec: LearnerSpec,
    /// Set when a call panicked: the learner's state can no longer be trusted.
    poisoned: Option<String>,
}

/// An error of a shim: a code and a message.
type ShimError = (i32, String);

fn invalid(message: impl Into<String>) -> ShimError {
    (ENGRAM_ERR_INVALID_ARGUMENT, message.into())
}

/// Stores `message` in `*out_error` (when the host gave a place for it).
///
/// # Safety
/// `out_error` is null or valid for a pointer write.
unsafe fn set_error(out_error: *mut *mut c_char, message: &str) {
    if out_error.is_null() {
        return;
    }
    // An inner NUL would make CString fail; replace it rather than lose the message.
    let message = CString::new(message.replace('\0', "\u{FFFD}")).unwrap_or_default();
    // SAFETY: the caller guarantees `out_error` is writable.
    unsafe { *out_error = message.into_raw() };
}

/// The text of a panic payload.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-string panic payload".to_owned()
    }
}

/// Runs `f` on the instance behind `handle` with the ABI's error handling.
///
/// # Safety
/// `handle` is null or a live handle made by [`create`] for the same `T`, used by no other
/// thread; `out_error` is null or writable.
unsafe fn with_instance<T: Learner>(
    handle: *mut c_void,
    out_error: *mut *mut c_char,
    op: &str,
    f: impl FnOnce(&mut Instance<T>) -> Result<(), ShimError>,
) -> i32 {
    if handle.is_null() {
        // SAFETY: forwarded caller guarantee.
        unsafe { set_error(out_error, &format!("{op}: null learner handle")) };
        return ENGRAM_ERR_INVALID_ARGUMENT;
    }
    let instance = handle.cast::<Instance<T>>();
    // SAFETY: the caller guarantees the handle is live and exclusively ours.
    if let Some(first) = unsafe { &(*instance).poisoned } {
        let message = format!("{op}: learner is poisoned by an earlier panic ({first})");
        // SAFETY: forwarded caller guarantee.
        unsafe { set_error(out_error, &message) };
        return ENGRAM_ERR_POISONED;
    }
    // SAFETY: as above; the `&mut` lives only inside the closure.
    let result = catch_unwind(AssertUnwindSafe(|| f(unsafe { &mut *instance })));
    let (code, message) = match result {
        Ok(Ok(())) => return ENGRAM_OK,
        Ok(Err(error)) => error,
        Err(payload) => {
            let message = format!("panic in {op}: {}", panic_message(&*payload));
            // SAFETY: the closure has ended, no other reference exists.
            unsafe { (*instance).poisoned = Some(message.clone()) };
            (ENGRAM_ERR_PANIC, message)
        }
    };
    // SAFETY: forwarded caller guarantee.
    unsafe { set_error(out_error, &message) };
    code
}

/// The observation behind `obs`, checked against the spec.
///
/// # Safety
/// `obs` is null or points at a valid [`EngramObservation`] whose `vector` holds `vector_len`
/// floats that outlive `'a`.
unsafe fn observation<'a>(
    obs: *const EngramObservation,
    spec: &LearnerSpec,
) -> Result<Observation<'a>, ShimError> {
    if obs.is_null() {
        return Err(invalid("null observation"));
    }
    // SAFETY: non-null and valid by the caller's guarantee.
    let obs = unsafe { &*obs };
    if obs.vector_len as usize != spec.vector_len {
        return Err(invalid(format!(
            "observation vector has length {}, the spec says {}",
            obs.vector_len, spec.vector_len
        )));
    }
    // n_categories == 0 means a vector-only problem: the category carries no meaning.
    if spec.n_categories > 0 && obs.category as usize >= spec.n_categories {
        return Err(invalid(format!(
            "observation category {} is out of range 0..{}",
            obs.category, spec.n_categories
        )));
    }
    let vector: &[f32] = if obs.vector_len == 0 {
        &[]
    } else if obs.vector.is_null() {
        return Err(invalid("null observation vector with nonzero length"));
    } else {
        // SAFETY: non-null, `vector_len` floats, by the caller's guarantee.
        unsafe { std::slice::from_raw_parts(obs.vector, obs.vector_len as usize) }
    };
    Ok(Observation {
        category: obs.category,
        vector,
    })
}

/// The output values slice, checked against the spec.
///
/// # Safety
/// `values` is null or valid for writing `n` floats for `'a`, aliased by nothing else.
unsafe fn values_out<'a>(
    values: *mut f32,
    n: usize,
    spec: &LearnerSpec,
) -> Result<&'a mut [f32], ShimError> {
    if n != spec.n_actions {
        return Err(invalid(format!(
            "values has length {n}, the learner has {} actions",
            spec.n_actions
        )));
    }
    if values.is_null() {
        return Err(invalid("null values pointer"));
    }
    // SAFETY: non-null, `n` writable floats, by the caller's guarantee.
    Ok(unsafe { std::slice::from_raw_parts_mut(values, n) })
}

/// `create`: a learner `T` for `*spec` configured by the UTF-8 text at `config`.
///
/// # Safety
/// `spec` is null or valid; `config` is valid for reading `config_len` bytes (or null with
/// length 0); `out_handle` and `out_error` are null or writable.
pub unsafe extern "C" fn create<T: Learner, const MAX: u32>(
    spec: *const EngramLearnerSpec,
    config: *const u8,
    config_len: usize,
    out_handle: *mut *mut c_void,
    out_error: *mut *mut c_char,
) -> i32 {
    let result = catch_unwind(|| -> Result<*mut c_void, ShimError> {
        if spec.is_null() || out_handle.is_null() {
            return Err(invalid("create: null spec or out_handle"));
        }
        // SAFETY: non-null and valid by the caller's guarantee.
        let raw = unsafe { *spec };
        if raw.n_actions == 0 || raw.n_actions > MAX {
            return Err(invalid(format!(
                "spec asks for {} actions, this learner supports 1..={MAX}",
                raw.n_actions
            )));
        }
        let config: &[u8] = if config_len == 0 {
            &[]
        } else if config.is_null() {
            return Err(invalid("create: null config with nonzero length"));
        } else {
            // SAFETY: `config_len` readable bytes by the caller's guarantee.
            unsafe { std::slice::from_raw_parts(config, config_len) }
        };
        let config = std::str::from_utf8(config)
            .map_err(|e| invalid(format!("configuration is not UTF-8: {e}")))?;
        let spec = LearnerSpec {
            n_actions: raw.n_actions as usize,
            n_categories: raw.n_categories as usize,
            vector_len: raw.vector_len as usize,
            seed: raw.seed,
        };
        let learner =
            T::new(&spec, config).map_err(|e| (ENGRAM_ERR_LEARNER, error_message(&*e)))?;
        let instance = Box::new(Instance {
            learner,
            spec,
            poisoned: None,
        });
        Ok(Box::into_raw(instance).cast())
    });
    let (code, message) = match result {
        Ok(Ok(handle)) => {
            // SAFETY: checked non-null above; writable by the caller's guarantee.
            unsafe { *out_handle = handle };
            return ENGRAM_OK;
        }
        Ok(Err(error)) => error,
        Err(payload) => (
            ENGRAM_ERR_PANIC,
            format!("panic in create: {}", panic_message(&*payload)),
        ),
    };
    // SAFETY: forwarded caller guarantee.
    unsafe { set_error(out_error, &message) };
    code
}

/// `destroy`: drops the learner. A panic in its `Drop` is caught and the rest leaked.
///
/// # Safety
/// `handle` is null or a live handle from [`create`] for the same `T`; it is invalid afterwards.
pub unsafe extern "C" fn destroy<T: Learner>(handle: *mut c_void) {
    if handle.is_null() {
        return;
    }
    // SAFETY: a live handle made by `Box::into_raw` in `create`, by the caller's guarantee.
    let instance = unsafe { Box::from_raw(handle.cast::<Instance<T>>()) };
    if catch_unwind(AssertUnwindSafe(move || drop(instance))).is_err() {
        eprintln!("engram plugin: a learner panicked while being destroyed");
    }
}

/// `begin_episode`: resets the per-episode state.
///
/// # Safety
/// `handle` is null or a live handle from [`create`] for `T`, used by one thread at a time;
/// `out_error` is null or writable.
pub unsafe extern "C" fn begin_episode<T: Learner>(
    handle: *mut c_void,
    out_error: *mut *mut c_char,
) -> i32 {
    // SAFETY: forwarded caller guarantees.
    unsafe {
        with_instance::<T>(handle, out_error, "begin_episode", |i| {
            i.learner.begin_episode();
            Ok(())
        })
    }
}

/// `action_values`: advances by the observation and writes `n_values` action values.
///
/// # Safety
/// As [`begin_episode`]; `observation` is null or valid (its vector too); `values` is null or
/// writable for `n_values` floats.
pub unsafe extern "C" fn action_values<T: Learner>(
    handle: *mut c_void,
    observation: *const EngramObservation,
    feasible: u32,
    values: *mut f32,
    n_values: usize,
    out_error: *mut *mut c_char,
) -> i32 {
    // SAFETY: forwarded caller guarantees.
    unsafe {
        with_instance::<T>(handle, out_error, "action_values", |i| {
            let obs = self::observation(observation, &i.spec)?;
            let values = values_out(values, n_values, &i.spec)?;
            i.learner
                .action_values(&obs, feasible, values)
                .map_err(|e| (ENGRAM_ERR_LEARNER, error_message(&*e)))
        })
    }
}

/// `learn`: advances by the transition's observation, writes the action values there, learns,
/// and stores the TD error in `*out_td_error`.
///
/// # Safety
/// As [`action_values`]; `transition` is null or valid; `out_td_error` is null or writable.
pub unsafe extern "C" fn learn<T: Learner>(
    handle: *mut c_void,
    transition: *const EngramTransition,
    values: *mut f32,
    n_values: usize,
    out_td_error: *mut f32,
    out_error: *mut *mut c_char,
) -> i32 {
    // SAFETY: forwarded caller guarantees.
    unsafe {
        with_instance::<T>(handle, out_error, "learn", |i| {
            if transition.is_null() || out_td_error.is_null() {
                return Err(invalid("learn: null transition or out_td_error"));
            }
            let raw = &*transition;
            let observation = self::observation(&raw.observation, &i.spec)?;
            if raw.action as usize >= i.spec.n_actions {
                return Err(invalid(format!(
                    "transition action {} is out of range 0..{}",
                    raw.action, i.spec.n_actions
                )));
            }
            let values = values_out(values, n_values, &i.spec)?;
            let transition = Transition {
                observation,
                feasible: raw.feasible,
                action: raw.action,
                reward: raw.reward,
                terminal: raw.terminal != 0,
            };
            let td = i
                .learner
                .learn(&transition, values)
                .map_err(|e| (ENGRAM_ERR_LEARNER, error_message(&*e)))?;
            *out_td_error = td;
            Ok(())
        })
    }
}

/// `save`: the checkpoint bytes, in a buffer to be freed with [`free_buffer`].
///
/// # Safety
/// As [`begin_episode`]; `out_buffer` is null or writable.
pub unsafe extern "C" fn save<T: Learner>(
    handle: *mut c_void,
    out_buffer: *mut EngramBuffer,
    out_error: *mut *mut c_char,
) -> i32 {
    // SAFETY: forwarded caller guarantees.
    unsafe {
        with_instance::<T>(handle, out_error, "save", |i| {
            if out_buffer.is_null() {
                return Err(invalid("save: null out_buffer"));
            }
            let bytes = i
                .learner
                .save()
                .map_err(|e| (ENGRAM_ERR_LEARNER, error_message(&*e)))?;
            let bytes: Box<[u8]> = bytes.into_boxed_slice();
            let len = bytes.len();
            *out_buffer = EngramBuffer {
                data: Box::into_raw(bytes).cast::<u8>(),
                len,
            };
            Ok(())
        })
    }
}

/// `load`: restores a checkpoint.
///
/// # Safety
/// As [`begin_episode`]; `data` is valid for reading `len` bytes (or null with length 0).
pub unsafe extern "C" fn load<T: Learner>(
    handle: *mut c_void,
    data: *const u8,
    len: usize,
    out_error: *mut *mut c_char,
) -> i32 {
    // SAFETY: forwarded caller guarantees.
    unsafe {
        with_instance::<T>(handle, out_error, "load", |i| {
            let bytes: &[u8] = if len == 0 {
                &[]
            } else if data.is_null() {
                return Err(invalid("load: null data with nonzero length"));
            } else {
                std::slice::from_raw_parts(data, len)
            };
            i.learner
                .load(bytes)
                .map_err(|e| (ENGRAM_ERR_LEARNER, error_message(&*e)))
        })
    }
}

/// A string as a plugin-allocated buffer (freed with [`free_buffer`]).
fn text_buffer(text: String) -> EngramBuffer {
    let bytes: Box<[u8]> = text.into_bytes().into_boxed_slice();
    let len = bytes.len();
    if len == 0 {
        return EngramBuffer::EMPTY;
    }
    EngramBuffer {
        data: Box::into_raw(bytes).cast::<u8>(),
        len,
    }
}

/// `export_c`: the learner's acting half as C99 ([`Learner::export_c`]) in four buffers to be
/// freed with [`free_buffer`]; [`ENGRAM_ERR_UNSUPPORTED`] when the learner has none.
///
/// # Safety
/// As [`begin_episode`]; `out_export` is null or writable.
pub unsafe extern "C" fn export_c<T: Learner>(
    handle: *mut c_void,
    out_export: *mut EngramCExport,
    out_error: *mut *mut c_char,
) -> i32 {
    // SAFETY: forwarded caller guarantees.
    unsafe {
        with_instance::<T>(handle, out_error, "export_c", |i| {
            if out_export.is_null() {
                return Err(invalid("export_c: null out_export"));
            }
            let Some(result) = i.learner.export_c() else {
                return Err((
                    ENGRAM_ERR_UNSUPPORTED,
                    "this learner has no C exporter".to_owned(),
                ));
            };
            let c = result.map_err(|e| (ENGRAM_ERR_LEARNER, error_message(&*e)))?;
            *out_export = EngramCExport {
                header: text_buffer(c.header),
                source: text_buffer(c.source),
                libm: text_buffer(c.libm.join("\n")),
                notes: text_buffer(c.notes.join("\n")),
            };
            Ok(())
        })
    }
}

/// `free_error`: frees a message this plugin stored in an `out_error`.
///
/// # Safety
/// `message` is null or a pointer this plugin returned through `out_error`, not yet freed.
pub unsafe extern "C" fn free_error(message: *mut c_char) {
    if !message.is_null() {
        // SAFETY: made by `CString::into_raw` in `set_error`, by the caller's guarantee.
        drop(unsafe { CString::from_raw(message) });
    }
}

/// `free_buffer`: frees a buffer this plugin returned from `save` or `export_c`.
///
/// # Safety
/// `buffer` is [`EngramBuffer::EMPTY`] or a buffer this plugin's `save` returned, not yet freed.
pub unsafe extern "C" fn free_buffer(buffer: EngramBuffer) {
    if !buffer.data.is_null() {
        let slice = std::ptr::slice_from_raw_parts_mut(buffer.data, buffer.len);
        // SAFETY: made by `Box::into_raw` of a `Box<[u8]>` of this length in `save`.
        drop(unsafe { Box::from_raw(slice) });
    }
}

#[cfg(test)]
mod tests {
    use crate::{
        Learner, LearnerError, LearnerPlugin, LearnerSpec, Observation, PluginError, Transition,
    };
    use std::path::Path;

    /// Values are one weight per action; learning moves the taken action's weight to the reward.
    struct Averager {
        weights: Vec<f32>,
        panic_on_reward: Option<f32>,
    }

    impl Learner for Averager {
        fn new(spec: &LearnerSpec, config: &str) -> Result<Self, LearnerError> {
            let panic_on_reward = match config.trim() {
                "" => None,
                other => Some(
                    other
                        .parse()
                        .map_err(|e| format!("bad config {other:?}: {e}"))?,
                ),
            };
            Ok(Averager {
                weights: vec![0.0; spec.n_actions],
                panic_on_reward,
            })
        }
        fn begin_episode(&mut self) {}
        fn action_values(
            &mut self,
            _: &Observation<'_>,
            _: u32,
            values: &mut [f32],
        ) -> Result<(), LearnerError> {
            values.copy_from_slice(&self.weights);
            Ok(())
        }
        fn learn(&mut self, t: &Transition<'_>, values: &mut [f32]) -> Result<f32, LearnerError> {
            if Some(t.reward) == self.panic_on_reward {
                panic!("reward {} is cursed", t.reward);
            }
            values.copy_from_slice(&self.weights);
            let w = &mut self.weights[t.action as usize];
            let td = t.reward - *w;
            *w += 0.5 * td;
            Ok(td)
        }
        fn save(&self) -> Result<Vec<u8>, LearnerError> {
            Ok(self.weights.iter().flat_map(|w| w.to_le_bytes()).collect())
        }
        fn load(&mut self, bytes: &[u8]) -> Result<(), LearnerError> {
            if bytes.len() != 4 * self.weights.len() {
                return Err(format!(
                    "checkpoint has {} bytes, expected {}",
                    bytes.len(),
                    4 * self.weights.len()
                )
                .into());
            }
            for (w, b) in self.weights.iter_mut().zip(bytes.chunks_exact(4)) {
                *w = f32::from_le_bytes(b.try_into().expect("4 bytes"));
            }
            Ok(())
        }
    }

    crate::export_learner!(
        Averager,
        name = "averager",
        version = env!("CARGO_PKG_VERSION"),
        description = concat!("test ", "learner"),
        max_actions = 4,
    );

    fn plugin() -> LearnerPlugin {
        // SAFETY: the vtable is a static of this test binary.
        unsafe { LearnerPlugin::from_vtable(engram_plugin_entry(), Path::new("(in-process)")) }
            .expect("valid vtable")
    }

    fn spec(n_actions: usize) -> LearnerSpec {
        LearnerSpec {
            n_actions,
            n_categories: 3,
            vector_len: 2,
            seed: 7,
        }
    }

    #[test]
    fn the_macro_describes_the_learner() {
        assert_eq!(engram_plugin_abi_version(), crate::abi::ABI_VERSION);
        let plugin = plugin();
        let info = plugin.info();
        assert_eq!(info.name, "averager");
        assert_eq!(info.version, env!("CARGO_PKG_VERSION"));
        assert_eq!(info.description, "test learner");
        assert_eq!(info.max_actions, 4);
    }

    #[test]
    fn a_learner_round_trips_through_the_abi() {
        let plugin = plugin();
        let mut learner = plugin.create(&spec(3), "").unwrap();
        learner.begin_episode().unwrap();
        let vector = [0.5, -0.5];
        let observation = Observation {
            category: 1,
            vector: &vector,
        };
        let t = Transition {
            observation,
            feasible: 0b111,
            action: 2,
            reward: 4.0,
            terminal: false,
        };
        let mut values = [9.0; 3];
        assert_eq!(learner.learn(&t, &mut values).unwrap(), 4.0);
        assert_eq!(values, [0.0, 0.0, 0.0]);
        learner
            .action_values(&observation, 0b111, &mut values)
            .unwrap();
        assert_eq!(values, [0.0, 0.0, 2.0]);
        let checkpoint = learner.save().unwrap();
        let mut other = plugin.create(&spec(3), "").unwrap();
        other.load(&checkpoint).unwrap();
        other
            .action_values(&observation, 0b111, &mut values)
            .unwrap();
        assert_eq!(values, [0.0, 0.0, 2.0]);
        let error = other.load(&[1, 2, 3]).unwrap_err();
        assert!(
            error.to_string().contains("checkpoint has 3 bytes"),
            "{error}"
        );
    }

    #[test]
    fn contract_violations_are_errors_not_crashes() {
        let plugin = plugin();
        assert!(matches!(
            plugin.create(&spec(5), ""),
            Err(PluginError::TooManyActions {
                requested: 5,
                max: 4,
                ..
            })
        ));
        let error = plugin.create(&spec(2), "nonsense").unwrap_err();
        assert!(
            error.to_string().contains("bad config \"nonsense\""),
            "{error}"
        );
        let mut learner = plugin.create(&spec(2), "").unwrap();
        let mut values = [0.0; 3];
        let obs = Observation {
            category: 0,
            vector: &[0.0, 0.0],
        };
        assert!(matches!(
            learner.action_values(&obs, 1, &mut values),
            Err(PluginError::LengthMismatch {
                expected: 2,
                got: 3,
                ..
            })
        ));
        let obs = Observation {
            category: 3,
            vector: &[0.0, 0.0],
        };
        let error = learner
            .action_values(&obs, 1, &mut values[..2])
            .unwrap_err();
        assert!(
            error
                .to_string()
                .contains("category 3 is out of range 0..3"),
            "{error}"
        );
    }

    #[test]
    fn a_panic_becomes_an_error_and_poisons_the_learner() {
        let plugin = plugin();
        let mut learner = plugin.create(&spec(2), "13").unwrap();
        let obs = Observation {
            category: 0,
            vector: &[0.0, 0.0],
        };
        let t = Transition {
            observation: obs,
            feasible: 3,
            action: 0,
            reward: 13.0,
            terminal: true,
        };
        let error = learner.learn(&t, &mut [0.0; 2]).unwrap_err();
        assert!(
            matches!(
                error,
                PluginError::Call {
                    code: crate::abi::ENGRAM_ERR_PANIC,
                    ..
                }
            ),
            "{error}"
        );
        assert!(
            error
                .to_string()
                .contains("panic in learn: reward 13 is cursed"),
            "{error}"
        );
        let error = learner.begin_episode().unwrap_err();
        assert!(
            matches!(
                error,
                PluginError::Call {
                    code: crate::abi::ENGRAM_ERR_POISONED,
                    ..
                }
            ),
            "{error}"
        );
    }

    /// One operation of a property-test script.
    #[derive(Debug, Clone)]
    enum Op {
        Begin,
        Values {
            category: u32,
            feasible: u32,
        },
        Learn {
            category: u32,
            action: u32,
            reward: f32,
            terminal: bool,
        },
        SaveLoad,
    }

    fn op(
        n_actions: u32,
        n_categories: u32,
    ) -> impl proptest::strategy::Strategy<Value = Op> + Clone {
        use proptest::prelude::*;
        prop_oneof![
            Just(Op::Begin),
            (0..n_categories, any::<u32>())
                .prop_map(|(category, feasible)| Op::Values { category, feasible }),
            (0..n_categories, 0..n_actions, -10.0f32..10.0, any::<bool>()).prop_map(
                |(category, action, reward, terminal)| Op::Learn {
                    category,
                    action,
                    reward,
                    terminal
                }
            ),
            Just(Op::SaveLoad),
        ]
    }

    use proptest::strategy::Strategy as _;

    proptest::proptest! {
        /// Driving a learner through the C ABI gives bit-for-bit what calling it directly gives.
        #[test]
        fn the_abi_is_transparent(
            (n_actions, n_categories, vector, script) in (1u32..=4, 1u32..=3, proptest::collection::vec(-1.0f32..1.0, 0..4))
                .prop_flat_map(|(a, c, v)| (
                    proptest::strategy::Just(a),
                    proptest::strategy::Just(c),
                    proptest::strategy::Just(v),
                    proptest::collection::vec(op(a, c), 0..40),
                ))
        ) {
            let spec = LearnerSpec {
                n_actions: n_actions as usize,
                n_categories: n_categories as usize,
                vector_len: vector.len(),
                seed: 0,
            };
            let mut direct = Averager::new(&spec, "").unwrap();
            let plugin = plugin();
            let mut hosted = plugin.create(&spec, "").unwrap();
            let n = spec.n_actions;
            for op in script {
                let (mut a, mut b) = (vec![f32::NAN; n], vec![f32::NAN; n]);
                match op {
                    Op::Begin => {
                        direct.begin_episode();
                        hosted.begin_episode().unwrap();
                    }
                    Op::Values { category, feasible } => {
                        let obs = Observation { category, vector: &vector };
                        direct.action_values(&obs, feasible, &mut a).unwrap();
                        hosted.action_values(&obs, feasible, &mut b).unwrap();
                    }
                    Op::Learn { category, action, reward, terminal } => {
                        let observation = Observation { category, vector: &vector };
                        let t = Transition { observation, feasible: u32::MAX, action, reward, terminal };
                        let td_direct = direct.learn(&t, &mut a).unwrap();
                        let td_hosted = hosted.learn(&t, &mut b).unwrap();
                        proptest::prop_assert_eq!(td_direct.to_bits(), td_hosted.to_bits());
                    }
                    Op::SaveLoad => {
                        let bytes = hosted.save().unwrap();
                        proptest::prop_assert_eq!(&bytes, &direct.save().unwrap());
                        hosted = plugin.create(&spec, "").unwrap();
                        hosted.load(&bytes).unwrap();
                    }
                }
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                proptest::prop_assert_eq!(bits(&a), bits(&b));
            }
        }

        /// Arbitrary checkpoint bytes are refused or accepted, never a crash.
        #[test]
        fn arbitrary_checkpoints_never_crash(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..64)) {
            let plugin = plugin();
            let mut learner = plugin.create(&spec(3), "").unwrap();
            let accepted = learner.load(&bytes).is_ok();
            proptest::prop_assert_eq!(accepted, bytes.len() == 12);
        }
    }
}
