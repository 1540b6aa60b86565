//! The lockstep pipeline in one process: the four stages the live nodes run
//! ([`SourceStage`], [`ExtractorStage`], [`PolicyStage`], [`ExecutorStage`]), called in exactly
//! the order of one live lockstep frame, with no bus between them. Same config and seed as a
//! live lockstep run, same session message for message — and the same per-topic counts and
//! digests in the reports, which is how that is tested (`tests/pipeline.rs`).
//!
//! One frame k (ARCHITECTURE.md, "One lockstep frame"):
//! 1. the source senses frame k: `odometry` k, `sensors` k (after an episode's `Start`);
//! 2. ARAVQ answers `sensors` k with `events` k;
//! 3. the policy takes `sensors` k (the feasibility mask at k) and answers `events` k, when it
//!    is an event, with `actions` k;
//! 4. the executor takes `sensors` k, `odometry` k and `actions` k and gives `motor` k;
//! 5. the source steps the world with `motor` k, which may end the episode (`End`).
//!
//! The policy is any [`Policy`], the trait the live policy node hosts: the explorer, or a
//! learner plugin in [`engram_policy::LearnerPolicy`].

use engram_aravq::node::ExtractorStage;
use engram_aravq::{AravqConfig, ModelSet};
use engram_bus::{
    ActionValues, EventHeader, MotorCommand, NodeReport, Odometry, Outcome, SensorHeader,
};
use engram_executor::node::ExecutorStage;
use engram_policy::node::{Policy, PolicyError, PolicyStage};
use engram_sim::node::SourceStage;
use engram_sim::{Pose, SimConfig, SENSOR_NAMES};
use engram_task::{ExecutorConfig, Task};

use crate::TrainError;

/// What an in-process run simulates: the sections of a pipeline config that its stages use.
#[derive(Debug, Clone)]
pub struct InProcessConfig {
    /// The task (`task`): its behaviors, feasibility and cue.
    pub task: std::sync::Arc<dyn Task>,
    /// The simulated world (`[sim]`).
    pub sim: SimConfig,
    /// ARAVQ's parameters (`[aravq]`).
    pub aravq: AravqConfig,
    /// Model vectors ARAVQ starts from (frozen when `aravq.adapt` is false); `None`: none.
    pub models: Option<ModelSet>,
    /// The behaviors and the feasibility filter (`[executor]`).
    pub executor: ExecutorConfig,
    /// The pipeline seed (`pipeline.seed`).
    pub seed: u64,
    /// Episodes to run (0 runs none).
    pub episodes: u32,
}

/// Everything the stages made for one frame, as the live nodes would publish it.
#[derive(Debug, Clone, Copy)]
pub struct FrameRecord<'a> {
    /// The `sensors` header.
    pub sensors: &'a SensorHeader,
    /// The sensor values.
    pub values: &'a [f32],
    /// The `odometry` message.
    pub odometry: &'a Odometry,
    /// The `events` header.
    pub event: &'a EventHeader,
    /// The winning model vector (empty without a winner).
    pub vector: &'a [f32],
    /// The `actions` message, when the frame is an event.
    pub actions: Option<&'a ActionValues>,
    /// The `motor` message.
    pub motor: &'a MotorCommand,
    /// The robot's true pose in the maze when frame k was sensed (no live node publishes it;
    /// `engram eval --plot` draws it).
    pub pose: Pose,
}

/// How one episode went.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeResult {
    /// Episode number.
    pub index: u32,
    /// The episode's cue code (the task's; `u32::MAX` when unknown).
    pub cue: u32,
    /// How it ended.
    pub outcome: Outcome,
    /// The reward at its end.
    pub reward: f32,
    /// Frames in it.
    pub frames: u32,
    /// ARAVQ events in it.
    pub events: u32,
}

/// What an in-process run produced.
#[derive(Debug, Clone)]
pub struct InProcessRun {
    /// Every episode, in order.
    pub episodes: Vec<EpisodeResult>,
    /// ARAVQ's model vectors at the end.
    pub models: ModelSet,
    /// One report per stage, as the live nodes report (`aravq`, `executor`, the policy's name,
    /// `sim`): per-topic counts and digests of every message, and the nodes' notes (without the
    /// realtime-only ones).
    pub reports: Vec<NodeReport>,
}

fn policy_error(e: PolicyError) -> TrainError {
    match e {
        PolicyError::Learner(reason) => TrainError::Policy(engram_plugin::error_message(&reason)),
        other => TrainError::Policy(other.to_string()),
    }
}

/// Runs `config.episodes` episodes of the lockstep pipeline with `policy` in the policy slot,
/// calling `on_frame` with every frame's messages (before the world steps with its `motor`).
pub fn run(
    config: &InProcessConfig,
    policy: &mut dyn Policy,
    on_frame: &mut dyn FnMut(&FrameRecord<'_>),
) -> Result<InProcessRun, TrainError> {
    // The launcher checks these before any node starts; here the runner does.
    config
        .sim
        .validate()
        .map_err(|e| TrainError::Config(e.to_string()))?;
    let layout: Vec<String> = SENSOR_NAMES.iter().map(|n| n.to_string()).collect();
    let task = &config.task;
    let config_error = |e: engram_task::TaskError| TrainError::Config(e.to_string());
    let feasibility = task
        .feasibility(&layout, &config.executor)
        .map_err(config_error)?;
    let controller = task
        .controller(&layout, &config.executor)
        .map_err(config_error)?;
    let mut source = SourceStage::new(&config.sim, config.seed, Some(config.episodes));
    let mut extractor = ExtractorStage::new(&config.aravq, config.models.clone(), layout.len())?;
    let mut policy = PolicyStage::new(policy, feasibility, task.behaviors());
    let mut executor = ExecutorStage::new(controller);
    let mut episodes = Vec::new();
    while let Some(start) = source.begin_episode() {
        policy.episode_message(&start).map_err(policy_error)?;
        let mut events = 0;
        loop {
            let frame = source.sense();
            let pose = source.world().pose();
            let (sensors, values) = (&frame.header, &frame.values[..]);
            let (event, vector) = extractor.step(sensors, values);
            policy.sensors(sensors, values);
            let actions = policy.event(&event, vector).map_err(policy_error)?;
            executor.observe(sensors, values, &frame.odometry);
            let motor = executor.command(actions.as_ref());
            // The live policy reads `motor` k before event k+1, as here.
            policy.motor(&motor);
            events += event.is_event as u32;
            on_frame(&FrameRecord {
                sensors,
                values,
                odometry: &frame.odometry,
                event: &event,
                vector,
                actions: actions.as_ref(),
                motor: &motor,
                pose,
            });
            if let Some(end) = source.step(&motor) {
                policy.episode_message(&end).map_err(policy_error)?;
                episodes.push(EpisodeResult {
                    index: end.episode,
                    cue: end.cue,
                    outcome: end.outcome().unwrap_or(Outcome::None),
                    reward: end.reward,
                    frames: end.frames,
                    events,
                });
                break;
            }
        }
    }
    let (aravq, models) = extractor.finish();
    // In the order the launcher lists the live nodes' reports.
    let reports = vec![aravq, executor.finish(), policy.finish(), source.finish()];
    Ok(InProcessRun {
        episodes,
        models,
        reports,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use engram_policy::{ExploreConfig, ExploreMode, Explorer};

    fn config(episodes: u32) -> InProcessConfig {
        InProcessConfig {
            task: engram_task::builtin("tmaze").unwrap(),
            sim: SimConfig::default(),
            aravq: AravqConfig::default(),
            models: None,
            executor: ExecutorConfig::default(),
            seed: 1,
            episodes,
        }
    }

    fn explorer(mode: ExploreMode) -> Explorer {
        let t = engram_task::builtin("tmaze").unwrap();
        Explorer::new(
            ExploreConfig { mode },
            1,
            t.behaviors().clone(),
            t.explore_plan(),
        )
    }

    #[test]
    fn the_balanced_explorer_reaches_the_goal_of_each_episodes_turn() {
        let run = run(
            &config(8),
            &mut explorer(ExploreMode::Balanced),
            &mut |_| {},
        )
        .unwrap();
        let index: Vec<u32> = run.episodes.iter().map(|e| e.index).collect();
        assert_eq!(index, (0..8).collect::<Vec<_>>());
        for e in &run.episodes {
            // Right, right, left, left, … against the alternating lamp (on = goal right).
            let right = (e.index / 2) % 2 == 0;
            let expected = if right == (e.cue == 1) {
                (Outcome::Correct, 1.0)
            } else {
                (Outcome::Wrong, -0.5)
            };
            assert_eq!((e.outcome, e.reward), expected, "{e:?}");
            assert_eq!(e.cue == 1, e.index % 2 == 0);
            assert!(e.events >= 3, "{e:?}");
        }
        assert!(run.models.len() >= 4, "{} model vectors", run.models.len());
    }

    #[test]
    fn every_frame_gets_one_record_with_its_messages_seq() {
        let mut frames = 0u32;
        let mut actions = 0u64;
        let run = run(&config(3), &mut explorer(ExploreMode::Random), &mut |f| {
            let seq = f.sensors.seq;
            assert_eq!((f.odometry.seq, f.event.seq, f.motor.seq), (seq, seq, seq));
            assert_eq!(f.values.len(), SENSOR_NAMES.len());
            assert_eq!(f.vector.len(), f.event.len as usize);
            assert_eq!(f.actions.is_some(), f.event.is_event == 1);
            assert_eq!(f.motor.decision == 1, f.actions.is_some());
            if let Some(a) = f.actions {
                assert_eq!(a.seq, seq);
                actions += 1;
            }
            frames += 1;
        })
        .unwrap();
        assert_eq!(frames, run.episodes.iter().map(|e| e.frames).sum::<u32>());
        let events: u32 = run.episodes.iter().map(|e| e.events).sum();
        assert_eq!(actions, events as u64);
        let count = |node: &str, topic: &str| {
            let r = run.reports.iter().find(|r| r.node == node).unwrap();
            r.published.iter().find(|t| t.topic == topic).unwrap().count
        };
        assert_eq!(count("sim", "sensors"), frames as u64);
        assert_eq!(count("aravq", "events"), frames as u64);
        assert_eq!(count("executor", "motor"), frames as u64);
        assert_eq!(count("explore", "actions"), actions);
        assert_eq!(count("sim", "episode"), 6);
    }

    #[test]
    fn the_chosen_action_at_each_event_is_feasible_under_that_frames_motor_mask() {
        let mut checked = 0;
        let mut turns = 0;
        run(&config(6), &mut explorer(ExploreMode::Balanced), &mut |f| {
            if let Some(a) = f.actions {
                let mask = f.motor.feasible_mask;
                assert_eq!(
                    a.action,
                    engram_policy::best_feasible(&a.values[..3], mask),
                    "seq {}: chose {} under mask {mask:03b}",
                    a.seq,
                    a.action
                );
                checked += 1;
                turns += (a.action != 0) as u32;
            }
        })
        .unwrap();
        assert!(checked > 6 && turns >= 6, "{checked} events, {turns} turns");
    }

    #[test]
    fn the_same_config_and_seed_give_the_same_session() {
        let go = |seed| {
            let mut c = config(4);
            c.seed = seed;
            let r = run(&c, &mut explorer(ExploreMode::Random), &mut |_| {}).unwrap();
            let digests: Vec<_> = r.reports.into_iter().map(|r| r.published).collect();
            (r.episodes, digests)
        };
        assert_eq!(go(1), go(1));
        assert_ne!(go(1).1, go(2).1);
    }

    #[test]
    fn frozen_model_vectors_stay_as_given() {
        let first = run(
            &config(4),
            &mut explorer(ExploreMode::Balanced),
            &mut |_| {},
        )
        .unwrap();
        let mut c = config(2);
        c.aravq.adapt = false;
        c.models = Some(first.models.clone());
        c.seed = 7;
        let second = run(&c, &mut explorer(ExploreMode::Balanced), &mut |_| {}).unwrap();
        assert_eq!(second.models, first.models);
    }

    #[test]
    fn a_bad_executor_config_is_refused_before_anything_runs() {
        let mut c = config(1);
        c.executor.filter_frames = 0;
        let mut called = false;
        let e = run(&c, &mut explorer(ExploreMode::Balanced), &mut |_| {
            called = true
        })
        .unwrap_err();
        assert!(e.to_string().contains("filter_frames"), "{e}");
        assert!(!called);
    }
}
