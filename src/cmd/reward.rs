//! `engram reward VALUE [--end-episode]`: a person's reward on a real robot.

use std::time::Duration;

use anyhow::{Context, Result};
use engram_bus::Bus;

/// `engram reward`.
#[derive(Debug, Clone, clap::Args)]
pub struct RewardArgs {
    /// The reward, e.g. 1 or -0.5.
    #[arg(allow_hyphen_values = true)]
    pub value: f32,
    /// End the episode with this reward.
    #[arg(long)]
    pub end_episode: bool,
    /// The outcome recorded with --end-episode: correct, wrong, timeout or aborted.
    /// Default: correct for a reward > 0, wrong for < 0, aborted for 0.
    #[arg(long)]
    pub outcome: Option<String>,
    /// Pipeline name.
    #[arg(long, default_value = "tmaze")]
    pub pipeline: String,
    /// Longest wait for a frame of the running pipeline, ms.
    #[arg(long, default_value_t = 5000)]
    pub timeout_ms: u64,
}

impl RewardArgs {
    /// Gives the reward and says at which frame.
    pub fn run(&self) -> Result<u8> {
        let msg = give_reward(
            &self.pipeline,
            self.value,
            self.end_episode.then_some(self.outcome.as_deref()),
            Duration::from_millis(self.timeout_ms),
        )?;
        println!(
            "{} {:+} at frame {} of episode {}",
            if self.end_episode {
                "ended episode with reward"
            } else {
                "reward"
            },
            msg.reward,
            msg.seq,
            msg.episode
        );
        Ok(crate::exit::OK)
    }
}

/// `engram reward`: publishes a person's reward (`Reward`, or `End` when `end` is given, with
/// its outcome name) on `episode` at the newest frame of `pipeline`, and returns it.
pub fn give_reward(
    pipeline: &str,
    value: f32,
    end: Option<Option<&str>>,
    timeout: Duration,
) -> Result<engram_bus::EpisodeEvent> {
    use engram_bus::{topics, EpisodeEvent, EpisodeKind, Outcome, SensorHeader};
    if !value.is_finite() || value.abs() > 1e6 {
        anyhow::bail!("the reward must be a finite number within ±1000000, got {value}");
    }
    let outcome = match end {
        None => Outcome::None,
        Some(None) if value > 0.0 => Outcome::Correct,
        Some(None) if value < 0.0 => Outcome::Wrong,
        Some(None) => Outcome::Aborted,
        Some(Some(name)) => [
            Outcome::Correct,
            Outcome::Wrong,
            Outcome::Timeout,
            Outcome::Aborted,
        ]
        .into_iter()
        .find(|o| o.name() == name)
        .with_context(|| {
            format!("unknown outcome `{name}`; outcomes: correct, wrong, timeout, aborted")
        })?,
    };
    engram_bus::shutdown::install_handler();
    let bus = Bus::open(pipeline, "reward")?;
    let sensors = bus
        .slice_topic::<SensorHeader>(topics::SENSORS)?
        .subscriber()?;
    let episode = bus.topic::<EpisodeEvent>(topics::EPISODE)?.publisher()?;
    // The frame the person sees now: the reward belongs to it and its episode.
    let frame = *sensors
        .recv(Some(timeout))
        .map_err(|e| match e {
            engram_bus::BusError::Timeout { .. } => anyhow::anyhow!(
                "no sensor frame of pipeline `{pipeline}` within {} ms: is it running \
                 (`engram run …`, pipeline.name = \"{pipeline}\")?",
                timeout.as_millis()
            ),
            e => e.into(),
        })?
        .header();
    let msg = EpisodeEvent {
        seq: frame.seq,
        stamp_ns: frame.stamp_ns,
        episode: frame.episode,
        kind: if end.is_some() {
            EpisodeKind::End
        } else {
            EpisodeKind::Reward
        } as u32,
        outcome: outcome as u32,
        cue: u32::MAX,
        reward: value,
        frames: 0,
    };
    if episode.send(&msg)? == 0 {
        anyhow::bail!("nobody listens on `episode` of pipeline `{pipeline}`");
    }
    // Stay until the pipeline has taken it: iceoryx2 hands a sample to a subscriber only once
    // that subscriber has connected to this publisher, which it does on its next receive, so
    // leaving at once can lose it. Evidence: for an end, a frame of the next episode; for a
    // reward, two frames published after the send (the source looked at `episode` between
    // them). At least LINGER, at most LINGER_MAX (the last episode's end stops the source).
    const LINGER: Duration = Duration::from_millis(250);
    const LINGER_MAX: Duration = Duration::from_secs(2);
    let sent = std::time::Instant::now();
    while let Ok(Some(_)) = sensors.try_recv() {} // frames published before the send
    let mut fresh = 0;
    let mut taken = false;
    while sent.elapsed() < LINGER_MAX && !(taken && sent.elapsed() >= LINGER) {
        match sensors.recv(Some(Duration::from_millis(50))) {
            Ok(f) => {
                fresh += 1;
                taken |= if end.is_some() {
                    f.header().episode > msg.episode
                } else {
                    fresh >= 2
                };
            }
            Err(engram_bus::BusError::Timeout { .. }) => {}
            Err(_) => break,
        }
    }
    drop((sensors, episode, bus));
    let _ = engram_bus::runtime::sweep(pipeline, None);
    Ok(msg)
}
