//! [`Task`]: everything task-specific, behind one interface. The generic layers (bus, recorder,
//! replay, train, the policy host, view) ask a `Task` for sensor roles, behaviors and outcomes
//! and never name sensors, behaviors, lamps or turns themselves.

use crate::{
    BehaviorSet, Controller, ExecutorConfig, FeasibilityFilter, SensorRole, TaskC, TaskError,
};

/// Which measure of the learning curve selects the network (the estimators live in
/// `engram-train`; the task says which one its episodes call for).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimatorKind {
    /// The episode's first switch decides it (one decisive choice per episode: the T-maze).
    FirstSwitch,
    /// The episode's first `n` switches decide it (`n` decisive choices in sequence: the double
    /// T-maze's two junctions).
    Switches(u32),
    /// Weighted importance sampling over the episodes consistent with the network (any number
    /// of decisions per episode).
    Consistency,
}

/// How the exploration policy covers a task's goals: at an episode's j-th switch it prefers one
/// of `choices`, so that over `cue_period × choicesⁿ` episodes (n = `decisions`) every path to a
/// goal meets every cue state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExplorePlan {
    /// The non-default behaviors chosen between at a decision, in the order the balanced
    /// schedule takes them.
    pub choices: Vec<u32>,
    /// Decisions (switches) an episode needs to reach a goal.
    pub decisions: u32,
    /// Episodes after which the cue states repeat (the world's cue schedule), so the balanced
    /// schedule changes path only after each cue state was seen on the same path.
    pub cue_period: u32,
    /// Lamps no schedule fixes (on at random, like the distractor's): the explorer cannot pair
    /// their states with the paths, so [`ExplorePlan::episodes`] grows 4× for each.
    pub random_cues: u32,
}

impl ExplorePlan {
    /// The paths to a goal: `choicesⁿ`, n = `decisions`.
    pub fn paths(&self) -> u32 {
        (self.choices.len().max(1) as u32).pow(self.decisions)
    }

    /// The default number of exploration episodes: 3 for every (scheduled cue state, path)
    /// pair (the paper's 12 in the T-maze), 4× for each random lamp — 12 per pair and random
    /// state on average, so that every combination reaches its goal in the data (with 2× a
    /// pair went missing in 1 of 16 runs: docs/tasks-results.md).
    pub fn episodes(&self) -> u32 {
        3 * self.cue_period.max(1) * self.paths() * 4u32.pow(self.random_cues)
    }
}

/// A task: a world, a robot's sensor roles and a behavior set, and how episodes are judged.
pub trait Task: Send + Sync + std::fmt::Debug {
    /// Its name, as logs and reports write it (`tmaze`).
    fn name(&self) -> &str;
    /// What gets this task back from [`crate::resolve`], as configs, sessions and bundles hold
    /// it: a built-in task's name, or a task file's absolute path.
    fn spec(&self) -> &str {
        self.name()
    }
    /// One line: what the task tests.
    fn summary(&self) -> &str;
    /// The behaviors, by action index.
    fn behaviors(&self) -> &BehaviorSet;
    /// What the channel named `name` is to this task.
    fn sensor_role(&self, name: &str) -> SensorRole {
        SensorRole::by_name(name)
    }
    /// A controller running the behaviors over frames of the layout `sensors` (channel names,
    /// in frame order), tuned by the pipeline's `executor` section.
    fn controller(
        &self,
        sensors: &[String],
        config: &ExecutorConfig,
    ) -> Result<Box<dyn Controller>, TaskError>;
    /// The feasibility filter the controller decides with, for the policy host.
    fn feasibility(
        &self,
        sensors: &[String],
        config: &ExecutorConfig,
    ) -> Result<Box<dyn FeasibilityFilter>, TaskError>;
    /// The estimator that selects the network.
    fn estimator(&self) -> EstimatorKind;
    /// How the exploration policy covers the goals.
    fn explore_plan(&self) -> ExplorePlan;
    /// A cue code (`EpisodeEvent::cue`, the bitmask of cue lamps on) in words, e.g. `lamp on`.
    fn cue_name(&self, cue: u32) -> String {
        format!("cue {cue:#b}")
    }
    /// The goal an episode with cue code `cue` reached, in words, from whether it was the
    /// correct one (`None` when the task cannot tell).
    fn goal_name(&self, _cue: u32, _correct: bool) -> Option<String> {
        None
    }
    /// The built-in world the simulator runs for this task (a name `sim.world` takes).
    fn world(&self) -> &str;
    /// The controller of [`Task::controller`] (same layout, same config) as C99 ([`TaskC`]),
    /// for a policy exported to a microcontroller. Optional: the default, `None`, says this
    /// task's behaviors cannot be exported.
    fn export_c(
        &self,
        _sensors: &[String],
        _config: &ExecutorConfig,
    ) -> Option<Result<TaskC, TaskError>> {
        None
    }
}
