//! Lockstep throughput with and without `--record`: how much the recorder's part in the frame
//! protocol (the source waits for its acknowledgement of every frame) costs, and how much of
//! that the scene (`/scene/*`, `/tf`, drawn by the recorder) is.
//!
//! `cargo bench -p engram --bench lockstep` runs `engram run configs/sim-tmaze.toml --episodes N
//! --json` R rounds of three cases — without `--record`, with it and `pipeline.scene = false`,
//! with it and the scene — interleaved (so all see the same machine load), checks that every
//! recording holds every published message, and prints each run's frames/s, the medians and
//! the files' sizes. `LOCKSTEP_EPISODES` (default 300) and `LOCKSTEP_RUNS`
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
fn run(episodes: u32, record: Option<&Path>, scene: bool) -> (f64, f64, u64) {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/sim-tmaze.toml");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_engram"));
    cmd.arg("run")
        .arg(config)
        .args([
            "--set",
            &format!("pipeline.name=bench{}", std::process::id()),
        ])
        .args(["--set", &format!("pipeline.scene={scene}")])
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
    // Removed when main ends or panics.
    let dir = tempfile::Builder::new()
        .prefix("engram-bench-lockstep-")
        .tempdir()
        .unwrap();
    let file = dir.path().join("session.mcap");
    // Without --record; with it, no scene; with it and the scene (the default).
    let cases: [(Option<&Path>, bool, &str); 3] = [
        (None, false, "without --record"),
        (Some(&file), false, "--record, no scene"),
        (Some(&file), true, "--record + scene"),
    ];
    let mut fps = vec![Vec::new(); 3];
    let mut cpu = vec![Vec::new(); 3];
    let mut size = vec![Vec::new(); 3];
    println!("lockstep, {episodes} episodes per run, {runs} rounds of three cases, interleaved");
    println!(
        "| round | {} | {} | {} |",
        cases[0].2, cases[1].2, cases[2].2
    );
    println!("|---|---:|---:|---:|");
    for r in 0..runs {
        // Rotate which case goes first, so none always runs on a fresh (or tired) machine.
        let mut cells = vec![String::new(); 3];
        for k in 0..3 {
            let i = (r as usize + k) % 3;
            let (record, scene, _) = cases[i];
            let (f, c, lost) = run(episodes, record, scene);
            assert_eq!(lost, 0, "a lockstep recording lost messages");
            let bytes = record.map_or(0, |p| std::fs::metadata(p).map_or(0, |m| m.len()));
            fps[i].push(f);
            cpu[i].push(c);
            size[i].push(bytes as f64);
            cells[i] = format!("{f:.0} frames/s, {c:.1} µs/frame");
        }
        println!("| {} | {} | {} | {} |", r + 1, cells[0], cells[1], cells[2]);
    }
    let m: Vec<f64> = fps.iter().map(|v| median(v)).collect();
    let c: Vec<f64> = cpu.iter().map(|v| median(v)).collect();
    println!(
        "| median | **{:.0} frames/s**, {:.1} µs/frame | **{:.0}** ({:.2} ×), {:.1} µs/frame | **{:.0}** ({:.2} ×), {:.1} µs/frame |",
        m[0], c[0], m[1], m[1] / m[0], c[1], m[2], m[2] / m[0], c[2]
    );
    println!(
        "file size, median: no scene {:.1} MB, with the scene {:.1} MB ({:.2} ×); the scene costs \
         {:.0} % of the recorded frames/s (every recording lossless)",
        median(&size[1]) / 1e6,
        median(&size[2]) / 1e6,
        median(&size[2]) / median(&size[1]).max(1.0),
        100.0 * (1.0 - m[2] / m[1])
    );
}
