//! Resolving a config before the pipeline starts: the sensor layout a robot announces or a
//! session was recorded with goes into the config every node reads (its length, ARAVQ's
//! scaling and weights by name, the executor's frame period), and the options of the nodes that
//! follow from the whole config (the recorder's metadata, the scene).

use std::path::Path;
use std::time::Duration;

use engram_serial::{Endpoint, Hello, Robot, RobotOptions};

use crate::{ConfigError, PipelineConfig, PipelineError, SourceKind, SourceSection};

/// `config` with the sensor layout `replay.file` was recorded with, when it was recorded on
/// a robot (its config holds `source.layout`): the length and, unless `aravq.scale` is set,
/// ARAVQ's scaling from the robot's announced ranges. A simulated session gets `aravq.weights`
/// by the simulator's sensor names.
pub fn with_session_layout(config: &PipelineConfig) -> Result<PipelineConfig, PipelineError> {
    let Some(file) = &config.replay.file else {
        return Ok(config.clone());
    };
    let recorded = PipelineConfig::of_session(file, &[])?;
    let mut c = config.clone();
    let Some(layout) = recorded.source.layout else {
        // A simulated session: the simulator's sensors.
        let names = engram_sim::SENSOR_NAMES.map(String::from).to_vec();
        c.resolve_layout(&names, "(replay config)")?;
        return Ok(c);
    };
    if c.aravq.scale.is_identity() {
        // The scale the session's events were made with (its weights folded in already).
        c.aravq.scale = recorded.aravq.scale;
        c.aravq.weights.clear();
    }
    c.executor.frame_period = recorded.executor.frame_period;
    c.source.layout = Some(layout);
    let names = c.sensor_names().expect("the layout is set");
    c.resolve_layout(
        &names,
        &format!("{} (the layout it was recorded with)", file.display()),
    )?;
    Ok(c)
}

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
pub fn with_robot_layout(config: &PipelineConfig) -> Result<PipelineConfig, PipelineError> {
    let section = &config.source;
    let at = endpoint(section);
    let hello =
        Robot::probe(&at, &robot_options(section)).map_err(|source| PipelineError::Robot {
            at: at.to_string(),
            source,
        })?;
    Ok(apply_layout(config, hello)?)
}

/// [`with_robot_layout`] without asking: `hello` is the robot's announcement.
pub fn apply_layout(config: &PipelineConfig, hello: Hello) -> Result<PipelineConfig, ConfigError> {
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

/// What the scene of a session or a live view is drawn from: the simulator's maze and robot, or,
/// for a robot (a session with a robot's layout), its odometry alone (its world is not known).
pub fn scene_geometry(config: &PipelineConfig) -> engram_scene::SceneGeometry {
    let geometry = match config.source.layout {
        Some(_) => engram_scene::SceneGeometry::robot(config.sim.robot.radius),
        None => engram_scene::SceneGeometry::simulated(&config.sim),
    };
    let names = config
        .task_impl()
        .map(|t| t.behaviors().names())
        .unwrap_or_default();
    geometry.with_behaviors(names)
}

/// Recorder options for `config`: every topic, the pipeline's bus options, the config text and
/// the ARAVQ parameters as metadata; stops by itself after the configured episodes.
pub fn recorder_options(
    config: &PipelineConfig,
    config_path: &Path,
    output: &Path,
) -> Result<engram_recorder::RecorderOptions, PipelineError> {
    let mut options =
        engram_recorder::RecorderOptions::new(config.pipeline.name.clone(), output.to_path_buf());
    options.bus = config.bus_options();
    let a = &config.aravq;
    let mut metadata = engram_recorder::SessionMetadata {
        pipeline: config.pipeline.name.clone(),
        // The file was just loaded; failing to read it again is an error, not an empty config.
        config: std::fs::read_to_string(config_path).map_err(|source| PipelineError::Read {
            file: config_path.to_path_buf(),
            source,
        })?,
        ..Default::default()
    };
    for (k, v) in [
        ("delta", a.delta.to_string()),
        ("epsilon", a.epsilon.to_string()),
        ("n", a.buffer_len.to_string()),
        ("beta", a.beta.to_string()),
        ("novelty", format!("{:?}", a.novelty).to_lowercase()),
    ] {
        metadata.aravq.insert(k.to_string(), v);
    }
    // The task, so `train` knows it without the config file's text (which `--set` changes miss).
    metadata.extra.insert("task".into(), config.task.clone());
    if let Some(h) = &config.source.layout {
        // The robot's layout, readable without parsing the config.
        let join = |f: &dyn Fn(&engram_serial::SensorSpec) -> String| {
            h.sensors.iter().map(f).collect::<Vec<_>>().join(",")
        };
        metadata
            .extra
            .insert("sensors".into(), join(&|s| s.name.clone()));
        metadata
            .extra
            .insert("sensor_min".into(), join(&|s| s.min.to_string()));
        metadata
            .extra
            .insert("sensor_max".into(), join(&|s| s.max.to_string()));
        metadata
            .extra
            .insert("sensor_rate_hz".into(), h.rate_hz.to_string());
    }
    options.session = options.session.clone().with_metadata(metadata);
    options.scene = config.pipeline.scene.then(|| scene_geometry(config));
    // The source waits for the recorder before its first frame: every loss counts.
    options.from_start = true;
    // In lockstep the recorder is part of the frame protocol: the source waits for it.
    options.acknowledge = config.pipeline.clock == engram_bus::ClockMode::Lockstep;
    if config.pipeline.episodes > 0 {
        options.stop_after_episodes = Some(config.pipeline.episodes);
    }
    Ok(options)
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

    #[test]
    fn a_config_the_recorder_cannot_read_is_an_error_naming_it() {
        let missing = Path::new("/nonexistent/engram-pipeline.toml");
        let err = recorder_options(
            &PipelineConfig::parse("test.toml", "", &[]).unwrap(),
            missing,
            Path::new("out.mcap"),
        )
        .unwrap_err();
        assert!(
            format!("{err:#}").contains("/nonexistent/engram-pipeline.toml"),
            "{err:#}"
        );
    }
}
