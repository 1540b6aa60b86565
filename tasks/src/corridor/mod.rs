//! The corridor robot: the paper's three behaviors (`forward`, `turn-left`, `turn-right`) over
//! four side-looking IR sensors, and the tasks built on them (the T-maze and the memory-task
//! suite). Everything here is task code: the generic layers see it only through [`Task`].

mod behavior;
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
/// their world, how many decisions an episode takes and how the cue reads.
#[derive(Debug, Clone)]
pub struct CorridorTask {
    name: &'static str,
    summary: &'static str,
    world: &'static str,
    behaviors: BehaviorSet,
    estimator: EstimatorKind,
    decisions: u32,
    cue_period: u32,
    /// Names of the cue lamps, bit k of the cue code being lamp k.
    lamps: &'static [&'static str],
}

impl CorridorTask {
    /// The paper's T-maze: a lamp in the stem, on = goal right; one decision at the junction.
    pub fn tmaze() -> Self {
        Self {
            name: "tmaze",
            summary: "the paper's T-maze: a lamp in the stem says which arm holds the goal",
            world: "tmaze",
            behaviors: behavior_set(),
            estimator: EstimatorKind::FirstSwitch,
            decisions: 1,
            cue_period: 2,
            lamps: &["lamp"],
        }
    }
}

impl Task for CorridorTask {
    fn name(&self) -> &str {
        self.name
    }

    fn summary(&self) -> &str {
        self.summary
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
            cue_period: self.cue_period,
        }
    }

    fn cue_name(&self, cue: u32) -> String {
        if self.lamps.len() == 1 {
            return format!(
                "{} {}",
                self.lamps[0],
                if cue & 1 == 1 { "on" } else { "off" }
            );
        }
        self.lamps
            .iter()
            .enumerate()
            .map(|(k, l)| format!("{l} {}", if cue >> k & 1 == 1 { "on" } else { "off" }))
            .collect::<Vec<_>>()
            .join(", ")
    }

    fn goal_name(&self, cue: u32, correct: bool) -> Option<String> {
        // The T-maze: lamp on = goal right.
        if self.name != "tmaze" {
            return None;
        }
        let right = (cue & 1 == 1) == correct;
        Some(if right { "right" } else { "left" }.to_string())
    }

    fn world(&self) -> &str {
        self.world
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(t.cue_name(1), "lamp on");
        assert_eq!(t.cue_name(0), "lamp off");
        assert_eq!(
            t.behaviors().names(),
            ["forward", "turn-left", "turn-right"]
        );
        assert_eq!(t.behaviors().default, 0);
        assert!(t.behaviors().commits(2));
    }
}
