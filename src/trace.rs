//! A run as `engram events` sees it — a [`Trace`]: frames, episodes and ARAVQ's model vectors,
//! either of a fresh in-process run ([`explore`], [`run`]: `engram_train::in_process`, the live
//! lockstep pipeline's own stages in one process, so the trace is the one `engram run` would
//! give) or of a recording, an MCAP session file ([`from_recording`]).

use anyhow::Result;
use engram_aravq::node::ExtractorStage;
use engram_aravq::ModelSet;
use engram_bus::Outcome;
use engram_policy::node::Policy;
use engram_policy::Explorer;
use engram_sim::EpisodeEnd;
use engram_train::in_process::{self, InProcessConfig};

use engram_pipeline::PipelineConfig;

/// One frame of a trace.
#[derive(Debug, Clone)]
pub struct FrameTrace {
    /// Episode.
    pub episode: u32,
    /// Raw sensor values.
    pub sensors: Vec<f32>,
    /// ARAVQ's winner after this frame.
    pub winner: Option<usize>,
    /// Whether this frame was an event.
    pub is_event: bool,
    /// Behavior running (action index).
    pub behavior: usize,
    /// Feasibility mask.
    pub feasible: u32,
}

/// One episode's outcome.
#[derive(Debug, Clone)]
pub struct EpisodeTrace {
    /// Episode number.
    pub episode: u32,
    /// The episode's cue code (the task's), when known.
    pub cue: Option<u32>,
    /// How it ended (`None`: the recording stops before its end, or it was aborted).
    pub end: Option<EpisodeEnd>,
    /// Frames.
    pub frames: u32,
    /// Events in it.
    pub events: u32,
}

/// Frames, episodes and ARAVQ's model vectors of a run.
pub struct Trace {
    /// Every frame.
    pub frames: Vec<FrameTrace>,
    /// Every episode.
    pub episodes: Vec<EpisodeTrace>,
    /// ARAVQ's model vectors at the end.
    pub models: ModelSet,
    /// Frames ARAVQ rejected (NaN, infinity, wrong length).
    pub rejected: u64,
}

fn end_of(outcome: Option<Outcome>) -> Option<EpisodeEnd> {
    match outcome {
        Some(Outcome::Correct) => Some(EpisodeEnd::Correct),
        Some(Outcome::Wrong) => Some(EpisodeEnd::Wrong),
        Some(Outcome::Timeout) => Some(EpisodeEnd::Timeout),
        _ => None,
    }
}

/// Runs `episodes` episodes of the configured pipeline with the exploration policy.
pub fn explore(config: &PipelineConfig, episodes: u32) -> Result<Trace> {
    let task = config.task_impl()?;
    let mut explorer = Explorer::new(
        config.explore.clone(),
        config.pipeline.seed,
        task.behaviors().clone(),
        task.explore_plan(),
    );
    simulate(config, episodes, None, &mut explorer)
}

/// The in-process lockstep pipeline of `config` with `policy`; `models` (or the config's
/// `extractor.models` file) starts ARAVQ.
fn simulate(
    config: &PipelineConfig,
    episodes: u32,
    models: Option<ModelSet>,
    policy: &mut dyn Policy,
) -> Result<Trace> {
    let models = match (models, &config.extractor.models) {
        (Some(m), _) => Some(m),
        (None, Some(p)) => Some(ModelSet::load(p)?),
        (None, None) => None,
    };
    let setup = InProcessConfig {
        task: config.task_impl()?,
        sim: config.sim.clone(),
        aravq: config.aravq.clone(),
        models,
        executor: config.executor.clone(),
        seed: config.pipeline.seed,
        episodes,
    };
    let mut frames = Vec::new();
    let run = in_process::run(&setup, policy, &mut |f| {
        frames.push(FrameTrace {
            episode: f.sensors.episode,
            sensors: f.values.to_vec(),
            winner: usize::try_from(f.event.winner).ok(),
            is_event: f.event.is_event != 0,
            behavior: f.motor.behavior as usize,
            feasible: f.motor.feasible_mask,
        })
    })?;
    let rejected = run
        .reports
        .iter()
        .find(|r| r.node == "aravq")
        .map_or(0, |r| r.rejected);
    let episodes = run
        .episodes
        .iter()
        .map(|e| EpisodeTrace {
            episode: e.index,
            cue: (e.cue != u32::MAX).then_some(e.cue),
            end: end_of(Some(e.outcome)),
            frames: e.frames,
            events: e.events,
        })
        .collect();
    Ok(Trace {
        frames,
        episodes,
        models: run.models,
        rejected,
    })
}

/// A recorded session seen through ARAVQ: `config`'s parameters, learning online from the
/// recorded sensors exactly as the extractor node does (buffer emptied at each episode start).
pub fn from_recording(path: &std::path::Path, config: &PipelineConfig) -> Result<Trace> {
    // One read of the file: the episodes, and what the executor did at each frame (behavior
    // after fallback, feasibility), if recorded.
    let data = engram_replay::read_session(path)?;
    let task = data.task()?;
    let messages = data.messages;
    let episodes = engram_replay::episodes_from_messages(&messages, task.behaviors());
    let motor: std::collections::HashMap<u64, engram_bus::MotorCommand> = messages
        .iter()
        .filter_map(|m| match m {
            engram_bus::schema::Message::Motor(c) => Some((c.seq, *c)),
            _ => None,
        })
        .collect();
    let dim = episodes
        .iter()
        .flat_map(|e| e.frames.first())
        .map(|f| f.values.len())
        .next()
        .ok_or_else(|| anyhow::anyhow!("{}: no sensor frames", path.display()))?;
    // The extractor node's own stage, so the events are the ones the node would find.
    let mut stage = ExtractorStage::new(&config.aravq, None, dim)?;
    let mut frames = Vec::new();
    let mut traces = Vec::new();
    for e in &episodes {
        stage.begin_episode();
        let mut events = 0;
        for f in &e.frames {
            let (winner, is_event) = stage.classify(&f.values);
            events += is_event as u32;
            frames.push(FrameTrace {
                episode: e.index,
                sensors: f.values.clone(),
                winner,
                is_event,
                behavior: motor.get(&f.seq).map_or(0, |c| c.behavior as usize),
                feasible: motor.get(&f.seq).map_or(0, |c| c.feasible_mask),
            });
        }
        traces.push(EpisodeTrace {
            episode: e.index,
            cue: e.cue,
            end: end_of(e.outcome),
            frames: e.frames.len() as u32,
            events,
        });
    }
    let rejected = stage.aravq().rejected();
    let (_, models) = stage.finish();
    Ok(Trace {
        frames,
        episodes: traces,
        rejected,
        models,
    })
}
