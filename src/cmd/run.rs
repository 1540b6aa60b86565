//! `engram run`: a pipeline, every node its own process.

use std::path::PathBuf;

use anyhow::Result;
use engram_pipeline::PipelineConfig;

use crate::exit;
use crate::launcher;

/// `engram run CONFIG`.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// Pipeline config: a TOML file or a built-in's name (`engram config list`).
    pub config: PathBuf,
    /// Override a config value: `--set sim.maze.corridor_width=0.6`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Episodes to run (overrides pipeline.episodes).
    #[arg(long)]
    pub episodes: Option<u32>,
    /// Print one JSON object with the summary instead of lines.
    #[arg(long)]
    pub json: bool,
    /// Put this policy bundle (`engram train`'s output) in the policy slot: its learner,
    /// checkpoint and frozen model vectors.
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Extra directories to search for learner plugins.
    #[arg(long = "plugin-path")]
    pub plugin_path: Vec<PathBuf>,
    /// Record every topic into this MCAP file (ROS 2 profile).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Serve the running pipeline for Foxglove too (`engram view`): on this port of
    /// 127.0.0.1, 8765 without a value.
    #[arg(long, value_name = "PORT", num_args = 0..=1, default_missing_value = "8765")]
    pub view: Option<u16>,
    /// Exit 0 even when the recording lost messages (realtime: the bus dropped what the
    /// recorder could not take in time). They are counted and reported either way.
    #[arg(long, requires = "record")]
    pub allow_drops: bool,
}

/// A path as a TOML string value.
pub fn toml_path(p: &std::path::Path) -> String {
    let p = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    format!("{:?}", p.display().to_string())
}

impl RunArgs {
    /// Runs the pipeline and prints its summary.
    pub fn run(&self) -> Result<u8> {
        let mut set = self.set.clone();
        if let Some(bundle) = &self.policy {
            set.push("policy.kind=learner".into());
            set.push(format!("learner.bundle={}", toml_path(bundle)));
        }
        if !self.plugin_path.is_empty() {
            let dirs: Vec<String> = self.plugin_path.iter().map(|p| toml_path(p)).collect();
            set.push(format!("learner.plugin_path=[{}]", dirs.join(", ")));
        }
        if let Some(n) = self.episodes {
            set.push(format!("pipeline.episodes={n}"));
        }
        let cfg = PipelineConfig::load(&self.config, &set)?;
        if let Some(bundle) = &self.policy {
            // Its learner is found before any process starts (the policy node says which).
            let search = engram_plugin::search_path(&cfg.learner.plugin_path);
            let b = engram_train::Bundle::load(bundle)?;
            b.check_task(cfg.task_impl()?.as_ref(), bundle)?;
            b.find_learner(&search, bundle)?;
        }
        let summary = launcher::run(
            &cfg,
            &launcher::RunOptions {
                quiet: self.json,
                record: self.record.clone(),
                view: self
                    .view
                    .map(|port| std::net::SocketAddr::from(([127, 0, 0, 1], port))),
            },
        )?;
        if self.json {
            println!("{}", serde_json::to_string(&summary)?);
        } else {
            print_summary(&summary);
        }
        if summary.interrupted {
            eprintln!(
                "engram: interrupted after {} episodes",
                summary.episodes.len()
            );
            return Ok(exit::INTERRUPTED);
        }
        if let Some(r) = summary.recording.as_ref().filter(|r| r.lost > 0) {
            eprintln!(
                "engram: the recording {} lost {} messages ({}){}",
                r.file.display(),
                r.lost,
                r.describe_losses(),
                if self.allow_drops {
                    "; accepted (--allow-drops)"
                } else {
                    "; lockstep records losslessly, or pass --allow-drops to accept losses"
                }
            );
            if !self.allow_drops {
                return Ok(exit::LOST);
            }
        }
        Ok(exit::OK)
    }
}

/// The run's summary as lines.
fn print_summary(s: &launcher::RunSummary) {
    let n = s.episodes.len();
    use engram_bus::Outcome;
    let count = |o: Outcome| s.episodes.iter().filter(|e| e.outcome == o).count();
    println!(
        "{n} episodes: {} correct, {} wrong, {} timeout; {} frames in {:.2} s ({:.0} frames/s)",
        count(Outcome::Correct),
        count(Outcome::Wrong),
        count(Outcome::Timeout),
        s.frames,
        s.seconds,
        s.frames_per_second
    );
    for r in &s.nodes {
        if !r.notes.is_empty() {
            let notes: Vec<String> = r.notes.iter().map(|(k, v)| format!("{k} {v}")).collect();
            println!("  {:<9} {}", r.node, notes.join(", "));
        }
    }
    if s.rejoins > 0 {
        let files: Vec<String> = s
            .recordings
            .iter()
            .map(|f| f.display().to_string())
            .collect();
        println!(
            "the peer was lost and rejoined {} times{}",
            s.rejoins,
            if files.is_empty() {
                String::new()
            } else {
                format!("; recorded in turn to {}", files.join(", "))
            }
        );
    }
    if let Some(r) = &s.recording {
        let recorded: u64 = r.topics.values().map(|t| t.recorded).sum();
        if r.lost == 0 {
            println!(
                "recorded {}: {recorded} messages, every published message",
                r.file.display()
            );
        } else {
            println!(
                "recorded {}: {recorded} messages, LOST {} ({})",
                r.file.display(),
                r.lost,
                r.describe_losses()
            );
        }
    }
}
