//! `engram node KIND`: one process of a pipeline.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use engram_bus::{shutdown, Bus, NodeReport};

use engram_pipeline::topology::{expected_subscribers, pipeline_kinds, source_kind, NodeKind};
use engram_pipeline::{PipelineConfig, PolicyKind};

/// `engram node KIND --config RESOLVED`: one process of a pipeline.
#[derive(Debug, Clone, clap::Args)]
pub struct NodeArgs {
    /// Which node: sim, aravq, executor, explore, policy, recorder, replay, robot, bridge.
    #[arg(value_parser = |s: &str| s.parse::<NodeKind>())]
    pub kind: NodeKind,
    /// Resolved pipeline config.
    #[arg(long)]
    pub config: PathBuf,
    /// Write the node's report (counts, digests) here as JSON at exit.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// The recorder's output file.
    #[arg(long)]
    pub output: Option<PathBuf>,
    /// A recorder is part of the pipeline (the source waits for it).
    #[arg(long)]
    pub recording: bool,
    /// Started by `engram run` (the source waits for the launcher too).
    #[arg(long)]
    pub launched: bool,
    /// The simulator's first episode number (`engram run` resumes a rejoined half so).
    #[arg(long, default_value_t = 0)]
    pub first_episode: u32,
    /// The simulator's first frame seq (`engram run` resumes a rejoined half so).
    #[arg(long, default_value_t = 0)]
    pub first_seq: u64,
    /// The bridge hands a fresh peer this progress (`completed=C next_episode=E next_seq=S`;
    /// `engram run` gives it after a rejoin).
    #[arg(long, value_parser = parse_progress)]
    pub offer: Option<engram_bridge::Progress>,
    /// The bridge writes the peer's progress here once joined (`engram run` starts the source
    /// from it).
    #[arg(long)]
    pub handover: Option<PathBuf>,
}

fn parse_progress(text: &str) -> Result<engram_bridge::Progress, String> {
    engram_bridge::Progress::parse(text)?.ok_or_else(|| "`none` is no progress to offer".into())
}

impl NodeArgs {
    /// Runs the node; exit 5 when a bridge lost its peer (`engram run` may restart the half).
    pub fn run(&self) -> Result<u8> {
        match self.run_node() {
            Ok(()) => Ok(crate::exit::OK),
            Err(e)
                if matches!(
                    e.downcast_ref::<engram_bridge::BridgeError>(),
                    Some(engram_bridge::BridgeError::PeerLost { .. })
                ) =>
            {
                eprintln!("engram: {}", crate::exit::render(&e));
                Ok(crate::exit::PEER_LOST)
            }
            Err(e) => Err(e),
        }
    }
}

impl NodeArgs {
    /// Runs node `kind` with the resolved config at `config_path`; writes its report to `report`.
    /// `resume` is where a simulator source resumes a session (first episode, first seq; see
    /// `engram_sim::SourceStage::resume`). At exit, the last process of a pipeline whose launcher
    /// is gone (killed) removes the pipeline's files and the launcher's scratch folder.
    fn run_node(&self) -> Result<()> {
        shutdown::install_handler();
        let config = PipelineConfig::load(&self.config, &[])?;
        let result = run_node(self, &config);
        // The bus is dropped by now. While the launcher lives it holds the pipeline's lock and
        // cleans up itself; otherwise whoever leaves last does.
        if let Ok(engram_bus::runtime::Sweep::Removed(_)) =
            engram_bus::runtime::sweep(&config.pipeline.name, None)
        {
            crate::scratch::remove_orphaned_run_dirs(&config.pipeline.name);
        }
        result
    }
}

fn run_node(args: &NodeArgs, config: &PipelineConfig) -> Result<()> {
    let (kind, config_path, recording, launched) = (
        args.kind,
        args.config.as_path(),
        args.recording,
        args.launched,
    );
    let (report, output) = (args.report.as_deref(), args.output.as_deref());
    let resume = (args.first_episode, args.first_seq);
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
    let task = config.task_impl()?;
    // The layout the task's controller steers with (a robot's, once its hello was folded in).
    let layout = config.sensor_names().unwrap_or_default();
    // Every policy slot's node: the policy over the task's feasibility filter and behaviors.
    let run_policy = |policy: &mut dyn engram_policy::node::Policy| -> Result<NodeReport> {
        let feasibility = task.feasibility(&layout, &config.executor)?;
        Ok(engram_policy::node::run(
            &bus,
            policy,
            feasibility,
            task.behaviors(),
            clock,
            peer_timeout,
            // A period that is no duration (validated elsewhere) counts nothing, never panics.
            Duration::try_from_secs_f64(config.executor.frame_period).unwrap_or(Duration::MAX),
        )?)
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
                offer: args.offer,
                handover: args.handover.clone(),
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
            let controller = task.controller(&layout, &config.executor)?;
            engram_executor::node::run(&bus, controller, clock, peer_timeout)?
        }
        NodeKind::Explore => {
            let mut explorer = engram_policy::Explorer::new(
                config.explore.clone(),
                config.pipeline.seed,
                task.behaviors().clone(),
                task.explore_plan(),
            );
            run_policy(&mut explorer)?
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
            run_policy(&mut policy)?
        }
        NodeKind::Policy => {
            let lc = &config.learner;
            let search = engram_plugin::search_path(&lc.plugin_path);
            // `python:module:Class`: the Python plugin, the class in its config.
            let (name, learner_config) = crate::python_learner::map(&lc.name, &lc.config);
            let plugin = engram_plugin::resolve(&name, &search)?;
            let categories = match &config.extractor.models {
                Some(p) => engram_aravq::ModelSet::load(p)?.len(),
                None => lc.categories,
            };
            let spec = engram_plugin::LearnerSpec {
                n_actions: task.behaviors().len(),
                n_categories: categories.max(1),
                vector_len: sensor_len()?,
                seed: config.pipeline.seed,
            };
            let mut learner = plugin.create(&spec, &learner_config)?;
            if let Some(ckpt) = &lc.checkpoint {
                let bytes = std::fs::read(ckpt)
                    .with_context(|| format!("reading the checkpoint {}", ckpt.display()))?;
                learner.load(&bytes)?;
            }
            let mut policy = engram_policy::LearnerPolicy::new(learner, lc);
            run_policy(&mut policy)?
        }
        NodeKind::Replay => {
            let options = engram_replay::node::ReplayNodeOptions {
                file: config
                    .replay
                    .file
                    .clone()
                    .context("source.kind = \"replay\" needs replay.file")?,
                looping: config.replay.looping,
                rate: config.replay.rate,
                clock,
                wait_for: expected_subscribers(config, recording, launched),
                peer_timeout,
                recorder: recording,
                // The session's own length when it was recorded on a robot.
                dim: config.sensor_len().unwrap_or(engram_sim::SENSOR_LEN),
                ranges: match &config.source.layout {
                    Some(h) => h.ranges(),
                    None => engram_sim::node::sensor_ranges(),
                },
                names: config
                    .sensor_names()
                    .unwrap_or_else(|| engram_sim::SENSOR_NAMES.map(String::from).to_vec()),
            };
            engram_replay::node::run(&bus, &options)?
        }
        NodeKind::Robot => {
            let s = &config.source;
            let options = engram_serial::node::SourceOptions {
                endpoint: engram_pipeline::resolve::endpoint(s),
                robot: engram_pipeline::resolve::robot_options(s),
                layout: s.layout.clone(),
                episodes: (config.pipeline.episodes > 0).then_some(config.pipeline.episodes),
                wait_for: expected_subscribers(config, recording, launched),
                peer_timeout,
                motor_wait: Duration::from_millis(s.motor_wait_ms),
                resume,
                fast_frames: s.fast_frames,
                robot_drives: s.robot_drives,
            };
            engram_serial::node::run(&bus, &options)?
        }
        NodeKind::Recorder => {
            let Some(output) = output else {
                bail!("node recorder needs --output FILE.mcap");
            };
            let options = engram_pipeline::resolve::recorder_options(config, config_path, output)?;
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
