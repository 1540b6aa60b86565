//! The `engram` command: parses flags and dispatches to each subcommand's `run`; the work is in
//! the crates (ARCHITECTURE.md, "The binary").

mod cmd;
mod demo;
mod eval;
mod eval_plot;
mod exit;
mod keys;
mod launcher;
mod node;
mod python_learner;
mod robot_demo;
mod scratch;
mod trace;
mod train;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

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

#[derive(Subcommand)]
enum Cmd {
    /// The paper's experiment end to end on the built-in simulator: 12 exploration episodes
    /// recorded live → offline training → 1,000 live evaluation episodes; the paper's figures
    /// beside ours.
    Demo(demo::DemoArgs),
    /// Train a learner plugin offline from recorded sessions (experience replay, paper §IV);
    /// writes the policy bundle, the Fig. 6 learning curve (CSV, PNG) and a summary.
    Train(train::TrainArgs),
    /// Evaluate a policy bundle: the live multi-process pipeline (default) or in-process on the
    /// same per-frame stage code; correct / wrong / timeout, with a 95 % interval.
    Eval(eval::EvalArgs),
    /// Run a pipeline: every node as its own process, joined by iceoryx2.
    Run(cmd::run::RunArgs),
    /// Record a running pipeline's topics into an MCAP file until Ctrl-C (or N episodes).
    Record(cmd::session::RecordArgs),
    /// Republish a recorded session on the bus.
    Replay(cmd::session::ReplayArgs),
    /// Channels, counts, duration, episodes, events per episode and model vectors of a session.
    Inspect(cmd::session::InspectArgs),
    /// Write a complete, indexed copy of a damaged (e.g. killed) session: every whole chunk.
    Recover(cmd::session::RecoverArgs),
    /// List the learner plugins found, with their origin, version and ABI.
    Plugins(cmd::plugins::PluginsArgs),
    /// Export a policy bundle as C99 for the robot's microcontroller (`--c DIR`): frozen ARAVQ,
    /// the learner's forward pass and the task's behaviors; no allocation, no I/O.
    Export(cmd::export::ExportArgs),
    /// Run one process of a pipeline (the launcher does this for you).
    Node(node::NodeArgs),
    /// ARAVQ's view of a session: model vectors, events per episode, a Fig. 5-style PNG. Of a
    /// recording (`engram events F.mcap`), or of a fresh in-process simulator run.
    Events(cmd::events::EventsArgs),
    /// A person gives a reward on a real robot (the paper's experimenter): an `episode` message
    /// at the pipeline's newest frame; with --end-episode it also ends the episode (the robot is
    /// then carried back to the start).
    Reward(cmd::reward::RewardArgs),
    /// The simulator behind the hardware wire protocol, on a pseudo-terminal or a TCP port: a
    /// robot for `source.kind = "serial"` / `"tcp"` without a robot. Prints a line per goal
    /// reached and a JSON report when stopped (Ctrl-C).
    RobotEmulator(cmd::robot_emulator::RobotEmulatorArgs),
    /// The configs built into engram (`configs/*.toml`): any command that takes a CONFIG file
    /// also takes one of these names.
    Config(cmd::config::ConfigArgs),
    /// Remove what a pipeline left in shared memory (after nodes started by hand, or a crash).
    /// Only while none of its processes runs.
    Clean(cmd::bus::CleanArgs),
    /// List the topics on the bus of a pipeline.
    Topics(cmd::bus::TopicsArgs),
    /// Print an `iceoryx2.toml` with which iceoryx2's own tools (`iox2 service list|hz|subscribe`)
    /// see the pipeline's services: `mkdir -p config && engram iox2-config > config/iceoryx2.toml`.
    #[command(name = "iox2-config")]
    Iox2Config(cmd::bus::Iox2ConfigArgs),
    /// Serve a running pipeline live to Foxglove (WebSocket, `foxglove.websocket.v1`) until
    /// its run ends or Ctrl-C: in Foxglove, Open connection → Foxglove WebSocket →
    /// ws://localhost:8765.
    View(cmd::bus::ViewArgs),
    /// Print the messages of a topic until Ctrl-C, as `ros2 topic echo` does: YAML `field: value`
    /// lines with the ROS 2 field names and `---` after each message, or one JSON object per line.
    Echo(cmd::echo::EchoArgs),
    /// This machine's headline speeds, each beside its baseline from the same run: bus hop,
    /// lockstep frames/s, recording cost, learner iterations/s, ARAVQ frames/s.
    Bench(cmd::bench::BenchArgs),
}

fn main() -> ExitCode {
    // Default SIGPIPE: `engram events | head` ends quietly instead of panicking on a closed pipe.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    let cli = Cli::parse();
    init_tracing(cli.verbosity);
    register_builtin_learners();
    let result = match cli.command {
        Cmd::Demo(a) => a.run(),
        Cmd::Train(a) => a.run(),
        Cmd::Eval(a) => a.run(),
        Cmd::Run(a) => a.run(),
        Cmd::Record(a) => a.run(),
        Cmd::Replay(a) => a.run(),
        Cmd::Inspect(a) => a.run(),
        Cmd::Recover(a) => a.run(),
        Cmd::Plugins(a) => a.run(),
        Cmd::Export(a) => a.run(),
        Cmd::Node(a) => a.run(),
        Cmd::Events(a) => a.run(),
        Cmd::Reward(a) => a.run(),
        Cmd::RobotEmulator(a) => a.run(),
        Cmd::Config(a) => a.run(),
        Cmd::Clean(a) => a.run(),
        Cmd::Topics(a) => a.run(),
        Cmd::Iox2Config(a) => a.run(),
        Cmd::View(a) => a.run(),
        Cmd::Echo(a) => a.run(),
        Cmd::Bench(a) => a.run(),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("engram: {}", exit::render(&e));
            ExitCode::from(exit::FAILURE)
        }
    }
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
