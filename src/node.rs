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
    "sim", "aravq", "executor", "explore", "policy", "recorder", "replay", "bridge",
];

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

/// The node kinds `engram run` starts on this host, the source last (it waits for the others
/// to listen): `pipeline.nodes`, or every node but the bridge; the recorder when `recording`.
pub fn host_kinds(config: &PipelineConfig, recording: bool) -> Vec<&'static str> {
    let listed =
        |n: &str| config.pipeline.nodes.is_empty() || config.pipeline.nodes.iter().any(|m| m == n);
    let mut kinds = Vec::new();
    for (name, kind) in [
        ("aravq", "aravq"),
        ("executor", "executor"),
        ("policy", policy_kind(config)),
        ("bridge", "bridge"),
    ] {
        if listed(name) && (name != "bridge" || !config.pipeline.nodes.is_empty()) {
            kinds.push(kind);
        }
    }
    if recording || config.pipeline.nodes.iter().any(|n| n == "recorder") {
        kinds.push("recorder");
    }
    if listed("source") {
        kinds.push(source_kind(config));
    }
    kinds
}

/// Topics node `kind` subscribes to (the bridge: its `topics_out`).
fn subscriptions<'c>(kind: &str, config: &'c PipelineConfig) -> Vec<&'c str> {
    match kind {
        "sim" | "replay" => vec![topics::MOTOR],
        "aravq" => vec![topics::SENSORS],
        "executor" => vec![
            topics::SENSORS,
            topics::ODOMETRY,
            topics::EVENTS,
            topics::ACTIONS,
        ],
        "explore" | "policy" => vec![
            topics::SENSORS,
            topics::EVENTS,
            topics::EPISODE,
            topics::MOTOR,
        ],
        "recorder" => topics::ALL.to_vec(),
        "bridge" => config
            .bridge
            .topics_out
            .iter()
            .map(|t| t.as_str())
            .collect(),
        _ => Vec::new(),
    }
}

/// Subscribers per topic on this host's bus once its nodes run: [`expected_subscribers`] for a
/// one-host pipeline, else counted from `pipeline.nodes` (the bridge counts for its
/// `topics_out`). A source waits for these before its first frame, a bridge for those of its
/// `topics_in` before it tells the other half it is ready.
pub fn expected_subscribers_for(
    config: &PipelineConfig,
    recording: bool,
    launched: bool,
) -> Vec<(String, usize)> {
    if config.pipeline.nodes.is_empty() {
        return expected_subscribers(recording, launched);
    }
    let kinds = host_kinds(config, recording);
    topics::ALL
        .iter()
        .map(|&t| {
            let n = kinds
                .iter()
                .filter(|k| subscriptions(k, config).contains(&t))
                .count();
            (
                t.to_string(),
                n + (launched && t == topics::EPISODE) as usize,
            )
        })
        .collect()
}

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
    let result: NodeReport = match kind {
        "sim" => {
            let options = engram_sim::node::SourceOptions {
                clock,
                seed: config.pipeline.seed,
                episodes: (config.pipeline.episodes > 0).then_some(config.pipeline.episodes),
                wait_for: expected_subscribers_for(config, recording, launched),
                peer_timeout,
                recorder: recording,
            };
            engram_sim::node::run(&bus, &config.sim, &options)?
        }
        "bridge" => {
            let options = engram_bridge::BridgeOptions {
                clock,
                episodes: (config.pipeline.episodes > 0).then_some(config.pipeline.episodes),
                peer_timeout,
                wait_for: expected_subscribers_for(config, recording, launched),
                recorder: recording,
                max_values: engram_sim::SENSOR_LEN,
            };
            engram_bridge::run(&bus, &config.bridge, &options)?
        }
        "aravq" => match policy_bundle(config)? {
            // The policy's events must be the ones it was trained on: the bundle's frozen set.
            Some((bundle, _)) => engram_aravq::node::run_with_models(
                &bus,
                &bundle.manifest.aravq,
                Some(bundle.models()?),
                config.extractor.save_models.as_deref(),
                engram_sim::SENSOR_LEN,
            )?,
            None => engram_aravq::node::run(
                &bus,
                &config.aravq,
                &config.extractor,
                engram_sim::SENSOR_LEN,
            )?,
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
                vector_len: engram_sim::SENSOR_LEN,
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
            &expected_subscribers_for(config, recording, launched),
            peer_timeout,
            recording,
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

#[cfg(test)]
mod tests {
    use super::*;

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
                    expected_subscribers_for(&all, recording, launched),
                    expected_subscribers(recording, launched)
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
        ]
        .iter()
        .map(|(t, n)| (t.to_string(), *n))
        .collect();
        assert_eq!(expected_subscribers_for(&robot, false, true), want);
        assert_eq!(host_kinds(&robot, false), vec!["executor", "bridge", "sim"]);
        let learner = listing(&["aravq", "policy", "recorder", "bridge"]);
        assert_eq!(
            host_kinds(&learner, false),
            vec!["aravq", "explore", "bridge", "recorder"]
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
