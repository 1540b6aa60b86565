//! `engram demo`: the paper's experiment end to end on the built-in simulator, with the
//! paper's figures beside ours.
//!
//! Per seed S (exploration, training and learner seed; evaluation on seed S + 1000):
//! 1. online exploration: 12 episodes through the live multi-process pipeline (lockstep), the
//!    balanced explorer (both goals with the lamp on and off), recorded to MCAP;
//! 2. offline training (engram-train): the recorded episodes, events re-extracted with the
//!    final model vectors frozen, replayed through the RL-LSTM plugin; the Fig. 6 curve; the
//!    kept network as a policy bundle;
//! 3. evaluation: the bundle drives the live pipeline for 1,000 new episodes.
//!
//! `--seeds K` runs seeds S..S+K on every core and prints one table.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use engram_train::{bundle_of, Dataset, DatasetOptions, TrainOptions, Trainer};
use serde::Serialize;

use engram_pipeline::PipelineConfig;

/// `engram demo`: the paper's experiment end to end on the built-in simulator.
#[derive(Debug, Clone, clap::Args)]
pub struct DemoArgs {
    /// Where the sessions, bundles, curves, plots and report go.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Seed of exploration and training (evaluation: seed + 1000).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Run this many seeds (seed, seed+1, …) on every core and print one table.
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// The task to solve (`tmaze`, `double-tmaze`, `distractor`, `long-corridor`); default the
    /// config's (`tmaze`).
    #[arg(long)]
    pub task: Option<String>,
    /// Exploration episodes; default: 3 for every (cue state, path) pair the explorer drives,
    /// which is the paper's 12 in the T-maze, 4× for each lamp on at random (48 in the
    /// distractor task).
    #[arg(long)]
    pub episodes: Option<u32>,
    /// Offline training iterations (one iteration = one event step).
    #[arg(long, default_value_t = 1_600_000)]
    pub iterations: u64,
    /// Live evaluation episodes.
    #[arg(long, default_value_t = 1000)]
    pub eval_episodes: u32,
    /// Pipeline config: a file or a built-in's name (`engram config list`); default: the
    /// built-in T-maze, sim-tmaze (hardware-serial with --robot-emulator).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The learner plugin (name or path), or `python:module:Class` (a Python class, run by the
    /// plugin `python`; give it `--learner-config ""` or its own settings).
    #[arg(long, default_value = "rl-lstm")]
    pub learner: String,
    /// The learner's configuration (TOML text for the built-ins), e.g. `preset = "paper"`.
    #[arg(long, default_value = crate::train::DEMO_LEARNER_CONFIG)]
    pub learner_config: String,
    /// Override a pipeline config value.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Extra directories to search for learner plugins.
    #[arg(long = "plugin-path")]
    pub plugin_path: Vec<PathBuf>,
    /// Print the per-seed figures as one JSON array on stdout too.
    #[arg(long)]
    pub json: bool,
    /// The robot workflow instead of the simulator source: `engram robot-emulator` on a
    /// pty, exploration and evaluation over the wire protocol, every episode ended by a
    /// scripted person at the goal the robot reaches (what a user does by hand with a
    /// robot: README, "On a robot"); default config hardware-serial.
    #[arg(long)]
    pub robot_emulator: bool,
    /// With --robot-emulator: IR sensors the robot has, 4 or 8 (then the light is the
    /// ninth value).
    #[arg(long, default_value_t = 4, requires = "robot_emulator")]
    pub ir_sensors: usize,
}

impl DemoArgs {
    /// Runs the demo and prints its table (and the JSON array with `--json`).
    pub fn run(&self) -> Result<u8> {
        let builtin = if self.robot_emulator {
            "hardware-serial"
        } else {
            engram_pipeline::DEFAULT_CONFIG
        };
        let mut set = self.set.clone();
        if let Some(t) = &self.task {
            set.insert(0, format!("task={t:?}"));
        }
        let config = PipelineConfig::load_or_builtin(self.config.as_deref(), builtin, &set)?;
        let mut args = self.clone();
        if args.episodes.is_none() {
            args.episodes = Some(config.task_impl()?.explore_plan().episodes());
        }
        if self.robot_emulator && !config.source.kind.is_hardware() {
            anyhow::bail!(
                "--robot-emulator runs a robot's pipeline: the config needs source.kind = \
                 \"serial\" (the built-in hardware-serial)"
            );
        }
        engram_serial::emulator::IrLayout::with_ir_sensors(self.ir_sensors)?;
        let demo = Demo {
            args,
            config,
            robot: self
                .robot_emulator
                .then_some(crate::robot_demo::EmulatedRobot {
                    ir_sensors: self.ir_sensors,
                    onboard: None,
                }),
        };
        let results = run(&demo)?;
        if self.json {
            println!("{}", serde_json::to_string(&results)?);
        }
        Ok(crate::exit::OK)
    }
}

/// A demo about to run: its flags, its config resolved, its robot.
#[derive(Debug, Clone)]
pub struct Demo {
    /// The flags.
    pub args: DemoArgs,
    /// The pipeline config (sim, ARAVQ, executor).
    pub config: PipelineConfig,
    /// Run on the emulated robot (the hardware path) instead of the simulator source.
    pub robot: Option<crate::robot_demo::EmulatedRobot>,
}

/// One seed's robot: the config file the emulator and the pipeline share, and where its pty
/// goes.
struct RobotRun {
    robot: crate::robot_demo::EmulatedRobot,
    config_file: PathBuf,
    pty: PathBuf,
    seed: u64,
}

impl RobotRun {
    fn new(
        demo: &Demo,
        robot: &crate::robot_demo::EmulatedRobot,
        dir: &Path,
        seed: u64,
    ) -> Result<Self> {
        let config_file = dir.join("robot.toml");
        std::fs::write(&config_file, toml::to_string(&demo.config)?)
            .with_context(|| format!("writing {}", config_file.display()))?;
        Ok(Self {
            robot: robot.clone(),
            config_file,
            pty: std::env::temp_dir()
                .join(format!("engram-demo-{}-s{seed}.pty", std::process::id())),
            seed,
        })
    }

    /// Runs `work` with the robot emulator (world seed `seed`) serving and the person ending
    /// the episodes of pipeline `name`; then stops both and sweeps the pipeline's files.
    fn with_robot<T>(&self, seed: u64, name: &str, work: impl FnOnce() -> Result<T>) -> Result<T> {
        let robot =
            crate::robot_demo::Robot::start(&self.robot, &self.config_file, &self.pty, seed, name)?;
        let result = work();
        robot.stop()?;
        let _ = engram_bus::runtime::sweep(name, None);
        result
    }

    fn explore(
        &self,
        cfg: &PipelineConfig,
        seed: u64,
        session: &Path,
        run: &dyn Fn(&PipelineConfig, Option<PathBuf>) -> Result<crate::launcher::RunSummary>,
    ) -> Result<crate::launcher::RunSummary> {
        let name = format!("demo{}r{seed}", std::process::id());
        let cfg =
            crate::robot_demo::robot_config(cfg, &self.pty, &name, seed, cfg.pipeline.episodes);
        self.with_robot(seed, &name, || run(&cfg, Some(session.to_path_buf())))
    }

    fn evaluate(
        &self,
        demo: &Demo,
        sets: &[String],
        bundle: &Path,
        eval_seed: u64,
    ) -> Result<crate::eval::EvalResult> {
        let name = format!("demo{}q{}", std::process::id(), self.seed);
        let mut sets = sets.to_vec();
        sets.push(format!("pipeline.name={name}"));
        sets.push(format!("source.port={:?}", self.pty.display().to_string()));
        // The lockstep emulator's frames come faster than it announces (robot_demo::robot_config).
        sets.push("source.fast_frames=\"pass\"".into());
        self.with_robot(eval_seed, &name, || {
            crate::eval::run_with_config(
                &demo.config,
                &sets,
                bundle,
                demo.args.eval_episodes,
                eval_seed,
                false,
                true,
                None,
            )
        })
    }
}

/// One seed's figures.
#[derive(Debug, Clone, Serialize)]
pub struct SeedResult {
    /// Seed.
    pub seed: u64,
    /// Model vectors ARAVQ found.
    pub model_vectors: usize,
    /// Events per recorded episode (re-extracted).
    pub events_per_episode: f64,
    /// Training episodes used.
    pub training_episodes: usize,
    /// Iteration from which the estimate stayed at the optimum.
    pub solved_at: Option<u64>,
    /// Iteration at which the estimate first reached the optimum.
    pub reached_at: Option<u64>,
    /// The kept network's estimate.
    pub estimated_reward: f32,
    /// Training wall time of every run tried, s.
    pub training_seconds: f64,
    /// The training runs tried ([`engram_train::Restarts`]) and which one was kept.
    pub training_runs: Vec<engram_train::Attempt>,
    /// Index in `training_runs` of the kept run.
    pub kept_run: usize,
    /// Live evaluation.
    pub evaluation: engram_train::Evaluation,
    /// Evaluation seed.
    pub eval_seed: u64,
    /// Where its files are.
    pub dir: PathBuf,
}

fn one_seed(demo: &Demo, seed: u64, verbose: bool) -> Result<SeedResult> {
    let dir = if demo.args.seeds == 1 {
        demo.args.out.clone()
    } else {
        demo.args.out.join(format!("seed-{seed}"))
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let say = |s: String| {
        if verbose {
            println!("{s}");
        }
    };
    // 1. Exploration, live.
    let mut cfg = demo.config.clone();
    cfg.pipeline.seed = seed;
    cfg.pipeline.episodes = demo.args.episodes.unwrap_or(12);
    cfg.pipeline.name = format!("demo{}s{seed}", std::process::id());
    let session = dir.join("exploration.mcap");
    let robot = match &demo.robot {
        Some(r) => {
            say(format!(
                "1. online exploration on the robot: `engram robot-emulator` ({} IR + light) on a \
                 pty, {} episodes, each node its own process; a scripted person ends each \
                 episode at the goal the robot reaches",
                r.ir_sensors,
                demo.args.episodes.unwrap_or(12)
            ));
            Some(RobotRun::new(demo, r, &dir, seed)?)
        }
        None => {
            say(format!(
                "1. online exploration: {} episodes, each node its own process",
                demo.args.episodes.unwrap_or(12)
            ));
            None
        }
    };
    let run = |cfg: &PipelineConfig, record: Option<PathBuf>| {
        crate::launcher::run(
            cfg,
            &crate::launcher::RunOptions {
                quiet: !verbose,
                record,
                view: None,
            },
        )
    };
    let summary = match &robot {
        Some(r) => r.explore(&cfg, seed, &session, &run),
        None => run(&cfg, Some(session.clone())),
    }
    .with_context(|| format!("seed {seed}: exploration"))?;
    say(format!(
        "   {} frames in {:.2} s, recorded to {}",
        summary.frames,
        summary.seconds,
        session.display()
    ));

    // 2. Offline training from the file.
    let data = Dataset::from_sessions(std::slice::from_ref(&session), &DatasetOptions::default())
        .with_context(|| format!("seed {seed}: reading the exploration session"))?;
    say(format!(
        "2. ARAVQ (δ=.3, ε=.8, n=10, β=.001): {} model vectors, {:.1} events per episode (paper: 8 and 10.3)",
        data.models.len(),
        data.events_per_episode()
    ));
    data.models.save(&dir.join("model-vectors.json"))?;
    if verbose {
        let png = dir.join("fig5-events.png");
        fig5(&session, &data, &png)?;
        say(format!("   wrote {}", png.display()));
    }
    // `python:module:Class`: the Python plugin, the class in its config (as `engram train`).
    let (learner, settings) =
        crate::python_learner::map(&demo.args.learner, &demo.args.learner_config);
    let plugin = crate::train::resolve_learner(&learner, &demo.args.plugin_path)?;
    let trainer = Trainer::new(plugin, settings, data.task.behaviors().len());
    say(format!(
        "3. offline {} training by experience replay of the {} recorded episodes ({} iterations)",
        trainer.plugin().info().name,
        data.episodes.len(),
        demo.args.iterations
    ));
    let options = TrainOptions {
        iterations: demo.args.iterations,
        seed,
        augmentation: engram_train::Augmentation::recommended(),
        ..TrainOptions::default()
    };
    let search = trainer.search(
        &data,
        &options,
        &engram_train::Restarts::recommended(),
        &mut |_, _| {},
    )?;
    let report = &search.kept;
    if search.attempts.len() > 1 {
        let tried: Vec<String> = search
            .attempts
            .iter()
            .map(|a| {
                format!(
                    "{:.2}{}",
                    a.estimated_reward,
                    if a.augmented { "" } else { " (recorded only)" }
                )
            })
            .collect();
        say(format!(
            "   the first run's estimate was below the optimum, so {} runs (other starts, and without the perturbed copies): {}; kept run {}",
            tried.len(),
            tried.join(", "),
            search.kept_attempt + 1
        ));
    }
    let bundle = dir.join("policy.bundle");
    bundle_of(&trainer, &data, report).save(&bundle)?;
    let curve = vec![(format!("seed {seed}"), report.curve.clone())];
    std::fs::write(
        dir.join("learning-curve.csv"),
        engram_train::plot::curves_csv(&curve),
    )?;
    engram_train::plot::plot_curves(&dir.join("learning-curve.png"), &curve, report.optimum)?;
    say(match report.solved_at {
        Some(at) => format!(
            "   the estimate reached the optimum {:.2} at {at} iterations and stayed (paper: ~200,000), {:.2} s",
            report.optimum, report.seconds
        ),
        None => format!(
            "   the estimate did not stay at the optimum {:.2} to the end; kept the network of iteration {} (estimate {:.2})",
            report.optimum, report.kept_at, report.estimated_reward
        ),
    });
    if let (Some(at), Some(secs)) = (report.reached_at, report.reached_seconds) {
        say(format!(
            "   it first reached the optimum at {at} iterations, {secs:.2} s into training; {} iterations in {:.2} s",
            report.iterations, report.seconds
        ));
    }
    say(format!("   bundle {}", bundle.display()));

    // 3. The bundle drives the live robot.
    let eval_seed = seed + 1000;
    say(format!(
        "4. the learned policy drives the live pipeline for {} new episodes (seed {eval_seed})",
        demo.args.eval_episodes
    ));
    let mut sets = vec![];
    if !demo.args.plugin_path.is_empty() {
        let dirs: Vec<String> = demo
            .args
            .plugin_path
            .iter()
            .map(|p| format!("{:?}", p.display().to_string()))
            .collect();
        sets.push(format!("learner.plugin_path=[{}]", dirs.join(", ")));
    }
    let eval = match &robot {
        Some(r) => r.evaluate(demo, &sets, &bundle, eval_seed)?,
        None => {
            sets.push(format!("pipeline.name=demo{}e{seed}", std::process::id()));
            crate::eval::run_with_config(
                &demo.config,
                &sets,
                &bundle,
                demo.args.eval_episodes,
                eval_seed,
                false,
                true,
                None,
            )?
        }
    };
    say(format!("   {} (paper: optimal)", eval.evaluation.line()));
    Ok(SeedResult {
        seed,
        model_vectors: data.models.len(),
        events_per_episode: data.events_per_episode(),
        training_episodes: data.episodes.len(),
        solved_at: report.solved_at,
        reached_at: report.reached_at,
        estimated_reward: report.estimated_reward,
        training_seconds: search.attempts.iter().map(|a| a.seconds).sum(),
        training_runs: search.attempts.clone(),
        kept_run: search.kept_attempt,
        evaluation: eval.evaluation,
        eval_seed,
        dir,
    })
}

/// The Fig. 5-style plot of the first lamp-on episode (the first complete one when the session
/// does not know the lamp, a robot's), seen through the frozen model vectors.
fn fig5(session: &Path, data: &Dataset, png: &Path) -> Result<()> {
    let s = engram_replay::read_session(session)?;
    let episodes = engram_replay::episodes_from_messages(&s.messages, data.task.behaviors());
    // The cue's first bit set: the T-maze's lamp on.
    let Some(e) = episodes
        .iter()
        .find(|e| e.cue.is_some_and(|c| c & 1 == 1) && e.is_complete())
        .or_else(|| episodes.iter().find(|e| e.is_complete()))
    else {
        return Ok(());
    };
    let mut stage = engram_aravq::node::ExtractorStage::new(
        &data.aravq,
        Some(data.models.clone()),
        data.models.dim(),
    )?;
    let raw: Vec<Vec<f32>> = e.frames.iter().map(|f| f.values.clone()).collect();
    let winners: Vec<Option<usize>> = raw.iter().map(|f| stage.classify(f).0).collect();
    engram_aravq::plot::plot_fig5(
        png,
        &scaled(&data.aravq.scale, &raw),
        &winners,
        &data.models,
        &data
            .layout
            .sensors
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>(),
    )?;
    Ok(())
}

/// `frames` in ARAVQ's scaled units, the model vectors' (what Fig. 5 plots them against).
pub fn scaled(scale: &engram_aravq::InputScale, frames: &[Vec<f32>]) -> Vec<Vec<f32>> {
    frames
        .iter()
        .map(|f| {
            let mut out = vec![0.0; f.len()];
            scale.apply(f, &mut out);
            out
        })
        .collect()
}

/// Runs the demo; returns each seed's figures.
pub fn run(demo: &Demo) -> Result<Vec<SeedResult>> {
    std::fs::create_dir_all(&demo.args.out)
        .with_context(|| format!("creating {}", demo.args.out.display()))?;
    let seeds: Vec<u64> = (0..demo.args.seeds.max(1))
        .map(|k| demo.args.seed + k)
        .collect();
    let results = if seeds.len() == 1 {
        vec![one_seed(demo, seeds[0], true)?]
    } else {
        println!(
            "{} seeds ({}–{}), each: {} exploration episodes → {} training iterations → {} live evaluation episodes",
            seeds.len(),
            seeds[0],
            seeds[seeds.len() - 1],
            demo.args.episodes.unwrap_or(12),
            demo.args.iterations,
            demo.args.eval_episodes
        );
        let results = crate::train::on_every_core(&seeds, |&seed| {
            let r = one_seed(demo, seed, false);
            if let Ok(r) = &r {
                eprintln!(
                    "seed {seed}: {:.1} % live",
                    100.0 * r.evaluation.success_rate
                );
            }
            r
        });
        let mut out = Vec::new();
        for (seed, r) in seeds.iter().zip(results) {
            out.push(r.with_context(|| format!("seed {seed}"))?);
        }
        out
    };
    print_table(&results);
    std::fs::write(
        demo.args.out.join("report.json"),
        serde_json::to_string_pretty(&results)?,
    )?;
    println!(
        "report, sessions, bundles, curves and plots in {}",
        demo.args.out.display()
    );
    Ok(results)
}

/// The per-seed table, with the paper's figures in the first row.
pub fn print_table(results: &[SeedResult]) {
    println!();
    println!("| seed | model vectors | events/episode | estimate first 1.0 at | kept estimate | live correct | wrong | timeout |");
    println!("|---|---|---|---|---|---|---|---|");
    println!("| paper | 8 | 10.3 | ~200,000 | 1.0 | optimal | – | – |");
    for r in results {
        let e = &r.evaluation;
        println!(
            "| {} | {} | {:.1} | {} | {:.2} | {}/{} ({:.1} %) | {} | {} |",
            r.seed,
            r.model_vectors,
            r.events_per_episode,
            r.reached_at.map_or("–".to_string(), |s| s.to_string()),
            r.estimated_reward,
            e.correct,
            e.episodes,
            100.0 * e.success_rate,
            e.wrong,
            e.timeout
        );
    }
    if results.len() > 1 {
        let at_98 = results
            .iter()
            .filter(|r| r.evaluation.success_rate >= 0.98)
            .count();
        let mean = results
            .iter()
            .map(|r| r.evaluation.success_rate)
            .sum::<f64>()
            / results.len() as f64;
        println!(
            "mean live success {:.1} %; {at_98} of {} seeds at ≥ 98 %",
            100.0 * mean,
            results.len()
        );
    }
}
