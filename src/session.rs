//! The whole lockstep pipeline in one process, on the pure libraries: simulator → ARAVQ →
//! policy → executor. It computes exactly what the multi-process lockstep pipeline computes
//! (same order of operations per frame), for tools and reports that want traces without a bus.

use anyhow::Result;
use engram_aravq::Aravq;
use engram_executor::Executor;
use engram_policy::Explorer;
use engram_sim::{EpisodeEnd, World, SENSOR_LEN};

use crate::config::PipelineConfig;

/// One frame of a session trace.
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
    /// Lamp on.
    pub light: bool,
    /// How it ended (`None`: the recording stops before its end, or it was aborted).
    pub end: Option<EpisodeEnd>,
    /// Frames.
    pub frames: u32,
    /// Events in it.
    pub events: u32,
    /// Reward at its end.
    pub reward: f32,
}

/// Frames, episodes and the ARAVQ state after a session.
pub struct Session {
    /// Every frame.
    pub frames: Vec<FrameTrace>,
    /// Every episode.
    pub episodes: Vec<EpisodeTrace>,
    /// The extractor at the end (its model vectors).
    pub aravq: Aravq,
}

/// Runs `episodes` episodes of the configured pipeline with the exploration policy.
pub fn explore(config: &PipelineConfig, episodes: u32) -> Result<Session> {
    let explorer = Explorer::new(config.explore.clone(), config.pipeline.seed);
    run(config, episodes, None, &mut |ev| {
        Ok(explorer.values(ev.episode).to_vec())
    })
}

/// What a policy sees at an event in-process.
pub struct EventView<'a> {
    /// Episode.
    pub episode: u32,
    /// True on the first event of an episode (recurrent state resets before it).
    pub first: bool,
    /// Winning model vector index.
    pub winner: usize,
    /// The model vector.
    pub vector: &'a [f32],
    /// Feasibility mask now.
    pub feasible: u32,
}

/// Runs `episodes` episodes with `policy` giving action values at each event; `models` starts
/// ARAVQ from a saved set (frozen when the config says `adapt = false`).
pub fn run(
    config: &PipelineConfig,
    episodes: u32,
    models: Option<engram_aravq::ModelSet>,
    policy: &mut dyn FnMut(&EventView<'_>) -> Result<Vec<f32>>,
) -> Result<Session> {
    let mut world = World::new(config.sim.clone(), config.pipeline.seed);
    let mut aravq = match (models, &config.extractor.models) {
        (Some(m), _) => Aravq::with_models(config.aravq.clone(), m)?,
        (None, Some(p)) => {
            Aravq::with_models(config.aravq.clone(), engram_aravq::ModelSet::load(p)?)?
        }
        (None, None) => Aravq::new(config.aravq.clone(), SENSOR_LEN)?,
    };
    let mut executor = Executor::new(config.executor.clone());
    let mut frames = Vec::new();
    let mut traces = Vec::new();
    let mut buf = [0.0f32; SENSOR_LEN];
    for episode in 0..episodes {
        world.begin_episode(episode);
        if episode > 0 {
            aravq.reset_episode();
        }
        executor.begin_episode();
        let mut events = 0;
        loop {
            world.sense(&mut buf);
            let o = world.odometry();
            executor.observe(&buf[..4], o.x, o.y, o.theta);
            let step = aravq.step(&buf).ok();
            let is_event = step.is_some_and(|s| s.is_event);
            if is_event {
                let winner = step.and_then(|s| s.winner).unwrap_or(0);
                let vector = aravq.models().get(winner).unwrap_or(&[]).to_vec();
                let values = policy(&EventView {
                    episode,
                    first: events == 0,
                    winner,
                    vector: &vector,
                    feasible: executor.feasible(),
                })?;
                events += 1;
                executor.decide(&values);
            }
            let c = executor.command();
            frames.push(FrameTrace {
                episode,
                sensors: buf.to_vec(),
                winner: step.and_then(|s| s.winner),
                is_event,
                behavior: c.behavior.index(),
                feasible: c.feasible,
            });
            if let Some((end, reward)) = world.step(c.left, c.right).end {
                traces.push(EpisodeTrace {
                    episode,
                    light: world.light_on(),
                    end: Some(end),
                    frames: world.frames_in_episode(),
                    events,
                    reward,
                });
                break;
            }
        }
    }
    Ok(Session {
        frames,
        episodes: traces,
        aravq,
    })
}

/// A recorded session seen through ARAVQ: `config`'s parameters, learning online from the
/// recorded sensors exactly as the extractor node does (buffer emptied at each episode start).
pub fn from_recording(path: &std::path::Path, config: &PipelineConfig) -> Result<Session> {
    // One read of the file: the episodes, and what the executor did at each frame (behavior
    // after fallback, feasibility), if recorded.
    let (messages, _, _) = engram_replay::read_messages(path)?;
    let episodes = engram_replay::episodes_from_messages(&messages);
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
    let mut aravq = Aravq::new(config.aravq.clone(), dim)?;
    let mut frames = Vec::new();
    let mut traces = Vec::new();
    for (i, e) in episodes.iter().enumerate() {
        if i > 0 {
            aravq.reset_episode();
        }
        let mut events = 0;
        for f in &e.frames {
            let step = aravq.step(&f.values).ok();
            let is_event = step.is_some_and(|s| s.is_event);
            events += is_event as u32;
            frames.push(FrameTrace {
                episode: e.index,
                sensors: f.values.clone(),
                winner: step.and_then(|s| s.winner),
                is_event,
                behavior: motor.get(&f.seq).map_or(0, |c| c.behavior as usize),
                feasible: motor.get(&f.seq).map_or(0, |c| c.feasible_mask),
            });
        }
        let end = match e.outcome {
            Some(engram_bus::Outcome::Correct) => Some(EpisodeEnd::Correct),
            Some(engram_bus::Outcome::Wrong) => Some(EpisodeEnd::Wrong),
            Some(engram_bus::Outcome::Timeout) => Some(EpisodeEnd::Timeout),
            _ => None,
        };
        traces.push(EpisodeTrace {
            episode: e.index,
            light: e.cue.unwrap_or(false),
            end,
            frames: e.frames.len() as u32,
            events,
            reward: e.reward,
        });
    }
    Ok(Session {
        frames,
        episodes: traces,
        aravq,
    })
}
