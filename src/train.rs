//! `engram train`: offline training of a learner plugin from recorded sessions (the work is in
//! engram-train; this is flags, progress and files).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use anyhow::{Context, Result};
use engram_plugin::{LearnerPlugin, PluginError};
use engram_train::{bundle_of, Dataset, DatasetOptions, TrainOptions, TrainReport, Trainer};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use serde::Serialize;

/// The demo's learner settings (README "Choices we made"): α = 0.001 on the model vector;
/// 8 memory cells and 6 hidden units (the plugin's defaults are 4 and 3), which the long
/// corridor's memory needs; and γ = 0.98, λ = 0.95 (the paper's 0.95 and 0.8), whose longer
/// traces the double T-maze's first decision needs (docs/tasks-results.md).
pub const DEMO_LEARNER_CONFIG: &str =
    "alpha = 0.001\nencoding = \"vector\"\ncells = 8\nhidden = 6\ngamma = 0.98\nlambda = 0.95";

/// `engram train`: a learner plugin trained offline from recorded sessions.
#[derive(Debug, Clone, clap::Args)]
pub struct TrainArgs {
    /// Recorded sessions (MCAP), e.g. from `engram run … --record F.mcap`.
    #[arg(required = true)]
    pub sessions: Vec<PathBuf>,
    /// Learner plugin: a name `engram plugins` lists, a path to its shared library, or
    /// `python:module:Class` (a Python class, run by the plugin `python`).
    #[arg(long)]
    pub learner: String,
    /// The learner's configuration file (its own format; TOML for the built-ins).
    #[arg(long)]
    pub learner_config: Option<PathBuf>,
    /// A learner setting, after the file: `--set learner.alpha=0.001`.
    #[arg(long = "set", value_name = "learner.KEY=VALUE")]
    pub set: Vec<String>,
    /// Iterations (event steps replayed) per seed (the paper's run: 200,000, without copies).
    #[arg(long, default_value_t = 1_600_000)]
    pub iterations: u64,
    /// Estimate the network every this many iterations.
    #[arg(long, default_value_t = 2_000)]
    pub eval_interval: u64,
    /// The learner's seed (the first one with --seeds).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Train this many seeds (seed, seed+1, …) on every core.
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// Frozen model vectors (JSON) to re-extract the events with, instead of the sessions'
    /// final set.
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Perturbed copies of every recorded episode added to each training pass (fresh
    /// noise, time warp, start shift; 0: the recorded episodes only).
    #[arg(long, default_value_t = 16)]
    pub augment: usize,
    /// Fixed perturbed copies of every episode the estimate also judges (docs/selection.md).
    #[arg(long, default_value_t = 32)]
    pub estimate_copies: usize,
    /// Distinct sets of training copies, cycled pass after pass.
    #[arg(long, default_value_t = 64)]
    pub augment_pool: usize,
    /// The learning curve's estimator, which also chooses the network kept: first-turn (the
    /// network's first switch, judged by the recorded episodes that made the same one),
    /// switches:N (its first N switches, likewise) or consistency (weighted importance
    /// sampling over whole episodes); default: the one the sessions' task asks for. None reads
    /// the cue, the goal or the true pose (docs/selection.md).
    #[arg(long, value_parser = parse_estimator)]
    pub estimator: Option<String>,
    /// Choose only among the actions the data took in each situation (batch-constrained).
    #[arg(long)]
    pub constrain: bool,
    /// Initialisations of the learner tried, in turn, until one keeps a network at the optimum
    /// estimate; the best estimate is kept (1: one run).
    #[arg(long, default_value_t = engram_train::Restarts::recommended().starts)]
    pub starts: u32,
    /// Do not also try each start on the recorded episodes without perturbed copies.
    #[arg(long)]
    pub no_unaugmented: bool,
    /// Output directory.
    #[arg(long, default_value = "out/train")]
    pub out: PathBuf,
    /// Extra directories to search for learner plugins.
    #[arg(long = "plugin-path")]
    pub plugin_path: Vec<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

impl TrainArgs {
    /// Runs `engram train` and prints what it made.
    pub fn run(&self) -> Result<u8> {
        let (data, runs) = run(self)?;
        if self.json {
            println!("{}", to_json(self, &data, &runs));
        } else {
            print(&data, &runs);
        }
        Ok(crate::exit::OK)
    }

    /// The perturbed copies asked for.
    fn augmentation(&self) -> engram_train::Augmentation {
        engram_train::Augmentation {
            copies: self.augment,
            estimate_copies: self.estimate_copies,
            pool: self.augment_pool,
            ..Default::default()
        }
    }

    /// The runs tried per seed.
    fn restarts(&self) -> engram_train::Restarts {
        engram_train::Restarts {
            starts: self.starts,
            unaugmented: !self.no_unaugmented,
        }
    }

    /// The estimator asked for (checked by [`parse_estimator`]).
    fn estimator(&self) -> Option<engram_train::Estimator> {
        self.estimator.as_deref().map(|e| match e {
            "consistency" => engram_train::Estimator::Consistency,
            "first-turn" => engram_train::Estimator::FirstTurn,
            n => engram_train::Estimator::Switches(
                n.trim_start_matches("switches:").parse().unwrap_or(1),
            ),
        })
    }

    /// The learner's settings: `--learner-config`'s text with every `--set learner.KEY=VALUE`.
    fn learner_settings(&self) -> Result<String> {
        let (origin, text) = match &self.learner_config {
            Some(f) => (
                f.display().to_string(),
                std::fs::read_to_string(f)
                    .with_context(|| format!("reading the learner config {}", f.display()))?,
            ),
            None => ("(no --learner-config)".to_string(), String::new()),
        };
        Ok(engram_pipeline::overrides::apply_section(
            &origin, &text, "learner", &self.set,
        )?)
    }
}

/// One seed's result, as printed and written.
#[derive(Debug, Clone, Serialize)]
pub struct SeedRun {
    /// The seed.
    pub seed: u64,
    /// Iterations replayed.
    pub iterations: u64,
    /// Iteration from which the estimate stayed at the optimum (null: never).
    pub solved_at: Option<u64>,
    /// The kept network's estimate.
    pub estimated_reward: f32,
    /// Iteration the kept network was taken at.
    pub kept_at: u64,
    /// Iteration at which the estimate first reached the optimum.
    pub reached_at: Option<u64>,
    /// Wall time to `reached_at`, s.
    pub reached_seconds: Option<f64>,
    /// The best estimate the data allows.
    pub optimum: f32,
    /// Wall time of every run tried, s.
    pub seconds: f64,
    /// Learning iterations per second.
    pub iterations_per_second: f64,
    /// The bundle written.
    pub bundle: PathBuf,
    /// The kept network's learner seed.
    pub learner_seed: u64,
    /// Index in `tried` of the kept run.
    pub kept_run: usize,
    /// Every run tried ([`engram_train::Restarts`]).
    pub tried: Vec<engram_train::Attempt>,
    /// The kept run's learning curve.
    #[serde(skip)]
    pub report: TrainReport,
}

/// `job` of every item on every core (a queue the cores take from), the results in the items'
/// order: the same as running them one after another.
pub fn on_every_core<I: Sync, T: Send>(items: &[I], job: impl Fn(&I) -> T + Sync) -> Vec<T> {
    let slots: Mutex<Vec<Option<T>>> = Mutex::new(items.iter().map(|_| None).collect());
    let next = AtomicUsize::new(0);
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(items.len());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(item) = items.get(i) else { break };
                let r = job(item);
                slots.lock().expect("no panic while locked")[i] = Some(r);
            });
        }
    });
    slots
        .into_inner()
        .expect("threads joined")
        .into_iter()
        .map(|r| r.expect("every item ran"))
        .collect()
}

/// Resolves a learner by name or path; a name that matches nothing says what was found and
/// what was rejected, and why.
pub fn resolve_learner(name_or_path: &str, plugin_path: &[PathBuf]) -> Result<LearnerPlugin> {
    let dirs = engram_plugin::search_path(plugin_path);
    match engram_plugin::resolve(name_or_path, &dirs) {
        Ok(p) => Ok(p),
        Err(e @ PluginError::NotFound { .. }) => {
            let found = engram_plugin::discover(&dirs);
            let mut text = e.to_string();
            if !found.rejected.is_empty() {
                text.push_str("; rejected:");
                for r in &found.rejected {
                    text.push_str(&format!("\n  {}: {}", r.path.display(), r.error));
                }
            }
            text.push_str(
                "\n(the built-in learners are rl-lstm and memoryless; for a plugin file add its \
                 directory with --plugin-path or ENGRAM_PLUGIN_PATH, or give its path)",
            );
            if name_or_path == crate::python_learner::PLUGIN {
                text.push_str(crate::python_learner::NOT_FOUND_HINT);
            }
            Err(anyhow::anyhow!(text))
        }
        Err(e) => Err(e.into()),
    }
}

fn bar_style() -> ProgressStyle {
    ProgressStyle::with_template(
        "{prefix:>8} [{bar:30}] {pos}/{len} iterations  {msg}  ({elapsed}, eta {eta})",
    )
    .expect("a valid template")
    .progress_chars("=> ")
}

/// Runs `engram train`; returns each seed's run. Progress goes to stderr only on a terminal.
pub fn run(args: &TrainArgs) -> Result<(Dataset, Vec<SeedRun>)> {
    let mut options = DatasetOptions::default();
    if let Some(m) = &args.models {
        options.models = Some(engram_aravq::ModelSet::load(m)?);
    }
    let data = Dataset::from_sessions(&args.sessions, &options)?;
    // `python:module:Class`: the Python plugin, the class in its config.
    let (learner, settings) = crate::python_learner::map(&args.learner, &args.learner_settings()?);
    let plugin = resolve_learner(&learner, &args.plugin_path)?;
    let n_actions = data.task.behaviors().len();
    let trainer = Trainer::new(plugin, settings, n_actions);
    // Refuse a bad config (unknown key, bad value) before any thread starts.
    trainer
        .plugin()
        .create(&data.spec(n_actions, args.seed), trainer.config())
        .with_context(|| format!("learner `{}`", trainer.plugin().info().name))?;
    if args.seeds == 0 {
        anyhow::bail!("--seeds 0: train at least one seed");
    }
    if args.starts == 0 {
        anyhow::bail!("--starts 0: train at least one start");
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let seeds: Vec<u64> = (0..args.seeds).map(|k| args.seed + k).collect();
    let tty = std::io::stderr().is_terminal();
    let multi = MultiProgress::new();
    let results = on_every_core(&seeds, |&seed| {
        let bar = if tty {
            let b = multi.add(ProgressBar::new(args.iterations));
            b.set_style(bar_style());
            b.set_prefix(format!("seed {seed}"));
            b
        } else {
            ProgressBar::hidden()
        };
        let options = TrainOptions {
            iterations: args.iterations,
            eval_interval: args.eval_interval,
            keep_best: true,
            seed,
            augmentation: args.augmentation(),
            estimator: args.estimator(),
            constrain: args.constrain,
            new_switches: true,
            learner_seed: None,
        };
        let report = trainer
            .search(&data, &options, &args.restarts(), &mut |run, p| {
                bar.set_position(p.iteration);
                bar.set_message(format!(
                    "run {}: estimate {:+.2} (best {:+.2}, {:.0} % of episodes agree)",
                    run + 1,
                    p.estimate.reward,
                    p.best,
                    100.0 * p.estimate.coverage
                ));
            })
            .map_err(anyhow::Error::from);
        bar.finish_and_clear();
        report
    });
    let mut runs = Vec::new();
    for (seed, r) in seeds.iter().zip(results) {
        let search = r.with_context(|| format!("training seed {seed}"))?;
        let report = search.kept;
        let name = if args.seeds == 1 {
            "policy.bundle".to_string()
        } else {
            format!("policy-seed{seed}.bundle")
        };
        let path = args.out.join(name);
        bundle_of(&trainer, &data, &report).save(&path)?;
        runs.push(SeedRun {
            seed: *seed,
            iterations: report.iterations,
            solved_at: report.solved_at,
            estimated_reward: report.estimated_reward,
            kept_at: report.kept_at,
            reached_at: report.reached_at,
            reached_seconds: report.reached_seconds,
            optimum: report.optimum,
            seconds: search.attempts.iter().map(|a| a.seconds).sum(),
            iterations_per_second: report.iterations_per_second,
            bundle: path,
            learner_seed: report.learner_seed,
            kept_run: search.kept_attempt,
            tried: search.attempts,
            report,
        });
    }
    let curves: Vec<(String, Vec<engram_train::CurvePoint>)> = runs
        .iter()
        .map(|r| (format!("seed {}", r.seed), r.report.curve.clone()))
        .collect();
    let csv = args.out.join("learning-curve.csv");
    std::fs::write(&csv, engram_train::plot::curves_csv(&curves))
        .with_context(|| format!("writing {}", csv.display()))?;
    let optimum = runs.first().map_or(1.0, |r| r.optimum);
    engram_train::plot::plot_curves(&args.out.join("learning-curve.png"), &curves, optimum)?;
    Ok((data, runs))
}

/// The JSON object `engram train --json` prints.
pub fn to_json(args: &TrainArgs, data: &Dataset, runs: &[SeedRun]) -> serde_json::Value {
    let dataset = serde_json::json!({
        "sessions": data.sessions,
        "episodes": data.episodes.len(),
        "steps": data.steps(),
        "model_vectors": data.models.len(),
        "events_per_episode": data.events_per_episode(),
    });
    let first = &runs[0];
    let mut out = serde_json::json!({
        "learner": args.learner,
        "iterations": first.iterations,
        "solved_at": first.solved_at,
        "reached_at": first.reached_at,
        "reached_seconds": first.reached_seconds,
        "estimated_reward": first.estimated_reward,
        "optimum": first.optimum,
        "seconds": first.seconds,
        "iterations_per_second": first.iterations_per_second,
        "bundle": first.bundle,
        "seed": first.seed,
        "learner_seed": first.learner_seed,
        "kept_run": first.kept_run,
        "tried": first.tried,
        "curve_csv": args.out.join("learning-curve.csv"),
        "curve_png": args.out.join("learning-curve.png"),
        "dataset": dataset,
    });
    if runs.len() > 1 {
        out["runs"] = serde_json::to_value(runs).expect("runs serialize");
    }
    out
}

/// The lines `engram train` prints.
pub fn print(data: &Dataset, runs: &[SeedRun]) {
    println!(
        "dataset: {} episodes, {} event steps ({:.1} per episode), {} model vectors, from {}",
        data.episodes.len(),
        data.steps(),
        data.events_per_episode(),
        data.models.len(),
        data.sessions
            .iter()
            .map(|s| format!(
                "{} ({} episodes, sha256 {}…)",
                s.name,
                s.episodes,
                &s.sha256[..12]
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for r in runs {
        let solved = match r.solved_at {
            Some(at) => format!("reached the optimum {:.2} at {at} and stayed", r.optimum),
            None => format!("never stayed at the optimum {:.2}", r.optimum),
        };
        println!(
            "seed {}: {} iterations in {:.2} s ({:.0}/s); estimate {solved}; kept the network of iteration {} (estimate {:.2}) → {}",
            r.seed,
            r.iterations,
            r.seconds,
            r.iterations_per_second,
            r.kept_at,
            r.estimated_reward,
            r.bundle.display()
        );
        if r.tried.len() > 1 {
            println!("  runs tried (the best estimate kept, ties to the earlier):");
            for (i, a) in r.tried.iter().enumerate() {
                println!(
                    "  {} learner seed {}, {}: estimate {:.2} at {} ({:.1} s)",
                    if i == r.kept_run { "*" } else { " " },
                    a.learner_seed,
                    if a.augmented {
                        "augmented"
                    } else {
                        "recorded episodes only"
                    },
                    a.estimated_reward,
                    a.kept_at,
                    a.seconds
                );
            }
        }
    }
}

/// `--estimator`: `first-turn`, `consistency` or `switches:N` (N ≥ 1).
fn parse_estimator(text: &str) -> Result<String, String> {
    match text {
        "first-turn" | "consistency" => Ok(text.to_string()),
        _ => match text.strip_prefix("switches:").map(str::parse::<u32>) {
            Some(Ok(n)) if n >= 1 => Ok(text.to_string()),
            _ => Err(format!(
                "`{text}` is not an estimator: first-turn, switches:N (N ≥ 1) or consistency"
            )),
        },
    }
}
