//! The `engram` command: parses flags and dispatches; the work is in the crates.

mod config;
mod demo;
mod eval;
mod eval_plot;
mod keys;
mod launcher;
mod node;
mod replay_source;
mod robot_demo;
mod robot_source;
mod trace;
mod train;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

use config::PipelineConfig;

#[derive(Parser)]
#[command(
    name = "engram",
    version,
    about = "Robots that learn what to remember (Bakker et al. 2003)"
)]
struct Cli {
    /// Log more: `-v` info, `-vv` debug, `-vvv` trace (default: warnings; `RUST_LOG` overrides).
    #[arg(short = 'v', action = clap::ArgAction::Count, global = true)]
    verbosity: u8,
    #[command(subcommand)]
    command: Cmd,
}

/// Logs to stderr at the level `-v` asks for, or as `RUST_LOG` says (e.g.
/// `RUST_LOG=engram_recorder=debug`): the recorder's warnings of lost messages show by default.
fn init_tracing(verbose: u8) {
    use tracing_subscriber::EnvFilter;
    let level = match verbose {
        0 => "warn",
        1 => "info",
        2 => "debug",
        _ => "trace",
    };
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(level));
    // `try_init`: a second call (never in the binary) must not panic.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
}

#[derive(Subcommand)]
enum ConfigAction {
    /// List the built-in configs.
    List,
    /// Print a built-in config, to save and edit: `engram config show sim-tmaze > my.toml`.
    Show {
        /// Its name (`engram config list`).
        name: String,
    },
}

#[derive(Subcommand)]
enum Cmd {
    /// The paper's experiment end to end on the built-in simulator: 12 exploration episodes
    /// recorded live → offline training → 1,000 live evaluation episodes; the paper's figures
    /// beside ours.
    Demo {
        /// Where the sessions, bundles, curves, plots and report go.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Seed of exploration and training (evaluation: seed + 1000).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Run this many seeds (seed, seed+1, …) on every core and print one table.
        #[arg(long, default_value_t = 1)]
        seeds: u64,
        /// Exploration episodes (paper: 12).
        #[arg(long, default_value_t = 12)]
        episodes: u32,
        /// Offline training iterations (one iteration = one event step).
        #[arg(long, default_value_t = 1_600_000)]
        iterations: u64,
        /// Live evaluation episodes.
        #[arg(long, default_value_t = 1000)]
        eval_episodes: u32,
        /// Pipeline config; default: the built-in T-maze (configs/sim-tmaze.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The learner plugin (name or path).
        #[arg(long, default_value = "rl-lstm")]
        learner: String,
        /// The learner's configuration (TOML text for the built-ins), e.g. `preset = "paper"`.
        #[arg(long, default_value = DEMO_LEARNER_CONFIG)]
        learner_config: String,
        /// Override a pipeline config value.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Extra directories to search for learner plugins.
        #[arg(long = "plugin-path")]
        plugin_path: Vec<PathBuf>,
        /// Print the per-seed figures as one JSON array on stdout too.
        #[arg(long)]
        json: bool,
        /// The robot workflow instead of the simulator source: `engram robot-emulator` on a
        /// pty, exploration and evaluation over the wire protocol, every episode ended by a
        /// scripted person at the goal the robot reaches (what a user does by hand with a
        /// robot: README, "On a robot"); default config configs/hardware-serial.toml.
        #[arg(long)]
        robot_emulator: bool,
        /// With --robot-emulator: IR sensors the robot has, 4 or 8 (then the light is the
        /// ninth value).
        #[arg(long, default_value_t = 4, requires = "robot_emulator")]
        ir_sensors: usize,
    },
    /// Train a learner plugin offline from recorded sessions (experience replay, paper §IV);
    /// writes the policy bundle, the Fig. 6 learning curve (CSV, PNG) and a summary.
    Train {
        /// Recorded sessions (MCAP), e.g. from `engram run … --record F.mcap`.
        #[arg(required = true)]
        sessions: Vec<PathBuf>,
        /// Learner plugin: a name `engram plugins` lists, or a path to its shared library.
        #[arg(long)]
        learner: String,
        /// The learner's configuration file (its own format; TOML for the built-ins).
        #[arg(long)]
        learner_config: Option<PathBuf>,
        /// A learner setting, after the file: `--set learner.alpha=0.001`.
        #[arg(long = "set", value_name = "learner.KEY=VALUE")]
        set: Vec<String>,
        /// Iterations (event steps replayed) per seed (the paper's run: 200,000, without copies).
        #[arg(long, default_value_t = 1_600_000)]
        iterations: u64,
        /// Estimate the network every this many iterations.
        #[arg(long, default_value_t = 2_000)]
        eval_interval: u64,
        /// The learner's seed (the first one with --seeds).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Train this many seeds (seed, seed+1, …) on every core.
        #[arg(long, default_value_t = 1)]
        seeds: u64,
        /// Frozen model vectors (JSON) to re-extract the events with, instead of the sessions'
        /// final set.
        #[arg(long)]
        models: Option<PathBuf>,
        /// Perturbed copies of every recorded episode added to each training pass (fresh
        /// noise, time warp, start shift; 0: the recorded episodes only).
        #[arg(long, default_value_t = 16)]
        augment: usize,
        /// Fixed perturbed copies of every episode the estimate also judges (docs/selection.md).
        #[arg(long, default_value_t = 32)]
        estimate_copies: usize,
        /// Distinct sets of training copies, cycled pass after pass.
        #[arg(long, default_value_t = 64)]
        augment_pool: usize,
        /// The learning curve's estimator, which also chooses the network kept: first-turn (the
        /// network's first turn, judged by the recorded episodes that made the same turn) or
        /// consistency (weighted importance sampling over whole episodes). Neither reads the
        /// cue, the goal or the true pose (docs/selection.md).
        #[arg(long, default_value = "first-turn", value_parser = ["first-turn", "consistency"])]
        estimator: String,
        /// Choose only among the actions the data took in each situation (batch-constrained).
        #[arg(long)]
        constrain: bool,
        /// Output directory.
        #[arg(long, default_value = "out/train")]
        out: PathBuf,
        /// Extra directories to search for learner plugins.
        #[arg(long = "plugin-path")]
        plugin_path: Vec<PathBuf>,
        /// Print one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Evaluate a policy bundle: the live multi-process pipeline (default) or in-process on the
    /// same per-frame stage code; correct / wrong / timeout, by lamp, with a 95 % interval.
    Eval {
        /// The policy bundle (`engram train`'s output).
        #[arg(long)]
        policy: PathBuf,
        /// Pipeline config (TOML); default: the built-in T-maze (configs/sim-tmaze.toml).
        config: Option<PathBuf>,
        /// Override a config value: `--set sim.maze.corridor_width=0.375`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Episodes.
        #[arg(long, default_value_t = 1000)]
        episodes: u32,
        /// Evaluation seed; default: the bundle's seed + 1000, one its sessions never used.
        #[arg(long)]
        seed: Option<u64>,
        /// In one process (fast) instead of the live pipeline.
        #[arg(long)]
        in_process: bool,
        /// Draw the maze from above with every episode's path, coloured by outcome, into this
        /// PNG (the true pose: in-process the simulator's, live its `true_pose` topic; a session
        /// without one: the odometry from the nominal start).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Extra directories to search for the bundle's learner plugin.
        #[arg(long = "plugin-path")]
        plugin_path: Vec<PathBuf>,
        /// Print one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Run a pipeline: every node as its own process, joined by iceoryx2.
    Run {
        /// Pipeline config (TOML).
        config: PathBuf,
        /// Override a config value: `--set sim.maze.corridor_width=0.6`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Episodes to run (overrides pipeline.episodes).
        #[arg(long)]
        episodes: Option<u32>,
        /// Print one JSON object with the summary instead of lines.
        #[arg(long)]
        json: bool,
        /// Put this policy bundle (`engram train`'s output) in the policy slot: its learner,
        /// checkpoint and frozen model vectors.
        #[arg(long)]
        policy: Option<PathBuf>,
        /// Extra directories to search for learner plugins.
        #[arg(long = "plugin-path")]
        plugin_path: Vec<PathBuf>,
        /// Record every topic into this MCAP file (ROS 2 profile).
        #[arg(long)]
        record: Option<PathBuf>,
        /// Serve the running pipeline for Foxglove too (`engram view`): on this port of
        /// 127.0.0.1, 8765 without a value.
        #[arg(long, value_name = "PORT", num_args = 0..=1, default_missing_value = "8765")]
        view: Option<u16>,
        /// Exit 0 even when the recording lost messages (realtime: the bus dropped what the
        /// recorder could not take in time). They are counted and reported either way.
        #[arg(long, requires = "record")]
        allow_drops: bool,
    },
    /// Record a running pipeline's topics into an MCAP file until Ctrl-C (or N episodes).
    Record {
        /// Output file.
        output: PathBuf,
        /// Pipeline name.
        #[arg(long, default_value = "tmaze")]
        pipeline: String,
        /// Stop after this many episodes ended.
        #[arg(long)]
        episodes: Option<u32>,
    },
    /// Republish a recorded session on the bus.
    Replay {
        /// Session file.
        file: PathBuf,
        /// Pipeline to publish on.
        #[arg(long, default_value = "tmaze")]
        pipeline: String,
        /// Speed factor over the original timing.
        #[arg(long, default_value_t = 1.0, conflicts_with = "max")]
        rate: f64,
        /// As fast as possible.
        #[arg(long)]
        max: bool,
        /// Start again at the end.
        #[arg(long = "loop")]
        looping: bool,
        /// Only these topics.
        #[arg(long, num_args = 1..)]
        topics: Vec<String>,
    },
    /// Channels, counts, duration, episodes, events per episode and model vectors of a session.
    Inspect {
        /// Session file.
        file: PathBuf,
        /// One JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Write a complete, indexed copy of a damaged (e.g. killed) session: every whole chunk.
    Recover {
        /// Damaged session.
        input: PathBuf,
        /// Repaired copy.
        output: PathBuf,
    },
    /// List the learner plugins found, with their ABI and description.
    Plugins {
        /// A plugin file to check, or a directory to search, instead of the search path.
        path: Option<PathBuf>,
        /// Extra directories to search.
        #[arg(long = "plugin-path")]
        plugin_path: Vec<PathBuf>,
    },
    /// Run one process of a pipeline (the launcher does this for you).
    Node {
        /// Which node.
        kind: node::NodeKind,
        /// Resolved pipeline config.
        #[arg(long)]
        config: PathBuf,
        /// Write the node's report (counts, digests) here as JSON at exit.
        #[arg(long)]
        report: Option<PathBuf>,
        /// The recorder's output file.
        #[arg(long)]
        output: Option<PathBuf>,
        /// A recorder is part of the pipeline (the source waits for it).
        #[arg(long)]
        recording: bool,
        /// Started by `engram run` (the source waits for the launcher too).
        #[arg(long)]
        launched: bool,
        /// The simulator's first episode number (`engram run` resumes a rejoined half so).
        #[arg(long, default_value_t = 0)]
        first_episode: u32,
        /// The simulator's first frame seq (`engram run` resumes a rejoined half so).
        #[arg(long, default_value_t = 0)]
        first_seq: u64,
    },
    /// ARAVQ's view of a session: model vectors, events per episode, a Fig. 5-style PNG. Of a
    /// recording (`engram events F.mcap`), or of a fresh in-process simulator run.
    Events {
        /// A recorded session (MCAP); without it the simulator runs in-process.
        session: Option<PathBuf>,
        /// Pipeline config (TOML). Default: the config recorded in the session, or the built-in
        /// config engram ships (`configs/sim-tmaze.toml`, built in).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Override a config value.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Episodes to run.
        #[arg(long, default_value_t = 12)]
        episodes: u32,
        /// Write the Fig. 5-style plot of the first light-on episode here.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Print every event (episode, frame, winner).
        #[arg(long)]
        verbose: bool,
    },
    /// A person gives a reward on a real robot (the paper's experimenter): an `episode` message
    /// at the pipeline's newest frame; with --end-episode it also ends the episode (the robot is
    /// then carried back to the start).
    Reward {
        /// The reward, e.g. 1 or -0.5.
        #[arg(allow_hyphen_values = true)]
        value: f32,
        /// End the episode with this reward.
        #[arg(long)]
        end_episode: bool,
        /// The outcome recorded with --end-episode: correct, wrong, timeout or aborted.
        /// Default: correct for a reward > 0, wrong for < 0, aborted for 0.
        #[arg(long)]
        outcome: Option<String>,
        /// Pipeline name.
        #[arg(long, default_value = "tmaze")]
        pipeline: String,
        /// Longest wait for a frame of the running pipeline, ms.
        #[arg(long, default_value_t = 5000)]
        timeout_ms: u64,
    },
    /// The simulator behind the hardware wire protocol, on a pseudo-terminal or a TCP port: a
    /// robot for `source.kind = "serial"` / `"tcp"` without a robot. Prints a line per goal
    /// reached and a JSON report when stopped (Ctrl-C).
    RobotEmulator {
        /// Create a pty and link its slave at this path (removed on exit).
        #[arg(long, conflicts_with = "tcp", required_unless_present = "tcp")]
        pty: Option<PathBuf>,
        /// Listen on this host:port.
        #[arg(long)]
        tcp: Option<String>,
        /// Pipeline config whose [sim] section is the world (default: built-in T-maze).
        config: Option<PathBuf>,
        /// Override a config value (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// IR sensors announced: 4 (the simulator's) or 8 (4 more beams after the side ones; the
        /// light comes last).
        #[arg(long, default_value_t = 4)]
        ir_sensors: usize,
        /// Motors stop when no command came for this long, ms.
        #[arg(long, default_value_t = 500)]
        watchdog_ms: u64,
        /// Robot time per wall time (10 = ten times faster than real time).
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// Robot time waits for the host: each frame goes out when the last one's motor command
        /// came back (or the watchdog expired), as fast as the host answers; --speed paces it
        /// only at a goal. For tests and evaluations at machine speed.
        #[arg(long)]
        lockstep: bool,
        /// For testing a host: after every N frames send line noise, a bad CRC, a short frame,
        /// a frame of another protocol version and one with another sensor count.
        #[arg(long, value_name = "N")]
        faults_every: Option<u32>,
    },
    /// The configs built into engram (`configs/*.toml`): any command that takes a CONFIG file
    /// also takes one of these names.
    Config {
        #[command(subcommand)]
        action: ConfigAction,
    },
    /// Remove what a pipeline left in shared memory (after nodes started by hand, or a crash).
    /// Only while none of its processes runs.
    Clean {
        /// Pipeline name.
        #[arg(long, default_value = "tmaze")]
        pipeline: String,
    },
    /// List the topics on the bus of a pipeline.
    Topics {
        /// Pipeline name.
        #[arg(long, default_value = "tmaze")]
        pipeline: String,
    },
    /// Print an `iceoryx2.toml` with which iceoryx2's own tools (`iox2 service list|hz|subscribe`)
    /// see the pipeline's services: `mkdir -p config && engram iox2-config > config/iceoryx2.toml`.
    #[command(name = "iox2-config")]
    Iox2Config {
        /// Pipeline name.
        #[arg(long, default_value = "tmaze")]
        pipeline: String,
    },
    /// Serve a running pipeline live to Foxglove (WebSocket, `foxglove.websocket.v1`) until
    /// its run ends or Ctrl-C: in Foxglove, Open connection → Foxglove WebSocket →
    /// ws://localhost:8765.
    View {
        /// Pipeline name.
        #[arg(long, default_value = "tmaze")]
        pipeline: String,
        /// Port to listen on (0: any free port; the address is printed).
        #[arg(long, default_value_t = 8765)]
        port: u16,
        /// Address to listen on (0.0.0.0: other hosts too).
        #[arg(long, default_value = "127.0.0.1")]
        host: std::net::IpAddr,
        /// The pipeline's config, for the scene's maze and robot (`/scene/*`, `/tf`); default:
        /// the built-in T-maze (configs/sim-tmaze.toml).
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Print every message on a topic until Ctrl-C.
    Echo {
        /// sensors | odometry | events | actions | motor | episode
        topic: String,
        /// Pipeline name.
        #[arg(long, default_value = "tmaze")]
        pipeline: String,
        /// Stop after this many messages.
        #[arg(long)]
        count: Option<u64>,
    },
}

/// The demo's learner settings (README "Choices we made").
const DEMO_LEARNER_CONFIG: &str = "alpha = 0.001\nencoding = \"vector\"";

/// Exit codes (README, "Exit codes"). clap uses 2 for a usage error.
mod exit {
    /// Everything worked.
    pub const OK: u8 = 0;
    /// An error: bad config or arguments, I/O, a node died, a live pipeline of that name, ….
    pub const FAILURE: u8 = 1;
    /// The session file is damaged: `inspect` described, `replay` replayed and `recover` copied
    /// its whole part.
    pub const DAMAGED: u8 = 3;
    /// A recording lost messages (`run --record` without `--allow-drops`, `record`, or
    /// `inspect` of a file whose recorder counted losses).
    pub const LOST: u8 = 4;
    /// `node bridge`: the peer half was lost (`engram run` restarts the half when
    /// `bridge.rejoin_ms` > 0, else stops it with 1).
    pub const PEER_LOST: u8 = 5;
    /// Stopped by Ctrl-C (SIGINT) or SIGTERM; `run` printed its summary first.
    pub const INTERRUPTED: u8 = 130;
}

/// The learners linked into `engram`: found by name through the same plugin ABI (vtable and
/// checks) as a plugin file, without `dlopen` (engram_plugin::register_builtin has the rule for
/// a file of the same name).
fn register_builtin_learners() {
    for vtable in [
        engram_rl_lstm::engram_learner_vtable(),
        engram_memoryless::engram_learner_vtable(),
    ] {
        if let Err(e) = engram_plugin::register_builtin(vtable) {
            eprintln!("engram: a built-in learner is unusable: {e}");
        }
    }
}

fn main() -> ExitCode {
    // Default SIGPIPE: `engram events | head` ends quietly instead of panicking on a closed pipe.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    let cli = Cli::parse();
    init_tracing(cli.verbosity);
    register_builtin_learners();
    match run(cli) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("engram: {}", render(&e));
            ExitCode::from(exit::FAILURE)
        }
    }
}

/// The error and its causes, each cause once: many messages already quote their source
/// (`cannot open plugin P: <loader's message>`), so a cause already in the text is skipped.
fn render(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if !text.contains(&c) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&c);
        }
    }
    text
}

fn run(cli: Cli) -> Result<u8> {
    match cli.command {
        Cmd::Run {
            config,
            mut set,
            episodes,
            json,
            policy,
            plugin_path,
            record,
            view,
            allow_drops,
        } => {
            if let Some(bundle) = policy {
                // Checked here, so a bad file fails before any process starts.
                engram_train::Bundle::load(&bundle)?;
                let bundle = std::path::absolute(&bundle).unwrap_or(bundle);
                set.push("policy.kind=learner".into());
                set.push(format!(
                    "learner.bundle={}",
                    toml_string(&bundle.display().to_string())
                ));
            }
            if !plugin_path.is_empty() {
                let dirs: Vec<String> = plugin_path
                    .iter()
                    .map(|p| {
                        toml_string(
                            &std::path::absolute(p)
                                .unwrap_or(p.clone())
                                .display()
                                .to_string(),
                        )
                    })
                    .collect();
                set.push(format!("learner.plugin_path=[{}]", dirs.join(", ")));
            }
            if let Some(n) = episodes {
                set.push(format!("pipeline.episodes={n}"));
            }
            let cfg = PipelineConfig::load(&config, &set)?;
            let summary = launcher::run(
                &cfg,
                &launcher::RunOptions {
                    quiet: json,
                    record,
                    view: view.map(|port| std::net::SocketAddr::from(([127, 0, 0, 1], port))),
                },
            )?;
            if json {
                println!("{}", serde_json::to_string(&summary)?);
            } else {
                print_summary(&summary);
            }
            if summary.interrupted {
                eprintln!(
                    "engram: interrupted after {} episodes",
                    summary.episodes.len()
                );
                return Ok(exit::INTERRUPTED);
            }
            if let Some(r) = summary.recording.as_ref().filter(|r| r.lost > 0) {
                eprintln!(
                    "engram: the recording {} lost {} messages ({}){}",
                    r.file.display(),
                    r.lost,
                    r.describe_losses(),
                    if allow_drops {
                        "; accepted (--allow-drops)"
                    } else {
                        "; lockstep records losslessly, or pass --allow-drops to accept losses"
                    }
                );
                if !allow_drops {
                    return Ok(exit::LOST);
                }
            }
            Ok(exit::OK)
        }
        Cmd::Eval {
            policy,
            config,
            set,
            episodes,
            seed,
            in_process,
            plot,
            plugin_path,
            json,
        } => {
            let r = eval::run(&eval::EvalArgs {
                policy,
                config,
                set,
                episodes,
                seed,
                in_process,
                plugin_path,
                quiet: json,
                plot,
            })?;
            if json {
                println!("{}", serde_json::to_string(&r)?);
            } else {
                eval::print(&r);
            }
            Ok(exit::OK)
        }
        Cmd::Train {
            sessions,
            learner,
            learner_config,
            set,
            iterations,
            eval_interval,
            seed,
            seeds,
            models,
            augment,
            estimate_copies,
            augment_pool,
            estimator,
            constrain,
            out,
            plugin_path,
            json,
        } => {
            let args = train::TrainArgs {
                augmentation: engram_train::Augmentation {
                    copies: augment,
                    estimate_copies,
                    pool: augment_pool,
                    ..Default::default()
                },
                estimator: if estimator == "consistency" {
                    engram_train::Estimator::Consistency
                } else {
                    engram_train::Estimator::FirstTurn
                },
                constrain,
                sessions,
                learner,
                learner_config: train::learner_config_text(learner_config.as_deref(), &set)?,
                iterations,
                eval_interval,
                seed,
                seeds,
                out,
                plugin_path,
                models,
            };
            let (data, runs) = train::run(&args)?;
            if json {
                println!("{}", train::to_json(&args, &data, &runs));
            } else {
                train::print(&data, &runs);
            }
            Ok(exit::OK)
        }
        Cmd::Demo {
            out,
            seed,
            seeds,
            iterations,
            eval_episodes,
            config,
            learner,
            learner_config,
            set,
            episodes,
            plugin_path,
            json,
            robot_emulator,
            ir_sensors,
        } => {
            let config = match (&config, robot_emulator) {
                (None, true) => config::PipelineConfig::builtin("hardware-serial", &set)?,
                _ => eval::load_config(config.as_deref(), &set)?,
            };
            if robot_emulator && !config.source.kind.is_hardware() {
                anyhow::bail!(
                    "--robot-emulator runs a robot's pipeline: the config needs source.kind = \
                     \"serial\" (configs/hardware-serial.toml)"
                );
            }
            engram_serial::emulator::IrLayout::with_ir_sensors(ir_sensors)?;
            let results = demo::run(&demo::DemoArgs {
                robot: robot_emulator.then_some(robot_demo::EmulatedRobot { ir_sensors }),
                config,
                out,
                seed,
                seeds,
                episodes,
                iterations,
                eval_episodes,
                learner,
                learner_config,
                plugin_path,
            })?;
            if json {
                println!("{}", serde_json::to_string(&results)?);
            }
            Ok(exit::OK)
        }
        Cmd::Node {
            kind,
            config,
            report,
            output,
            recording,
            launched,
            first_episode,
            first_seq,
        } => {
            match node::run(
                kind,
                &config,
                report.as_deref(),
                output.as_deref(),
                recording,
                launched,
                (first_episode, first_seq),
            ) {
                Ok(()) => Ok(exit::OK),
                // Said apart from other failures: `engram run` may restart the half for it.
                Err(e)
                    if matches!(
                        e.downcast_ref::<engram_bridge::BridgeError>(),
                        Some(engram_bridge::BridgeError::PeerLost { .. })
                    ) =>
                {
                    eprintln!("engram: {}", render(&e));
                    Ok(exit::PEER_LOST)
                }
                Err(e) => Err(e),
            }
        }
        Cmd::Record {
            output,
            pipeline,
            episodes,
        } => {
            engram_bus::shutdown::install_handler();
            let mut options = engram_recorder::RecorderOptions::new(pipeline.clone(), output);
            options.stop_after_episodes = episodes;
            let s = engram_recorder::run_recorder(options)?;
            println!(
                "{}: {} messages in {} chunks, {} lost",
                s.path.display(),
                s.total_messages(),
                s.chunks,
                s.lost(),
            );
            if s.lost() > 0 {
                let per: Vec<String> = s
                    .topics
                    .iter()
                    .filter(|(_, t)| t.lost > 0)
                    .map(|(n, t)| format!("{n} {}", t.lost))
                    .collect();
                eprintln!(
                    "engram: the bus dropped {} messages before the recorder took them ({})",
                    s.lost(),
                    per.join(", ")
                );
                return Ok(exit::LOST);
            }
            Ok(exit::OK)
        }
        Cmd::Replay {
            file,
            pipeline,
            rate,
            max,
            looping,
            topics,
        } => {
            engram_bus::shutdown::install_handler();
            let mut options = engram_replay::ReplayOptions::new(file.clone(), pipeline.clone());
            options.speed = if max {
                engram_replay::Speed::Max
            } else {
                engram_replay::Speed::Rate(rate)
            };
            options.looping = looping;
            for t in &topics {
                let ch = engram_bus::schema::Channel::from_name(t).map_err(|_| {
                    anyhow::anyhow!(
                        "unknown topic `{t}`; topics: {}",
                        engram_bus::topics::ALL.join(", ")
                    )
                })?;
                options.channels.push(ch);
            }
            let s = engram_replay::run_replay(options)?;
            println!("{}", serde_json::to_string(&s)?);
            if let Some(d) = &s.damage {
                eprintln!(
                    "engram: {} is damaged; its whole part was replayed: {d}",
                    file.display()
                );
                return Ok(exit::DAMAGED);
            }
            Ok(if s.interrupted {
                exit::INTERRUPTED
            } else {
                exit::OK
            })
        }
        Cmd::Inspect { file, json } => {
            let i = engram_replay::inspect(&file)?;
            if json {
                println!("{}", i.to_json());
            } else {
                print!("{}", i.to_text());
            }
            Ok(if i.damage.is_some() {
                exit::DAMAGED
            } else if i.lost.values().any(|&n| n > 0) {
                exit::LOST
            } else {
                exit::OK
            })
        }
        Cmd::Recover { input, output } => {
            let s = engram_replay::recover(&input, &output)?;
            print!("{}", s.to_text(&input, &output));
            Ok(if s.is_damaged() {
                exit::DAMAGED
            } else {
                exit::OK
            })
        }
        Cmd::Events {
            session,
            config,
            set,
            episodes,
            plot,
            json,
            verbose,
        } => {
            let cfg = match (&config, &session) {
                (Some(path), _) => PipelineConfig::load(path, &set)?,
                (None, Some(path)) => PipelineConfig::of_session(path, &set)?,
                (None, None) => eval::load_config(None, &set)?,
            };
            let s = match session {
                Some(path) => trace::from_recording(&path, &cfg)?,
                None => trace::explore(&cfg, episodes)?,
            };
            events(s, &cfg.aravq.scale, plot, json, verbose)?;
            Ok(exit::OK)
        }
        Cmd::Plugins { path, plugin_path } => {
            plugins(path, plugin_path)?;
            Ok(exit::OK)
        }
        Cmd::Reward {
            value,
            end_episode,
            outcome,
            pipeline,
            timeout_ms,
        } => {
            let msg = robot_source::give_reward(
                &pipeline,
                value,
                end_episode.then_some(outcome.as_deref()),
                std::time::Duration::from_millis(timeout_ms),
            )?;
            println!(
                "{} {:+} at frame {} of episode {}",
                if end_episode {
                    "ended episode with reward"
                } else {
                    "reward"
                },
                msg.reward,
                msg.seq,
                msg.episode
            );
            Ok(exit::OK)
        }
        Cmd::RobotEmulator {
            pty,
            tcp,
            config,
            set,
            ir_sensors,
            watchdog_ms,
            speed,
            lockstep,
            faults_every,
        } => {
            let at = match (pty, tcp) {
                (Some(p), _) => engram_serial::emulator::Serve::Pty(p),
                (None, Some(a)) => engram_serial::emulator::Serve::Tcp(a),
                (None, None) => unreachable!("clap requires one"),
            };
            let config = match config {
                Some(p) => PipelineConfig::load(&p, &set)?,
                None => PipelineConfig::parse("built-in", "", &set)?,
            };
            let mut options = robot_source::emulator_options(
                &config,
                ir_sensors,
                watchdog_ms,
                speed,
                faults_every,
            )?;
            options.lockstep = lockstep;
            robot_source::emulate(&config, &at, options)?;
            Ok(exit::OK)
        }
        Cmd::Config { action } => {
            match action {
                ConfigAction::List => {
                    for (name, _) in config::BUILTIN_CONFIGS {
                        println!("{name}");
                    }
                }
                ConfigAction::Show { name } => match config::builtin_config(&name) {
                    Some(text) => print!("{text}"),
                    None => anyhow::bail!(
                        "no built-in config named `{name}`; the built-in configs: {}",
                        config::BUILTIN_CONFIGS
                            .iter()
                            .map(|(n, _)| *n)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                },
            }
            Ok(exit::OK)
        }
        Cmd::Clean { pipeline } => {
            let removed = launcher::clean(&pipeline)?;
            println!("removed {removed} files of pipeline {pipeline}");
            Ok(exit::OK)
        }
        Cmd::Topics { pipeline } => {
            for t in engram_bus::topics::list(&pipeline)? {
                println!("{:<32} {}", t.service, t.pattern);
            }
            Ok(exit::OK)
        }
        Cmd::View {
            pipeline,
            port,
            host,
            config,
        } => {
            let config = eval::load_config(config.as_deref(), &[])?;
            let scene = config.pipeline.scene.then(|| node::scene_geometry(&config));
            view(pipeline, std::net::SocketAddr::new(host, port), scene)?;
            Ok(exit::OK)
        }
        Cmd::Iox2Config { pipeline } => {
            print!("{}", engram_bus::iceoryx2_toml(&pipeline)?);
            Ok(exit::OK)
        }
        Cmd::Echo {
            topic,
            pipeline,
            count,
        } => {
            echo(&pipeline, &topic, count)?;
            Ok(exit::OK)
        }
    }
}

fn print_summary(s: &launcher::RunSummary) {
    let n = s.episodes.len();
    use engram_bus::Outcome;
    let count = |o: Outcome| s.episodes.iter().filter(|e| e.outcome == o).count();
    println!(
        "{n} episodes: {} correct, {} wrong, {} timeout; {} frames in {:.2} s ({:.0} frames/s)",
        count(Outcome::Correct),
        count(Outcome::Wrong),
        count(Outcome::Timeout),
        s.frames,
        s.seconds,
        s.frames_per_second
    );
    for r in &s.nodes {
        if !r.notes.is_empty() {
            let notes: Vec<String> = r.notes.iter().map(|(k, v)| format!("{k} {v}")).collect();
            println!("  {:<9} {}", r.node, notes.join(", "));
        }
    }
    if s.rejoins > 0 {
        let files: Vec<String> = s
            .recordings
            .iter()
            .map(|f| f.display().to_string())
            .collect();
        println!(
            "the peer was lost and rejoined {} times{}",
            s.rejoins,
            if files.is_empty() {
                String::new()
            } else {
                format!("; recorded in turn to {}", files.join(", "))
            }
        );
    }
    if let Some(r) = &s.recording {
        let recorded: u64 = r.topics.values().map(|t| t.recorded).sum();
        if r.lost == 0 {
            println!(
                "recorded {}: {recorded} messages, every published message",
                r.file.display()
            );
        } else {
            println!(
                "recorded {}: {recorded} messages, LOST {} ({})",
                r.file.display(),
                r.lost,
                r.describe_losses()
            );
        }
    }
}

fn view(
    pipeline: String,
    addr: std::net::SocketAddr,
    scene: Option<engram_scene::SceneGeometry>,
) -> Result<()> {
    use std::io::Write;
    engram_bus::shutdown::install_handler();
    let view = engram_view::View::bind(engram_view::ViewOptions {
        pipeline: pipeline.clone(),
        addr,
        scene,
        ..Default::default()
    })?;
    println!(
        "engram view: pipeline {pipeline} on ws://{} (Foxglove: Open connection → Foxglove WebSocket)",
        view.local_addr()
    );
    std::io::stdout().flush()?;
    let s = view.serve()?;
    if s.pipeline_ended {
        println!("engram view: pipeline {pipeline} stopped");
    }
    println!(
        "{} clients; {} messages sent, {} dropped for slow clients",
        s.clients, s.sent, s.dropped
    );
    for (topic, t) in &s.topics {
        println!(
            "  {topic:<20} {} received, {} lost on the bus, {} queued, {} dropped",
            t.received, t.bus_lost, t.queued, t.dropped
        );
    }
    Ok(())
}

fn echo(pipeline: &str, topic: &str, count: Option<u64>) -> Result<()> {
    use engram_bus::*;
    let channel = schema::Channel::from_name(topic).map_err(|_| {
        anyhow::anyhow!(
            "unknown topic `{topic}`; topics: {}",
            topics::ALL.join(", ")
        )
    })?;
    shutdown::install_handler();
    let bus = Bus::open(pipeline, "echo")?;
    let sub = AnySubscriber::open(&bus, channel)?;
    let mut seen = 0u64;
    while count.is_none_or(|c| seen < c) {
        match sub.recv(None) {
            Ok(m) => println!("{}", m.debug_line()),
            Err(BusError::Shutdown) => break,
            Err(e) => return Err(e.into()),
        }
        seen += 1;
    }
    Ok(())
}

fn end_name(end: Option<engram_sim::EpisodeEnd>) -> String {
    end.map(|e| format!("{e:?}").to_lowercase())
        .unwrap_or_else(|| "unfinished".into())
}

fn events(
    s: trace::Trace,
    scale: &engram_aravq::InputScale,
    plot: Option<PathBuf>,
    json: bool,
    verbose: bool,
) -> Result<()> {
    let per: Vec<u32> = s.episodes.iter().map(|e| e.events).collect();
    let mean = per.iter().sum::<u32>() as f64 / per.len().max(1) as f64;
    let (min, max) = (
        per.iter().copied().min().unwrap_or(0),
        per.iter().copied().max().unwrap_or(0),
    );
    let models = &s.models;
    if verbose {
        for (t, f) in s.frames.iter().enumerate() {
            if f.is_event {
                println!(
                    "episode {:>3} frame {:>6} winner {:?} behavior {} mask {:03b} sensors {:.2?}",
                    f.episode, t, f.winner, f.behavior, f.feasible, f.sensors
                );
            }
        }
    }
    if let Some(path) = &plot {
        let first = s
            .episodes
            .iter()
            .find(|e| e.light)
            .map(|e| e.episode)
            .unwrap_or(0);
        let frames: Vec<&trace::FrameTrace> =
            s.frames.iter().filter(|f| f.episode == first).collect();
        let raw: Vec<Vec<f32>> = frames.iter().map(|f| f.sensors.clone()).collect();
        let winners: Vec<Option<usize>> = frames.iter().map(|f| f.winner).collect();
        engram_aravq::plot::plot_fig5(
            path,
            &demo::scaled(scale, &raw),
            &winners,
            models,
            &["IR1", "IR2", "IR3", "IR4", "light"],
        )?;
    }
    if json {
        let vectors: Vec<Vec<f32>> = models.iter().map(|v| v.to_vec()).collect();
        let eps: Vec<serde_json::Value> = s
            .episodes
            .iter()
            .map(|e| serde_json::json!({"episode": e.episode, "light": e.light, "end": end_name(e.end), "frames": e.frames, "events": e.events}))
            .collect();
        println!(
            "{}",
            serde_json::json!({"model_vectors": vectors, "events_per_episode": {"mean": mean, "min": min, "max": max}, "episodes": eps, "rejected": s.rejected})
        );
        return Ok(());
    }
    println!("{} model vectors:", models.len());
    for (i, v) in models.iter().enumerate() {
        println!("  m{i}: {:.2?}", v);
    }
    println!(
        "events per episode over {} episodes: mean {mean:.1}, min {min}, max {max}",
        per.len()
    );
    for e in &s.episodes {
        println!(
            "  episode {:>3}  light {:<3}  {:<8}  frames {:>4}  events {}",
            e.episode,
            if e.light { "on" } else { "off" },
            end_name(e.end),
            e.frames,
            e.events
        );
    }
    if let Some(p) = plot {
        println!("wrote {}", p.display());
    }
    Ok(())
}

fn toml_string(s: &str) -> String {
    format!("{:?}", s)
}

fn plugins(path: Option<PathBuf>, plugin_path: Vec<PathBuf>) -> Result<()> {
    let print = |i: &engram_plugin::PluginInfo| {
        println!(
            "{:<14} {:<8} abi {}  actions ≤{:<3} {}\n               {}",
            i.name,
            i.version,
            i.abi_version,
            i.max_actions,
            i.description,
            i.path.display()
        );
    };
    if let Some(p) = &path {
        if p.is_file() {
            let plugin = engram_plugin::LearnerPlugin::load(p)?;
            print(plugin.info());
            return Ok(());
        }
    }
    let dirs = match path {
        Some(p) => vec![p],
        None => engram_plugin::search_path(&plugin_path),
    };
    let found = engram_plugin::discover(&dirs);
    println!(
        "engram hosts learner ABI {}; built-ins first, then the files found",
        engram_plugin::abi::ABI_VERSION
    );
    for p in &found.plugins {
        print(p.info());
    }
    for r in &found.rejected {
        println!("rejected {}: {}", r.path.display(), r.error);
    }
    if found.plugins.is_empty() {
        println!(
            "no learner plugins in {}",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(())
}
