//! The one embedded CPython of the process: started once, on the first learner, and never
//! finalized (plugins are never unloaded).

use std::ffi::{c_void, CString};
use std::sync::OnceLock;

use pyo3::prelude::*;
use pyo3::types::PyList;

/// Starts the interpreter (once) and prepares `sys.path` and `sys.stdout`; `Err` says why
/// Python cannot run here (the same text every time).
///
/// - libpython's symbols are made global, so the C extensions Python imports (numpy's) find
///   them: the host opened this plugin with `RTLD_LOCAL`, which hid them.
/// - `sys.path`: the current directory first (as `python -m` has it), then what Python itself
///   reads (`PYTHONPATH`, the standard library), then the site-packages of the virtual
///   environment named by `VIRTUAL_ENV` (an activated venv), if any.
/// - `sys.stdout` is `sys.stderr`: a learner's `print` never mixes into `engram … --json`.
pub fn ready() -> Result<(), String> {
    static READY: OnceLock<Result<(), String>> = OnceLock::new();
    READY
        .get_or_init(|| {
            promote_libpython()?;
            // Py_InitializeEx(0): no signal handlers (the host keeps its Ctrl-C); the GIL is
            // released when it returns, so every call takes it for itself.
            Python::initialize();
            Python::attach(|py| prepare(py).map_err(|e| crate::learner::describe(py, &e)))
        })
        .clone()
}

fn prepare(py: Python<'_>) -> PyResult<()> {
    let sys = py.import("sys")?;
    let path = sys.getattr("path")?.cast_into::<PyList>()?;
    let cwd = py.import("os")?.getattr("getcwd")?.call0()?;
    path.insert(0, cwd)?;
    if let Some(venv) = std::env::var_os("VIRTUAL_ENV").filter(|v| !v.is_empty()) {
        let code = CString::new(
            "import site, sys, os\n\
             lib = os.path.join(venv, 'lib', 'python%d.%d' % sys.version_info[:2], 'site-packages')\n\
             if os.path.isdir(lib): site.addsitedir(lib)\n",
        )
        .expect("no NUL");
        let locals = pyo3::types::PyDict::new(py);
        locals.set_item("venv", venv)?;
        py.run(&code, None, Some(&locals))?;
    }
    sys.setattr("stdout", sys.getattr("stderr")?)?;
    Ok(())
}

/// Re-opens the libpython this plugin links with `RTLD_GLOBAL | RTLD_NOLOAD` (found from one
/// of its symbols), so that extension modules loaded later resolve against it.
fn promote_libpython() -> Result<(), String> {
    let symbol = pyo3::ffi::Py_IsInitialized as *const c_void;
    // SAFETY: `dladdr` only reads the address and fills `info`.
    let mut info: libc::Dl_info = unsafe { std::mem::zeroed() };
    // SAFETY: as above; `info` is a valid out-pointer.
    if unsafe { libc::dladdr(symbol, &mut info) } == 0 || info.dli_fname.is_null() {
        return Err("python learner: cannot find the libpython this plugin links".into());
    }
    // SAFETY: `dli_fname` is a NUL-terminated path owned by the loader; RTLD_NOLOAD opens
    // nothing new, it only changes the flags of the library already loaded.
    let handle = unsafe {
        libc::dlopen(
            info.dli_fname,
            libc::RTLD_NOW | libc::RTLD_GLOBAL | libc::RTLD_NOLOAD,
        )
    };
    if handle.is_null() {
        // SAFETY: as above.
        let name = unsafe { std::ffi::CStr::from_ptr(info.dli_fname) };
        return Err(format!(
            "python learner: cannot make {} global for Python's extension modules",
            name.to_string_lossy()
        ));
    }
    // The handle is kept on purpose: libpython stays loaded for the process.
    Ok(())
}
