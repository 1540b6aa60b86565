//! Sessions as numpy arrays: `read_session`, `read_dataset`, `inspect`.
//!
//! One pass of `engram-replay`'s [`SessionReader`] decodes the file (every whole chunk of a
//! damaged one, as `engram inspect` reads it); `episodes_from_messages` groups the messages into
//! episodes and `build_steps` cuts their event steps, both for the task the session names. This
//! module only lays the results out as arrays: per frame (sensors, odometry, behavior, stamp),
//! per frame's `events` entry (winner, is_event, model vector) and per step (observation, mask,
//! action, reward, terminal).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use engram_bus::schema::Message;
use engram_bus::{EventHeader, Odometry};
use engram_replay::{Ending, Item, SessionReader, Step};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;

use crate::PyEngramError;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Session>()?;
    m.add_class::<Episode>()?;
    m.add_class::<Frames>()?;
    m.add_class::<Events>()?;
    m.add_class::<Steps>()?;
    m.add_class::<Dataset>()?;
    m.add_function(wrap_pyfunction!(read_session, m)?)?;
    m.add_function(wrap_pyfunction!(read_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(inspect, m)?)?;
    Ok(())
}

/// A session file read as far as it is whole.
#[pyclass(frozen, get_all, module = "engram")]
pub struct Session {
    /// The file, as given.
    pub path: String,
    /// The task the session ran (its metadata's, else the default task).
    pub task: String,
    /// The task's behavior names, by action index.
    pub behaviors: Vec<String>,
    /// `complete`, `summary damaged` or `damaged` (as `engram inspect` says).
    pub status: String,
    /// What is wrong with the file, if anything (`engram inspect`'s DAMAGED line).
    pub damage: Option<String>,
    /// Byte offset of the first unreadable record of a damaged data section.
    pub damage_offset: Option<u64>,
    /// Complete chunks read.
    pub chunks: u64,
    /// Messages read per topic (every channel of the file, engram's or not).
    pub counts: BTreeMap<String, u64>,
    /// Messages of engram channels that did not decode.
    pub undecodable: u64,
    /// Metadata records by name (`engram`: the pipeline, its config text, ARAVQ's parameters).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The episodes, in order (`list[Episode]`).
    pub episodes: Py<PyAny>,
}

#[pymethods]
impl Session {
    fn __len__(&self, py: Python<'_>) -> PyResult<usize> {
        self.episodes.bind(py).len()
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "Session({:?}, task={:?}, status={:?}, episodes={})",
            self.path,
            self.task,
            self.status,
            self.episodes.bind(py).len()?
        ))
    }
}

/// One episode: its frames, the `events` entry of each frame, its event steps.
#[pyclass(frozen, get_all, module = "engram")]
pub struct Episode {
    /// Episode number.
    pub index: u32,
    /// `correct`, `wrong`, `timeout`, `aborted`; `None` when the session stops before its end.
    pub outcome: Option<String>,
    /// Sum of the rewards given in it.
    pub reward: f32,
    /// The task's cue code (for the simulator's worlds the bitmask of cue lamps on), if known.
    pub cue: Option<u32>,
    /// Whether the session holds the episode's end.
    pub complete: bool,
    /// Per sensor frame.
    pub frames: Py<Frames>,
    /// Per frame, its `events` entry.
    pub events: Py<Events>,
    /// Per ARAVQ event, the step cut at it.
    pub steps: Py<Steps>,
}

#[pymethods]
impl Episode {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Episode(index={}, outcome={:?}, reward={}, cue={:?}, frames={}, steps={})",
            self.index,
            self.outcome,
            self.reward,
            self.cue,
            self.frames.get().n,
            self.steps.bind(py).get().n
        )
    }
}

/// Per sensor frame of an episode, in frame order (n frames, d sensor values).
#[pyclass(frozen, get_all, module = "engram")]
pub struct Frames {
    /// Frames.
    pub n: usize,
    /// Frame numbers, `uint64[n]`.
    pub seq: Py<PyAny>,
    /// Stamps, ns, `uint64[n]`.
    pub stamp: Py<PyAny>,
    /// Sensor values, `float32[n, d]`.
    pub sensors: Py<PyAny>,
    /// Odometry `x, y, theta, v, omega` per frame, `float64[n, 5]` (NaN where none was recorded).
    pub odometry: Py<PyAny>,
    /// The behavior running at the frame (its `motor` command), `int32[n]`; -1 where none.
    pub behavior: Py<PyAny>,
    /// The feasibility mask at the frame (bit k: behavior k), `uint32[n]`; 0 where none.
    pub feasible: Py<PyAny>,
}

/// Per sensor frame, its `events` entry (n frames, d model-vector values).
#[pyclass(frozen, get_all, module = "engram")]
pub struct Events {
    /// The winning model vector's index, `int32[n]`; -1 without a winner (or no entry).
    pub winner: Py<PyAny>,
    /// Whether the frame is an ARAVQ event (a change of winner), `bool[n]`.
    pub is_event: Py<PyAny>,
    /// Model vectors ARAVQ held at the frame, `uint32[n]`.
    pub model_count: Py<PyAny>,
    /// The winning model vector, `float32[n, d]`; NaN without a winner.
    pub model_vector: Py<PyAny>,
}

/// An episode's event steps, what a learner learns from (k steps, d values, a actions).
#[pyclass(frozen, get_all, module = "engram")]
pub struct Steps {
    /// Steps.
    pub n: usize,
    /// Frame of each step's event, `uint64[k]`.
    pub seq: Py<PyAny>,
    /// Observation: the winning model vector, `float32[k, d]`.
    pub observation: Py<PyAny>,
    /// Observation: the winning model vector's index (the event category), `int64[k]`.
    pub category: Py<PyAny>,
    /// Feasible behaviors at the event's frame, `bool[k, a]`.
    pub mask: Py<PyAny>,
    /// The action executed during the step (the behavior on its last frame), `int64[k]`.
    pub action: Py<PyAny>,
    /// Reward received after the step, up to the next one, `float32[k]`.
    pub reward: Py<PyAny>,
    /// The episode ended with this step, `bool[k]`.
    pub terminal: Py<PyAny>,
    /// The executor acted on the event (false in the middle of a committed behavior), `bool[k]`.
    pub decided: Py<PyAny>,
}

/// The trainer's data: the episodes `engram train` learns from, events re-extracted with the
/// frozen model vectors.
#[pyclass(frozen, get_all, module = "engram")]
pub struct Dataset {
    /// The task the sessions ran.
    pub task: String,
    /// The task's behavior names, by action index.
    pub behaviors: Vec<String>,
    /// The frozen model vectors, `float32[m, d]` (row i is category i).
    pub models: Py<PyAny>,
    /// The sessions' file names, in the order given.
    pub sessions: Vec<String>,
    /// Complete episodes used (`list[Episode]`: `frames`/`events` as recorded, `steps` the
    /// trainer's).
    pub episodes: Py<PyAny>,
    /// Episodes left out per session (no end, or frames without a motor command).
    pub skipped: Vec<usize>,
}

fn array<T: numpy::Element>(py: Python<'_>, v: Vec<T>) -> Py<PyAny> {
    PyArray1::from_vec(py, v).into_any().unbind()
}

fn matrix<T: numpy::Element>(
    py: Python<'_>,
    flat: Vec<T>,
    rows: usize,
    cols: usize,
) -> PyResult<Py<PyAny>> {
    Ok(PyArray1::from_vec(py, flat)
        .reshape([rows, cols])?
        .into_any()
        .unbind())
}

/// The per-frame extras `episodes_from_messages` leaves out (odometry, every `events` entry),
/// by (episode, seq).
#[derive(Default)]
struct Extras {
    odometry: HashMap<(u32, u64), Odometry>,
    events: HashMap<(u32, u64), (EventHeader, Vec<f32>)>,
}

impl Extras {
    fn of(messages: &[Message]) -> Self {
        let mut x = Extras::default();
        for m in messages {
            match m {
                Message::Odometry(o) => {
                    x.odometry.insert((o.episode, o.seq), *o);
                }
                Message::Events {
                    header,
                    model_vector,
                } => {
                    x.events.insert(
                        (header.episode, header.seq),
                        (*header, model_vector.clone()),
                    );
                }
                _ => {}
            }
        }
        x
    }
}

fn steps_of(py: Python<'_>, steps: &[Step], n_actions: usize, dim: usize) -> PyResult<Steps> {
    let k = steps.len();
    let mut observation = Vec::with_capacity(k * dim);
    let mut mask = Vec::with_capacity(k * n_actions);
    for s in steps {
        // A vector of another length (a foreign session) is padded or cut to the frames' d.
        observation.extend((0..dim).map(|i| s.vector.get(i).copied().unwrap_or(f32::NAN)));
        mask.extend((0..n_actions).map(|a| s.feasible & (1 << a) != 0));
    }
    Ok(Steps {
        n: k,
        seq: array(py, steps.iter().map(|s| s.seq).collect()),
        observation: matrix(py, observation, k, dim)?,
        category: array(py, steps.iter().map(|s| s.category as i64).collect()),
        mask: matrix(py, mask, k, n_actions)?,
        action: array(py, steps.iter().map(|s| s.action as i64).collect()),
        reward: array(py, steps.iter().map(|s| s.reward).collect()),
        terminal: array(py, steps.iter().map(|s| s.terminal).collect()),
        decided: array(py, steps.iter().map(|s| s.decided).collect()),
    })
}

fn episode_of(
    py: Python<'_>,
    e: &engram_replay::Episode,
    steps: &[Step],
    extras: &Extras,
    n_actions: usize,
) -> PyResult<Episode> {
    let n = e.frames.len();
    let dim = e.frames.first().map_or(0, |f| f.values.len());
    let mut sensors = Vec::with_capacity(n * dim);
    let mut odometry = Vec::with_capacity(n * 5);
    let mut winner = Vec::with_capacity(n);
    let mut is_event = Vec::with_capacity(n);
    let mut model_count = Vec::with_capacity(n);
    let mut model_vector = Vec::with_capacity(n * dim);
    for f in &e.frames {
        sensors.extend((0..dim).map(|i| f.values.get(i).copied().unwrap_or(f32::NAN)));
        match extras.odometry.get(&(e.index, f.seq)) {
            Some(o) => odometry.extend([o.x, o.y, o.theta, o.v, o.omega]),
            None => odometry.extend([f64::NAN; 5]),
        }
        match extras.events.get(&(e.index, f.seq)) {
            Some((h, v)) => {
                winner.push(h.winner);
                is_event.push(h.is_event != 0);
                model_count.push(h.model_count);
                model_vector.extend((0..dim).map(|i| v.get(i).copied().unwrap_or(f32::NAN)));
            }
            None => {
                winner.push(EventHeader::NO_WINNER);
                is_event.push(false);
                model_count.push(0);
                model_vector.extend(std::iter::repeat_n(f32::NAN, dim));
            }
        }
    }
    let frames = Frames {
        n,
        seq: array(py, e.frames.iter().map(|f| f.seq).collect()),
        stamp: array(py, e.frames.iter().map(|f| f.stamp_ns).collect()),
        sensors: matrix(py, sensors, n, dim)?,
        odometry: matrix(py, odometry, n, 5)?,
        behavior: array(
            py,
            e.frames
                .iter()
                .map(|f| f.behavior.map_or(-1, |b| b as i32))
                .collect(),
        ),
        feasible: array(
            py,
            e.frames.iter().map(|f| f.feasible.unwrap_or(0)).collect(),
        ),
    };
    let events = Events {
        winner: array(py, winner),
        is_event: array(py, is_event),
        model_count: array(py, model_count),
        model_vector: matrix(py, model_vector, n, dim)?,
    };
    Ok(Episode {
        index: e.index,
        outcome: e.outcome.map(|o| o.name().to_string()),
        reward: e.reward,
        cue: e.cue,
        complete: e.is_complete(),
        frames: Py::new(py, frames)?,
        events: Py::new(py, events)?,
        steps: Py::new(py, steps_of(py, steps, n_actions, dim)?)?,
    })
}

/// What one pass over a file gives (no Python in it: it runs with the GIL released).
struct Read {
    messages: Vec<Message>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    counts: BTreeMap<String, u64>,
    ending: Ending,
    chunks: u64,
    undecodable: u64,
}

fn read(path: &Path) -> Result<Read, PyEngramError> {
    let mut reader = SessionReader::open(path)?;
    let mut out = Read {
        messages: Vec::new(),
        metadata: BTreeMap::new(),
        counts: BTreeMap::new(),
        ending: Ending::Complete,
        chunks: 0,
        undecodable: 0,
    };
    for item in reader.by_ref() {
        match item? {
            Item::Message(m) => {
                *out.counts.entry(m.channel.topic.clone()).or_default() += 1;
                if let Some(ch) = m.channel.engram {
                    match Message::decode(ch, &m.data) {
                        Ok(msg) => out.messages.push(msg),
                        Err(_) => out.undecodable += 1,
                    }
                }
            }
            Item::Channel(c) => {
                out.counts.entry(c.topic.clone()).or_default();
            }
            Item::Metadata { name, map } => {
                out.metadata.insert(name, map);
            }
            Item::Header { .. } => {}
        }
    }
    out.ending = reader.ending().cloned().unwrap_or(Ending::Complete);
    out.chunks = reader.chunks();
    Ok(out)
}

/// `engram inspect`'s status and damage (its exact words) for `ending`, and the offset of a
/// damaged data section.
pub(crate) fn status_of(ending: &Ending) -> (&'static str, Option<String>, Option<u64>) {
    match ending {
        Ending::Complete => ("complete", None, None),
        Ending::SummaryDamaged { error } => ("summary damaged", Some(error.clone()), None),
        Ending::Damaged { offset, error, .. } => ("damaged", Some(error.clone()), Some(*offset)),
    }
}

/// Warns (`engram.DamagedSessionWarning`) that `path` is damaged, as `engram inspect` says it.
pub(crate) fn warn_damage(
    py: Python<'_>,
    path: &str,
    damage: &str,
    offset: Option<u64>,
) -> PyResult<()> {
    let category = py.get_type::<crate::DamagedSessionWarning>();
    let at = offset.map_or(String::new(), |o| format!(" at byte {o}"));
    let text = format!(
        "{path} is damaged{at}: {damage}; every whole chunk before it was read (`engram recover` writes a whole copy)"
    );
    let text = std::ffi::CString::new(text).unwrap_or_default();
    PyErr::warn(py, &category, &text, 1)
}

/// Reads a session file (`engram run --record` writes one) into episodes of numpy arrays.
///
/// Frames, the `events` entry of every frame and the event steps recorded online (cut by
/// `engram_replay::build_steps` for the session's task). A damaged file gives every whole chunk
/// and warns with `DamagedSessionWarning`; `status`/`damage` say what `engram inspect` says.
#[pyfunction]
#[pyo3(signature = (path))]
fn read_session(py: Python<'_>, path: PathBuf) -> PyResult<Session> {
    let label = path.display().to_string();
    let (data, task, episodes) = py.detach(|| -> Result<_, PyEngramError> {
        let data = read(&path)?;
        let task = engram_task::builtin(&engram_replay::task_name_of(&data.metadata))?;
        let episodes = engram_replay::episodes_from_messages(&data.messages, task.behaviors());
        Ok((data, task, episodes))
    })?;
    let extras = py.detach(|| Extras::of(&data.messages));
    let n_actions = task.behaviors().len();
    let list = pyo3::types::PyList::empty(py);
    for e in &episodes {
        list.append(Py::new(
            py,
            episode_of(py, e, &e.steps, &extras, n_actions)?,
        )?)?;
    }
    let (status, damage, damage_offset) = status_of(&data.ending);
    if let Some(d) = &damage {
        warn_damage(py, &label, d, damage_offset)?;
    }
    Ok(Session {
        path: label,
        task: task.name().to_string(),
        behaviors: task
            .behaviors()
            .names()
            .iter()
            .map(|s| s.to_string())
            .collect(),
        status: status.to_string(),
        damage,
        damage_offset,
        chunks: data.chunks,
        counts: data.counts,
        undecodable: data.undecodable,
        metadata: data.metadata,
        episodes: list.into_any().unbind(),
    })
}

/// The trainer's dataset of one or more sessions (`engram train`'s `Dataset::from_sessions`):
/// complete episodes, their steps cut by the events ARAVQ re-extracts with the frozen model
/// vectors (the sessions' final set), as the learner sees them.
#[pyfunction]
#[pyo3(signature = (paths))]
fn read_dataset(py: Python<'_>, paths: Vec<PathBuf>) -> PyResult<Dataset> {
    let (data, sessions) = py.detach(|| -> Result<_, PyEngramError> {
        let data =
            engram_train::Dataset::from_sessions(&paths, &engram_train::DatasetOptions::default())?;
        // The recorded frames of each episode, with their odometry and `events` entries.
        let mut sessions = Vec::new();
        for p in &paths {
            sessions.push(Extras::of(&read(p)?.messages));
        }
        Ok((data, sessions))
    })?;
    let n_actions = data.task.behaviors().len();
    let list = pyo3::types::PyList::empty(py);
    for (e, recorded) in data.episodes.iter().zip(&data.recorded) {
        let episode = episode_of(py, recorded, &e.steps, &sessions[e.session], n_actions)?;
        list.append(Py::new(py, episode)?)?;
    }
    let m = data.models.len();
    Ok(Dataset {
        task: data.task.name().to_string(),
        behaviors: data
            .task
            .behaviors()
            .names()
            .iter()
            .map(|s| s.to_string())
            .collect(),
        models: matrix(py, data.models.as_flat().to_vec(), m, data.models.dim())?,
        sessions: data.sessions.iter().map(|s| s.name.clone()).collect(),
        episodes: list.into_any().unbind(),
        skipped: data.sessions.iter().map(|s| s.skipped).collect(),
    })
}

/// `engram inspect F.mcap --json`'s object, as a dict.
#[pyfunction]
fn inspect(py: Python<'_>, path: PathBuf) -> PyResult<Py<PyAny>> {
    let report = py
        .detach(|| engram_replay::inspect(&path))
        .map_err(PyEngramError::from)?;
    crate::messages::json_to_py(py, &report.to_json())
}
