//! `engram eval`: a policy bundle drives the simulated robot for many episodes, in the live
//! multi-process pipeline (default) or in-process on the same per-frame stage code; the
//! summary is engram-train's [`Evaluation`].

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use engram_bus::Outcome;
use engram_train::maze_plot::PathSource;
use engram_train::{Bundle, EpisodeOutcome, Evaluation};
use serde::Serialize;

use engram_pipeline::{PipelineConfig, PolicyKind};

/// `engram eval`: a policy bundle drives the robot for many episodes.
#[derive(Debug, Clone, clap::Args)]
pub struct EvalArgs {
    /// The policy bundle (`engram train`'s output).
    #[arg(long)]
    pub policy: PathBuf,
    /// Pipeline config: a file or a built-in's name; default: the built-in T-maze (sim-tmaze).
    pub config: Option<PathBuf>,
    /// Override a config value: `--set sim.maze.corridor_width=0.375`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Episodes.
    #[arg(long, default_value_t = 1000)]
    pub episodes: u32,
    /// Evaluation seed; default: the bundle's training seed + 1000, one its sessions never used.
    #[arg(long)]
    pub seed: Option<u64>,
    /// In one process (fast) instead of the live pipeline.
    #[arg(long)]
    pub in_process: bool,
    /// Draw the maze from above with every episode's path, coloured by outcome, into this
    /// PNG (the true pose: in-process the simulator's, live its `true_pose` topic; a session
    /// without one: the odometry from the nominal start).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Extra directories to search for the bundle's learner plugin.
    #[arg(long = "plugin-path")]
    pub plugin_path: Vec<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// The robot drives itself: `engram robot-emulator --onboard LIB` (the bundle exported to
    /// C, `engram export --c`, built as a shared library) on a pty, world seed the evaluation
    /// seed, and the live host with `source.robot_drives = true` (default config: the built-in
    /// hardware-serial) records nothing and ends each episode for a scripted person who
    /// watches the robot's goal lines, as `engram demo --robot-emulator` does.
    #[arg(long, value_name = "LIB", conflicts_with_all = ["in_process", "plot"])]
    pub onboard: Option<PathBuf>,
}

impl EvalArgs {
    /// Runs `engram eval` and prints the result.
    pub fn run(&self) -> Result<u8> {
        let r = run(self)?;
        if self.json {
            println!("{}", serde_json::to_string(&r)?);
        } else {
            print(&r);
        }
        Ok(crate::exit::OK)
    }
}

/// An evaluation's result.
#[derive(Debug, Clone, Serialize)]
pub struct EvalResult {
    /// The summary.
    #[serde(flatten)]
    pub evaluation: Evaluation,
    /// Every episode.
    pub per_episode: Vec<EpisodeOutcome>,
    /// The evaluation seed.
    pub seed: u64,
    /// "live" or "in-process".
    pub mode: &'static str,
    /// Wall time, s.
    pub seconds: f64,
    /// The bundle.
    pub policy: PathBuf,
    /// The bundle's learner.
    pub learner: String,
    /// The bundle's training estimate.
    pub estimated_reward: f32,
    /// Where the bundle's training reached the optimum (null: never).
    pub solved_at: Option<u64>,
}

fn outcome_of(outcome: Outcome) -> Outcome {
    match outcome {
        Outcome::None => Outcome::Aborted,
        ended => ended,
    }
}

/// Runs `engram eval`.
pub fn run(args: &EvalArgs) -> Result<EvalResult> {
    let bundle = Bundle::load(&args.policy)?;
    let seed = args.seed.unwrap_or(bundle.manifest.training_seed() + 1000);
    // With no config, the bundle's own task and world (a `--set` still wins).
    let mut set = args.set.clone();
    if args.config.is_none() {
        set.insert(0, format!("task={:?}", bundle.manifest.task));
        if let Some(world) = &bundle.manifest.world {
            set.insert(1, format!("sim.world={world:?}"));
        }
    }
    let builtin = match args.onboard {
        Some(_) => "hardware-serial",
        None => engram_pipeline::DEFAULT_CONFIG,
    };
    let mut config = PipelineConfig::load_or_builtin(args.config.as_deref(), builtin, &set)?;
    if !args.set.iter().any(|s| s.starts_with("pipeline.name=")) {
        // Its own bus: an evaluation never meets a pipeline the user runs.
        config.pipeline.name = format!("eval{}", std::process::id());
    }
    config
        .learner
        .plugin_path
        .extend(args.plugin_path.iter().map(|p| absolute(p)));
    if let Some(lib) = &args.onboard {
        return onboard(&config, args, seed, &absolute(lib));
    }
    run_with_config(
        &config,
        &[],
        &args.policy,
        args.episodes,
        seed,
        args.in_process,
        args.json,
        args.plot.as_deref(),
    )
}

/// `--onboard LIB`: the emulated robot drives itself with the exported policy in `lib` (world
/// seed `seed`); the live host of `config` (a robot's) only ends the episodes a scripted person
/// judges at the robot's goal lines.
fn onboard(config: &PipelineConfig, args: &EvalArgs, seed: u64, lib: &Path) -> Result<EvalResult> {
    if !config.source.kind.is_hardware() {
        anyhow::bail!(
            "--onboard runs a robot's pipeline: the config needs source.kind = \"serial\" (the \
             built-in hardware-serial)"
        );
    }
    let config_file =
        std::env::temp_dir().join(format!("engram-eval-{}-robot.toml", std::process::id()));
    std::fs::write(&config_file, toml::to_string(config)?)
        .with_context(|| format!("writing {}", config_file.display()))?;
    let pty = std::env::temp_dir().join(format!("engram-eval-{}.pty", std::process::id()));
    let name = config.pipeline.name.clone();
    let mut config = crate::robot_demo::robot_config(config, &pty, &name, seed, args.episodes);
    config.source.robot_drives = true;
    // The emulator's layout is the one the policy was trained on (its input width).
    let width = Bundle::load(&args.policy)?.manifest.model_dim;
    let layout = engram_serial::emulator::IrLayout::with_sensor_values(
        width,
        &format!("the sensor values of {}", args.policy.display()),
    )?;
    let robot = crate::robot_demo::Robot::start(
        &crate::robot_demo::EmulatedRobot {
            ir_sensors: layout.ir_sensors(),
            onboard: Some(lib.to_path_buf()),
        },
        &config_file,
        &pty,
        seed,
        &name,
    )?;
    let result = run_with_config(
        &config,
        &[],
        &args.policy,
        args.episodes,
        seed,
        false,
        args.json,
        None,
    );
    let stopped = robot.stop();
    let _ = std::fs::remove_file(&config_file);
    let _ = engram_bus::runtime::sweep(&name, None);
    stopped?;
    let mut result = result?;
    result.mode = "live, the robot driving itself (onboard)";
    Ok(result)
}

/// Evaluates the bundle at `policy` on `config` (plus `sets`), `episodes` episodes of seed
/// `seed`, live or in-process; draws the episodes' paths into `plot` when given.
#[allow(clippy::too_many_arguments)]
pub fn run_with_config(
    config: &PipelineConfig,
    sets: &[String],
    policy: &Path,
    episodes: u32,
    seed: u64,
    in_process: bool,
    quiet: bool,
    plot: Option<&Path>,
) -> Result<EvalResult> {
    let bundle = Bundle::load(policy)?;
    let mut config = if sets.is_empty() {
        config.clone()
    } else {
        let text = toml::to_string(config).context("serializing the pipeline config")?;
        PipelineConfig::parse("(pipeline config)", &text, sets)?
    };
    config.policy.kind = PolicyKind::Learner;
    config.learner.bundle = Some(absolute(policy));
    config.pipeline.seed = seed;
    config.pipeline.episodes = episodes;
    // The learner is checked here, before any process starts (the line saying which file it
    // is comes from whoever hosts it: `in_process` or the policy node).
    bundle.check_task(config.task_impl()?.as_ref(), policy)?;
    let search = engram_plugin::search_path(&config.learner.plugin_path);
    drop(bundle.resolve_learner(&search, policy)?);
    if let Some(file) = plot {
        // Before the episodes, not after them.
        std::fs::File::create(file)
            .with_context(|| format!("cannot write the plot {}", file.display()))?;
    }
    let started = std::time::Instant::now();
    let (per_episode, mode) = if in_process {
        let mut poses = plot.map(|_| crate::eval_plot::PoseCollector::default());
        let per_episode = self::in_process(&config, &bundle, policy, poses.as_mut())?;
        if let (Some(file), Some(poses)) = (plot, poses) {
            let paths = poses.paths(&per_episode);
            crate::eval_plot::draw(file, &config.sim, &paths, PathSource::TruePose)?;
        }
        (per_episode, "in-process")
    } else if let Some(file) = plot {
        // The pose of every frame, losslessly: the run is recorded (then the file removed),
        // without the scene, which the plot does not read.
        let recording =
            std::env::temp_dir().join(format!("engram-eval-{}.mcap", std::process::id()));
        let mut recorded = config.clone();
        recorded.pipeline.scene = false;
        let result = live(&recorded, quiet, Some(&recording)).and_then(|per_episode| {
            let (paths, source) =
                crate::eval_plot::recorded_paths(&recording, &config.sim, &per_episode)?;
            crate::eval_plot::draw(file, &config.sim, &paths, source)?;
            Ok(per_episode)
        });
        let _ = std::fs::remove_file(&recording);
        let per_episode = result?;
        (per_episode, "live")
    } else {
        (live(&config, quiet, None)?, "live")
    };
    Ok(EvalResult {
        evaluation: Evaluation::of(&per_episode).named_by(config.task_impl()?.as_ref()),
        per_episode,
        seed,
        mode,
        seconds: started.elapsed().as_secs_f64(),
        policy: policy.to_path_buf(),
        learner: bundle.manifest.learner.to_string(),
        estimated_reward: bundle.manifest.training.estimated_reward,
        solved_at: bundle.manifest.training.solved_at,
    })
}

fn absolute(p: &Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

/// The live multi-process pipeline, the bundle in the policy slot.
fn live(
    config: &PipelineConfig,
    quiet: bool,
    record: Option<&Path>,
) -> Result<Vec<EpisodeOutcome>> {
    let summary = crate::launcher::run(
        config,
        &crate::launcher::RunOptions {
            quiet: true,
            record: record.map(Path::to_path_buf),
            view: None,
        },
    )
    .context("the live evaluation pipeline")?;
    if !quiet {
        eprintln!(
            "{} episodes, {} frames in {:.1} s ({:.0} frames/s)",
            summary.episodes.len(),
            summary.frames,
            summary.seconds,
            summary.frames_per_second
        );
    }
    Ok(summary
        .episodes
        .iter()
        .map(|l| EpisodeOutcome {
            episode: l.episode,
            cue: l.cue,
            outcome: outcome_of(l.outcome),
            reward: l.reward,
            frames: l.frames,
            events: None,
        })
        .collect())
}

/// The same stages in one process.
fn in_process(
    config: &PipelineConfig,
    bundle: &Bundle,
    origin: &Path,
    mut poses: Option<&mut crate::eval_plot::PoseCollector>,
) -> Result<Vec<EpisodeOutcome>> {
    let search = engram_plugin::search_path(&config.learner.plugin_path);
    let found = bundle.find_learner(&search, origin)?;
    // Which file hosts the learner (stderr: stdout may be JSON). Live, the policy node says it.
    eprintln!("engram: {found}");
    let learner = bundle.learner(&found.plugin, origin)?;
    let mut policy = bundle.policy(learner, &config.learner);
    let run = engram_train::in_process::run(
        &engram_train::in_process::InProcessConfig {
            task: config.task_impl()?,
            sim: config.sim.clone(),
            aravq: bundle.manifest.aravq.clone(),
            models: Some(bundle.models()?),
            executor: config.executor.clone(),
            seed: config.pipeline.seed,
            episodes: config.pipeline.episodes,
        },
        &mut policy,
        &mut |frame| {
            if let Some(p) = poses.as_mut() {
                p.frame(frame)
            }
        },
    )?;
    Ok(run
        .episodes
        .iter()
        .map(|e| EpisodeOutcome {
            episode: e.index,
            cue: (e.cue != u32::MAX).then_some(e.cue),
            outcome: e.outcome,
            reward: e.reward,
            frames: e.frames,
            events: Some(e.events),
        })
        .collect())
}

/// The lines `engram eval` prints.
pub fn print(r: &EvalResult) {
    let solved = match r.solved_at {
        Some(at) => format!("solved at {at}"),
        None => "never solved".into(),
    };
    println!(
        "{} on seed {} ({}, {:.1} s): {}",
        r.policy.display(),
        r.seed,
        r.mode,
        r.seconds,
        r.evaluation.line()
    );
    println!(
        "  learner {}; training estimate {:.2}, {solved}",
        r.learner, r.estimated_reward
    );
    if let Some(e) = r.evaluation.events_per_episode {
        println!("  {e:.1} events per episode");
    }
}
