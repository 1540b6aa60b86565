//! The corridor robot: the paper's three behaviors (`forward`, `turn-left`, `turn-right`) over
//! four side-looking IR sensors, and the tasks built on them (the T-maze and the memory-task
//! suite). Everything here is task code: the generic layers see it only through [`Task`].

mod behavior;
mod export_c;
mod feasibility;

pub use behavior::{Behavior, Command, Executor, ExecutorConfig, N_BEHAVIORS};
pub use feasibility::Feasibility;

use crate::{
    BehaviorSet, BehaviorSpec, Controller, EstimatorKind, ExplorePlan, FeasibilityFilter,
    SensorRole, Side, Task, TaskError,
};

/// The frame indices of the left-front, left-rear, right-front and right-rear IR readings in a
/// layout of channel names, found by their roles ([`SensorRole::by_name`]). A layout whose names
/// do not say (e.g. `value0`…) is read as the simulator's: the first four values, in that order.
pub fn ir_channels(sensors: &[String]) -> [usize; 4] {
    let find = |side: Side, rear: bool| {
        sensors.iter().position(|n| {
            SensorRole::by_name(n)
                == SensorRole::Range {
                    side: Some(side),
                    rear,
                }
        })
    };
    match (
        find(Side::Left, false),
        find(Side::Left, true),
        find(Side::Right, false),
        find(Side::Right, true),
    ) {
        (Some(a), Some(b), Some(c), Some(d)) => [a, b, c, d],
        _ => [0, 1, 2, 3],
    }
}

/// The corridor behaviors as a [`BehaviorSet`]: forward is the default, the turns commit (a
/// turn once begun completes its 90°).
pub fn behavior_set() -> BehaviorSet {
    BehaviorSet {
        behaviors: Behavior::ALL
            .iter()
            .map(|b| BehaviorSpec {
                name: b.name().to_string(),
                commits: *b != Behavior::Forward,
            })
            .collect(),
        default: Behavior::Forward.index() as u32,
    }
}

/// A task of the corridor robot in one world: the T-maze and the suite's tasks differ only in
/// their world (its goals, lamps and their names), how many decisions an episode takes and the
/// estimator that suits that.
#[derive(Debug, Clone)]
pub struct CorridorTask {
    name: String,
    /// Its name, or its task file's path ([`Task::spec`]).
    spec: String,
    summary: String,
    /// A built-in world's name or a world file's absolute path (what `sim.world` takes).
    world: String,
    behaviors: BehaviorSet,
    estimator: EstimatorKind,
    decisions: u32,
    /// The world's goal and lamp names, read from its file on first use.
    names: std::sync::Arc<std::sync::OnceLock<WorldNames>>,
}

/// What of a world names a cue and a goal.
#[derive(Debug, Clone, Default)]
struct WorldNames {
    /// Goal names, by index, and the goal each cue code makes correct.
    goals: Vec<String>,
    /// Lamp names, bit k of the cue code being lamp k.
    lamps: Vec<String>,
    /// The world, for [`engram_world::World::goal_of_cue`].
    world: Option<engram_world::World>,
}

/// The suite's tasks: (name, world, decisions per episode, one line).
const SUITE: &[(&str, &str, u32, &str)] = &[
    (
        "tmaze",
        "tmaze",
        1,
        "the paper's T-maze: a lamp in the stem says which arm holds the goal",
    ),
    (
        "double-tmaze",
        "double-tmaze",
        2,
        "two lamps, two junctions, four goals: keep 2 bits over two decisions",
    ),
    (
        "distractor",
        "distractor",
        1,
        "the T-maze with a second, random lamp after the cue: learn which one matters",
    ),
    (
        "long-corridor",
        "long-corridor",
        1,
        "the cue, then a 37 m corridor of landmarks: memory over more than 20 events",
    ),
];

/// The names of the suite's tasks.
pub const SUITE_TASKS: &[&str] = &["tmaze", "double-tmaze", "distractor", "long-corridor"];

impl CorridorTask {
    /// The paper's T-maze: a lamp in the stem, on = goal right; one decision at the junction.
    pub fn tmaze() -> Self {
        Self::suite("tmaze").expect("the T-maze is in the suite")
    }

    /// The same task as `spec` gives it back ([`Task::spec`]: a task file's path).
    pub fn with_spec(mut self, spec: &str) -> Self {
        self.spec = spec.to_string();
        self
    }

    /// The suite's task `name` ([`SUITE_TASKS`]).
    pub fn suite(name: &str) -> Option<Self> {
        let &(name, world, decisions, summary) = SUITE.iter().find(|t| t.0 == name)?;
        Some(Self::new(name, summary, world, decisions))
    }

    /// A task of the corridor robot named `name` in `world` (a built-in world's name or a world
    /// file's path) whose episodes take `decisions` switches to reach a goal: what a task file
    /// ([`crate::load_file`]) describes.
    pub fn new(name: &str, summary: &str, world: &str, decisions: u32) -> Self {
        let decisions = decisions.max(1);
        Self {
            name: name.to_string(),
            spec: name.to_string(),
            summary: summary.to_string(),
            world: world.to_string(),
            behaviors: behavior_set(),
            // The episode's decisions decide it: its first switch, or its first n.
            estimator: if decisions == 1 {
                EstimatorKind::FirstSwitch
            } else {
                EstimatorKind::Switches(decisions)
            },
            decisions,
            names: Default::default(),
        }
    }

    fn names(&self) -> &WorldNames {
        self.names.get_or_init(|| {
            let radius = 0.1;
            match engram_world::load(&self.world, &Default::default(), radius) {
                Ok(w) => WorldNames {
                    goals: w.goals.iter().map(|g| g.name.clone()).collect(),
                    lamps: w.lamps.iter().map(|l| l.name.clone()).collect(),
                    world: Some(w),
                },
                Err(_) => WorldNames::default(),
            }
        })
    }
}

impl Task for CorridorTask {
    fn name(&self) -> &str {
        &self.name
    }

    fn spec(&self) -> &str {
        &self.spec
    }

    fn summary(&self) -> &str {
        &self.summary
    }

    fn behaviors(&self) -> &BehaviorSet {
        &self.behaviors
    }

    fn controller(
        &self,
        sensors: &[String],
        config: &ExecutorConfig,
    ) -> Result<Box<dyn Controller>, TaskError> {
        config.validate()?;
        Ok(Box::new(Executor::with_channels(
            config.clone(),
            ir_channels(sensors),
        )))
    }

    fn feasibility(
        &self,
        sensors: &[String],
        config: &ExecutorConfig,
    ) -> Result<Box<dyn FeasibilityFilter>, TaskError> {
        config.validate()?;
        Ok(Box::new(Feasibility::with_channels(
            config,
            ir_channels(sensors),
        )))
    }

    fn estimator(&self) -> EstimatorKind {
        self.estimator
    }

    fn explore_plan(&self) -> ExplorePlan {
        ExplorePlan {
            // Right first: the balanced explorer's first episodes turn right.
            choices: vec![
                Behavior::TurnRight.index() as u32,
                Behavior::TurnLeft.index() as u32,
            ],
            decisions: self.decisions,
            // The goal schedule alternates over the goals: every path meets each goal's cue.
            cue_period: self.names().goals.len().max(1) as u32,
            random_cues: self.names().world.as_ref().map_or(0, |w| {
                w.lamps
                    .iter()
                    .filter(|l| l.rule == engram_world::LampRule::Random)
                    .count() as u32
            }),
        }
    }

    fn cue_name(&self, cue: u32) -> String {
        let lamps = &self.names().lamps;
        if lamps.len() == 1 {
            return format!("{} {}", lamps[0], if cue & 1 == 1 { "on" } else { "off" });
        }
        lamps
            .iter()
            .enumerate()
            .map(|(k, l)| format!("{l} {}", if cue >> k & 1 == 1 { "on" } else { "off" }))
            .collect::<Vec<_>>()
            .join(", ")
    }

    fn goal_name(&self, cue: u32, correct: bool) -> Option<String> {
        let names = self.names();
        let goal = names.world.as_ref()?.goal_of_cue(cue)?;
        match (correct, names.goals.len()) {
            (true, _) => names.goals.get(goal).cloned(),
            // A wrong end of two goals is the other one; of more, the host cannot tell which.
            (false, 2) => names.goals.get(1 - goal.min(1)).cloned(),
            (false, _) => None,
        }
    }

    fn world(&self) -> &str {
        &self.world
    }

    fn export_c(
        &self,
        sensors: &[String],
        config: &ExecutorConfig,
    ) -> Option<Result<crate::TaskC, TaskError>> {
        Some(
            config
                .validate()
                .map(|()| export_c::export(config, ir_channels(sensors))),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_suite_task_names_its_goals_and_covers_them() {
        for name in SUITE_TASKS {
            let t = CorridorTask::suite(name).unwrap();
            let plan = t.explore_plan();
            assert!(plan.cue_period >= 2, "{name}: {plan:?}");
            assert!(t.goal_name(0, true).is_some(), "{name}");
        }
        let d = CorridorTask::suite("double-tmaze").unwrap();
        assert_eq!(d.explore_plan().decisions, 2);
        assert_eq!(d.explore_plan().cue_period, 4);
        assert_eq!(d.estimator(), EstimatorKind::Switches(2));
        assert_eq!(d.goal_name(3, true).as_deref(), Some("right-right"));
    }

    fn names(n: &[&str]) -> Vec<String> {
        n.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn the_ir_channels_are_found_by_name_wherever_they_are() {
        let layout = names(&[
            "light",
            "ir_right_rear",
            "ir_left_front",
            "ir_right_front",
            "ir_left_rear",
        ]);
        assert_eq!(ir_channels(&layout), [2, 4, 3, 1]);
        assert_eq!(
            ir_channels(&names(&["a", "b", "c", "d", "e"])),
            [0, 1, 2, 3]
        );
    }

    #[test]
    fn a_controller_steers_with_the_channels_its_layout_names() {
        let task = CorridorTask::tmaze();
        let layout = names(&[
            "light",
            "ir_left_front",
            "ir_left_rear",
            "ir_right_front",
            "ir_right_rear",
        ]);
        let mut c = task
            .controller(&layout, &ExecutorConfig::default())
            .unwrap();
        // Light first, then walls on both sides: only forward is feasible.
        c.observe(&[0.9, 0.5, 0.5, 0.5, 0.5], Default::default());
        assert_eq!(c.feasible(), 0b001);
        // Left open: read from channels 1 and 2, not 0 and 1.
        for _ in 0..3 {
            c.observe(&[0.9, 0.0, 0.0, 0.5, 0.5], Default::default());
        }
        assert_eq!(c.feasible(), 0b011);
        assert_eq!(c.decide(&[0.0, 1.0, 0.0]), 1);
    }

    #[test]
    fn the_tmaze_names_its_cue_and_its_behaviors() {
        let t = CorridorTask::tmaze();
        assert_eq!(t.cue_name(1), "cue on");
        assert_eq!(t.cue_name(0), "cue off");
        assert_eq!(t.goal_name(1, true).as_deref(), Some("right"));
        assert_eq!(t.goal_name(1, false).as_deref(), Some("left"));
        assert_eq!(t.goal_name(0, true).as_deref(), Some("left"));
        assert_eq!(t.explore_plan().cue_period, 2);
        assert_eq!(
            t.behaviors().names(),
            ["forward", "turn-left", "turn-right"]
        );
        assert_eq!(t.behaviors().default, 0);
        assert!(t.behaviors().commits(2));
    }
}
