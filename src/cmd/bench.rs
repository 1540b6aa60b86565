//! `engram bench [--quick] [--json]`: this machine's headline figures, each beside its baseline
//! measured in the same run (BENCHMARKS.md has the long versions and what they mean):
//!
//! - **hop**: one bus hop between two processes with lockstep's wait (yield, then block) and
//!   with a blocking wait, against bare iceoryx2 blocking (`engram_bus::hop`);
//! - **lockstep**: frames/s of `engram run` on the built-in simulator with lockstep's wait,
//!   against the blocking wait of before (`--set bus.yield_us=0`), runs interleaved;
//! - **record**: the same runs with `--record`, against none;
//! - **learner**: RL-LSTM iterations/s over a long run against a short one, on a session the
//!   record runs wrote (a slowdown late in a run shows as a ratio below 1);
//! - **seeds**: `engram train --seeds K` (K = this machine's cores, at least 2) against the
//!   same K seeds trained one after the other: the speed-up of training seeds at once;
//! - **aravq**: frames/s of `Aravq::step` at 5 dims and 8 model vectors against the naive mean
//!   (`engram_aravq::reference`).
//!
//! Every measurement but ARAVQ's runs in child processes of this binary, so an installed
//! `engram` measures itself.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use engram_bus::hop::{self, Variant};

/// `engram bench`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// Fewer and shorter repetitions: done in under a minute.
    #[arg(long)]
    pub quick: bool,
    /// Print one JSON object on stdout: one key per figure, each with its baseline.
    #[arg(long)]
    pub json: bool,
    /// The echo side of the hop measurement (started by `engram bench` itself).
    #[arg(long = "hop-echo", num_args = 2, value_names = ["VARIANT", "PID"], hide = true)]
    pub hop_echo: Option<Vec<String>>,
}

/// One figure and its baseline from the same run.
#[derive(Debug, Clone, serde::Serialize)]
struct Figure {
    /// What is measured.
    what: String,
    value: f64,
    baseline: f64,
    /// What the baseline is.
    baseline_is: String,
    unit: &'static str,
    /// value / baseline.
    ratio: f64,
    /// The single runs behind the medians.
    runs: Vec<f64>,
    baseline_runs: Vec<f64>,
}

impl Figure {
    fn new(
        what: &str,
        unit: &'static str,
        runs: Vec<f64>,
        baseline_is: &str,
        base: Vec<f64>,
    ) -> Self {
        let (value, baseline) = (median(&runs), median(&base));
        Self {
            what: what.into(),
            value,
            baseline,
            baseline_is: baseline_is.into(),
            unit,
            ratio: value / baseline,
            runs,
            baseline_runs: base,
        }
    }
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => (s[n / 2 - 1] + s[n / 2]) / 2.0,
    }
}

/// The sizes of a run.
struct Plan {
    hop_trips: usize,
    rounds: usize,
    episodes: u32,
    short_iterations: u64,
    long_iterations: u64,
    seeds_iterations: u64,
    aravq_passes: usize,
}

impl BenchArgs {
    /// Runs the figures; prints a table (or JSON).
    pub fn run(self) -> Result<u8> {
        if let Some(echo) = &self.hop_echo {
            let variant = Variant::from_key(&echo[0])
                .with_context(|| format!("--hop-echo: no variant {:?}", echo[0]))?;
            let pid: u32 = echo[1].parse().context("--hop-echo: PID")?;
            hop::echo(variant, pid).map_err(anyhow::Error::msg)?;
            return Ok(0);
        }
        let plan = if self.quick {
            Plan {
                hop_trips: 4_000,
                rounds: 3,
                episodes: 40,
                short_iterations: 50_000,
                long_iterations: 400_000,
                seeds_iterations: 100_000,
                aravq_passes: 100,
            }
        } else {
            Plan {
                hop_trips: 30_000,
                rounds: 5,
                episodes: 300,
                short_iterations: 100_000,
                long_iterations: 2_000_000,
                seeds_iterations: 400_000,
                aravq_passes: 500,
            }
        };
        let started = Instant::now();
        let scratch = Scratch::new()?;
        let mut figures: Vec<(&str, Figure)> = Vec::new();
        let say = |what: &str| {
            if !self.json {
                eprintln!("engram bench: {what} …");
            }
        };

        say("bus hop");
        figures.extend(hops(plan.hop_trips)?);
        say("lockstep and recording");
        let (lockstep, record, session) = lockstep(&plan, scratch.path())?;
        figures.push(("lockstep", lockstep));
        figures.push(("record", record));
        say("learner");
        figures.push(("learner", learner(&plan, &session, scratch.path())?));
        say("training seeds at once");
        figures.push(("seeds", seeds(&plan, &session, scratch.path())?));
        say("ARAVQ");
        figures.push(("aravq", aravq(plan.aravq_passes)));

        let seconds = started.elapsed().as_secs_f64();
        if self.json {
            let mut out = serde_json::Map::new();
            for (key, f) in &figures {
                out.insert(key.to_string(), serde_json::to_value(f)?);
            }
            out.insert("seconds".into(), seconds.into());
            out.insert("quick".into(), self.quick.into());
            out.insert("cores".into(), cores().into());
            println!("{}", serde_json::Value::Object(out));
        } else {
            println!(
                "engram bench{} on {} cores, {seconds:.0} s\n",
                if self.quick { " --quick" } else { "" },
                cores()
            );
            println!(
                "{:<42} {:>18} {:>18}  {:<34} {:>7}",
                "figure", "value", "baseline", "baseline is", "ratio"
            );
            for (_, f) in &figures {
                println!(
                    "{:<42} {:>18} {:>18}  {:<34} {:>6.2}×",
                    f.what,
                    format!("{} {}", fmt(f.value), f.unit),
                    format!("{} {}", fmt(f.baseline), f.unit),
                    f.baseline_is,
                    f.ratio
                );
            }
            println!("\nmedians; the machine's noise shows in the runs behind them (--json)");
        }
        Ok(0)
    }
}

/// The bench's files (a recording, training output), removed when it ends.
struct Scratch(std::path::PathBuf);

impl Scratch {
    fn new() -> Result<Self> {
        let dir = std::env::temp_dir().join(format!("engram-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("creating the scratch directory {}", dir.display()))?;
        Ok(Self(dir))
    }

    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn fmt(v: f64) -> String {
    if v >= 1e6 {
        format!("{:.2}M", v / 1e6)
    } else if v >= 1e3 {
        format!("{:.1}k", v / 1e3)
    } else {
        format!("{v:.2}")
    }
}

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Hops of lockstep's wait and of a blocking one, each beside bare iceoryx2 blocking: the
/// variants run in alternating blocks so they share the machine's noise.
fn hops(trips: usize) -> Result<Vec<(&'static str, Figure)>> {
    let pid = std::process::id();
    let variants = [
        Variant::EngramYield,
        Variant::EngramBlock,
        Variant::BareBlock,
    ];
    let mut runs = Vec::new();
    for v in variants {
        let mut cmd = engram()?;
        cmd.arg("bench");
        runs.push(hop::spawn(pid, v, cmd).map_err(anyhow::Error::msg)?);
    }
    hop::interleaved(&mut runs, hop::WARMUP.min(trips), trips, 250).map_err(anyhow::Error::msg)?;
    for run in &mut runs {
        hop::stop(run).map_err(anyhow::Error::msg)?;
    }
    let hops_us: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| r.hops_ns.iter().map(|&h| h as f64 / 1e3).collect())
        .collect();
    // Every port and node gone first: then nothing of the run may be left.
    drop(runs);
    let left = hop::clean_up(pid);
    if !left.is_empty() {
        bail!("the hop measurement left files behind: {left:?}");
    }
    let us = |i: usize| hops_us[i].clone();
    let bare = "bare iceoryx2, blocking";
    Ok(vec![
        (
            "hop",
            Figure::new(
                "bus hop, lockstep's wait (yield, block)",
                "µs",
                us(0),
                bare,
                us(2),
            ),
        ),
        (
            "hop_blocking",
            Figure::new("bus hop, blocking wait", "µs", us(1), bare, us(2)),
        ),
    ])
}

/// One `engram run` of the built-in simulator: (frames/s, recording's lost messages).
fn run_once(episodes: u32, set: &[&str], record: Option<&Path>) -> Result<(f64, u64)> {
    let mut cmd = engram()?;
    cmd.args([
        "run",
        "sim-tmaze",
        "--json",
        "--episodes",
        &episodes.to_string(),
    ])
    .args([
        "--set",
        &format!("pipeline.name=bench{}", std::process::id()),
    ]);
    for s in set {
        cmd.args(["--set", s]);
    }
    if let Some(f) = record {
        cmd.arg("--record").arg(f);
    }
    let s = json_of(cmd, &format!("engram run {set:?}"))?;
    let fps = s["frames_per_second"]
        .as_f64()
        .context("frames_per_second in engram run's output")?;
    Ok((fps, s["recording"]["lost"].as_u64().unwrap_or(0)))
}

/// This binary, to run one of its commands as a child.
fn engram() -> Result<Command> {
    Ok(Command::new(
        std::env::current_exe().context("the engram binary")?,
    ))
}

/// The one JSON object that `cmd` (an engram command with `--json`, `what` in messages)
/// prints, or its stderr when it fails.
fn json_of(mut cmd: Command, what: &str) -> Result<serde_json::Value> {
    let out = cmd
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("running {what}"))?;
    if !out.status.success() {
        bail!("{what} failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    serde_json::from_slice(&out.stdout).with_context(|| format!("{what}'s --json output"))
}

/// Lockstep frames/s with its wait against the blocking one, and with `--record` against none,
/// `rounds` interleaved rounds; returns the last recording too.
fn lockstep(plan: &Plan, dir: &Path) -> Result<(Figure, Figure, std::path::PathBuf)> {
    let (mut now, mut blocking, mut recorded) = (Vec::new(), Vec::new(), Vec::new());
    let session = dir.join("bench.mcap");
    for _ in 0..plan.rounds {
        now.push(run_once(plan.episodes, &[], None)?.0);
        blocking.push(run_once(plan.episodes, &["bus.yield_us=0"], None)?.0);
        let _ = std::fs::remove_file(&session);
        let (fps, lost) = run_once(plan.episodes, &[], Some(&session))?;
        if lost > 0 {
            bail!("the recording lost {lost} messages: lockstep must lose none");
        }
        recorded.push(fps);
    }
    let what = format!("lockstep, {} episodes", plan.episodes);
    Ok((
        Figure::new(
            &what,
            "frames/s",
            now.clone(),
            "blocking wait (bus.yield_us=0)",
            blocking,
        ),
        Figure::new(
            &format!("{what}, --record"),
            "frames/s",
            recorded,
            "no recording",
            now,
        ),
        session,
    ))
}

/// RL-LSTM iterations/s of `engram train` over a long and a short run of the same session.
fn learner(plan: &Plan, session: &Path, dir: &Path) -> Result<Figure> {
    let rate = |iterations: u64| -> Result<f64> {
        let mut cmd = engram()?;
        cmd.arg("train")
            .arg(session)
            .args(["--learner", "rl-lstm", "--json"])
            .args(["--iterations", &iterations.to_string()])
            .arg("--out")
            .arg(dir.join(format!("train-{iterations}")));
        json_of(cmd, "engram train")?["iterations_per_second"]
            .as_f64()
            .context("iterations_per_second in engram train's output")
    };
    let (short, long) = (rate(plan.short_iterations)?, rate(plan.long_iterations)?);
    Ok(Figure::new(
        &format!("rl-lstm, {} iterations", plan.long_iterations),
        "it/s",
        vec![long],
        &format!("the first {} iterations", plan.short_iterations),
        vec![short],
    ))
}

/// Seeds trained per minute by one `engram train --seeds K` (K = the cores, at least 2)
/// against K one-seed runs one after the other, `rounds` interleaved rounds: the ratio is the
/// speed-up a user gets from `--seeds K`. One start each (no restarts: a restart would make
/// the seeds' work unequal), on the session the record runs wrote.
fn seeds(plan: &Plan, session: &Path, dir: &Path) -> Result<Figure> {
    let k = cores().max(2) as u64;
    let train = |seed: u64, seeds: u64| -> Result<f64> {
        let mut cmd = engram()?;
        cmd.arg("train")
            .arg(session)
            .args([
                "--learner",
                "rl-lstm",
                "--json",
                "--starts",
                "1",
                "--no-unaugmented",
            ])
            .args(["--iterations", &plan.seeds_iterations.to_string()])
            .args(["--seed", &seed.to_string(), "--seeds", &seeds.to_string()])
            .arg("--out")
            .arg(dir.join(format!("seeds-{seed}-{seeds}")));
        let t = Instant::now();
        json_of(cmd, "engram train --seeds")?;
        Ok(t.elapsed().as_secs_f64())
    };
    let (mut together, mut apart) = (Vec::new(), Vec::new());
    for _ in 0..plan.rounds.min(3) {
        let t = train(1, k)?;
        together.push(60.0 * k as f64 / t);
        let mut t = 0.0;
        for seed in 1..=k {
            t += train(seed, 1)?;
        }
        apart.push(60.0 * k as f64 / t);
    }
    Ok(Figure::new(
        &format!("train --seeds {k}, {} iterations", plan.seeds_iterations),
        "seeds/min",
        together,
        &format!("the {k} seeds one after the other"),
        apart,
    ))
}

/// `Aravq::step` frames/s (CPU time of this thread) against the naive mean, 5 dims, 8 models.
fn aravq(passes: usize) -> Figure {
    use engram_aravq::reference::{config, frames, models, Naive};
    use engram_aravq::{Aravq, Novelty};
    use std::hint::black_box;
    let (data, m) = (frames(5), models(5, 8));
    let cfg = config(8, Novelty::Mean);
    let (mut fast, mut naive) = (
        Aravq::with_models(cfg.clone(), m.clone()).expect("the reference models fit"),
        Naive::new(&cfg, &m),
    );
    let (mut crate_runs, mut naive_runs) = (Vec::new(), Vec::new());
    let per_run = (passes / 5).max(1);
    for _ in 0..5 {
        let t = thread_cpu();
        for _ in 0..per_run {
            for f in &data {
                black_box(fast.step(black_box(f)).expect("a 5-dim frame"));
            }
        }
        crate_runs.push((per_run * data.len()) as f64 / (thread_cpu() - t));
        let t = thread_cpu();
        for _ in 0..per_run {
            for f in &data {
                black_box(naive.step(black_box(f)));
            }
        }
        naive_runs.push((per_run * data.len()) as f64 / (thread_cpu() - t));
    }
    Figure::new(
        "ARAVQ step, 5 dims, 8 model vectors",
        "frames/s",
        crate_runs,
        "naive mean (O(n·dim))",
        naive_runs,
    )
}

/// This thread's CPU time, s: a busy machine's waits do not count against ARAVQ.
fn thread_cpu() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid out-pointer; CLOCK_THREAD_CPUTIME_ID exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}
