//! `Pipeline`: the in-process lockstep pipeline, stepped by its caller.
//!
//! The stages are the ones `engram eval --in-process` runs (`engram_train::in_process`, shown
//! equal to the live pipeline message for message by `tests/pipeline.rs`): the simulator's
//! [`SourceStage`], ARAVQ's [`ExtractorStage`], the policy host's [`PolicyStage`] and the
//! [`ExecutorStage`], called in the order of one live lockstep frame. Only the loop is turned
//! inside out: where `in_process::run` asks its policy at an event, a `Pipeline` stops and
//! returns the observation, and the caller's next `step(action)` answers it.
//!
//! - Event level: one step per ARAVQ event (a frame whose winner changed). The observation is the
//!   winning model vector and its index (the category); the action is a behavior of the task;
//!   the mask is the feasibility the policy host gives a learner at that frame.
//! - Frame level: one step per sensor frame. The observation is the frame's sensor values; the
//!   action is given to the executor at every frame (a committed behavior still completes, a
//!   running one chosen again carries on).
//!
//! The action goes to the executor as the policy node sends it: value 1 for the chosen
//! behavior, 0 for the rest, so an infeasible choice runs the best feasible one by those values,
//! as the live executor's fallback does.

use std::mem::ManuallyDrop;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::Arc;

use engram_aravq::node::ExtractorStage;
use engram_aravq::{AravqConfig, ModelSet};
use engram_bus::{ActionValues, EpisodeEvent, EventHeader, MotorCommand, Outcome, MAX_ACTIONS};
use engram_executor::node::ExecutorStage;
use engram_plugin::PluginError;
use engram_policy::node::{EventContext, Policy, PolicyError, PolicyStage};
use engram_sim::node::{SourceFrame, SourceStage};
use engram_sim::{SimConfig, SENSOR_NAMES};
use engram_task::{ExecutorConfig, Task};
use numpy::{PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::PyEngramError;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Pipeline>()?;
    Ok(())
}

/// The policy slot's occupant: the action the caller gave, as the policy node would answer.
struct Agent {
    next: Arc<AtomicU32>,
    n_actions: usize,
}

impl Policy for Agent {
    fn begin_episode(&mut self, _episode: u32) {}

    fn act(&mut self, _ctx: &EventContext<'_>, values: &mut [f32]) -> Result<u32, PluginError> {
        let a = self.next.load(Ordering::Relaxed);
        values.fill(0.0);
        if let Some(v) = values.get_mut(a as usize) {
            *v = 1.0;
        }
        Ok(a)
    }

    fn n_actions(&self) -> usize {
        self.n_actions
    }

    fn name(&self) -> &str {
        "python"
    }
}

/// A [`PolicyStage`] that owns the [`Agent`] it hosts (the stage borrows its policy).
struct Host {
    stage: ManuallyDrop<PolicyStage<'static>>,
    agent: *mut Agent,
    next: Arc<AtomicU32>,
}

impl Host {
    fn new(task: &dyn Task, executor: &ExecutorConfig) -> Result<Self, PyEngramError> {
        let layout = layout();
        let feasibility = task.feasibility(&layout, executor)?;
        let next = Arc::new(AtomicU32::new(0));
        let agent = Box::into_raw(Box::new(Agent {
            next: next.clone(),
            n_actions: task.behaviors().len(),
        }));
        // SAFETY: `agent` comes from `Box::into_raw` and is freed only in `Drop`, after the stage
        // (the one holder of this `&mut`) is dropped; nothing else dereferences it (the caller's
        // action reaches the agent through the atomic `next`).
        let stage = PolicyStage::new(unsafe { &mut *agent }, feasibility, task.behaviors());
        Ok(Self {
            stage: ManuallyDrop::new(stage),
            agent,
            next,
        })
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        // SAFETY: the stage goes first, then the agent it borrowed (see `Host::new`); neither is
        // used again.
        unsafe {
            ManuallyDrop::drop(&mut self.stage);
            drop(Box::from_raw(self.agent));
        }
    }
}

fn layout() -> Vec<String> {
    SENSOR_NAMES.iter().map(|n| n.to_string()).collect()
}

/// A frame stopped at, waiting for the caller's action.
struct Pending {
    frame: SourceFrame,
    event: EventHeader,
    vector: Vec<f32>,
    mask: u32,
}

/// The four stages of one run (one seed).
struct Stages {
    source: SourceStage,
    extractor: ExtractorStage,
    executor: ExecutorStage,
    host: Host,
    pending: Option<Pending>,
    /// The last frame's behavior running (its `motor` command).
    behavior: u32,
    /// Events (ARAVQ) and frames in the episode so far.
    events: u32,
    frames: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Level {
    Event,
    Frame,
}

/// What a run stopped at.
enum Stop {
    Decision,
    End(EpisodeEvent),
}

fn policy_error(e: PolicyError) -> PyEngramError {
    PyEngramError::Invalid {
        what: "policy stage",
        got: e.to_string(),
        expected: "an answer".into(),
    }
}

/// The in-process pipeline of one task, stepped one event (or frame) at a time.
#[pyclass(unsendable, module = "engram")]
pub struct Pipeline {
    task: Arc<dyn Task>,
    sim: SimConfig,
    aravq: AravqConfig,
    models: Option<ModelSet>,
    executor: ExecutorConfig,
    level: Level,
    run: Option<Stages>,
}

impl Pipeline {
    fn stages(&self, seed: u64) -> Result<Stages, PyEngramError> {
        let task = self.task.as_ref();
        let controller = task.controller(&layout(), &self.executor)?;
        Ok(Stages {
            source: SourceStage::new(&self.sim, seed, None),
            extractor: ExtractorStage::new(&self.aravq, self.models.clone(), SENSOR_NAMES.len())?,
            executor: ExecutorStage::new(controller),
            host: Host::new(task, &self.executor)?,
            pending: None,
            behavior: task.behaviors().default,
            events: 0,
            frames: 0,
        })
    }

    fn running(&mut self) -> Result<&mut Stages, PyEngramError> {
        self.run.as_mut().ok_or_else(|| PyEngramError::Invalid {
            what: "step",
            got: "before reset".into(),
            expected: "reset() first".into(),
        })
    }
}

impl Stages {
    /// The rest of frame `frame` after the policy's answer: the executor's command, the world's
    /// step; the episode's End when it ended.
    fn finish_frame(
        &mut self,
        frame: &SourceFrame,
        actions: Option<&ActionValues>,
    ) -> Result<Option<EpisodeEvent>, PyEngramError> {
        self.executor
            .observe(&frame.header, &frame.values, &frame.odometry);
        let motor: MotorCommand = self.executor.command(actions);
        self.host.stage.motor(&motor);
        self.behavior = motor.behavior;
        self.frames += 1;
        let end = self.source.step(&motor);
        if let Some(end) = &end {
            self.host.stage.episode_message(end).map_err(policy_error)?;
        }
        Ok(end)
    }

    /// Runs frames until one needs the caller's action (an event, or any frame at frame level)
    /// or the episode ends.
    fn advance(&mut self, level: Level) -> Result<Stop, PyEngramError> {
        loop {
            let frame = self.source.sense();
            let (event, vector) = self.extractor.step(&frame.header, &frame.values);
            self.host.stage.sensors(&frame.header, &frame.values);
            let is_event = event.is_event != 0 && event.winner >= 0;
            self.events += is_event as u32;
            if is_event || level == Level::Frame {
                let mask = self
                    .host
                    .stage
                    .feasible_at(frame.header.episode, frame.header.seq);
                self.pending = Some(Pending {
                    frame,
                    event,
                    vector: vector.to_vec(),
                    mask,
                });
                return Ok(Stop::Decision);
            }
            // Not an event: the stage answers nothing, but sees the entry (episode bookkeeping).
            let vector = vector.to_vec();
            let actions = self
                .host
                .stage
                .event(&event, &vector)
                .map_err(policy_error)?;
            if let Some(end) = self.finish_frame(&frame, actions.as_ref())? {
                return Ok(Stop::End(end));
            }
        }
    }
}

/// One step's result: observation vector, category, reward, terminated, truncated, mask bits,
/// and the info values (behavior running, outcome name, cue, is_event, seq).
type StepResult = (
    Py<PyAny>,
    i64,
    f32,
    bool,
    bool,
    u32,
    u32,
    Option<&'static str>,
    Option<u32>,
    bool,
    u64,
);

impl Pipeline {
    fn observation(&self, py: Python<'_>, p: &Pending) -> (Py<PyAny>, i64) {
        match self.level {
            Level::Event => (
                PyArray1::from_slice(py, &p.vector).into_any().unbind(),
                p.event.winner as i64,
            ),
            Level::Frame => (
                PyArray1::from_slice(py, &p.frame.values)
                    .into_any()
                    .unbind(),
                p.event.winner as i64,
            ),
        }
    }

    fn result(
        &mut self,
        py: Python<'_>,
        stop: Stop,
        last: Pending,
    ) -> Result<StepResult, PyEngramError> {
        let level = self.level;
        let run = self.running()?;
        let behavior = run.behavior;
        match stop {
            Stop::Decision => {
                let p = run
                    .pending
                    .take()
                    .expect("a decision leaves its frame pending");
                let (seq, mask, ev) = (p.frame.header.seq, p.mask, p.event.is_event != 0);
                let (obs, cat) = self.observation(py, &p);
                self.running()?.pending = Some(p);
                Ok((
                    obs, cat, 0.0, false, false, mask, behavior, None, None, ev, seq,
                ))
            }
            Stop::End(end) => {
                let outcome = end.outcome().unwrap_or(Outcome::None);
                let (obs, cat) = self.observation(py, &last);
                let _ = level;
                Ok((
                    obs,
                    cat,
                    end.reward,
                    outcome != Outcome::Timeout,
                    outcome == Outcome::Timeout,
                    last.mask,
                    behavior,
                    Some(outcome.name()),
                    (end.cue != u32::MAX).then_some(end.cue),
                    last.event.is_event != 0,
                    last.frame.header.seq,
                ))
            }
        }
    }
}

#[pymethods]
impl Pipeline {
    /// A pipeline of the built-in config `sim-tmaze` running `task` (any of `BUILTIN_TASKS`),
    /// with `overrides` (`section.key=value`, as `engram run --set` takes them) and, when
    /// given, frozen model vectors `models` (`float32[m, d]`).
    #[new]
    #[pyo3(signature = (task, level, overrides=Vec::new(), models=None))]
    fn new(
        task: &str,
        level: &str,
        overrides: Vec<String>,
        models: Option<PyReadonlyArray2<'_, f32>>,
    ) -> PyResult<Self> {
        let level = match level {
            "event" => Level::Event,
            "frame" => Level::Frame,
            other => {
                return Err(PyEngramError::Invalid {
                    what: "level",
                    got: format!("{other:?}"),
                    expected: "\"event\" or \"frame\"".into(),
                }
                .into())
            }
        };
        let task_impl = engram_task::builtin(task).map_err(PyEngramError::from)?;
        let mut sets = vec![format!("task={task:?}")];
        sets.extend(overrides);
        let config =
            engram_pipeline::PipelineConfig::builtin(engram_pipeline::DEFAULT_CONFIG, &sets)
                .map_err(PyEngramError::from)?;
        config.sim.validate().map_err(|e| PyEngramError::Invalid {
            what: "sim",
            got: e.to_string(),
            expected: "a valid world".into(),
        })?;
        let mut aravq = config.aravq.clone();
        let models = match models {
            None => None,
            Some(m) => {
                let shape = m.shape().to_vec();
                let flat = m
                    .as_slice()
                    .map(<[f32]>::to_vec)
                    .unwrap_or_else(|_| m.as_array().iter().copied().collect());
                let set = ModelSet::from_flat(shape[1], flat).map_err(PyEngramError::from)?;
                if set.dim() != SENSOR_NAMES.len() {
                    return Err(PyEngramError::Invalid {
                        what: "models",
                        got: format!("vectors of {} values", set.dim()),
                        expected: format!(
                            "{} values (the simulator's sensor frame)",
                            SENSOR_NAMES.len()
                        ),
                    }
                    .into());
                }
                // Given model vectors are the policy's categories: they stay as given.
                aravq.adapt = false;
                Some(set)
            }
        };
        Ok(Self {
            task: task_impl,
            sim: config.sim.clone(),
            aravq,
            models,
            executor: config.executor.clone(),
            level,
            run: None,
        })
    }

    /// The task's name.
    #[getter]
    fn task(&self) -> String {
        self.task.name().to_string()
    }

    /// The task's behavior names, by action index.
    #[getter]
    fn behaviors(&self) -> Vec<String> {
        self.task
            .behaviors()
            .names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    /// Values per observation vector (the sensor frame's length).
    #[getter]
    fn vector_len(&self) -> usize {
        SENSOR_NAMES.len()
    }

    /// The most model vectors ARAVQ holds (categories are below it).
    #[getter]
    fn max_categories(&self) -> usize {
        match &self.models {
            Some(m) if !self.aravq.adapt => m.len().max(1),
            _ => self.aravq.max_models.max(1),
        }
    }

    /// Model vectors ARAVQ holds now, `float32[m, d]`.
    fn models(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let flat: Vec<f32> = match &self.run {
            Some(r) => r.extractor.aravq().models().as_flat().to_vec(),
            None => self
                .models
                .as_ref()
                .map(|m| m.as_flat().to_vec())
                .unwrap_or_default(),
        };
        let d = SENSOR_NAMES.len();
        let m = flat.len() / d;
        use numpy::PyArrayMethods;
        Ok(PyArray1::from_vec(py, flat)
            .reshape([m, d])?
            .into_any()
            .unbind())
    }

    /// Starts the next episode (a fresh run of seed `seed` when given, or when none runs or the
    /// current episode has not ended) and runs to its first decision.
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<StepResult> {
        let fresh = match (&self.run, seed) {
            (_, Some(s)) => Some(s),
            (None, None) => Some(0),
            (Some(r), None) if r.pending.is_some() => Some(0),
            _ => None,
        };
        if let Some(s) = fresh {
            self.run = Some(self.stages(s)?);
        }
        let level = self.level;
        let run = self.running()?;
        loop {
            let start = run
                .source
                .begin_episode()
                .expect("a pipeline's source runs without an episode limit");
            run.host
                .stage
                .episode_message(&start)
                .map_err(policy_error)?;
            run.events = 0;
            run.frames = 0;
            match run.advance(level)? {
                Stop::Decision => break,
                // An episode without a single decision (none in practice) is not one for the
                // caller: the next one starts.
                Stop::End(_) => continue,
            }
        }
        Ok(self.result(py, Stop::Decision, dummy())?)
    }

    /// Answers the pending decision with behavior `action` and runs to the next one or to the
    /// episode's end.
    fn step(&mut self, py: Python<'_>, action: i64) -> PyResult<StepResult> {
        let level = self.level;
        let n = self.task.behaviors().len();
        if action < 0 || action as usize >= n {
            return Err(PyEngramError::Invalid {
                what: "action",
                got: action.to_string(),
                expected: format!(
                    "a behavior index in 0..{n} ({})",
                    self.behaviors().join(", ")
                ),
            }
            .into());
        }
        let run = self.running()?;
        let Some(p) = run.pending.take() else {
            return Err(PyEngramError::Invalid {
                what: "step",
                got: "after the episode ended".into(),
                expected: "reset() first".into(),
            }
            .into());
        };
        run.host.next.store(action as u32, Ordering::Relaxed);
        let answer = run
            .host
            .stage
            .event(&p.event, &p.vector)
            .map_err(policy_error)?;
        // At frame level a frame that is no event is answered too: the same message the stage
        // makes at an event.
        let actions = answer.or_else(|| {
            (level == Level::Frame).then(|| {
                let mut values = [0.0f32; MAX_ACTIONS];
                values[action as usize] = 1.0;
                ActionValues {
                    seq: p.event.seq,
                    stamp_ns: p.event.stamp_ns,
                    episode: p.event.episode,
                    action: action as u32,
                    n_actions: n as u32,
                    _reserved: 0,
                    values,
                }
            })
        });
        let stop = match run.finish_frame(&p.frame, actions.as_ref())? {
            Some(end) => Stop::End(end),
            None => run.advance(level)?,
        };
        Ok(self.result(py, stop, p)?)
    }

    /// Frames and ARAVQ events of the episode so far.
    fn counts(&self) -> (u32, u32) {
        self.run.as_ref().map_or((0, 0), |r| (r.frames, r.events))
    }
}

/// A stand-in for the last frame where a result needs none (a decision carries its own).
fn dummy() -> Pending {
    Pending {
        frame: SourceFrame {
            odometry: Default::default(),
            true_pose: Default::default(),
            header: Default::default(),
            values: [0.0; SENSOR_NAMES.len()],
        },
        event: EventHeader::default(),
        vector: Vec::new(),
        mask: 0,
    }
}
