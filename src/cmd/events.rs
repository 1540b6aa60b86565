//! `engram events`: ARAVQ's view of a session or of a fresh in-process simulator run.

use std::path::PathBuf;

use anyhow::Result;
use engram_pipeline::PipelineConfig;

use crate::{demo, trace};

/// `engram events [SESSION]`.
#[derive(Debug, Clone, clap::Args)]
pub struct EventsArgs {
    /// A recorded session (MCAP); without it the simulator runs in-process.
    pub session: Option<PathBuf>,
    /// Pipeline config: a file or a built-in's name. Default: the config recorded in the
    /// session, or the built-in T-maze (sim-tmaze).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override a config value.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Episodes to run.
    #[arg(long, default_value_t = 12)]
    pub episodes: u32,
    /// Write the Fig. 5-style plot of the first light-on episode here.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Print every event (episode, frame, winner).
    #[arg(long)]
    pub verbose: bool,
}

impl EventsArgs {
    /// Extracts the events and prints them.
    pub fn run(&self) -> Result<u8> {
        let cfg = match (&self.config, &self.session) {
            (None, Some(path)) => PipelineConfig::of_session(path, &self.set)?,
            (config, _) => PipelineConfig::load_or_builtin(
                config.as_deref(),
                engram_pipeline::DEFAULT_CONFIG,
                &self.set,
            )?,
        };
        let s = match &self.session {
            Some(path) => trace::from_recording(path, &cfg)?,
            None => trace::explore(&cfg, self.episodes)?,
        };
        let task = cfg.task_impl()?;
        // The plot's channel labels: the source's sensor names (a session's recorded layout).
        let names = cfg.sensor_names().unwrap_or_else(|| {
            let n = s.frames.first().map_or(0, |f| f.sensors.len());
            (0..n).map(|i| format!("value{i}")).collect()
        });
        events(
            s,
            task.as_ref(),
            &names,
            &cfg.aravq.scale,
            self.plot.clone(),
            self.json,
            self.verbose,
        )?;
        Ok(crate::exit::OK)
    }
}

fn end_name(end: Option<engram_sim::EpisodeEnd>) -> String {
    end.map(|e| format!("{e:?}").to_lowercase())
        .unwrap_or_else(|| "unfinished".into())
}

fn events(
    s: trace::Trace,
    task: &dyn engram_task::Task,
    names: &[String],
    scale: &engram_aravq::InputScale,
    plot: Option<PathBuf>,
    json: bool,
    verbose: bool,
) -> Result<()> {
    let per: Vec<u32> = s.episodes.iter().map(|e| e.events).collect();
    let mean = per.iter().sum::<u32>() as f64 / per.len().max(1) as f64;
    let (min, max) = (
        per.iter().copied().min().unwrap_or(0),
        per.iter().copied().max().unwrap_or(0),
    );
    let models = &s.models;
    if verbose {
        for (t, f) in s.frames.iter().enumerate() {
            if f.is_event {
                println!(
                    "episode {:>3} frame {:>6} winner {:?} behavior {} mask {:03b} sensors {:.2?}",
                    f.episode, t, f.winner, f.behavior, f.feasible, f.sensors
                );
            }
        }
    }
    if let Some(path) = &plot {
        let first = s
            .episodes
            .iter()
            // The cue's first bit set (the T-maze's lamp on), else the first episode.
            .find(|e| e.cue.is_some_and(|c| c & 1 == 1))
            .map(|e| e.episode)
            .unwrap_or(0);
        let frames: Vec<&trace::FrameTrace> =
            s.frames.iter().filter(|f| f.episode == first).collect();
        let raw: Vec<Vec<f32>> = frames.iter().map(|f| f.sensors.clone()).collect();
        let winners: Vec<Option<usize>> = frames.iter().map(|f| f.winner).collect();
        engram_aravq::plot::plot_fig5(
            path,
            &demo::scaled(scale, &raw),
            &winners,
            models,
            &names.iter().map(String::as_str).collect::<Vec<_>>(),
        )?;
    }
    if json {
        let vectors: Vec<Vec<f32>> = models.iter().map(|v| v.to_vec()).collect();
        let eps: Vec<serde_json::Value> = s
            .episodes
            .iter()
            .map(|e| serde_json::json!({"episode": e.episode, "cue": e.cue, "end": end_name(e.end), "frames": e.frames, "events": e.events}))
            .collect();
        println!(
            "{}",
            serde_json::json!({"model_vectors": vectors, "events_per_episode": {"mean": mean, "min": min, "max": max}, "episodes": eps, "rejected": s.rejected})
        );
        return Ok(());
    }
    println!("{} model vectors:", models.len());
    for (i, v) in models.iter().enumerate() {
        println!("  m{i}: {:.2?}", v);
    }
    println!(
        "events per episode over {} episodes: mean {mean:.1}, min {min}, max {max}",
        per.len()
    );
    for e in &s.episodes {
        println!(
            "  episode {:>3}  {:<9}  {:<8}  frames {:>4}  events {}",
            e.episode,
            e.cue.map_or_else(|| "cue ?".into(), |c| task.cue_name(c)),
            end_name(e.end),
            e.frames,
            e.events
        );
    }
    if let Some(p) = plot {
        println!("wrote {}", p.display());
    }
    Ok(())
}
