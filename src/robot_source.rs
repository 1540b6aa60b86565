//! `source.kind = "serial"` / `"tcp"`: a robot as the pipeline's source, a thin adapter over
//! `engram_serial`. Before the pipeline starts, `engram run` asks the robot for its hello
//! ([`with_robot_layout`]): the announced layout goes into the config every node reads (so
//! ARAVQ, the learner and the recording take the robot's sensor length and ranges), then the
//! source node connects for the run.

use std::time::Duration;

use anyhow::{Context, Result};
use engram_bus::{Bus, NodeReport};
use engram_serial::{Endpoint, Hello, Robot, RobotOptions};

use crate::config::{PipelineConfig, SourceKind, SourceSection};

/// Where `[source]` says the robot is.
pub fn endpoint(section: &SourceSection) -> Endpoint {
    match section.kind {
        SourceKind::Tcp => Endpoint::Tcp {
            address: section.address.clone(),
        },
        _ => Endpoint::Serial {
            port: section.port.clone(),
            baud: section.baud,
        },
    }
}

/// The link timing of `[source]`.
pub fn robot_options(section: &SourceSection) -> RobotOptions {
    RobotOptions {
        hello_timeout: Duration::from_millis(section.hello_timeout_ms),
        backoff_min: Duration::from_millis(100),
        backoff_max: Duration::from_millis(section.reconnect_max_ms),
        silence_timeout: Duration::from_millis(section.silence_timeout_ms),
    }
}

/// `config` with the robot's announced layout: `source.layout` from its hello; ARAVQ's input
/// scaling from the announced ranges (unless `aravq.scale` is declared), with `aravq.weights`
/// by the announced names on top; the executor's frame
/// period from the announced rate. Checked again with the robot's sensor length.
pub fn with_robot_layout(config: &PipelineConfig) -> Result<PipelineConfig> {
    let section = &config.source;
    let at = endpoint(section);
    let hello = Robot::probe(&at, &robot_options(section))
        .with_context(|| format!("asking the robot on {at} for its sensor layout"))?;
    Ok(apply_layout(config, hello)?)
}

/// [`with_robot_layout`] without asking: `hello` is the robot's announcement.
pub fn apply_layout(
    config: &PipelineConfig,
    hello: Hello,
) -> Result<PipelineConfig, crate::config::ConfigError> {
    let mut c = config.clone();
    if c.aravq.scale.is_identity() {
        c.aravq.scale.min = hello.sensors.iter().map(|s| s.min).collect();
        c.aravq.scale.max = hello.sensors.iter().map(|s| s.max).collect();
    }
    c.executor.frame_period = 1.0 / hello.rate_hz as f64;
    c.source.layout = Some(hello);
    let names = c.sensor_names().expect("the layout is set");
    let origin = format!("the robot's hello on {}", endpoint(&c.source));
    c.resolve_layout(&names, &origin)?;
    Ok(c)
}

/// Runs the robot source node until its episodes are done (or shutdown).
pub fn run(
    bus: &Bus,
    config: &PipelineConfig,
    wait_for: &[(String, usize)],
    peer_timeout: Duration,
) -> Result<NodeReport> {
    let s = &config.source;
    let options = engram_serial::node::SourceOptions {
        endpoint: endpoint(s),
        robot: robot_options(s),
        layout: s.layout.clone(),
        episodes: (config.pipeline.episodes > 0).then_some(config.pipeline.episodes),
        wait_for: wait_for.to_vec(),
        peer_timeout,
        motor_wait: Duration::from_millis(s.motor_wait_ms),
    };
    Ok(engram_serial::node::run(bus, &options)?)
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

/// The emulator's options from `engram robot-emulator`'s flags, checked.
pub fn emulator_options(
    config: &PipelineConfig,
    ir_sensors: usize,
    watchdog_ms: u64,
    speed: f64,
    faults_every: Option<u32>,
) -> Result<engram_serial::emulator::EmulatorOptions> {
    use engram_serial::emulator::{EmulatorOptions, IrLayout};
    if !(1..=60_000).contains(&watchdog_ms) {
        anyhow::bail!("--watchdog-ms must be 1..=60000, got {watchdog_ms}");
    }
    if faults_every == Some(0) {
        anyhow::bail!("--faults-every must be ≥ 1 frame");
    }
    Ok(EmulatorOptions {
        watchdog: Duration::from_millis(watchdog_ms),
        layout: IrLayout::with_ir_sensors(ir_sensors)?,
        seed: config.pipeline.seed,
        speed,
        lockstep: false,
        faults_every,
    })
}

/// `engram robot-emulator`: serves `config`'s world at `at` until Ctrl-C; prints goal lines
/// and, at the end, the report as one JSON line (`report {…}`).
pub fn emulate(
    config: &PipelineConfig,
    at: &engram_serial::emulator::Serve,
    options: engram_serial::emulator::EmulatorOptions,
) -> Result<()> {
    engram_bus::shutdown::install_handler();
    let mut out = std::io::stdout();
    let report = engram_serial::emulator::serve(
        config.sim.clone(),
        at,
        options,
        &mut out,
        &engram_bus::shutdown::requested,
    )?;
    println!("report {}", serde_json::to_string(&report)?);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hello(n: usize, lo: f32, hi: f32) -> Hello {
        Hello {
            rate_hz: 10.0,
            sensors: (0..n)
                .map(|i| engram_serial::SensorSpec {
                    name: format!("ir{i}"),
                    min: lo,
                    max: hi,
                })
                .collect(),
        }
    }

    fn serial() -> PipelineConfig {
        PipelineConfig::parse(
            "t",
            "[pipeline]\nclock = \"realtime\"\n[source]\nkind = \"serial\"\nport = \"/dev/x\"\n",
            &[],
        )
        .unwrap()
    }

    #[test]
    fn the_announced_layout_sets_the_length_the_scaling_and_the_frame_period() {
        let c = serial();
        assert_eq!(
            c.sensor_len(),
            None,
            "unknown until the robot announced itself"
        );
        let c = apply_layout(&c, hello(9, 0.0, 4095.0)).unwrap();
        assert_eq!(c.sensor_len(), Some(9));
        assert_eq!(c.aravq.scale.max, vec![4095.0; 9]);
        assert_eq!(c.executor.frame_period, 0.1);
        // What every node reads back.
        let text = toml::to_string(&c).unwrap();
        let back = PipelineConfig::parse("resolved", &text, &[]).unwrap();
        assert_eq!(back.source.layout, c.source.layout);
        assert_eq!(back.sensor_len(), Some(9));
    }

    #[test]
    fn a_declared_scale_of_another_length_is_refused_naming_the_robot() {
        let c = PipelineConfig::parse(
            "t",
            "[pipeline]\nclock = \"realtime\"\n[source]\nkind = \"serial\"\n\
             [aravq.scale]\nmin = [0, 0, 0, 0, 0]\nmax = [1, 1, 1, 1, 1]\n",
            &[],
        )
        .unwrap();
        let e = apply_layout(&c, hello(9, 0.0, 1.0)).unwrap_err();
        assert!(e.origin.contains("hello"), "{e}");
        assert!(e.key.starts_with("aravq.scale"), "{e}");
    }

    #[test]
    fn a_robot_needs_the_realtime_clock() {
        let e = PipelineConfig::parse("t", "[source]\nkind = \"tcp\"\n", &[]).unwrap_err();
        assert_eq!(e.key, "pipeline.clock", "{e}");
        let e = PipelineConfig::parse(
            "t",
            "[pipeline]\nclock = \"realtime\"\n[source]\nkind = \"tcp\"\naddress = \"nocolon\"\n",
            &[],
        )
        .unwrap_err();
        assert_eq!(e.key, "source.address", "{e}");
    }
}
