//! The exported C against the Rust pipeline on many live (in-process lockstep) episodes of a
//! bundle — the figure behind BENCHMARKS.md's "The policy on the robot":
//!
//! ```sh
//! cargo run --release -p engram-export --example equivalence -- BUNDLE EPISODES SEED OUT_DIR
//! ```
//!
//! Exports the bundle to `OUT_DIR/c`, builds the replay harness (`export/tests/c/replay.c`) with
//! `cc -std=c99 -O2 -Wall -Wextra -Werror -lm`, runs the episodes, writes their frames to
//! `OUT_DIR/frames.txt` (the harness's input format, also the ARM benchmark's) and prints the
//! agreement: decisions with the same behavior and action, and frames equal in every field.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use engram_export::{export_bundle, ExportOptions};
use engram_policy::LearnerConfig;
use engram_task::ExecutorConfig;
use engram_train::in_process::{self, InProcessConfig};
use engram_train::Bundle;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, bundle, episodes, seed, out] = &args[..] else {
        return Err("usage: equivalence BUNDLE EPISODES SEED OUT_DIR".into());
    };
    engram_plugin::register_builtin(engram_rl_lstm::engram_learner_vtable())?;
    let (episodes, seed): (u32, u64) = (episodes.parse()?, seed.parse()?);
    let out = PathBuf::from(out);
    let c_dir = out.join("c");
    let policy = export_bundle(Path::new(bundle), &ExportOptions::default())?;
    policy.write(&c_dir)?;
    let exe = out.join("replay");
    let harness = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/c/replay.c");
    let status = Command::new("cc")
        .args(["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I"])
        .arg(&c_dir)
        .arg(c_dir.join("engram_policy.c"))
        .arg(harness)
        .args(["-lm", "-o"])
        .arg(&exe)
        .status()?;
    if !status.success() {
        return Err("cc failed".into());
    }

    let b = Bundle::load(Path::new(bundle))?;
    let task = engram_task::builtin(&b.manifest.task)?;
    let plugin = engram_plugin::builtins()
        .into_iter()
        .find(|p| p.info().name == b.manifest.learner.name)
        .ok_or("the bundle's learner is not built in")?;
    let learner = b.learner(&plugin, Path::new(bundle))?;
    let mut p = b.policy(learner, &LearnerConfig::default());
    let config = InProcessConfig {
        task,
        sim: Default::default(),
        aravq: b.manifest.aravq.clone(),
        models: Some(b.models()?),
        executor: ExecutorConfig::default(),
        seed,
        episodes,
    };
    let mut input = String::new();
    let mut rust = Vec::new();
    let mut episode = None;
    let started = std::time::Instant::now();
    let run = in_process::run(&config, &mut p, &mut |f| {
        if episode != Some(f.sensors.episode) {
            input.push_str("r\n");
            episode = Some(f.sensors.episode);
        }
        let o = f.odometry;
        input.push_str(&format!("f {:e} {:e} {:e}", o.x, o.y, o.theta));
        for v in f.values {
            input.push_str(&format!(" {v:e}"));
        }
        input.push('\n');
        let m = f.motor;
        let values: String = (0..3)
            .map(|k| format!(" {:08x}", f.actions.map_or(0, |a| a.values[k].to_bits())))
            .collect();
        rust.push(format!(
            "{} {} {} {} {} 0 {:08x} {:08x}{values}",
            m.behavior,
            m.feasible_mask,
            m.decision,
            f.actions.map_or(0, |a| a.action),
            f.event.winner,
            m.left.to_bits(),
            m.right.to_bits()
        ));
    })?;
    let rust_seconds = started.elapsed().as_secs_f64();
    std::fs::write(out.join("frames.txt"), &input)?;
    let mut child = Command::new(&exe)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()?;
    let mut stdin = child.stdin.take().ok_or("no stdin")?;
    let text = input.clone();
    let writer = std::thread::spawn(move || stdin.write_all(text.as_bytes()));
    let started = std::time::Instant::now();
    let c_out = child.wait_with_output()?;
    let c_seconds = started.elapsed().as_secs_f64();
    writer.join().map_err(|_| "writer panicked")??;
    let c: Vec<&str> = std::str::from_utf8(&c_out.stdout)?.lines().collect();
    if c.len() != rust.len() {
        return Err(format!("{} C lines for {} frames", c.len(), rust.len()).into());
    }
    let (mut decisions, mut same_decisions, mut same_frames) = (0u64, 0u64, 0u64);
    let mut first = None;
    for (i, (r, k)) in rust.iter().zip(&c).enumerate() {
        let rv: Vec<&str> = r.split(' ').collect();
        let kv: Vec<&str> = k.split(' ').collect();
        if rv[2] == "1" {
            decisions += 1;
            same_decisions += (kv[2] == "1" && rv[0] == kv[0] && rv[3] == kv[3]) as u64;
        }
        if r == k {
            same_frames += 1;
        } else if first.is_none() {
            first = Some(format!("frame {i}: rust {r} / c {k}"));
        }
    }
    let correct = run
        .episodes
        .iter()
        .filter(|e| e.outcome == engram_bus::Outcome::Correct)
        .count();
    println!(
        "{episodes} episodes (seed {seed}), {correct} correct; {} frames; decisions: {same_decisions}/{decisions} equal ({:.3} %); frames equal in every field: {same_frames}/{} ({:.3} %); rust pipeline {rust_seconds:.2} s, C harness {c_seconds:.2} s (with text parsing)",
        rust.len(),
        100.0 * same_decisions as f64 / decisions.max(1) as f64,
        rust.len(),
        100.0 * same_frames as f64 / rust.len().max(1) as f64,
    );
    if let Some(d) = first {
        println!("first difference: {d}");
    }
    Ok(())
}
