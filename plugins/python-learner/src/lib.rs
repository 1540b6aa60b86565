//! Learners written in Python: `libengram_python_learner.so` is a learner plugin like any other
//! (the SDK's [`engram_plugin::export_learner!`], the one learner ABI) whose learner is an
//! instance of a Python class, run in a CPython embedded with PyO3.
//!
//! The `engram` binary never links libpython: it maps the learner name `python:module:Class`
//! (`engram train S.mcap --learner python:tmaze_q:KLastQ`, or `learner.name =
//! "python:module:Class"` in a pipeline config) to this plugin, found by its learner name
//! `python` on the plugin search path like every plugin file, with the configuration text
//! [`PythonConfig`] (`class = "module:Class"`, the user's learner config as `config`).
//!
//! # Key types
//!
//! - [`PythonLearner`]: the SDK's [`engram_plugin::Learner`] over the Python object.
//! - [`PythonConfig`]: the plugin's configuration text (TOML).
//!
//! # The Python class
//!
//! The SDK's `Learner` trait, one method for one (`engram.Learner` in the Python package
//! documents it, and subclassing it is optional):
//!
//! ```python
//! class MyLearner:
//!     def __init__(self, spec, config: str): ...   # spec.n_actions, .n_categories, .vector_len, .seed
//!     def begin_episode(self) -> None: ...
//!     def action_values(self, observation, feasible: int) -> np.ndarray: ...  # float32[n_actions]
//!     def learn(self, transition) -> tuple[np.ndarray, float]: ...            # (values, td_error)
//!     def save(self) -> bytes: ...
//!     def load(self, checkpoint: bytes) -> None: ...
//! ```
//!
//! `observation.category` (int) and `observation.vector` (float32[vector_len]);
//! `transition.observation`, `.feasible` (bit k: action k possible), `.action`, `.reward`,
//! `.terminal`. Values are a 1-D numpy array of `n_actions` float32 or float64.
//!
//! # What it checks, before any episode
//!
//! Creating a learner imports the module, finds the class, checks it has the five methods,
//! instantiates it, then probes it: `begin_episode()`, one `action_values` (category 0, a zero
//! vector, every action feasible) and `save()`. A missing module, class or method, an
//! exception, or a return of the wrong type, shape or dtype is an error naming the method and
//! what was expected. Every later call's return is checked the same way; a Python exception is
//! the call's error with its traceback (`engram` prints it and exits 1).
//!
//! # Threads and the GIL
//!
//! The interpreter starts once per process, on the first learner, without signal handlers.
//! Every call takes the GIL for that call only (`Python::attach`) and releases it on return,
//! so the host may call from any thread and learners on several threads (`engram train
//! --seeds K`) take turns; none holds the GIL between calls.
//!
//! # Where Python looks
//!
//! `sys.path` is: the `python_path` directories, the current directory, `PYTHONPATH`, the
//! standard library of the libpython this plugin was built against, and the site-packages of
//! the virtual environment in `VIRTUAL_ENV` (an activated venv). `print` goes to stderr.
#![deny(missing_docs)]

mod config;
mod interpreter;
mod learner;

pub use config::PythonConfig;
pub use learner::{PythonLearner, METHODS};

/// The learner name this plugin registers (`engram plugins` lists it): the host maps
/// `python:module:Class` to it.
pub const NAME: &str = "python";

engram_plugin::export_learner!(
    PythonLearner,
    name = "python",
    version = env!("CARGO_PKG_VERSION"),
    description = "a Python class (python:module:Class) run in embedded CPython",
    max_actions = 32,
);
