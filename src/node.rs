//! `engram node KIND`: one process of a pipeline.

use std::path::Path;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use engram_bus::{shutdown, topics, Bus, NodeReport};

use crate::config::{PipelineConfig, PolicyKind};

/// The node kind that fills the policy slot of `config`.
pub fn policy_kind(config: &PipelineConfig) -> &'static str {
    match config.policy.kind {
        PolicyKind::Explore => "explore",
        PolicyKind::Learner => "policy",
    }
}

/// Node kinds `engram node` runs.
pub const KINDS: [&str; 5] = ["sim", "aravq", "executor", "explore", "policy"];

/// Subscribers per topic the source waits for before its first frame.
pub fn expected_subscribers(_config: &PipelineConfig) -> Vec<(String, usize)> {
    vec![
        (topics::SENSORS.into(), 2),  // aravq, executor
        (topics::ODOMETRY.into(), 1), // executor
        (topics::EVENTS.into(), 2),   // executor, policy
        (topics::ACTIONS.into(), 1),  // executor
        (topics::MOTOR.into(), 2),    // source, policy
        (topics::EPISODE.into(), 1),  // policy
    ]
}

/// Runs node `kind` with the resolved config at `config_path`; writes its report to `report`.
pub fn run(kind: &str, config_path: &Path, report: Option<&Path>) -> Result<()> {
    shutdown::install_handler();
    let config = PipelineConfig::load(config_path, &[])?;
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
                wait_for: expected_subscribers(&config),
                peer_timeout,
            };
            engram_sim::node::run(&bus, &config.sim, &options)?
        }
        "aravq" => engram_aravq::node::run(
            &bus,
            &config.aravq,
            &config.extractor,
            engram_sim::SENSOR_LEN,
        )?,
        "executor" => engram_executor::node::run(&bus, &config.executor, clock, peer_timeout)?,
        "explore" => {
            let mut explorer =
                engram_policy::Explorer::new(config.explore.clone(), config.pipeline.seed);
            engram_policy::node::run(&bus, &mut explorer, "explore")?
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
            engram_policy::node::run(&bus, &mut policy, "policy")?
        }
        other => bail!("unknown node kind `{other}`; kinds: {}", KINDS.join(", ")),
    };
    if let Some(path) = report {
        std::fs::write(path, serde_json::to_string_pretty(&result)?)
            .with_context(|| format!("writing the report {}", path.display()))?;
    }
    Ok(())
}
