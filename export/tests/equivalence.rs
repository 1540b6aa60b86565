//! The exported C against the Rust pipeline: a bundle of the real rl-lstm is exported, compiled
//! with the host's `cc` (`-std=c99 -O2 -Wall -Wextra -Werror`, `-lm`), fed the recorded frames
//! of live (in-process lockstep) episodes of the same bundle, and must choose the same behavior
//! at every decision and give the same wheel command at every frame. Also: NaN and out-of-range
//! sensor values follow the host's rule on the C side, and bad bundles write nothing.

#[path = "../../tests/common/skip.rs"]
mod skip;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use engram_aravq::node::ExtractorStage;
use engram_aravq::{AravqConfig, ModelSet};
use engram_bus::guard::{SensorGuard, SensorRange};
use engram_bus::{ActionValues, MotorCommand, Odometry, SensorHeader};
use engram_executor::node::ExecutorStage;
use engram_export::{export_bundle, ExportError, ExportOptions, FILES};
use engram_plugin::{LearnerPlugin, LearnerSpec};
use engram_policy::node::PolicyStage;
use engram_policy::{ExploreConfig, ExploreMode, Explorer, LearnerConfig, Support};
use engram_task::{ExecutorConfig, Task};
use engram_train::bundle::{BundleManifest, BundleSpec, LearnerIdentity, TrainingSummary};
use engram_train::in_process::{self, InProcessConfig};
use engram_train::Bundle;

fn register() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        engram_plugin::register_builtin(engram_rl_lstm::engram_learner_vtable()).unwrap();
        engram_plugin::register_builtin(engram_memoryless::engram_learner_vtable()).unwrap();
    });
}

fn builtin(name: &str) -> LearnerPlugin {
    register();
    engram_plugin::builtins()
        .into_iter()
        .find(|p| p.info().name == name)
        .unwrap()
}

fn task() -> std::sync::Arc<dyn Task> {
    engram_task::builtin("tmaze").unwrap()
}

/// Model vectors and support from balanced exploration, as `engram demo` gathers them.
fn explore() -> (ModelSet, Support) {
    let t = task();
    let mut explorer = Explorer::new(
        ExploreConfig {
            mode: ExploreMode::Balanced,
        },
        1,
        t.behaviors().clone(),
        t.explore_plan(),
    );
    let config = InProcessConfig {
        task: t,
        sim: Default::default(),
        aravq: AravqConfig::default(),
        models: None,
        executor: ExecutorConfig::default(),
        seed: 1,
        episodes: 8,
    };
    let mut support = Support::default();
    let mut previous: Option<(u32, u32)> = None;
    let run = in_process::run(&config, &mut explorer, &mut |f| {
        if let Some(a) = f.actions {
            let prev = previous.filter(|p| p.0 == a.episode).map(|p| p.1);
            support.record(prev, f.event.winner as u32, f.motor.behavior);
            previous = Some((a.episode, f.event.winner as u32));
        }
    })
    .unwrap();
    (run.models, support)
}

/// A bundle of the built-in `learner` over explored model vectors; its weights are the
/// learner's seeded initialisation (wide, so the values differ at every event).
fn bundle(learner: &str, config: &str) -> Bundle {
    let plugin = builtin(learner);
    let (models, support) = explore();
    let spec = LearnerSpec {
        n_actions: 3,
        n_categories: models.len(),
        vector_len: models.dim(),
        seed: 11,
    };
    let mut l = plugin.create(&spec, config).unwrap();
    let checkpoint = l.save().unwrap();
    Bundle {
        manifest: BundleManifest {
            learner: LearnerIdentity::of(plugin.info()),
            learner_config: config.into(),
            spec: BundleSpec::from(&spec),
            aravq: AravqConfig {
                adapt: false,
                ..AravqConfig::default()
            },
            model_dim: models.dim(),
            models: models.iter().map(|m| m.to_vec()).collect(),
            sessions: vec![],
            support: Some(support),
            new_switches_at: Some(vec![0]),
            task: "tmaze".into(),
            world: None,
            training: TrainingSummary {
                iterations: 0,
                solved_at: None,
                estimated_reward: 0.0,
                kept_at: 0,
                optimum: 1.0,
                seed: None,
            },
            engram_version: "test".into(),
        },
        checkpoint,
    }
}

/// One recorded frame and what the Rust pipeline did with it.
#[derive(Debug, Clone)]
struct Frame {
    episode: u32,
    values: Vec<f32>,
    pose: [f64; 3],
    /// behavior feasible decision action winner held left right values…, as the C harness
    /// prints.
    rust: String,
}

fn line(m: &MotorCommand, actions: Option<&ActionValues>, winner: i32, held: usize) -> String {
    let action = actions.map_or(0, |a| a.action);
    let values: String = (0..3)
        .map(|k| format!(" {:08x}", actions.map_or(0, |a| a.values[k].to_bits())))
        .collect();
    format!(
        "{} {} {} {} {} {} {:08x} {:08x}{values}",
        m.behavior,
        m.feasible_mask,
        m.decision,
        if m.decision == 1 { action } else { 0 },
        winner,
        held,
        m.left.to_bits(),
        m.right.to_bits()
    )
}

/// `episodes` live lockstep episodes of `b` (in process: the live nodes' stages, message for
/// message), every frame recorded with the pipeline's answer.
fn record(b: &Bundle, episodes: u32, seed: u64) -> Vec<Frame> {
    let t = task();
    let learner = b
        .learner(&builtin(&b.manifest.learner.name), Path::new("b"))
        .unwrap();
    let mut policy = b.policy(learner, &LearnerConfig::default());
    let config = InProcessConfig {
        task: t,
        sim: Default::default(),
        aravq: b.manifest.aravq.clone(),
        models: Some(b.models().unwrap()),
        executor: ExecutorConfig::default(),
        seed,
        episodes,
    };
    let mut frames = Vec::new();
    in_process::run(&config, &mut policy, &mut |f| {
        frames.push(Frame {
            episode: f.sensors.episode,
            values: f.values.to_vec(),
            pose: [f.odometry.x, f.odometry.y, f.odometry.theta],
            rust: line(f.motor, f.actions, f.event.winner, 0),
        })
    })
    .unwrap();
    frames
}

/// The Rust stages over recorded frames, as a robot source would feed them: the sensor rule
/// first (`SensorGuard`, the simulator's `[0, 1]` ranges), then ARAVQ, policy and executor.
fn replay(b: &Bundle, frames: &mut [Frame]) {
    let t = task();
    let layout: Vec<String> = engram_sim::SENSOR_NAMES
        .iter()
        .map(|s| s.to_string())
        .collect();
    let learner = b
        .learner(&builtin(&b.manifest.learner.name), Path::new("b"))
        .unwrap();
    let mut policy = b.policy(learner, &LearnerConfig::default());
    let mut guard = SensorGuard::new(vec![SensorRange::new(0.0, 1.0); layout.len()]);
    let mut extractor =
        ExtractorStage::new(&b.manifest.aravq, Some(b.models().unwrap()), layout.len()).unwrap();
    let feasibility = t.feasibility(&layout, &ExecutorConfig::default()).unwrap();
    let mut stage = PolicyStage::new(&mut policy, feasibility, t.behaviors());
    let mut executor =
        ExecutorStage::new(t.controller(&layout, &ExecutorConfig::default()).unwrap());
    for (seq, f) in frames.iter_mut().enumerate() {
        let mut values = f.values.clone();
        let held = guard.apply(&mut values);
        let header = SensorHeader {
            seq: seq as u64,
            stamp_ns: seq as u64,
            episode: f.episode,
            len: values.len() as u32,
        };
        let odometry = Odometry {
            seq: seq as u64,
            episode: f.episode,
            x: f.pose[0],
            y: f.pose[1],
            theta: f.pose[2],
            ..Default::default()
        };
        let (event, vector) = extractor.step(&header, &values);
        let vector = vector.to_vec();
        stage.sensors(&header, &values);
        let actions = stage.event(&event, &vector).unwrap();
        executor.observe(&header, &values, &odometry);
        let motor = executor.command(actions.as_ref());
        stage.motor(&motor);
        f.rust = line(&motor, actions.as_ref(), event.winner, held);
    }
}

/// Compiles the exported policy in `dir` with the test harness; `None` (skipped) without `cc`.
fn compile(dir: &Path) -> Option<PathBuf> {
    if Command::new("cc").arg("--version").output().is_err() {
        skip::skip(
            "the exported C policy against the Rust pipeline",
            "no C compiler `cc` on PATH",
            "install gcc (`apt-get install gcc`)",
        );
        return None;
    }
    let exe = dir.join("replay");
    let harness = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/c/replay.c");
    let out = Command::new("cc")
        .args([
            "-std=c99",
            "-O2",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
        ])
        .arg("-I")
        .arg(dir)
        .arg(dir.join("engram_policy.c"))
        .arg(harness)
        .arg("-lm")
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "cc failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(exe)
}

/// Runs the C harness over `frames`; one output line per frame.
fn run_c(exe: &Path, frames: &[Frame]) -> Vec<String> {
    let mut input = String::new();
    let mut episode = None;
    for f in frames {
        if episode != Some(f.episode) {
            input.push_str("r\n");
            episode = Some(f.episode);
        }
        input.push_str(&format!(
            "f {:e} {:e} {:e}",
            f.pose[0], f.pose[1], f.pose[2]
        ));
        for v in &f.values {
            input.push_str(&format!(" {v:e}"));
        }
        input.push('\n');
    }
    let mut child = Command::new(exe)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    assert!(out.status.success(), "the C harness failed");
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

fn export(b: &Bundle, dir: &Path) -> PathBuf {
    let path = dir.join("policy.bundle");
    b.save(&path).unwrap();
    let policy = export_bundle(&path, &ExportOptions::default()).unwrap();
    assert!(
        policy.libm.contains(&"sqrtf".to_string()),
        "{:?}",
        policy.libm
    );
    let out = dir.join("c");
    policy.write(&out).unwrap();
    out
}

/// Per-frame comparison: (decisions, decisions with the same behavior and action, frames,
/// frames equal in every field), and the first differences.
fn compare(frames: &[Frame], c: &[String]) -> (usize, usize, usize, usize, Vec<String>) {
    assert_eq!(c.len(), frames.len(), "one C line per frame");
    let (mut decisions, mut same_decisions, mut same) = (0, 0, 0);
    let mut diffs = Vec::new();
    for (i, (f, c)) in frames.iter().zip(c).enumerate() {
        let r: Vec<&str> = f.rust.split(' ').collect();
        let k: Vec<&str> = c.split(' ').collect();
        if r[2] == "1" {
            decisions += 1;
            same_decisions += (k[2] == "1" && r[0] == k[0] && r[3] == k[3]) as usize;
        }
        if f.rust == *c {
            same += 1;
        } else if diffs.len() < 5 {
            diffs.push(format!(
                "frame {i} (episode {}): rust {} / c {c}",
                f.episode, f.rust
            ));
        }
    }
    (decisions, same_decisions, frames.len(), same, diffs)
}

#[test]
fn the_exported_c_chooses_what_the_rust_pipeline_chose_on_recorded_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let b = bundle("rl-lstm", "init_range = 1.0");
    let c_dir = export(&b, dir.path());
    let Some(exe) = compile(&c_dir) else { return };
    let frames = record(&b, 100, 2);
    // The replay of the recording through the Rust stages is the live run itself.
    let mut replayed = frames.clone();
    replay(&b, &mut replayed);
    for (a, r) in frames.iter().zip(&replayed) {
        assert_eq!(a.rust, r.rust);
    }
    let c = run_c(&exe, &frames);
    let (decisions, same_decisions, n, same, diffs) = compare(&frames, &c);
    eprintln!(
        "{same_decisions}/{decisions} decisions and {same}/{n} frames (every field) equal; first differences: {diffs:#?}"
    );
    assert!(decisions > 300, "{decisions} decisions in 100 episodes");
    // Decisions with a choice: more than one behavior feasible.
    let choices = frames
        .iter()
        .filter(|f| {
            let r: Vec<&str> = f.rust.split(' ').collect();
            r[2] == "1" && r[1].parse::<u32>().unwrap().count_ones() > 1
        })
        .count();
    eprintln!("{choices} decisions with a choice");
    assert!(choices >= 50, "{choices} decisions with a choice");
    let turns = frames
        .iter()
        .filter(|f| f.rust.starts_with('1') || f.rust.starts_with('2'))
        .count();
    assert!(turns > 0, "the policy turns somewhere");
    assert!(
        same_decisions as f64 >= 0.999 * decisions as f64,
        "{same_decisions}/{decisions} decisions equal: {diffs:#?}"
    );
    assert!(
        same as f64 >= 0.999 * n as f64,
        "{same}/{n} frames: {diffs:#?}"
    );
}

#[test]
fn nan_and_out_of_range_sensor_values_follow_the_hosts_rule_in_the_c() {
    let dir = tempfile::tempdir().unwrap();
    let b = bundle("rl-lstm", "init_range = 1.0");
    let c_dir = export(&b, dir.path());
    let Some(exe) = compile(&c_dir) else { return };
    let mut frames = record(&b, 12, 3);
    // A broken wire: NaN, ±inf and far out of range, on every channel in turn; the very first
    // frame too (no good value yet: the range's midpoint).
    let bad = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 7.5, -3.0];
    for (i, f) in frames.iter_mut().enumerate() {
        if i == 0 || i % 7 == 3 {
            let ch = (i / 7) % f.values.len();
            f.values[ch] = bad[(i / 7) % bad.len()];
        }
        if i % 29 == 5 {
            f.values.iter_mut().for_each(|v| *v = f32::NAN);
        }
    }
    replay(&b, &mut frames);
    let held: usize = frames
        .iter()
        .map(|f| f.rust.split(' ').nth(5).unwrap().parse::<usize>().unwrap())
        .sum();
    assert!(held > 50, "{held} values held");
    let c = run_c(&exe, &frames);
    let (_, _, n, same, diffs) = compare(&frames, &c);
    assert_eq!(
        same, n,
        "every frame equal, the held counts too: {diffs:#?}"
    );
}

#[test]
fn a_learner_without_an_exporter_is_refused_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let b = bundle("memoryless", "");
    let path = dir.path().join("m.bundle");
    b.save(&path).unwrap();
    let e = export_bundle(&path, &ExportOptions::default()).unwrap_err();
    assert!(matches!(e, ExportError::NoLearnerExporter { .. }), "{e:?}");
    let text = e.to_string();
    assert!(
        text.contains("memoryless") && text.contains("cannot be exported to C"),
        "{text}"
    );
    // The CLI writes only after a successful export: the export is all in memory until then.
    assert!(!dir.path().join("c").exists());
}

#[test]
fn a_corrupt_bundle_is_refused_naming_it() {
    register();
    let dir = tempfile::tempdir().unwrap();
    let b = bundle("rl-lstm", "");
    let path = dir.path().join("bad.bundle");
    let mut bytes = b.to_bytes();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x55;
    std::fs::write(&path, &bytes).unwrap();
    let e = export_bundle(&path, &ExportOptions::default()).unwrap_err();
    assert!(e.to_string().contains("bad.bundle"), "{e}");
    for f in FILES {
        assert!(!dir.path().join(f).exists());
    }
}

/// Builds the exported C in `dir` as a shared library; `None` (skipped) without `cc`.
fn shared_library(dir: &Path) -> Option<PathBuf> {
    compile(dir)?;
    let lib = dir.join("libengram_policy.so");
    let out = Command::new("cc")
        .args([
            "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC",
        ])
        .arg(dir.join("engram_policy.c"))
        .arg("-lm")
        .arg("-o")
        .arg(&lib)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(lib)
}

#[test]
fn the_emulated_robot_drives_its_episodes_with_the_exported_policy_and_no_host() {
    let dir = tempfile::tempdir().unwrap();
    let b = bundle("rl-lstm", "init_range = 1.0");
    let c_dir = export(&b, dir.path());
    let Some(lib) = shared_library(&c_dir) else {
        return;
    };
    // SAFETY: the library was just built from the export.
    let mut policy = unsafe { engram_export::SharedPolicy::load(&lib) }.unwrap();
    assert_eq!(policy.n_sensors(), 5);
    let episodes = 60;
    let seed = 5;
    let options = engram_serial::emulator::EmulatorOptions {
        seed,
        ..Default::default()
    };
    let mut lines = Vec::new();
    let onboard = engram_serial::emulator::run_onboard(
        Default::default(),
        options,
        &mut policy,
        episodes,
        &mut lines,
        &|| false,
    )
    .unwrap();
    let text = String::from_utf8(lines).unwrap();
    assert_eq!(text.lines().count(), episodes as usize, "{text}");
    assert_eq!(onboard.episodes, episodes);
    assert_eq!(onboard.correct + onboard.wrong + onboard.timeout, episodes);
    // The same bundle driven from the host (the lockstep pipeline in process), same world seed.
    let frames = record(&b, episodes, seed);
    let host_frames = frames.len() as u64;
    let t = task();
    let learner = b.learner(&builtin("rl-lstm"), Path::new("b")).unwrap();
    let mut p = b.policy(learner, &LearnerConfig::default());
    let run = in_process::run(
        &InProcessConfig {
            task: t,
            sim: Default::default(),
            aravq: b.manifest.aravq.clone(),
            models: Some(b.models().unwrap()),
            executor: ExecutorConfig::default(),
            seed,
            episodes,
        },
        &mut p,
        &mut |_| {},
    )
    .unwrap();
    let host_correct = run
        .episodes
        .iter()
        .filter(|e| e.outcome == engram_bus::Outcome::Correct)
        .count() as u32;
    let same_outcome = run
        .episodes
        .iter()
        .zip(&onboard.goals)
        .filter(|(h, r)| {
            matches!(
                (h.outcome, r.outcome),
                (
                    engram_bus::Outcome::Correct,
                    engram_sim::EpisodeEnd::Correct
                ) | (engram_bus::Outcome::Wrong, engram_sim::EpisodeEnd::Wrong)
                    | (
                        engram_bus::Outcome::Timeout,
                        engram_sim::EpisodeEnd::Timeout
                    )
            )
        })
        .count();
    eprintln!(
        "onboard: {} correct, {} wrong, {} timeouts of {episodes} ({} frames); host: {host_correct} correct ({host_frames} frames); {same_outcome} episodes with the same outcome",
        onboard.correct, onboard.wrong, onboard.timeout, onboard.frames
    );
    // Odometry reaches the robot's policy as f32 (the wire's) instead of the host's f64: a
    // turn may begin a frame apart, rarely. The outcomes agree nearly everywhere.
    assert!(
        same_outcome as f64 >= 0.9 * episodes as f64,
        "{same_outcome}/{episodes} same outcomes"
    );
}
