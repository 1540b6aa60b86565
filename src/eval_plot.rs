//! `engram eval --plot F.png`: collects the path of every evaluated episode and draws them on
//! the maze (engram-train's [`maze_plot`]). In-process the path is the true pose the
//! simulator stage holds; live it is read back from a recording of the evaluation run (lossless
//! in lockstep): the `true_pose` topic a simulator publishes, or for a session without it the
//! `odometry` topic placed at the nominal start pose.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use engram_bus::schema::{Channel, Message};
use engram_sim::SimConfig;
use engram_train::in_process::FrameRecord;
use engram_train::maze_plot::{self, EpisodePath, PathSource};
use engram_train::EpisodeOutcome;

/// The true pose of every frame of an in-process run, by episode.
#[derive(Debug, Default)]
pub struct PoseCollector {
    points: BTreeMap<u32, Vec<(f64, f64)>>,
}

impl PoseCollector {
    /// Takes one frame's pose.
    pub fn frame(&mut self, frame: &FrameRecord<'_>) {
        self.points
            .entry(frame.sensors.episode)
            .or_default()
            .push((frame.pose.x, frame.pose.y));
    }

    /// The paths of the episodes in `outcomes` (those without frames get none).
    pub fn paths(self, outcomes: &[EpisodeOutcome]) -> Vec<EpisodePath> {
        pair(self.points, outcomes)
    }
}

fn pair(
    mut points: BTreeMap<u32, Vec<(f64, f64)>>,
    outcomes: &[EpisodeOutcome],
) -> Vec<EpisodePath> {
    outcomes
        .iter()
        .filter_map(|o| {
            points.remove(&o.episode).map(|points| EpisodePath {
                episode: o.episode,
                outcome: o.outcome,
                points,
            })
        })
        .collect()
}

/// The paths of the episodes in `outcomes` from the session `recording`: its `true_pose` when
/// it has one (a simulated run), else its odometry placed at the nominal start pose of `sim`.
pub fn recorded_paths(
    recording: &Path,
    sim: &SimConfig,
    outcomes: &[EpisodeOutcome],
) -> Result<(Vec<EpisodePath>, PathSource)> {
    let mut reader = engram_replay::SessionReader::open(recording)?;
    let mut odometry: BTreeMap<u32, Vec<(f64, f64)>> = BTreeMap::new();
    let mut true_pose: BTreeMap<u32, Vec<(f64, f64)>> = BTreeMap::new();
    for item in reader.by_ref() {
        if let engram_replay::Item::Message(m) = item? {
            let Some(ch @ (Channel::Odometry | Channel::TruePose)) = m.channel.engram else {
                continue;
            };
            match Message::decode(ch, &m.data)
                .with_context(|| format!("a {ch} message of {}", recording.display()))?
            {
                Message::Odometry(o) => odometry.entry(o.episode).or_default().push((o.x, o.y)),
                Message::TruePose(p) => true_pose.entry(p.episode).or_default().push((p.x, p.y)),
                _ => {}
            }
        }
    }
    if !true_pose.is_empty() {
        return Ok((pair(true_pose, outcomes), PathSource::TruePose));
    }
    let start = maze_plot::nominal_start(sim);
    let paths = pair(odometry, outcomes)
        .into_iter()
        .map(|p| EpisodePath::from_odometry(p.episode, p.outcome, start, p.points))
        .collect();
    Ok((paths, PathSource::Odometry))
}

/// Draws `paths` on the maze of `sim` into `file`.
pub fn draw(file: &Path, sim: &SimConfig, paths: &[EpisodePath], source: PathSource) -> Result<()> {
    maze_plot::plot_paths(file, sim, paths, source)?;
    Ok(())
}
