//! [`PythonLearner`]: the SDK's [`Learner`] over an instance of a Python class, every call under
//! the GIL taken for that call only, every return checked.

use engram_plugin::{Learner, LearnerError, LearnerSpec, Observation, Transition};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};

use crate::config::PythonConfig;

/// The methods a learner class must have, with what each takes and returns (the text of the
/// error when one is missing).
pub const METHODS: [(&str, &str); 5] = [
    ("begin_episode", "begin_episode(self) -> None"),
    (
        "action_values",
        "action_values(self, observation, feasible) -> numpy array of n_actions floats",
    ),
    (
        "learn",
        "learn(self, transition) -> (numpy array of n_actions floats, td_error)",
    ),
    ("save", "save(self) -> bytes"),
    ("load", "load(self, checkpoint: bytes) -> None"),
];

/// What the class's `__init__` gets as `spec`: the SDK's [`LearnerSpec`].
#[pyclass(frozen, get_all, module = "engram_python_learner")]
pub struct Spec {
    /// Number of actions; action values are this long.
    pub n_actions: usize,
    /// Number of event categories an observation's `category` can take.
    pub n_categories: usize,
    /// Length of an observation's `vector`.
    pub vector_len: usize,
    /// Seed for every random choice.
    pub seed: u64,
}

#[pymethods]
impl Spec {
    fn __repr__(&self) -> String {
        format!(
            "LearnerSpec(n_actions={}, n_categories={}, vector_len={}, seed={})",
            self.n_actions, self.n_categories, self.vector_len, self.seed
        )
    }
}

/// An ARAVQ event as `action_values` and `learn` get it: the SDK's [`Observation`].
#[pyclass(frozen, get_all, module = "engram_python_learner")]
pub struct PyObservation {
    /// The winning model vector's index, `0..n_categories`.
    pub category: u32,
    /// The winning model vector, a float32 numpy array of `vector_len`.
    pub vector: Py<PyAny>,
}

/// A step as `learn` gets it: the SDK's [`Transition`].
#[pyclass(frozen, get_all, module = "engram_python_learner")]
pub struct PyTransition {
    /// Observation o_t.
    pub observation: Py<PyObservation>,
    /// Bit k set when action k was feasible at o_t.
    pub feasible: u32,
    /// The action a_t executed.
    pub action: u32,
    /// The reward r_{t+1} that followed.
    pub reward: f32,
    /// The episode ended with this step.
    pub terminal: bool,
}

/// A learner running a Python class (see the crate docs for the class's methods).
pub struct PythonLearner {
    /// `module:Class`, for messages.
    class: String,
    n_actions: usize,
    /// The instance.
    object: Py<PyAny>,
    /// An exception `begin_episode` raised (the trait's `begin_episode` returns nothing): the
    /// next `action_values` or `learn` returns it.
    pending: Option<LearnerError>,
}

/// The name of `value`'s Python type, for messages.
fn type_name(value: &Bound<'_, PyAny>) -> String {
    value
        .get_type()
        .name()
        .map_or_else(|_| "?".into(), |n| n.to_string())
}

/// The exception's type, message and Python traceback, as Python prints them.
pub fn describe(py: Python<'_>, error: &PyErr) -> String {
    let formatted = (|| -> PyResult<String> {
        let tb = py.import("traceback")?;
        let lines = tb.call_method1(
            "format_exception",
            (error.get_type(py), error.value(py), error.traceback(py)),
        )?;
        let parts: Vec<String> = lines.extract()?;
        Ok(parts.concat())
    })();
    match formatted {
        Ok(text) => text.trim_end().to_owned(),
        Err(_) => error.to_string(),
    }
}

impl PythonLearner {
    fn fail(&self, py: Python<'_>, method: &str, error: &PyErr) -> LearnerError {
        format!(
            "python learner `{}`: `{method}` raised an exception:\n{}",
            self.class,
            describe(py, error)
        )
        .into()
    }

    fn call<'py>(
        &self,
        py: Python<'py>,
        method: &str,
        args: impl pyo3::call::PyCallArgs<'py>,
    ) -> Result<Bound<'py, PyAny>, LearnerError> {
        self.object
            .bind(py)
            .call_method1(method, args)
            .map_err(|e| self.fail(py, method, &e))
    }

    fn observation(py: Python<'_>, o: &Observation<'_>) -> PyResult<Py<PyObservation>> {
        Py::new(
            py,
            PyObservation {
                category: o.category,
                vector: PyArray1::from_slice(py, o.vector).into_any().unbind(),
            },
        )
    }

    /// Copies `returned` (what `method` returned) into `values`, or says what was expected.
    fn values(
        &self,
        method: &str,
        returned: &Bound<'_, PyAny>,
        values: &mut [f32],
    ) -> Result<(), LearnerError> {
        let n = self.n_actions;
        let expected =
            format!("expected a 1-D numpy array of n_actions = {n} float32 (or float64) values");
        let bad = |got: String| -> LearnerError {
            format!(
                "python learner `{}`: `{method}` returned {got}: {expected}",
                self.class
            )
            .into()
        };
        let Ok(array) = returned.cast::<PyUntypedArray>() else {
            return Err(bad(format!("a `{}`", type_name(returned))));
        };
        let dtype = array.dtype().to_string();
        if array.shape() != [n] {
            return Err(bad(format!(
                "an array of shape {:?} ({dtype})",
                array.shape()
            )));
        }
        if let Ok(a) = array.cast::<PyArray1<f32>>() {
            let ro = a.readonly();
            for (v, x) in values.iter_mut().zip(ro.as_array().iter()) {
                *v = *x;
            }
        } else if let Ok(a) = array.cast::<PyArray1<f64>>() {
            let ro = a.readonly();
            for (v, x) in values.iter_mut().zip(ro.as_array().iter()) {
                *v = *x as f32;
            }
        } else {
            return Err(bad(format!("an array of dtype {dtype}")));
        }
        Ok(())
    }

    /// Checks the class before it is instantiated: every method of [`METHODS`] present and
    /// callable.
    fn check_class(class_name: &str, class: &Bound<'_, PyAny>) -> Result<(), String> {
        for (method, signature) in METHODS {
            let callable = class
                .getattr_opt(method)
                .ok()
                .flatten()
                .is_some_and(|m| m.is_callable());
            if !callable {
                return Err(format!(
                    "python learner `{class_name}`: the class lacks the method `{method}` \
                     (expected {signature})"
                ));
            }
        }
        Ok(())
    }

    /// A probe of the instance before any episode: `begin_episode`, one `action_values`
    /// (category 0, a zero vector, every action feasible) checked like every later call, and
    /// `save` returning bytes. The host calls `begin_episode` again before its first episode.
    fn probe(&mut self, spec: &LearnerSpec) -> Result<(), LearnerError> {
        self.begin_episode_checked()?;
        let vector = vec![0.0f32; spec.vector_len];
        let observation = Observation {
            category: 0,
            vector: &vector,
        };
        let all = if spec.n_actions >= 32 {
            u32::MAX
        } else {
            (1u32 << spec.n_actions) - 1
        };
        let mut values = vec![0.0f32; spec.n_actions];
        self.action_values(&observation, all, &mut values)?;
        self.save()?;
        Ok(())
    }

    fn raise_pending(&mut self) -> Result<(), LearnerError> {
        self.pending.take().map_or(Ok(()), Err)
    }

    fn begin_episode_checked(&mut self) -> Result<(), LearnerError> {
        Python::attach(|py| self.call(py, "begin_episode", ()).map(drop))
    }
}

impl Learner for PythonLearner {
    fn new(spec: &LearnerSpec, config: &str) -> Result<Self, LearnerError> {
        let config = PythonConfig::from_toml(config)?;
        let (module_name, class_name) = config.module_and_class()?;
        crate::interpreter::ready()?;
        let class = config.class.clone();
        let object = Python::attach(|py| -> Result<Py<PyAny>, String> {
            let sys_path = py
                .import("sys")
                .and_then(|s| s.getattr("path"))
                .map_err(|e| describe(py, &e))?;
            for dir in config.python_path.iter().rev() {
                let dir = std::path::absolute(dir).unwrap_or_else(|_| dir.into());
                let dir = dir.to_string_lossy().into_owned();
                let present = sys_path.contains(&dir).unwrap_or(false);
                if !present {
                    sys_path
                        .call_method1("insert", (0, dir))
                        .map_err(|e| describe(py, &e))?;
                }
            }
            let module = py.import(module_name).map_err(|e| {
                let path = sys_path
                    .str()
                    .map_or_else(|_| "?".into(), |s| s.to_string());
                format!(
                    "python learner `{class}`: cannot import the module `{module_name}` \
                     (sys.path is the current directory, PYTHONPATH, python_path and \
                     VIRTUAL_ENV's site-packages: {path}):\n{}",
                    describe(py, &e)
                )
            })?;
            let cls = module.getattr_opt(class_name).ok().flatten().ok_or_else(|| {
                format!("python learner `{class}`: the module `{module_name}` has no class `{class_name}`")
            })?;
            Self::check_class(&class, &cls)?;
            let py_spec = Spec {
                n_actions: spec.n_actions,
                n_categories: spec.n_categories,
                vector_len: spec.vector_len,
                seed: spec.seed,
            };
            let object = cls.call1((py_spec, config.config.as_str())).map_err(|e| {
                format!(
                    "python learner `{class}`: `__init__(spec, config)` raised an exception:\n{}",
                    describe(py, &e)
                )
            })?;
            Ok(object.unbind())
        })?;
        let mut learner = PythonLearner {
            class: config.class.clone(),
            n_actions: spec.n_actions,
            object,
            pending: None,
        };
        learner.probe(spec)?;
        Ok(learner)
    }

    fn begin_episode(&mut self) {
        // The trait's `begin_episode` cannot fail; an exception here is kept and raised by
        // the next call, so it never passes silently.
        if let Err(e) = self.begin_episode_checked() {
            self.pending = Some(e);
        }
    }

    fn action_values(
        &mut self,
        observation: &Observation<'_>,
        feasible: u32,
        values: &mut [f32],
    ) -> Result<(), LearnerError> {
        self.raise_pending()?;
        Python::attach(|py| {
            let o = Self::observation(py, observation)
                .map_err(|e| self.fail(py, "action_values", &e))?;
            let r = self.call(py, "action_values", (o, feasible))?;
            self.values("action_values", &r, values)
        })
    }

    fn learn(
        &mut self,
        transition: &Transition<'_>,
        values: &mut [f32],
    ) -> Result<f32, LearnerError> {
        self.raise_pending()?;
        Python::attach(|py| {
            let o = Self::observation(py, &transition.observation)
                .map_err(|e| self.fail(py, "learn", &e))?;
            let t = Py::new(
                py,
                PyTransition {
                    observation: o,
                    feasible: transition.feasible,
                    action: transition.action,
                    reward: transition.reward,
                    terminal: transition.terminal,
                },
            )
            .map_err(|e| self.fail(py, "learn", &e))?;
            let r = self.call(py, "learn", (t,))?;
            let bad = |got: &str| -> LearnerError {
                format!(
                    "python learner `{}`: `learn` returned {got}: expected a tuple (values, \
                     td_error) of a 1-D numpy array of n_actions = {} float32 (or float64) \
                     values and a float",
                    self.class, self.n_actions
                )
                .into()
            };
            let pair = match r.cast::<PyTuple>() {
                Ok(t) if t.len() == 2 => t.clone(),
                Ok(t) => return Err(bad(&format!("a tuple of {} items", t.len()))),
                Err(_) => {
                    return Err(bad(&format!("a `{}`", type_name(&r))));
                }
            };
            self.values("learn", &pair.get_item(0).expect("two items"), values)?;
            let td = pair.get_item(1).expect("two items");
            td.extract::<f64>()
                .map(|td| td as f32)
                .map_err(|_| bad(&format!("a td_error of type `{}`", type_name(&td))))
        })
    }

    fn save(&self) -> Result<Vec<u8>, LearnerError> {
        Python::attach(|py| {
            let r = self.call(py, "save", ())?;
            match r.cast::<PyBytes>() {
                Ok(b) => Ok(b.as_bytes().to_vec()),
                Err(_) => {
                    let ty = type_name(&r);
                    Err(format!(
                        "python learner `{}`: `save` returned a `{ty}`: expected bytes",
                        self.class
                    )
                    .into())
                }
            }
        })
    }

    fn load(&mut self, checkpoint: &[u8]) -> Result<(), LearnerError> {
        Python::attach(|py| {
            let bytes = PyBytes::new(py, checkpoint);
            self.call(py, "load", (bytes,)).map(drop)
        })
    }
}
