//! Latency through the whole realtime pipeline: sensor frame in → motor command out.
//!
//! `cargo bench -p engram --bench hardware_latency` runs, for `LATENCY_SECONDS` (default 30):
//! 1. `engram robot-emulator --pty` (`--speed 10`: 50 frames/s of wall time) with `engram run
//!    configs/hardware-serial.toml`: the emulator times each frame from its write on the pty
//!    to the motor command for it read back (wire both ways, the robot node, aravq, policy,
//!    executor) — its report's median and p99;
//! 2. on both that pipeline and `configs/sim-tmaze.toml` in realtime at the same 50 Hz, an
//!    observer on the bus times `sensors` k → `motor` k (the pipeline without the wire), so
//!    the hardware source and the simulator source are measured the same way.
//!
//! Prints medians and p99s in µs.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use engram_bus::{topics, Bus, MotorCommand, SensorHeader};

fn engram() -> Command {
    Command::new(env!("CARGO_BIN_EXE_engram"))
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 * p) as usize).min(v.len() - 1)]
}

/// Observes `pipeline` (launched by `launcher`) for `seconds`: µs from each `sensors` k to its
/// `motor` k.
fn observe(pipeline: &str, launcher: u32, seconds: u64) -> Vec<f64> {
    // Join only once the launcher has made its scratch folder, after its start-up sweep (which
    // would find the name in use by this observer).
    let dir = engram_bus::runtime::runtime_dir().join(format!("run-{pipeline}-{launcher}"));
    let t0 = Instant::now();
    while !dir.exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "no pipeline {pipeline}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let bus = Bus::open(pipeline, "observer").expect("joining the pipeline");
    let sensors = bus
        .slice_topic::<SensorHeader>(topics::SENSORS)
        .unwrap()
        .subscriber()
        .unwrap();
    let motor = bus
        .topic::<MotorCommand>(topics::MOTOR)
        .unwrap()
        .subscriber()
        .unwrap();
    let mut seen = std::collections::HashMap::new();
    let mut out = Vec::new();
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(seconds) {
        while let Ok(Some(s)) = sensors.try_recv() {
            seen.insert(s.header().seq, Instant::now());
        }
        while let Ok(Some(m)) = motor.try_recv() {
            if let Some(t) = seen.remove(&m.seq) {
                out.push(t.elapsed().as_secs_f64() * 1e6);
            }
        }
        // Polling at 20 kHz: the observer's own delay is ≤ 50 µs, alike for both sources.
        std::thread::sleep(Duration::from_micros(50));
    }
    out
}

fn stop(child: &mut std::process::Child) {
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
}

fn report(name: &str, v: &mut [f64]) {
    if v.is_empty() {
        println!("{name:<48} no samples");
        return;
    }
    let (m, p) = (percentile(v, 0.5), percentile(v, 0.99));
    println!(
        "{name:<48} n {:>5}  median {m:>8.0} µs  p99 {p:>8.0} µs",
        v.len()
    );
}

fn main() {
    let quick = !std::env::args().any(|a| a == "--bench");
    let seconds: u64 = std::env::var("LATENCY_SECONDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(if quick { 3 } else { 30 });
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    // Removed when main ends or panics.
    let dir = tempfile::Builder::new()
        .prefix("engram-bench-latency-")
        .tempdir()
        .unwrap();
    let pty = dir.path().join("pty");

    // 1. The emulator and the hardware pipeline.
    let mut emu = engram()
        .arg("robot-emulator")
        .arg("--pty")
        .arg(&pty)
        .args(["--speed", "10"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    while !pty.exists() {
        std::thread::sleep(Duration::from_millis(10));
    }
    let hw = format!("lat-hw{}", std::process::id());
    let mut run = engram()
        .arg("run")
        .arg(root.join("configs/hardware-serial.toml"))
        .args(["--set", &format!("pipeline.name={hw}")])
        .args(["--set", &format!("source.port={}", pty.display())])
        .args(["--episodes", "0"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut bus_hw = observe(&hw, run.id(), seconds);
    stop(&mut run);
    run.wait().unwrap();
    stop(&mut emu);
    let mut wire = (None, None, 0);
    for line in BufReader::new(emu.stdout.take().unwrap())
        .lines()
        .map_while(Result::ok)
    {
        if let Some(j) = line.strip_prefix("report ") {
            let r: serde_json::Value = serde_json::from_str(j).unwrap();
            wire = (
                r["latency_median_us"].as_f64(),
                r["latency_p99_us"].as_f64(),
                r["latency_samples"].as_u64().unwrap_or(0),
            );
        }
    }
    emu.wait().unwrap();

    // 2. The simulator source at the same frame rate, realtime.
    let sim = format!("lat-sim{}", std::process::id());
    let mut run = engram()
        .arg("run")
        .arg(root.join("configs/sim-tmaze.toml"))
        .args(["--set", &format!("pipeline.name={sim}")])
        .args(["--set", "pipeline.clock=realtime"])
        .args(["--set", "sim.rate_hz=50", "--set", "sim.physics_hz=500"])
        .args(["--set", "executor.frame_period=0.02"])
        .args(["--episodes", "0"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut bus_sim = observe(&sim, run.id(), seconds);
    stop(&mut run);
    run.wait().unwrap();

    println!("sensor frame in → motor command out, realtime, 50 frames/s, {seconds} s each:");
    match wire {
        (Some(m), Some(p), n) => println!(
            "{:<48} n {n:>5}  median {m:>8.0} µs  p99 {p:>8.0} µs",
            "emulator over the pty (wire both ways)"
        ),
        _ => println!("emulator over the pty: no samples"),
    }
    report(
        "hardware source: sensors k → motor k on the bus",
        &mut bus_hw,
    );
    report(
        "simulator source: sensors k → motor k on the bus",
        &mut bus_sim,
    );
}
