//! engram for Python: the native half of the `engram` Python package (`engram._engram`), built
//! with PyO3 against CPython's stable ABI (abi3, CPython ≥ 3.9) by maturin.
//!
//! It adds no decoding and no pipeline of its own: it hands Python what the workspace's crates
//! already compute.
//!
//! - [`session`]: `read_session(path)` → a [`session::Session`] of episodes whose frames,
//!   per-frame events and event steps are numpy arrays, read by `engram-replay`
//!   (`SessionReader`, `episodes_from_messages`, `build_steps`) for the task the session names;
//!   `read_dataset(paths)` → the trainer's own steps (`engram_train::Dataset`, events
//!   re-extracted with the frozen model vectors); `inspect(path)` → `engram inspect --json`'s
//!   object. A damaged file is read as far as it is whole and the damage is reported, as
//!   `engram inspect` does.
//! - [`messages`]: `messages(path)` → an iterator over every message of every topic as plain
//!   Python values.
//! - [`env`]: `Pipeline`, the in-process lockstep pipeline (`engram eval --in-process`'s stages:
//!   the simulator's `SourceStage`, ARAVQ's `ExtractorStage`, the policy host's `PolicyStage`,
//!   the `ExecutorStage`) stepped one ARAVQ event or one sensor frame at a time, which the
//!   Python `engram.EngramEnv` (Gymnasium) wraps.
//!
//! The Python side (`python/engram/*.py`, stubs in `*.pyi`) is the documented surface; this
//! crate's items are what it calls.

use pyo3::prelude::*;

pub mod env;
mod error;
pub mod messages;
pub mod session;

pub use error::PyEngramError;

pyo3::create_exception!(
    _engram,
    EngramError,
    pyo3::exceptions::PyException,
    "What went wrong in engram: a file that cannot be read, an unknown task, a bad option. The \
     message names the file, key or value at fault."
);

pyo3::create_exception!(
    _engram,
    DamagedSessionWarning,
    pyo3::exceptions::PyUserWarning,
    "A session file is damaged (cut off by a killed recorder, or corrupt): everything before \
     the damage was read, as `engram inspect` reads it; `engram recover` writes a whole copy."
);

/// The native module `engram._engram`.
#[pymodule]
fn _engram(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("EngramError", py.get_type::<EngramError>())?;
    m.add(
        "DamagedSessionWarning",
        py.get_type::<DamagedSessionWarning>(),
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add(
        "BUILTIN_TASKS",
        engram_task::BUILTIN_TASKS
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>(),
    )?;
    session::register(m)?;
    messages::register(m)?;
    env::register(m)?;
    Ok(())
}
