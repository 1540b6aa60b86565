//! Lockstep throughput with and without `--record`: how much the recorder's part in the frame
//! protocol (the source waits for its acknowledgement of every frame) costs.
//!
//! `cargo bench -p engram --bench lockstep` runs `engram run configs/sim-tmaze.toml --episodes N
//! --json` R times without and R times with `--record`, interleaved (so both see the same
//! machine load), checks that every recording holds every published message, and prints each
//! run's frames/s and the medians. `LOCKSTEP_EPISODES` (default 300) and `LOCKSTEP_RUNS`
//! (default 5) change the size.

use std::path::Path;
use std::process::Command;

fn env_u32(key: &str, default: u32) -> u32 {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.len() % 2 == 1 {
        s[s.len() / 2]
    } else {
        (s[s.len() / 2 - 1] + s[s.len() / 2]) / 2.0
    }
}

/// One run: (frames/s, node CPU µs per frame, messages lost by the recording).
fn run(episodes: u32, record: Option<&Path>) -> (f64, f64, u64) {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/sim-tmaze.toml");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_engram"));
    cmd.arg("run")
        .arg(config)
        .args([
            "--set",
            &format!("pipeline.name=bench{}", std::process::id()),
        ])
        .args(["--episodes", &episodes.to_string(), "--json"]);
    if let Some(f) = record {
        cmd.arg("--record").arg(f);
    }
    let out = cmd.output().expect("engram runs");
    assert!(
        out.status.success(),
        "engram run failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let fps = s["frames_per_second"].as_f64().expect("frames_per_second");
    let frames = s["frames"].as_f64().expect("frames").max(1.0);
    let cpu = s["node_cpu_seconds"].as_f64().expect("node_cpu_seconds") * 1e6 / frames;
    let lost = s["recording"]["lost"].as_u64().unwrap_or(0);
    (fps, cpu, lost)
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` passes nothing: run once, small.
    let quick = !std::env::args().any(|a| a == "--bench");
    let episodes = if quick {
        2
    } else {
        env_u32("LOCKSTEP_EPISODES", 300)
    };
    let runs = if quick {
        1
    } else {
        env_u32("LOCKSTEP_RUNS", 5)
    };
    let file = std::env::temp_dir().join(format!("engram-bench-{}.mcap", std::process::id()));
    let (mut plain, mut recorded) = (Vec::new(), Vec::new());
    let (mut plain_cpu, mut recorded_cpu) = (Vec::new(), Vec::new());
    println!("lockstep, {episodes} episodes per run, {runs} runs each, interleaved");
    println!("| run | without --record | with --record | node CPU without | node CPU with |");
    println!("|---|---:|---:|---:|---:|");
    for r in 0..runs {
        // Alternate which goes first.
        let (a, b) = if r % 2 == 0 {
            let a = run(episodes, None);
            (a, run(episodes, Some(&file)))
        } else {
            let b = run(episodes, Some(&file));
            (run(episodes, None), b)
        };
        assert_eq!(b.2, 0, "a lockstep recording lost messages");
        plain.push(a.0);
        recorded.push(b.0);
        plain_cpu.push(a.1);
        recorded_cpu.push(b.1);
        println!(
            "| {} | {:.0} frames/s | {:.0} frames/s | {:.1} µs/frame | {:.1} µs/frame |",
            r + 1,
            a.0,
            b.0,
            a.1,
            b.1
        );
    }
    let (m0, m1) = (median(&plain), median(&recorded));
    let (c0, c1) = (median(&plain_cpu), median(&recorded_cpu));
    println!(
        "| median | **{m0:.0} frames/s** | **{m1:.0} frames/s** | {c0:.1} µs/frame | {c1:.1} µs/frame |"
    );
    println!(
        "with --record: {:.0} % of the frames/s without, {:.0} % more node CPU per frame \
         (every recording lossless)",
        100.0 * m1 / m0,
        100.0 * (c1 / c0 - 1.0)
    );
    let _ = std::fs::remove_file(&file);
}
