//! No computer in the loop, measured: the exported policy built as a shared library drives the
//! emulated robot with no host ([`engram_serial::emulator::run_onboard`]), against the same
//! bundle driven from the host (the lockstep pipeline in process), `EPISODES` episodes for each
//! of `SEEDS` world seeds (the bundle's seed + 1000 + 1..=SEEDS: seeds its sessions never used,
//! as `engram eval`'s default):
//!
//! ```sh
//! cargo run --release -p engram-export --example onboard -- BUNDLE EPISODES SEEDS OUT_DIR
//! ```

use std::path::{Path, PathBuf};
use std::process::Command;

use engram_export::{export_bundle, ExportOptions, SharedPolicy};
use engram_policy::LearnerConfig;
use engram_serial::emulator::{run_onboard, EmulatorOptions};
use engram_task::ExecutorConfig;
use engram_train::in_process::{self, InProcessConfig};
use engram_train::{wilson_interval, Bundle};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, bundle, episodes, seeds, out] = &args[..] else {
        return Err("usage: onboard BUNDLE EPISODES SEEDS OUT_DIR".into());
    };
    engram_plugin::register_builtin(engram_rl_lstm::engram_learner_vtable())?;
    let (episodes, seeds): (u32, u64) = (episodes.parse()?, seeds.parse()?);
    let out = PathBuf::from(out);
    let c_dir = out.join("c");
    export_bundle(Path::new(bundle), &ExportOptions::default())?.write(&c_dir)?;
    let lib = out.join("libengram_policy.so");
    let status = Command::new("cc")
        .args([
            "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC",
        ])
        .arg(c_dir.join("engram_policy.c"))
        .args(["-lm", "-o"])
        .arg(&lib)
        .status()?;
    if !status.success() {
        return Err("cc failed".into());
    }
    // SAFETY: built just now from the export.
    let mut policy = unsafe { SharedPolicy::load(&lib) }?;
    let b = Bundle::load(Path::new(bundle))?;
    let plugin = engram_plugin::builtins()
        .into_iter()
        .find(|p| p.info().name == b.manifest.learner.name)
        .ok_or("the bundle's learner is not built in")?;
    let (mut robot_total, mut host_total, mut same_total) = (0u32, 0u32, 0u32);
    for seed in 1..=seeds {
        let world_seed = b.manifest.training_seed() + 1000 + seed;
        let started = std::time::Instant::now();
        let onboard = run_onboard(
            Default::default(),
            EmulatorOptions {
                seed: world_seed,
                ..Default::default()
            },
            &mut policy,
            episodes,
            &mut std::io::sink(),
            &|| false,
        )?;
        let robot_seconds = started.elapsed().as_secs_f64();
        let learner = b.learner(&plugin, Path::new(bundle))?;
        let mut p = b.policy(learner, &LearnerConfig::default());
        let run = in_process::run(
            &InProcessConfig {
                task: engram_task::builtin(&b.manifest.task)?,
                sim: Default::default(),
                aravq: b.manifest.aravq.clone(),
                models: Some(b.models()?),
                executor: ExecutorConfig::default(),
                seed: world_seed,
                episodes,
            },
            &mut p,
            &mut |_| {},
        )?;
        let host = run
            .episodes
            .iter()
            .filter(|e| e.outcome == engram_bus::Outcome::Correct)
            .count() as u32;
        let same = run
            .episodes
            .iter()
            .zip(&onboard.goals)
            .filter(|(h, r)| {
                use engram_bus::Outcome as O;
                use engram_sim::EpisodeEnd as E;
                matches!(
                    (h.outcome, r.outcome),
                    (O::Correct, E::Correct) | (O::Wrong, E::Wrong) | (O::Timeout, E::Timeout)
                )
            })
            .count() as u32;
        let [rl, rh] = wilson_interval(onboard.correct, episodes);
        let [hl, hh] = wilson_interval(host, episodes);
        println!(
            "seed {world_seed}: robot alone {}/{episodes} correct [{:.1}, {:.1}] % ({:.2} s); host-driven {host}/{episodes} [{:.1}, {:.1}] %; same outcome {same}/{episodes}",
            onboard.correct,
            100.0 * rl,
            100.0 * rh,
            robot_seconds,
            100.0 * hl,
            100.0 * hh,
        );
        robot_total += onboard.correct;
        host_total += host;
        same_total += same;
    }
    let n = episodes * seeds as u32;
    let [rl, rh] = wilson_interval(robot_total, n);
    let [hl, hh] = wilson_interval(host_total, n);
    println!(
        "all: robot alone {robot_total}/{n} [{:.2}, {:.2}] %; host-driven {host_total}/{n} [{:.2}, {:.2}] %; same outcome {same_total}/{n}",
        100.0 * rl,
        100.0 * rh,
        100.0 * hl,
        100.0 * hh
    );
    Ok(())
}
