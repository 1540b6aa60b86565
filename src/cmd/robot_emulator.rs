//! `engram robot-emulator`: the simulator behind the hardware wire protocol.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Result;
use engram_pipeline::PipelineConfig;

/// `engram robot-emulator (--pty PATH | --tcp HOST:PORT) [CONFIG]`.
#[derive(Debug, Clone, clap::Args)]
pub struct RobotEmulatorArgs {
    /// Create a pty and link its slave at this path (removed on exit).
    #[arg(long, conflicts_with = "tcp", required_unless_present = "tcp")]
    pub pty: Option<PathBuf>,
    /// Listen on this host:port.
    #[arg(long)]
    pub tcp: Option<String>,
    /// Pipeline config whose [sim] section is the world: a file or a built-in's name (default:
    /// the built-in T-maze, sim-tmaze).
    pub config: Option<PathBuf>,
    /// Override a config value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// IR sensors announced: 4 (the simulator's) or 8 (4 more beams after the side ones; the
    /// light comes last).
    #[arg(long, default_value_t = 4)]
    pub ir_sensors: usize,
    /// Motors stop when no command came for this long, ms.
    #[arg(long, default_value_t = 500)]
    pub watchdog_ms: u64,
    /// Robot time per wall time (10 = ten times faster than real time).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Robot time waits for the host: each frame goes out when the last one's motor command
    /// came back (or the watchdog expired), as fast as the host answers; --speed paces it
    /// only at a goal. For tests and evaluations at machine speed.
    #[arg(long)]
    pub lockstep: bool,
    /// For testing a host: after every N frames send line noise, a bad CRC, a short frame,
    /// a frame of another protocol version and one with another sensor count.
    #[arg(long, value_name = "N")]
    pub faults_every: Option<u32>,
    /// For testing a host: on each episode reset send N frames of the episode before, then the
    /// acknowledgement (a host must not count them in the new episode).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub stale_frames: u32,
    /// For testing a host: over and over, frames of NaN, +inf, −inf and out-of-range values,
    /// a burst of 2,000 frames back to back, 5 periods of silence (engram_serial's
    /// emulator::hostile); prints `hostile cycle=N` after each cycle.
    #[arg(long, conflicts_with = "lockstep")]
    pub hostile: bool,
    /// With --hostile: this many cycles (counted from the host's connect), then plain frames.
    #[arg(long, value_name = "N", requires = "hostile")]
    pub hostile_cycles: Option<u64>,
    /// The robot drives itself with this policy on board: the C of `engram export --c` built
    /// as a shared library (`cc -std=c99 -O2 -shared -fPIC engram_policy.c -lm -o LIB`). A
    /// host that connects records its frames and decisions (`source.robot_drives = true`) and
    /// begins episodes; its motor commands are ignored, and the robot keeps driving without it.
    #[arg(long, value_name = "LIB", conflicts_with_all = ["lockstep", "hostile"])]
    pub onboard: Option<PathBuf>,
}

impl RobotEmulatorArgs {
    /// Serves until Ctrl-C.
    pub fn run(&self) -> Result<u8> {
        let at = match (&self.pty, &self.tcp) {
            (Some(p), _) => engram_serial::emulator::Serve::Pty(p.clone()),
            (None, Some(a)) => engram_serial::emulator::Serve::Tcp(a.clone()),
            (None, None) => unreachable!("clap requires one"),
        };
        let config = PipelineConfig::load_or_builtin(
            self.config.as_deref(),
            engram_pipeline::DEFAULT_CONFIG,
            &self.set,
        )?;
        let mut options = emulator_options(
            &config,
            self.ir_sensors,
            self.watchdog_ms,
            self.speed,
            self.faults_every,
        )?;
        options.lockstep = self.lockstep;
        options.stale_frames = self.stale_frames;
        options.hostile = self.hostile;
        options.hostile_cycles = self.hostile_cycles;
        match &self.onboard {
            Some(lib) => emulate_onboard(&config, &at, options, lib)?,
            None => emulate(&config, &at, options)?,
        }
        Ok(crate::exit::OK)
    }
}

/// The emulator's options from `engram robot-emulator`'s flags, checked.
pub fn emulator_options(
    config: &PipelineConfig,
    ir_sensors: usize,
    watchdog_ms: u64,
    speed: f64,
    faults_every: Option<u32>,
) -> Result<engram_serial::emulator::EmulatorOptions> {
    use engram_serial::emulator::{EmulatorOptions, IrLayout};
    if !(1..=60_000).contains(&watchdog_ms) {
        anyhow::bail!("--watchdog-ms must be 1..=60000, got {watchdog_ms}");
    }
    if faults_every == Some(0) {
        anyhow::bail!("--faults-every must be ≥ 1 frame");
    }
    Ok(EmulatorOptions {
        watchdog: Duration::from_millis(watchdog_ms),
        layout: IrLayout::with_ir_sensors(ir_sensors)?,
        seed: config.pipeline.seed,
        speed,
        lockstep: false,
        faults_every,
        stale_frames: 0,
        hostile: false,
        hostile_cycles: None,
    })
}

/// `engram robot-emulator`: serves `config`'s world at `at` until Ctrl-C; prints goal lines
/// and, at the end, the report as one JSON line (`report {…}`).
pub fn emulate(
    config: &PipelineConfig,
    at: &engram_serial::emulator::Serve,
    options: engram_serial::emulator::EmulatorOptions,
) -> Result<()> {
    engram_bus::shutdown::install_handler();
    let mut out = std::io::stdout();
    let report = engram_serial::emulator::serve(
        config.sim.clone(),
        at,
        options,
        &mut out,
        &engram_bus::shutdown::requested,
    )?;
    println!("report {}", serde_json::to_string(&report)?);
    Ok(())
}

/// `engram robot-emulator --onboard LIB`: as [`emulate`], the robot driving itself with the
/// exported policy in `lib` ([`engram_serial::emulator::serve_onboard`]).
pub fn emulate_onboard(
    config: &PipelineConfig,
    at: &engram_serial::emulator::Serve,
    options: engram_serial::emulator::EmulatorOptions,
    lib: &std::path::Path,
) -> Result<()> {
    // SAFETY: the user names a library built from `engram export --c` (the flag's contract);
    // it is loaded once, in this process only.
    let mut policy = unsafe { engram_export::SharedPolicy::load(lib) }?;
    let announced =
        engram_serial::emulator::EmulatedRobot::new(config.sim.clone(), options.clone())
            .hello()
            .len();
    if policy.n_sensors() != announced {
        anyhow::bail!(
            "the policy in {} was exported for {} sensor values, the emulated robot sends {} \
             (--ir-sensors, or `engram export --sensor`)",
            lib.display(),
            policy.n_sensors(),
            announced
        );
    }
    engram_bus::shutdown::install_handler();
    let mut out = std::io::stdout();
    let report = engram_serial::emulator::serve_onboard(
        config.sim.clone(),
        at,
        options,
        &mut policy,
        &mut out,
        &engram_bus::shutdown::requested,
    )?;
    println!("report {}", serde_json::to_string(&report)?);
    Ok(())
}
