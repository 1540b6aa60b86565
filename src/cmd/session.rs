//! The session files: `record`, `replay`, `inspect`, `recover` (engram-recorder, engram-replay).

use std::path::PathBuf;

use anyhow::Result;

use crate::exit;

/// `engram record OUTPUT`.
#[derive(Debug, Clone, clap::Args)]
pub struct RecordArgs {
    /// Output file.
    pub output: PathBuf,
    /// Pipeline name.
    #[arg(long, default_value = "tmaze")]
    pub pipeline: String,
    /// Stop after this many episodes ended.
    #[arg(long)]
    pub episodes: Option<u32>,
}

impl RecordArgs {
    /// Records until Ctrl-C or the episodes; exit 4 when the bus lost messages.
    pub fn run(&self) -> Result<u8> {
        engram_bus::shutdown::install_handler();
        let mut options =
            engram_recorder::RecorderOptions::new(self.pipeline.clone(), self.output.clone());
        options.stop_after_episodes = self.episodes;
        let s = engram_recorder::run_recorder(options)?;
        println!(
            "{}: {} messages in {} chunks, {} lost",
            s.path.display(),
            s.total_messages(),
            s.chunks,
            s.lost(),
        );
        if s.lost() > 0 {
            let per: Vec<String> = s
                .topics
                .iter()
                .filter(|(_, t)| t.lost > 0)
                .map(|(n, t)| format!("{n} {}", t.lost))
                .collect();
            eprintln!(
                "engram: the bus dropped {} messages before the recorder took them ({})",
                s.lost(),
                per.join(", ")
            );
            return Ok(exit::LOST);
        }
        Ok(exit::OK)
    }
}

/// `engram replay FILE`.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// Session file.
    pub file: PathBuf,
    /// Pipeline to publish on.
    #[arg(long, default_value = "tmaze")]
    pub pipeline: String,
    /// Speed factor over the original timing.
    #[arg(long, default_value_t = 1.0, conflicts_with = "max")]
    pub rate: f64,
    /// As fast as possible.
    #[arg(long)]
    pub max: bool,
    /// Start again at the end.
    #[arg(long = "loop")]
    pub looping: bool,
    /// Only these topics.
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
}

impl ReplayArgs {
    /// Republishes the session; exit 3 when it is damaged (its whole part was replayed).
    pub fn run(&self) -> Result<u8> {
        engram_bus::shutdown::install_handler();
        let mut options =
            engram_replay::ReplayOptions::new(self.file.clone(), self.pipeline.clone());
        options.speed = if self.max {
            engram_replay::Speed::Max
        } else {
            engram_replay::Speed::Rate(self.rate)
        };
        options.looping = self.looping;
        for t in &self.topics {
            options.channels.push(super::bus::channel(t)?);
        }
        let s = engram_replay::run_replay(options)?;
        println!("{}", serde_json::to_string(&s)?);
        if let Some(d) = &s.damage {
            eprintln!(
                "engram: {} is damaged; its whole part was replayed: {d}",
                self.file.display()
            );
            return Ok(exit::DAMAGED);
        }
        Ok(if s.interrupted {
            exit::INTERRUPTED
        } else {
            exit::OK
        })
    }
}

/// `engram inspect FILE`.
#[derive(Debug, Clone, clap::Args)]
pub struct InspectArgs {
    /// Session file.
    pub file: PathBuf,
    /// One JSON object.
    #[arg(long)]
    pub json: bool,
}

impl InspectArgs {
    /// Describes the session; exit 3 when damaged, 4 when its recorder counted losses.
    pub fn run(&self) -> Result<u8> {
        let i = engram_replay::inspect(&self.file)?;
        if self.json {
            println!("{}", i.to_json());
        } else {
            print!("{}", i.to_text());
        }
        Ok(if i.damage.is_some() {
            exit::DAMAGED
        } else if i.lost.values().any(|&n| n > 0) {
            exit::LOST
        } else {
            exit::OK
        })
    }
}

/// `engram recover INPUT OUTPUT`.
#[derive(Debug, Clone, clap::Args)]
pub struct RecoverArgs {
    /// Damaged session.
    pub input: PathBuf,
    /// Repaired copy.
    pub output: PathBuf,
}

impl RecoverArgs {
    /// Copies every whole chunk; exit 3 when the input was damaged.
    pub fn run(&self) -> Result<u8> {
        let s = engram_replay::recover(&self.input, &self.output)?;
        print!("{}", s.to_text(&self.input, &self.output));
        Ok(if s.is_damaged() {
            exit::DAMAGED
        } else {
            exit::OK
        })
    }
}
