//! The host side: loading plugins ([`LearnerPlugin`]), driving their learners
//! ([`LoadedLearner`]), and finding them ([`search_path`], [`discover`], [`resolve`]).

use std::ffi::{c_char, c_void, CStr, OsString};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use libloading::Library;

use crate::abi::{
    EngramBuffer, EngramLearnerSpec, EngramObservation, EngramPluginVTable, EngramTransition,
    ABI_VERSION, ABI_VERSION_SYMBOL, ENGRAM_OK, ENTRY_SYMBOL, MAX_ACTIONS, VTABLE_V1_SIZE,
};
use crate::learner::{LearnerSpec, Observation, Transition};
use crate::PluginError;

/// The environment variable listing extra plugin directories, separated like `PATH` (`:`).
pub const PLUGIN_PATH_ENV: &str = "ENGRAM_PLUGIN_PATH";

/// [`PluginInfo::path`] of a learner linked into the host ([`register_builtin`]).
pub const BUILTIN_ORIGIN: &str = "built-in";

/// The learners linked into this process, in registration order.
static BUILTINS: std::sync::Mutex<Vec<LearnerPlugin>> = std::sync::Mutex::new(Vec::new());

/// Registers a learner linked into the host (its vtable from
/// [`learner_vtable!`](crate::learner_vtable)) as a *built-in*: [`discover`] lists it first and
/// [`resolve`] finds it by name, through the same checks and the same [`LearnerPlugin`] as a
/// plugin file, without `dlopen`.
///
/// **The rule for a file of the same name:** a built-in wins by name. A plugin file on the
/// search path whose learner has a built-in's name is not loaded by that name; [`discover`]
/// lists it in [`Discovery::rejected`] as [`PluginError::Shadowed`] by the built-in. To load
/// that file anyway, give its path (`--learner ./libengram_x.so`): a path always opens the file.
///
/// Registering a name twice keeps the first registration (`Err` names the learner).
pub fn register_builtin(vtable: &'static EngramPluginVTable) -> Result<LearnerPlugin, PluginError> {
    // SAFETY: a `&'static` vtable made by `learner_vtable!` stays valid for the process.
    let plugin = unsafe { LearnerPlugin::from_vtable(vtable, Path::new(BUILTIN_ORIGIN))? };
    let mut builtins = BUILTINS.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(first) = builtins.iter().find(|b| b.info.name == plugin.info.name) {
        return Err(PluginError::Shadowed {
            path: PathBuf::from(BUILTIN_ORIGIN),
            name: first.info.name.clone(),
            by: PathBuf::from(BUILTIN_ORIGIN),
        });
    }
    builtins.push(plugin.clone());
    Ok(plugin)
}

/// The built-in learners registered so far ([`register_builtin`]).
pub fn builtins() -> Vec<LearnerPlugin> {
    BUILTINS.lock().unwrap_or_else(|p| p.into_inner()).clone()
}

/// What a plugin says about itself, plus where it was loaded from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PluginInfo {
    /// The learner's name (what `--learner NAME` matches).
    pub name: String,
    /// The learner's own version.
    pub version: String,
    /// One-line description.
    pub description: String,
    /// Most actions a learner of this plugin supports.
    pub max_actions: u32,
    /// The plugin's ABI version (equal to [`ABI_VERSION`] for every loaded plugin).
    pub abi_version: u32,
    /// The shared library it was loaded from; [`BUILTIN_ORIGIN`] for a built-in.
    pub path: PathBuf,
}

impl PluginInfo {
    /// Whether the learner is linked into the host ([`register_builtin`]) rather than loaded
    /// from a file.
    pub fn is_builtin(&self) -> bool {
        self.path.as_os_str() == BUILTIN_ORIGIN
    }
}

/// The function pointers of a checked vtable (all present).
#[derive(Clone, Copy)]
struct Functions {
    create: crate::abi::CreateFn,
    destroy: crate::abi::DestroyFn,
    begin_episode: crate::abi::BeginEpisodeFn,
    action_values: crate::abi::ActionValuesFn,
    learn: crate::abi::LearnFn,
    save: crate::abi::SaveFn,
    load: crate::abi::LoadFn,
    free_error: crate::abi::FreeErrorFn,
    free_buffer: crate::abi::FreeBufferFn,
    /// Optional: `None` when the vtable is too short for it or it is null.
    export_c: Option<crate::abi::ExportCFn>,
}

/// A loaded, checked learner plugin: its description and the means to create learners.
///
/// Cheap to clone. The shared library stays loaded for the rest of the process (see
/// [`LearnerPlugin::load`]).
#[derive(Clone)]
pub struct LearnerPlugin {
    info: Arc<PluginInfo>,
    functions: Functions,
}

impl std::fmt::Debug for LearnerPlugin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LearnerPlugin")
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

impl LearnerPlugin {
    /// Loads the shared library at `path` and checks that it is an engram learner plugin of
    /// this host's ABI version.
    ///
    /// Checks, in order: the library opens; it exports `engram_plugin_abi_version`; that
    /// returns [`ABI_VERSION`]; it exports `engram_plugin_entry`; the vtable is non-null, at
    /// least as large as version 1's, repeats the ABI version, has valid UTF-8 strings, a
    /// `max_actions` in `1..=32` and no null function.
    ///
    /// The library is never unloaded, not even when the check fails: the vtable, its strings
    /// and functions, and whatever the plugin registered with the C or Rust runtime (thread-local
    /// destructors, atexit handlers) point into it, and unloading a Rust `cdylib` while any of
    /// those remain is undefined behaviour. A process loads a handful of plugins, so the leak is
    /// bounded.
    ///
    /// Loading runs the library's initialisers: only load files you trust.
    pub fn load(path: impl AsRef<Path>) -> Result<LearnerPlugin, PluginError> {
        let path = path.as_ref();
        // SAFETY: opening a library runs its initialisers; the caller chose to trust the file.
        let library = unsafe { Library::new(path) }.map_err(|source| PluginError::Open {
            path: path.to_owned(),
            source,
        })?;
        // Never unloaded, see above.
        let library: &'static Library = Box::leak(Box::new(library));
        Self::from_library(library, path)
    }

    fn from_library(library: &'static Library, path: &Path) -> Result<LearnerPlugin, PluginError> {
        // SAFETY: the symbol's type is fixed by the ABI (`uint32_t (*)(void)`).
        let abi_version =
            unsafe { library.get::<unsafe extern "C" fn() -> u32>(ABI_VERSION_SYMBOL.as_bytes()) }
                .map_err(|_| PluginError::NotAPlugin {
                    path: path.to_owned(),
                })?;
        // SAFETY: the handshake takes no arguments and has no preconditions.
        let found = unsafe { abi_version() };
        if found != ABI_VERSION {
            return Err(PluginError::AbiMismatch {
                path: path.to_owned(),
                found,
                expected: ABI_VERSION,
            });
        }
        // SAFETY: the ABI version matched, so the entry's type is the one of version 1.
        let entry = unsafe {
            library
                .get::<unsafe extern "C" fn() -> *const EngramPluginVTable>(ENTRY_SYMBOL.as_bytes())
        }
        .map_err(|_| PluginError::MissingEntry {
            path: path.to_owned(),
        })?;
        // SAFETY: no arguments, no preconditions.
        let vtable = unsafe { entry() };
        // SAFETY: a plugin of this ABI returns null or a pointer to a static vtable; its size is
        // checked before any field past `struct_size` is read.
        unsafe { Self::from_vtable(vtable, path) }
    }

    /// Checks a vtable and builds a plugin from it; `origin` names it in errors and
    /// [`PluginInfo::path`].
    ///
    /// This is what [`LearnerPlugin::load`] does after the handshake; call it directly to host
    /// a learner linked into the process (for example the vtable an `engram_plugin_entry` of a
    /// statically linked crate returns).
    ///
    /// # Safety
    /// `vtable` is null or points at a vtable of ABI version [`ABI_VERSION`] that stays valid,
    /// with its strings and functions, for the rest of the process; at least its first
    /// `struct_size` bytes are readable.
    pub unsafe fn from_vtable(
        vtable: *const EngramPluginVTable,
        origin: &Path,
    ) -> Result<LearnerPlugin, PluginError> {
        let bad = |reason: String| PluginError::BadVTable {
            path: origin.to_owned(),
            reason,
        };
        if vtable.is_null() {
            return Err(bad("engram_plugin_entry returned null".into()));
        }
        // SAFETY: non-null; `struct_size` is the first field of every version.
        let struct_size = unsafe { (*vtable).struct_size };
        if struct_size < VTABLE_V1_SIZE {
            return Err(bad(format!(
                "struct_size is {struct_size} bytes, ABI version {ABI_VERSION} needs at least \
                 {VTABLE_V1_SIZE}"
            )));
        }
        // SAFETY: at least the version-1 fields are there.
        let vt = unsafe { &*vtable };
        if vt.abi_version != ABI_VERSION {
            return Err(bad(format!(
                "vtable says ABI version {}, the handshake said {ABI_VERSION}",
                vt.abi_version
            )));
        }
        if vt.max_actions == 0 || vt.max_actions > MAX_ACTIONS {
            return Err(bad(format!(
                "max_actions is {}, expected 1..={MAX_ACTIONS}",
                vt.max_actions
            )));
        }
        let text = |field: &str, ptr: *const c_char| -> Result<String, PluginError> {
            if ptr.is_null() {
                return Err(bad(format!("{field} is null")));
            }
            // SAFETY: non-null, NUL-terminated and static by the ABI.
            let s = unsafe { CStr::from_ptr(ptr) };
            s.to_str()
                .map(str::to_owned)
                .map_err(|e| bad(format!("{field} is not UTF-8: {e}")))
        };
        let name = text("name", vt.name)?;
        if name.is_empty() {
            return Err(bad("name is empty".into()));
        }
        let version = text("version", vt.version)?;
        let description = text("description", vt.description)?;
        macro_rules! function {
            ($field:ident) => {
                vt.$field
                    .ok_or_else(|| bad(format!("function {} is null", stringify!($field))))?
            };
        }
        let functions = Functions {
            create: function!(create),
            destroy: function!(destroy),
            begin_episode: function!(begin_episode),
            action_values: function!(action_values),
            learn: function!(learn),
            save: function!(save),
            load: function!(load),
            free_error: function!(free_error),
            free_buffer: function!(free_buffer),
            export_c: if struct_size >= crate::abi::VTABLE_EXPORT_C_SIZE {
                vt.export_c
            } else {
                None
            },
        };
        Ok(LearnerPlugin {
            info: Arc::new(PluginInfo {
                name,
                version,
                description,
                max_actions: vt.max_actions,
                abi_version: vt.abi_version,
                path: origin.to_owned(),
            }),
            functions,
        })
    }

    /// The plugin's description and path.
    pub fn info(&self) -> &PluginInfo {
        &self.info
    }

    /// Creates a learner for `spec` from the configuration text `config` (the learner's own
    /// format; empty means its defaults).
    pub fn create(&self, spec: &LearnerSpec, config: &str) -> Result<LoadedLearner, PluginError> {
        let info = &self.info;
        if spec.n_actions == 0 || spec.n_actions > info.max_actions as usize {
            return Err(PluginError::TooManyActions {
                learner: info.name.clone(),
                requested: spec.n_actions,
                max: info.max_actions,
            });
        }
        let field = |name: &'static str, value: usize| {
            u32::try_from(value).map_err(|_| PluginError::SpecOutOfRange { field: name, value })
        };
        let raw = EngramLearnerSpec {
            n_actions: field("n_actions", spec.n_actions)?,
            n_categories: field("n_categories", spec.n_categories)?,
            vector_len: field("vector_len", spec.vector_len)?,
            reserved: 0,
            seed: spec.seed,
        };
        let mut handle: *mut c_void = std::ptr::null_mut();
        let mut error: *mut c_char = std::ptr::null_mut();
        // SAFETY: every pointer is valid for the call; the config bytes outlive it.
        let code = unsafe {
            (self.functions.create)(&raw, config.as_ptr(), config.len(), &mut handle, &mut error)
        };
        // SAFETY: `error` is null or a message of this plugin.
        unsafe { self.check(code, error, "create") }?;
        if handle.is_null() {
            return Err(PluginError::Call {
                learner: info.name.clone(),
                op: "create",
                code,
                message: "create succeeded but returned a null handle".into(),
            });
        }
        Ok(LoadedLearner {
            plugin: self.clone(),
            handle,
            spec: spec.clone(),
        })
    }

    /// Turns a call's code and error message into a `Result`, freeing the message.
    ///
    /// # Safety
    /// `error` is null or a message this plugin returned through `out_error`, not yet freed.
    unsafe fn check(
        &self,
        code: i32,
        error: *mut c_char,
        op: &'static str,
    ) -> Result<(), PluginError> {
        let message = if error.is_null() {
            None
        } else {
            // SAFETY: a NUL-terminated string of this plugin, by the caller's guarantee.
            let text = unsafe { CStr::from_ptr(error) }
                .to_string_lossy()
                .into_owned();
            // SAFETY: freed exactly once, by the side that allocated it.
            unsafe { (self.functions.free_error)(error) };
            Some(text)
        };
        if code == ENGRAM_OK {
            return Ok(());
        }
        Err(PluginError::Call {
            learner: self.info.name.clone(),
            op,
            code,
            message: message.unwrap_or_else(|| "(no message)".into()),
        })
    }
}

/// A learner living in a plugin: the [`crate::Learner`] operations, safely, with
/// [`PluginError`]s.
///
/// Dropping it destroys the learner in the plugin. It may move between threads; the plugin
/// sees one call at a time because every mutating method takes `&mut self`.
pub struct LoadedLearner {
    plugin: LearnerPlugin,
    handle: *mut c_void,
    spec: LearnerSpec,
}

// SAFETY: the ABI requires a handle to be usable from any thread, one thread at a time, and
// `&mut self` on every call that may mutate guarantees the "one at a time".
unsafe impl Send for LoadedLearner {}

impl std::fmt::Debug for LoadedLearner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoadedLearner")
            .field("learner", &self.plugin.info.name)
            .field("spec", &self.spec)
            .finish_non_exhaustive()
    }
}

impl LoadedLearner {
    /// The plugin this learner lives in.
    pub fn plugin(&self) -> &LearnerPlugin {
        &self.plugin
    }

    /// The spec it was created for.
    pub fn spec(&self) -> &LearnerSpec {
        &self.spec
    }

    fn check_values(&self, values: &[f32]) -> Result<(), PluginError> {
        if values.len() != self.spec.n_actions {
            return Err(PluginError::LengthMismatch {
                what: "values",
                expected: self.spec.n_actions,
                got: values.len(),
            });
        }
        Ok(())
    }

    fn raw_observation(
        &self,
        observation: &Observation<'_>,
    ) -> Result<EngramObservation, PluginError> {
        if observation.vector.len() != self.spec.vector_len {
            return Err(PluginError::LengthMismatch {
                what: "observation vector",
                expected: self.spec.vector_len,
                got: observation.vector.len(),
            });
        }
        Ok(EngramObservation {
            category: observation.category,
            // Fits: vector_len was checked to fit in u32 at creation.
            vector_len: observation.vector.len() as u32,
            vector: observation.vector.as_ptr(),
        })
    }

    /// Resets the per-episode state (see [`crate::Learner::begin_episode`]).
    pub fn begin_episode(&mut self) -> Result<(), PluginError> {
        let mut error = std::ptr::null_mut();
        // SAFETY: live handle, exclusive by `&mut self`.
        let code = unsafe { (self.plugin.functions.begin_episode)(self.handle, &mut error) };
        // SAFETY: `error` is null or this plugin's message.
        unsafe { self.plugin.check(code, error, "begin_episode") }
    }

    /// Advances by `observation` and writes the action values (see
    /// [`crate::Learner::action_values`]); `values.len()` must be the spec's `n_actions`.
    pub fn action_values(
        &mut self,
        observation: &Observation<'_>,
        feasible: u32,
        values: &mut [f32],
    ) -> Result<(), PluginError> {
        self.check_values(values)?;
        let obs = self.raw_observation(observation)?;
        let mut error = std::ptr::null_mut();
        // SAFETY: live handle; `obs` and its vector and `values` are valid for the call.
        let code = unsafe {
            (self.plugin.functions.action_values)(
                self.handle,
                &obs,
                feasible,
                values.as_mut_ptr(),
                values.len(),
                &mut error,
            )
        };
        // SAFETY: `error` is null or this plugin's message.
        unsafe { self.plugin.check(code, error, "action_values") }
    }

    /// Advances by the transition's observation, writes the action values there, learns, and
    /// returns the TD error (see [`crate::Learner::learn`]).
    pub fn learn(
        &mut self,
        transition: &Transition<'_>,
        values: &mut [f32],
    ) -> Result<f32, PluginError> {
        self.check_values(values)?;
        let raw = EngramTransition {
            observation: self.raw_observation(&transition.observation)?,
            feasible: transition.feasible,
            action: transition.action,
            reward: transition.reward,
            terminal: u32::from(transition.terminal),
        };
        let mut td = 0.0f32;
        let mut error = std::ptr::null_mut();
        // SAFETY: live handle; every pointer is valid for the call.
        let code = unsafe {
            (self.plugin.functions.learn)(
                self.handle,
                &raw,
                values.as_mut_ptr(),
                values.len(),
                &mut td,
                &mut error,
            )
        };
        // SAFETY: `error` is null or this plugin's message.
        unsafe { self.plugin.check(code, error, "learn") }?;
        Ok(td)
    }

    /// The checkpoint bytes (see [`crate::Learner::save`]), copied out of the plugin's buffer.
    pub fn save(&mut self) -> Result<Vec<u8>, PluginError> {
        let mut buffer = EngramBuffer::EMPTY;
        let mut error = std::ptr::null_mut();
        // SAFETY: live handle; `buffer` and `error` are writable.
        let code = unsafe { (self.plugin.functions.save)(self.handle, &mut buffer, &mut error) };
        // SAFETY: `error` is null or this plugin's message.
        let checked = unsafe { self.plugin.check(code, error, "save") };
        let bytes = if buffer.data.is_null() || buffer.len == 0 {
            Vec::new()
        } else {
            // SAFETY: the plugin's buffer of `len` bytes, valid until freed below.
            unsafe { std::slice::from_raw_parts(buffer.data, buffer.len) }.to_vec()
        };
        if !buffer.data.is_null() {
            // SAFETY: freed once, by the plugin that allocated it.
            unsafe { (self.plugin.functions.free_buffer)(buffer) };
        }
        checked.map(|()| bytes)
    }

    /// The learner's acting half as C99 (see [`crate::Learner::export_c`]); `Ok(None)` when the
    /// learner cannot be exported (no `export_c` in its vtable, or it says it has none).
    pub fn export_c(&mut self) -> Result<Option<crate::CExport>, PluginError> {
        let Some(export) = self.plugin.functions.export_c else {
            return Ok(None);
        };
        let mut out = crate::abi::EngramCExport::EMPTY;
        let mut error = std::ptr::null_mut();
        // SAFETY: live handle, exclusive by `&mut self`; `out` and `error` are writable.
        let code = unsafe { export(self.handle, &mut out, &mut error) };
        let free = self.plugin.functions.free_buffer;
        let mut take = |b: EngramBuffer| -> Result<String, PluginError> {
            let bytes = if b.data.is_null() || b.len == 0 {
                Vec::new()
            } else {
                // SAFETY: the plugin's buffer of `len` bytes, valid until freed below.
                unsafe { std::slice::from_raw_parts(b.data, b.len) }.to_vec()
            };
            if !b.data.is_null() {
                // SAFETY: freed once, by the plugin that allocated it.
                unsafe { free(b) };
            }
            String::from_utf8(bytes).map_err(|e| PluginError::Call {
                learner: self.plugin.info.name.clone(),
                op: "export_c",
                code: crate::abi::ENGRAM_ERR_INVALID_ARGUMENT,
                message: format!("the C it returned is not UTF-8: {e}"),
            })
        };
        let parts = [out.header, out.source, out.libm, out.notes].map(&mut take);
        if code == crate::abi::ENGRAM_ERR_UNSUPPORTED {
            if !error.is_null() {
                // SAFETY: this plugin's message, freed once.
                unsafe { (self.plugin.functions.free_error)(error) };
            }
            return Ok(None);
        }
        // SAFETY: `error` is null or this plugin's message.
        unsafe { self.plugin.check(code, error, "export_c") }?;
        let [header, source, libm, notes] = parts;
        let lines = |t: String| -> Vec<String> {
            t.lines()
                .filter(|l| !l.trim().is_empty())
                .map(str::to_owned)
                .collect()
        };
        Ok(Some(crate::CExport {
            header: header?,
            source: source?,
            libm: lines(libm?),
            notes: lines(notes?),
        }))
    }

    /// Restores a checkpoint written by [`LoadedLearner::save`] of the same learner.
    pub fn load(&mut self, checkpoint: &[u8]) -> Result<(), PluginError> {
        let mut error = std::ptr::null_mut();
        // SAFETY: live handle; the bytes are valid for the call.
        let code = unsafe {
            (self.plugin.functions.load)(
                self.handle,
                checkpoint.as_ptr(),
                checkpoint.len(),
                &mut error,
            )
        };
        // SAFETY: `error` is null or this plugin's message.
        unsafe { self.plugin.check(code, error, "load") }
    }
}

impl Drop for LoadedLearner {
    fn drop(&mut self) {
        // SAFETY: the handle is live and never used again.
        unsafe { (self.plugin.functions.destroy)(self.handle) };
    }
}

/// The directories to look for plugins in, in order: the `cli` directories (`--plugin-path`),
/// then those in `ENGRAM_PLUGIN_PATH`, then the directory of the current executable, and that
/// directory's parent when it is called `deps` (cargo puts test binaries in `target/debug/deps`
/// and cdylibs in `target/debug`). Duplicates are dropped, keeping the first.
pub fn search_path(cli: &[PathBuf]) -> Vec<PathBuf> {
    search_path_from(
        cli,
        std::env::var_os(PLUGIN_PATH_ENV),
        std::env::current_exe().ok(),
    )
}

/// [`search_path`] with the environment variable's value and the executable's path given
/// explicitly (for tests and hosts that sandbox their environment).
pub fn search_path_from(
    cli: &[PathBuf],
    env: Option<OsString>,
    exe: Option<PathBuf>,
) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = cli.to_vec();
    if let Some(env) = env {
        dirs.extend(std::env::split_paths(&env).filter(|p| !p.as_os_str().is_empty()));
    }
    if let Some(dir) = exe.as_deref().and_then(Path::parent) {
        dirs.push(dir.to_owned());
        if dir.file_name().is_some_and(|n| n == "deps") {
            if let Some(parent) = dir.parent() {
                dirs.push(parent.to_owned());
            }
        }
    }
    let mut unique = Vec::with_capacity(dirs.len());
    for dir in dirs {
        if !unique.contains(&dir) {
            unique.push(dir);
        }
    }
    unique
}

/// A file that looked like a plugin but failed to load.
#[derive(Debug)]
pub struct Rejected {
    /// The file.
    pub path: PathBuf,
    /// Why it was rejected.
    pub error: PluginError,
}

/// What [`discover`] found.
#[derive(Debug, Default)]
pub struct Discovery {
    /// Every loadable learner, in search-path order; the first of a name wins, later ones with
    /// the same name are listed in `rejected` as [`PluginError::Shadowed`].
    pub plugins: Vec<LearnerPlugin>,
    /// Files named like a plugin (`libengram_*`) or exporting the handshake that did not load
    /// (wrong ABI version, missing entry, bad vtable, ...), and shadowed duplicates.
    pub rejected: Vec<Rejected>,
}

impl Discovery {
    /// The plugin whose learner is called `name`.
    pub fn find(&self, name: &str) -> Option<&LearnerPlugin> {
        self.plugins.iter().find(|p| p.info.name == name)
    }
}

fn is_shared_library(path: &Path) -> bool {
    let suffix = std::env::consts::DLL_SUFFIX; // ".so", ".dylib", ".dll"
    path.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.ends_with(suffix))
}

fn is_named_like_plugin(path: &Path) -> bool {
    let prefix = format!("{}engram_", std::env::consts::DLL_PREFIX);
    path.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.starts_with(&prefix))
}

/// Lists the built-in learners ([`register_builtin`]), then every loadable learner in the
/// `search_path` directories (not recursing); a file whose learner has the name of one listed
/// before it is rejected as shadowed.
///
/// Candidates are the shared libraries (`*.so` on Linux) in each directory, in file-name
/// order. A library that lacks the handshake symbol is skipped silently unless its name starts
/// with `libengram_` (then it is reported as rejected); any other failure is reported. Missing
/// or unreadable directories are skipped. Every candidate is loaded (and stays loaded).
pub fn discover(search_path: &[PathBuf]) -> Discovery {
    let mut discovery = Discovery {
        plugins: builtins(),
        rejected: Vec::new(),
    };
    let mut seen_files: Vec<PathBuf> = Vec::new();
    for dir in search_path {
        let Ok(entries) = std::fs::read_dir(dir) else {
            continue;
        };
        let mut files: Vec<PathBuf> = entries
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| p.is_file() && is_shared_library(p))
            .collect();
        files.sort();
        for path in files {
            // The same file reached through two directories (symlinks, `.` and its absolute
            // path) is listed once.
            let canonical = path.canonicalize().unwrap_or_else(|_| path.clone());
            if seen_files.contains(&canonical) {
                continue;
            }
            seen_files.push(canonical);
            // An absolute path: the dynamic loader opens exactly this file, whatever the
            // directory entry looked like (a relative search directory stays relative to where
            // engram was started, never to LD_LIBRARY_PATH).
            let path = std::path::absolute(&path).unwrap_or(path);
            match LearnerPlugin::load(&path) {
                Ok(plugin) => match discovery.find(&plugin.info.name) {
                    None => discovery.plugins.push(plugin),
                    Some(first) => {
                        let error = PluginError::Shadowed {
                            path: path.clone(),
                            name: plugin.info.name.clone(),
                            by: first.info.path.clone(),
                        };
                        discovery.rejected.push(Rejected { path, error });
                    }
                },
                Err(PluginError::NotAPlugin { .. } | PluginError::Open { .. })
                    if !is_named_like_plugin(&path) => {}
                Err(error) => discovery.rejected.push(Rejected { path, error }),
            }
        }
    }
    discovery
}

/// Finds a learner by file path or by name.
///
/// `name_or_path` is a path when it contains a path separator (`./rl-lstm.so`,
/// `/opt/x/libengram_foo.so`); it is then made absolute (against the current directory) and
/// opened as that file, never searched for. Anything else is a learner *name*, looked up with
/// [`discover`] in `search_path` only: a file of that name in the current directory is never
/// loaded, and the dynamic loader's own search (`LD_LIBRARY_PATH`, whose empty entries mean the
/// current directory) is never asked. A built-in of that name ([`register_builtin`]) wins
/// without any file being opened.
pub fn resolve(name_or_path: &str, search_path: &[PathBuf]) -> Result<LearnerPlugin, PluginError> {
    if name_or_path.contains(std::path::MAIN_SEPARATOR) || name_or_path.contains('/') {
        // (A path with a separator is never searched for by dlopen, even if it stays relative
        // because the current directory cannot be read.)
        let path =
            std::path::absolute(name_or_path).unwrap_or_else(|_| PathBuf::from(name_or_path));
        return LearnerPlugin::load(path);
    }
    if let Some(builtin) = builtins().into_iter().find(|b| b.info.name == name_or_path) {
        return Ok(builtin);
    }
    let discovery = discover(search_path);
    if let Some(plugin) = discovery.find(name_or_path) {
        return Ok(plugin.clone());
    }
    Err(PluginError::NotFound {
        name: name_or_path.to_owned(),
        searched: search_path.to_vec(),
        available: discovery
            .plugins
            .iter()
            .map(|p| p.info.name.clone())
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paths(list: &[&str]) -> Vec<PathBuf> {
        list.iter().map(PathBuf::from).collect()
    }

    #[test]
    fn the_search_path_is_cli_then_env_then_next_to_the_executable() {
        let found = search_path_from(
            &paths(&["/cli/a", "/cli/b"]),
            Some("/env/a::/env/b:/cli/a".into()),
            Some("/opt/engram/bin/engram".into()),
        );
        assert_eq!(
            found,
            paths(&["/cli/a", "/cli/b", "/env/a", "/env/b", "/opt/engram/bin"])
        );
    }

    #[test]
    fn a_cargo_deps_directory_adds_its_parent() {
        let found = search_path_from(&[], None, Some("/t/debug/deps/loader-1234".into()));
        assert_eq!(found, paths(&["/t/debug/deps", "/t/debug"]));
        assert!(search_path_from(&[], None, None).is_empty());
    }

    #[test]
    fn only_shared_libraries_are_candidates_and_the_prefix_marks_plugins() {
        let so = std::env::consts::DLL_SUFFIX;
        assert!(is_shared_library(Path::new(&format!("/x/libfoo{so}"))));
        assert!(!is_shared_library(Path::new("/x/libfoo.rlib")));
        assert!(!is_shared_library(Path::new(&format!("/x/libfoo{so}.d"))));
        let prefix = std::env::consts::DLL_PREFIX;
        assert!(is_named_like_plugin(Path::new(&format!(
            "/x/{prefix}engram_rl_lstm{so}"
        ))));
        assert!(!is_named_like_plugin(Path::new(&format!(
            "/x/{prefix}m{so}"
        ))));
    }
}
