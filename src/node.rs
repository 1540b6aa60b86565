//! `engram node KIND`: one process of a pipeline.

use std::path::Path;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use engram_bus::{shutdown, topics, Bus, NodeReport};

use crate::config::{PipelineConfig, PolicyKind};

/// The node kind that is the source of `config`.
pub fn source_kind(config: &PipelineConfig) -> &'static str {
    match config.source.kind {
        crate::config::SourceKind::Sim => "sim",
        crate::config::SourceKind::Replay => "replay",
        crate::config::SourceKind::Serial | crate::config::SourceKind::Tcp => "robot",
    }
}

/// The node kind that fills the policy slot of `config`.
pub fn policy_kind(config: &PipelineConfig) -> &'static str {
    match config.policy.kind {
        PolicyKind::Explore => "explore",
        PolicyKind::Learner => "policy",
    }
}

/// Node kinds `engram node` runs.
pub const KINDS: [&str; 8] = [
    "sim", "aravq", "executor", "explore", "policy", "recorder", "replay", "robot",
];

/// Subscribers per topic the source waits for before its first frame (`recording`: a recorder
/// listens to every topic too; `launched`: `engram run` listens to `episode`).
pub fn expected_subscribers(recording: bool, launched: bool) -> Vec<(String, usize)> {
    let r = recording as usize;
    let mut wanted = vec![
        (topics::SENSORS.into(), 3),  // aravq, executor, policy
        (topics::ODOMETRY.into(), 1), // executor
        (topics::EVENTS.into(), 2),   // executor, policy
        (topics::ACTIONS.into(), 1),  // executor
        (topics::MOTOR.into(), 2),    // source, policy (turns started)
        (topics::EPISODE.into(), 1 + launched as usize), // policy (+ launcher)
    ];
    for w in &mut wanted {
        w.1 += r;
    }
    wanted
}

/// Runs node `kind` with the resolved config at `config_path`; writes its report to `report`.
/// At exit, the last process of a pipeline whose launcher is gone (killed) removes the
/// pipeline's files and the launcher's scratch folder.
pub fn run(
    kind: &str,
    config_path: &Path,
    report: Option<&Path>,
    output: Option<&Path>,
    recording: bool,
    launched: bool,
) -> Result<()> {
    shutdown::install_handler();
    let config = PipelineConfig::load(config_path, &[])?;
    let result = run_node(
        kind,
        &config,
        config_path,
        report,
        output,
        recording,
        launched,
    );
    // The bus is dropped by now. While the launcher lives it holds the pipeline's lock and
    // cleans up itself; otherwise whoever leaves last does.
    if let Ok(engram_bus::runtime::Sweep::Removed(_)) =
        engram_bus::runtime::sweep(&config.pipeline.name, None)
    {
        crate::launcher::remove_orphaned_run_dirs(&config.pipeline.name);
    }
    result
}

fn run_node(
    kind: &str,
    config: &PipelineConfig,
    config_path: &Path,
    report: Option<&Path>,
    output: Option<&Path>,
    recording: bool,
    launched: bool,
) -> Result<()> {
    let bus = Bus::with_options(&config.pipeline.name, kind, config.bus_options())
        .with_context(|| format!("node {kind}"))?;
    let peer_timeout = Duration::from_millis(config.pipeline.peer_timeout_ms);
    let clock = config.pipeline.clock;
    // The sensor length: the simulator's, or the robot's hello (written in by `engram run`).
    let sensor_len = || {
        config.sensor_len().context(
            "the robot's sensor layout is unknown: start the pipeline with `engram run` (it asks \
             the robot for its hello) or set source.layout",
        )
    };
    let result: NodeReport = match kind {
        "sim" => {
            let options = engram_sim::node::SourceOptions {
                clock,
                seed: config.pipeline.seed,
                episodes: (config.pipeline.episodes > 0).then_some(config.pipeline.episodes),
                wait_for: expected_subscribers(recording, launched),
                peer_timeout,
                recorder: recording,
            };
            engram_sim::node::run(&bus, &config.sim, &options)?
        }
        "aravq" => match policy_bundle(config)? {
            // The policy's events must be the ones it was trained on: the bundle's frozen set.
            Some((bundle, _)) => engram_aravq::node::run_with_models(
                &bus,
                &bundle.manifest.aravq,
                Some(bundle.models()?),
                config.extractor.save_models.as_deref(),
                sensor_len()?,
            )?,
            None => engram_aravq::node::run(&bus, &config.aravq, &config.extractor, sensor_len()?)?,
        },
        "executor" => engram_executor::node::run(&bus, &config.executor, clock, peer_timeout)?,
        "explore" => {
            let mut explorer =
                engram_policy::Explorer::new(config.explore.clone(), config.pipeline.seed);
            engram_policy::node::run(&bus, &mut explorer, &config.executor, clock, peer_timeout)?
        }
        "policy" if config.learner.bundle.is_some() => {
            let (bundle, path) = policy_bundle(config)?.expect("a bundle is configured");
            let lc = &config.learner;
            let search = engram_plugin::search_path(&lc.plugin_path);
            let learner = bundle.resolve_learner(&search, &path)?;
            let mut policy = bundle.policy(learner, lc);
            engram_policy::node::run(&bus, &mut policy, &config.executor, clock, peer_timeout)?
        }
        "policy" => {
            let lc = &config.learner;
            let search = engram_plugin::search_path(&lc.plugin_path);
            let plugin = engram_plugin::resolve(&lc.name, &search)?;
            let categories = match &config.extractor.models {
                Some(p) => engram_aravq::ModelSet::load(p)?.len(),
                None => lc.categories,
            };
            let spec = engram_plugin::LearnerSpec {
                n_actions: engram_executor::N_BEHAVIORS,
                n_categories: categories.max(1),
                vector_len: sensor_len()?,
                seed: config.pipeline.seed,
            };
            let mut learner = plugin.create(&spec, &lc.config)?;
            if let Some(ckpt) = &lc.checkpoint {
                let bytes = std::fs::read(ckpt)
                    .with_context(|| format!("reading the checkpoint {}", ckpt.display()))?;
                learner.load(&bytes)?;
            }
            let mut policy = engram_policy::LearnerPolicy::new(learner, lc);
            engram_policy::node::run(&bus, &mut policy, &config.executor, clock, peer_timeout)?
        }
        "replay" => crate::replay_source::run(
            &bus,
            &config.replay,
            clock,
            &expected_subscribers(recording, launched),
            peer_timeout,
            recording,
            config.sensor_len(),
        )?,
        "robot" => crate::robot_source::run(
            &bus,
            config,
            &expected_subscribers(recording, launched),
            peer_timeout,
        )?,
        "recorder" => {
            let Some(output) = output else {
                bail!("node recorder needs --output FILE.mcap");
            };
            let options = recorder_options(config, config_path, output)?;
            let summary = engram_recorder::run_recorder(options)?;
            recorder_report(&summary)
        }
        other => bail!("unknown node kind `{other}`; kinds: {}", KINDS.join(", ")),
    };
    if let Some(path) = report {
        std::fs::write(path, serde_json::to_string_pretty(&result)?)
            .with_context(|| format!("writing the report {}", path.display()))?;
    }
    Ok(())
}

/// The policy bundle of `config` (`learner.bundle` with `policy.kind = "learner"`), loaded.
pub fn policy_bundle(
    config: &PipelineConfig,
) -> Result<Option<(engram_train::Bundle, std::path::PathBuf)>> {
    match (&config.policy.kind, &config.learner.bundle) {
        (PolicyKind::Learner, Some(path)) => {
            Ok(Some((engram_train::Bundle::load(path)?, path.clone())))
        }
        _ => Ok(None),
    }
}

/// The recorder node's report: the file, and per topic what it wrote and what the bus lost.
pub fn recorder_report(summary: &engram_recorder::RecordSummary) -> NodeReport {
    let mut r = NodeReport::new("recorder");
    r.note("file", summary.path.display());
    r.note("messages", summary.total_messages());
    r.note("lost", summary.lost());
    r.note("chunks", summary.chunks);
    for (topic, st) in &summary.topics {
        r.recorded.push(engram_bus::RecordedCount {
            topic: topic.clone(),
            written: st.written,
            lost: st.lost,
        });
    }
    r
}

/// Recorder options for `config`: every topic, the pipeline's bus options, the config text and
/// the ARAVQ parameters as metadata; stops by itself after the configured episodes.
pub fn recorder_options(
    config: &PipelineConfig,
    config_path: &Path,
    output: &Path,
) -> Result<engram_recorder::RecorderOptions> {
    let mut options =
        engram_recorder::RecorderOptions::new(config.pipeline.name.clone(), output.to_path_buf());
    options.bus = config.bus_options();
    let a = &config.aravq;
    let mut metadata = engram_recorder::SessionMetadata {
        pipeline: config.pipeline.name.clone(),
        config: std::fs::read_to_string(config_path).unwrap_or_default(),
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
    // The source waits for the recorder before its first frame: every loss counts.
    options.from_start = true;
    // In lockstep the recorder is part of the frame protocol: the source waits for it.
    options.acknowledge = config.pipeline.clock == engram_bus::ClockMode::Lockstep;
    if config.pipeline.episodes > 0 {
        options.stop_after_episodes = Some(config.pipeline.episodes);
    }
    Ok(options)
}
