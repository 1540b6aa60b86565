//! `engram node KIND`: one process of a pipeline.

use std::path::Path;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use engram_bus::schema::Channel;
use engram_bus::{shutdown, Bus, NodeReport};

use crate::config::{PipelineConfig, PolicyKind};

/// A kind of node `engram node` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum NodeKind {
    /// The simulator source.
    Sim,
    /// The ARAVQ extractor.
    Aravq,
    /// The behavior executor.
    Executor,
    /// The exploring policy.
    Explore,
    /// A learner plugin's policy.
    Policy,
    /// The MCAP recorder.
    Recorder,
    /// A recorded session as the source.
    Replay,
    /// A robot on a serial line or TCP as the source (`source.kind = "serial" | "tcp"`).
    Robot,
    /// One half's end of a pipeline split over two hosts (Zenoh, `[bridge]`).
    Bridge,
}

impl NodeKind {
    /// The kind's name, as given to `engram node`, and the node's name on the bus.
    pub fn name(self) -> &'static str {
        match self {
            NodeKind::Sim => "sim",
            NodeKind::Aravq => "aravq",
            NodeKind::Executor => "executor",
            NodeKind::Explore => "explore",
            NodeKind::Policy => "policy",
            NodeKind::Recorder => "recorder",
            NodeKind::Replay => "replay",
            NodeKind::Robot => "robot",
            NodeKind::Bridge => "bridge",
        }
    }

    /// The topics the node subscribes to, as each node declares them.
    pub fn subscribes(self) -> &'static [Channel] {
        match self {
            NodeKind::Sim => engram_sim::node::SUBSCRIBES,
            NodeKind::Aravq => engram_aravq::node::SUBSCRIBES,
            NodeKind::Executor => engram_executor::node::SUBSCRIBES,
            NodeKind::Explore | NodeKind::Policy => engram_policy::node::SUBSCRIBES,
            NodeKind::Recorder => &Channel::ALL,
            NodeKind::Replay => crate::replay_source::SUBSCRIBES,
            NodeKind::Robot => engram_serial::node::SUBSCRIBES,
            // Its `bridge.topics_out`, known only from the config (see `expected_subscribers`).
            NodeKind::Bridge => &[],
        }
    }
}

impl std::fmt::Display for NodeKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The node kind that is the source of `config`.
pub fn source_kind(config: &PipelineConfig) -> NodeKind {
    match config.source.kind {
        crate::config::SourceKind::Sim => NodeKind::Sim,
        crate::config::SourceKind::Replay => NodeKind::Replay,
        crate::config::SourceKind::Serial | crate::config::SourceKind::Tcp => NodeKind::Robot,
    }
}

/// The node kind that fills the policy slot of `config`.
pub fn policy_kind(config: &PipelineConfig) -> NodeKind {
    match config.policy.kind {
        PolicyKind::Explore => NodeKind::Explore,
        PolicyKind::Learner => NodeKind::Policy,
    }
}

/// Names `pipeline.nodes` may list: the source and policy slots by role, the rest by kind.
pub const HOST_NODES: [&str; 6] = [
    "source", "aravq", "executor", "policy", "recorder", "bridge",
];

/// Checks `pipeline.nodes` (and `[bridge]` when it lists the bridge); the error is (key, message).
pub fn validate_nodes(config: &PipelineConfig) -> Result<(), (String, String)> {
    let nodes = &config.pipeline.nodes;
    for n in nodes {
        if !HOST_NODES.contains(&n.as_str()) {
            return Err((
                "pipeline.nodes".into(),
                format!("unknown node `{n}` (nodes: {})", HOST_NODES.join(", ")),
            ));
        }
        if nodes.iter().filter(|m| *m == n).count() > 1 {
            return Err(("pipeline.nodes".into(), format!("`{n}` is listed twice")));
        }
    }
    if nodes.iter().any(|n| n == "bridge") {
        config.bridge.validate().map_err(|e| match e {
            engram_bridge::BridgeError::Config { key, message } => {
                (format!("bridge.{key}"), message)
            }
            other => ("bridge".into(), other.to_string()),
        })?;
    }
    Ok(())
}

/// The nodes `engram run` starts on this host, in start order, the source last (it waits for
/// the others to listen): `pipeline.nodes`, or every node but the bridge; the recorder when
/// `recording` (or listed).
pub fn pipeline_kinds(config: &PipelineConfig, recording: bool) -> Vec<NodeKind> {
    let nodes = &config.pipeline.nodes;
    let listed = |n: &str| nodes.is_empty() || nodes.iter().any(|m| m == n);
    let mut kinds = Vec::new();
    for (name, kind) in [
        ("aravq", NodeKind::Aravq),
        ("executor", NodeKind::Executor),
        ("policy", policy_kind(config)),
        ("bridge", NodeKind::Bridge),
    ] {
        if listed(name) && (kind != NodeKind::Bridge || !nodes.is_empty()) {
            kinds.push(kind);
        }
    }
    if recording || nodes.iter().any(|n| n == "recorder") {
        kinds.push(NodeKind::Recorder);
    }
    if listed("source") {
        kinds.push(source_kind(config));
    }
    kinds
}

/// Subscribers per topic the source of `config` waits for before its first frame: every
/// subscription the pipeline's nodes declare (`recording`: a recorder listens to every topic
/// too; `launched`: `engram run` listens to what [`crate::launcher::SUBSCRIBES`] says).
pub fn expected_subscribers(
    config: &PipelineConfig,
    recording: bool,
    launched: bool,
) -> Vec<(String, usize)> {
    let mut subscriptions: Vec<Vec<Channel>> = pipeline_kinds(config, recording)
        .into_iter()
        .map(|kind| match kind {
            // The bridge reads what it sends to the other half.
            NodeKind::Bridge => config
                .bridge
                .topics_out
                .iter()
                .filter_map(|t| Channel::from_name(t).ok())
                .collect(),
            kind => kind.subscribes().to_vec(),
        })
        .collect();
    if launched {
        subscriptions.push(crate::launcher::SUBSCRIBES.to_vec());
    }
    Channel::ALL
        .into_iter()
        .map(|ch| {
            let n = subscriptions.iter().filter(|s| s.contains(&ch)).count();
            (ch.name().to_string(), n)
        })
        .collect()
}

/// Runs node `kind` with the resolved config at `config_path`; writes its report to `report`.
/// `resume` is where a simulator source resumes a session (first episode, first seq; see
/// `engram_sim::SourceStage::resume`). At exit, the last process of a pipeline whose launcher
/// is gone (killed) removes the pipeline's files and the launcher's scratch folder.
#[allow(clippy::too_many_arguments)]
pub fn run(
    kind: NodeKind,
    config_path: &Path,
    report: Option<&Path>,
    output: Option<&Path>,
    recording: bool,
    launched: bool,
    resume: (u32, u64),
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
        resume,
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

#[allow(clippy::too_many_arguments)]
fn run_node(
    kind: NodeKind,
    config: &PipelineConfig,
    config_path: &Path,
    report: Option<&Path>,
    output: Option<&Path>,
    recording: bool,
    launched: bool,
    resume: (u32, u64),
) -> Result<()> {
    let bus = Bus::with_options(&config.pipeline.name, kind.name(), config.bus_options())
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
        NodeKind::Sim => {
            let options = engram_sim::node::SourceOptions {
                clock,
                seed: config.pipeline.seed,
                episodes: (config.pipeline.episodes > 0).then_some(config.pipeline.episodes),
                wait_for: expected_subscribers(config, recording, launched),
                peer_timeout,
                recorder: recording,
                resume,
            };
            engram_sim::node::run(&bus, &config.sim, &options)?
        }
        NodeKind::Bridge => {
            let options = engram_bridge::BridgeOptions {
                clock,
                episodes: (config.pipeline.episodes > 0).then_some(config.pipeline.episodes),
                peer_timeout,
                wait_for: expected_subscribers(config, recording, launched),
                recorder: recording,
                max_values: config.sensor_len().unwrap_or(engram_sim::SENSOR_LEN),
                follows_peer: !pipeline_kinds(config, recording).contains(&source_kind(config)),
            };
            engram_bridge::run(&bus, &config.bridge, &options)?
        }
        NodeKind::Aravq => match policy_bundle(config)? {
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
        NodeKind::Executor => {
            engram_executor::node::run(&bus, &config.executor, clock, peer_timeout)?
        }
        NodeKind::Explore => {
            let mut explorer =
                engram_policy::Explorer::new(config.explore.clone(), config.pipeline.seed);
            engram_policy::node::run(&bus, &mut explorer, &config.executor, clock, peer_timeout)?
        }
        NodeKind::Policy if config.learner.bundle.is_some() => {
            let (bundle, path) = policy_bundle(config)?.expect("a bundle is configured");
            let lc = &config.learner;
            let search = engram_plugin::search_path(&lc.plugin_path);
            let found = bundle.find_learner(&search, &path)?;
            // Once per node start, on stderr (the launcher passes it through; stdout may be JSON).
            eprintln!("engram: {found}");
            let learner = bundle.learner(&found.plugin, &path)?;
            let mut policy = bundle.policy(learner, lc);
            engram_policy::node::run(&bus, &mut policy, &config.executor, clock, peer_timeout)?
        }
        NodeKind::Policy => {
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
        NodeKind::Replay => crate::replay_source::run(
            &bus,
            &config.replay,
            clock,
            &expected_subscribers(config, recording, launched),
            peer_timeout,
            recording,
            config.sensor_len(),
        )?,
        NodeKind::Robot => crate::robot_source::run(
            &bus,
            config,
            &expected_subscribers(config, recording, launched),
            peer_timeout,
        )?,
        NodeKind::Recorder => {
            let Some(output) = output else {
                bail!("node recorder needs --output FILE.mcap");
            };
            let options = recorder_options(config, config_path, output)?;
            let summary = engram_recorder::run_recorder(options)?;
            recorder_report(&summary)
        }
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

/// What the scene of a session or a live view is drawn from: the simulator's maze and robot, or,
/// for a robot (a session with a robot's layout), its odometry alone (its world is not known).
pub fn scene_geometry(config: &PipelineConfig) -> engram_scene::SceneGeometry {
    match config.source.layout {
        Some(_) => engram_scene::SceneGeometry::robot(config.sim.robot.radius),
        None => engram_scene::SceneGeometry::simulated(&config.sim),
    }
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
        // The file was just loaded; failing to read it again is an error, not an empty config.
        config: std::fs::read_to_string(config_path).with_context(|| {
            format!("reading the config {} to record it", config_path.display())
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

    fn config(text: &str) -> PipelineConfig {
        PipelineConfig::parse("test.toml", text, &[]).unwrap()
    }

    fn wanted(config: &PipelineConfig, recording: bool, launched: bool) -> Vec<(&str, usize)> {
        let w = expected_subscribers(config, recording, launched);
        Channel::ALL
            .into_iter()
            .map(|ch| {
                let n = w.iter().find(|(t, _)| t == ch.name()).unwrap().1;
                (ch.name(), n)
            })
            .collect()
    }

    #[test]
    fn the_source_waits_for_every_subscription_the_nodes_declare() {
        let sim = config("");
        // aravq, executor, policy on sensors; executor on odometry; executor, policy on events;
        // executor on actions; source, policy on motor; policy on episode.
        assert_eq!(
            wanted(&sim, false, false),
            [
                ("sensors", 3),
                ("odometry", 1),
                ("events", 2),
                ("actions", 1),
                ("motor", 2),
                ("episode", 1),
                ("true_pose", 0)
            ]
        );
        // A recorder takes every topic; the launcher takes `episode`.
        assert_eq!(
            wanted(&sim, true, true),
            [
                ("sensors", 4),
                ("odometry", 2),
                ("events", 3),
                ("actions", 2),
                ("motor", 3),
                ("episode", 3),
                ("true_pose", 1)
            ]
        );
    }

    #[test]
    fn the_pipeline_starts_its_source_last() {
        let kinds = pipeline_kinds(&config(""), true);
        assert_eq!(
            kinds,
            [
                NodeKind::Aravq,
                NodeKind::Executor,
                NodeKind::Explore,
                NodeKind::Recorder,
                NodeKind::Sim
            ]
        );
    }

    #[test]
    fn a_config_the_recorder_cannot_read_is_an_error_naming_it() {
        let missing = Path::new("/nonexistent/engram-pipeline.toml");
        let err = recorder_options(&config(""), missing, Path::new("out.mcap")).unwrap_err();
        assert!(
            format!("{err:#}").contains("/nonexistent/engram-pipeline.toml"),
            "{err:#}"
        );
    }

    #[test]
    fn node_kinds_parse_from_their_names() {
        use clap::ValueEnum;
        for kind in NodeKind::value_variants() {
            assert_eq!(NodeKind::from_str(kind.name(), false), Ok(*kind));
        }
    }

    fn listing(nodes: &[&str]) -> PipelineConfig {
        let mut c = PipelineConfig::default();
        c.pipeline.nodes = nodes.iter().map(|n| n.to_string()).collect();
        c
    }

    #[test]
    fn listing_every_node_counts_the_subscribers_of_one_host() {
        let all = listing(&["source", "aravq", "executor", "policy"]);
        for recording in [false, true] {
            for launched in [false, true] {
                assert_eq!(
                    expected_subscribers(&all, recording, launched),
                    expected_subscribers(&PipelineConfig::default(), recording, launched)
                );
            }
        }
    }

    #[test]
    fn a_split_half_counts_its_own_nodes_and_the_bridge() {
        let mut robot = listing(&["source", "executor", "bridge"]);
        robot.bridge.topics_out = ["sensors", "odometry", "episode", "motor"]
            .map(String::from)
            .to_vec();
        let want: Vec<(String, usize)> = [
            ("sensors", 2),
            ("odometry", 2),
            ("events", 1),
            ("actions", 1),
            ("motor", 2),
            ("episode", 2),
            ("true_pose", 0),
        ]
        .iter()
        .map(|(t, n)| (t.to_string(), *n))
        .collect();
        assert_eq!(expected_subscribers(&robot, false, true), want);
        assert_eq!(
            pipeline_kinds(&robot, false),
            [NodeKind::Executor, NodeKind::Bridge, NodeKind::Sim]
        );
        let learner = listing(&["aravq", "policy", "recorder", "bridge"]);
        assert_eq!(
            pipeline_kinds(&learner, false),
            [
                NodeKind::Aravq,
                NodeKind::Explore,
                NodeKind::Bridge,
                NodeKind::Recorder
            ]
        );
    }

    #[test]
    fn unknown_or_repeated_nodes_are_refused() {
        assert_eq!(
            validate_nodes(&listing(&["sim"])).unwrap_err().0,
            "pipeline.nodes"
        );
        assert_eq!(
            validate_nodes(&listing(&["aravq", "aravq"])).unwrap_err().0,
            "pipeline.nodes"
        );
        // A listed bridge needs its section.
        assert!(validate_nodes(&listing(&["bridge"]))
            .unwrap_err()
            .0
            .starts_with("bridge."));
    }
}
