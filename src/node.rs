//! `engram node KIND`: one process of a pipeline.

use std::path::Path;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use engram_bus::{shutdown, topics, Bus, NodeReport};

use crate::config::{PipelineConfig, PolicyKind};

/// Node kinds `engram node` runs.
pub const KINDS: [&str; 4] = ["sim", "aravq", "executor", "explore"];

/// Subscribers per topic the source waits for before its first frame.
pub fn expected_subscribers(config: &PipelineConfig) -> Vec<(String, usize)> {
    let _ = config.policy.kind == PolicyKind::Explore;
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
        other => bail!("unknown node kind `{other}`; kinds: {}", KINDS.join(", ")),
    };
    if let Some(path) = report {
        std::fs::write(path, serde_json::to_string_pretty(&result)?)
            .with_context(|| format!("writing the report {}", path.display()))?;
    }
    Ok(())
}
