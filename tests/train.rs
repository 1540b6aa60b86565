//! Offline training and evaluation through the CLI: `engram train` on a recorded session for
//! every kind of learner (built-in, baseline, third party) through the same plugin path,
//! byte-identical bundles, and a clear error (exit code ≠ 0, nothing written) for each kind of
//! bad input. These tests run the built binary.

mod common;

use common::scratch;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;
use std::time::Duration;

fn engram() -> Command {
    Command::new(env!("CARGO_BIN_EXE_engram"))
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn text(out: &Output) -> String {
    format!(
        "status {:?}\nstdout: {}\nstderr: {}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Twelve recorded exploration episodes (the paper's amount), recorded once for every test.
fn session() -> &'static Path {
    static SESSION: OnceLock<PathBuf> = OnceLock::new();
    SESSION.get_or_init(|| {
        let file = common::process_scratch("session").join("exploration.mcap");
        let out = engram()
            .arg("run")
            .arg(root().join("configs/sim-tmaze.toml"))
            .args(["--episodes", "12", "--json", "--record"])
            .arg(&file)
            .args([
                "--set",
                &format!("pipeline.name=train{}", std::process::id()),
            ])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out));
        file
    })
}

/// Where cargo put the learner plugins of this build: next to this test binary
/// (`target/<profile>/deps`), which is not on the `engram` binary's own search path.
fn plugins() -> PathBuf {
    std::env::current_exe()
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf()
}

fn train(out_dir: &Path, learner: &str, extra: &[&str]) -> Output {
    engram()
        .arg("train")
        .arg("--plugin-path")
        .arg(plugins())
        .arg(session())
        .args([
            "--learner",
            learner,
            "--iterations",
            "20000",
            "--json",
            "--out",
        ])
        .arg(out_dir)
        .args(extra)
        .output()
        .unwrap()
}

fn json(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "{}", text(out));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(out)))
}

/// Builds `examples/third-party-learner` (outside the workspace) and returns its library.
fn third_party_library() -> PathBuf {
    let target = PathBuf::from(env!("CARGO_BIN_EXE_engram"))
        .parent()
        .and_then(Path::parent)
        .unwrap()
        .join("third-party-learner");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut child = Command::new(cargo)
        .args(["build", "--quiet", "--release", "--manifest-path"])
        .arg(root().join("examples/third-party-learner/Cargo.toml"))
        .arg("--target-dir")
        .arg(&target)
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + Duration::from_secs(900);
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            assert!(status.success(), "building the third-party example failed");
            break;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            panic!("building the third-party example took over 15 minutes");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let lib = target.join("release").join(format!(
        "{}engram_tabular_q{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    ));
    assert!(lib.is_file(), "{} missing", lib.display());
    lib
}

#[test]
fn rl_lstm_memoryless_and_a_third_party_learner_train_from_one_session_through_one_path() {
    let third = third_party_library();
    for (name, learner, plugin_name) in [
        ("rl-lstm", "rl-lstm".to_string(), "rl-lstm"),
        ("memoryless", "memoryless".to_string(), "memoryless"),
        ("third-party", third.display().to_string(), "tabular-q"),
    ] {
        let dir = scratch(&format!("learner-{name}"));
        let j = json(&train(&dir, &learner, &[]));
        for key in [
            "iterations",
            "solved_at",
            "estimated_reward",
            "seconds",
            "iterations_per_second",
            "bundle",
        ] {
            assert!(j.get(key).is_some(), "{name}: no `{key}` in {j}");
        }
        assert_eq!(j["iterations"], 20000, "{name}");
        assert_eq!(j["dataset"]["sessions"][0]["name"], "exploration.mcap");
        let bundle = PathBuf::from(j["bundle"].as_str().unwrap());
        let b = engram_train::Bundle::load(&bundle).unwrap();
        assert_eq!(b.manifest.learner.name, plugin_name, "{name}");
        assert_eq!(b.manifest.sessions[0].sha256.len(), 64);
        assert!(!b.checkpoint.is_empty(), "{name}: empty checkpoint");
        assert!(dir.join("learning-curve.csv").is_file());
        assert!(dir.join("learning-curve.png").is_file());
    }
}

#[test]
fn one_seed_gives_byte_identical_bundles_twice_and_another_seed_another() {
    let (a, b, c) = (scratch("same-a"), scratch("same-b"), scratch("other"));
    let ja = json(&train(&a, "rl-lstm", &["--seed", "3"]));
    let jb = json(&train(&b, "rl-lstm", &["--seed", "3"]));
    let jc = json(&train(&c, "rl-lstm", &["--seed", "4"]));
    let read = |j: &serde_json::Value| std::fs::read(j["bundle"].as_str().unwrap()).unwrap();
    assert_eq!(read(&ja), read(&jb), "same seed, same bytes");
    assert_ne!(
        read(&ja),
        read(&jc),
        "another seed initialises another network"
    );
}

#[test]
fn seeds_in_parallel_give_what_sequential_runs_give() {
    let par = scratch("par");
    let j = json(&train(&par, "rl-lstm", &["--seed", "5", "--seeds", "3"]));
    assert_eq!(j["runs"].as_array().unwrap().len(), 3);
    for seed in 5..8 {
        let one = scratch(&format!("seq{seed}"));
        let js = json(&train(&one, "rl-lstm", &["--seed", &seed.to_string()]));
        let sequential = std::fs::read(js["bundle"].as_str().unwrap()).unwrap();
        let parallel = std::fs::read(par.join(format!("policy-seed{seed}.bundle"))).unwrap();
        assert_eq!(sequential, parallel, "seed {seed}");
    }
}

/// The restarts (`--starts`, and the runs without perturbed copies): runs are tried in order
/// until one keeps a network at the optimum estimate; the best estimate is kept, a tie going to
/// the earlier run, and the bundle carries that run's learner seed.
#[test]
fn runs_below_the_optimum_are_trained_again_and_the_best_estimate_kept() {
    let dir = scratch("restarts");
    let j = json(&train(&dir, "rl-lstm", &["--seed", "2"]));
    let tried = j["tried"].as_array().unwrap();
    let optimum = j["optimum"].as_f64().unwrap();
    let estimate = |a: &serde_json::Value| a["estimated_reward"].as_f64().unwrap();
    // Three starts, each augmented and then on the recorded episodes alone, in that order.
    assert!((1..=6).contains(&tried.len()), "{j}");
    for (i, a) in tried.iter().enumerate() {
        assert_eq!(a["augmented"], i % 2 == 0, "run {i}: {j}");
        if i + 1 < tried.len() {
            assert!(
                estimate(a) < optimum - 1e-4,
                "went on after the optimum: {j}"
            );
        }
    }
    if tried.len() < 6 {
        assert!(
            estimate(tried.last().unwrap()) >= optimum - 1e-4,
            "stopped early: {j}"
        );
    }
    let seeds: std::collections::BTreeSet<u64> = tried
        .iter()
        .map(|a| a["learner_seed"].as_u64().unwrap())
        .collect();
    assert_eq!(
        seeds.len(),
        tried.len().div_ceil(2),
        "one seed per start: {j}"
    );
    assert_eq!(
        tried[0]["learner_seed"], 2,
        "start 0 is the seed's own: {j}"
    );
    let kept = j["kept_run"].as_u64().unwrap() as usize;
    let best = tried.iter().map(estimate).fold(f64::MIN, f64::max);
    assert!(estimate(&tried[kept]) >= best - 1e-4, "not the best: {j}");
    assert!(
        tried[..kept].iter().all(|a| estimate(a) < best - 1e-4),
        "a tie went to the later run: {j}"
    );
    assert_eq!(
        j["estimated_reward"].as_f64().unwrap(),
        estimate(&tried[kept])
    );
    let bundle = engram_train::Bundle::load(Path::new(j["bundle"].as_str().unwrap())).unwrap();
    assert_eq!(
        bundle.manifest.spec.seed,
        tried[kept]["learner_seed"].as_u64().unwrap()
    );

    let one = scratch("no-restarts");
    let j1 = json(&train(
        &one,
        "rl-lstm",
        &["--seed", "2", "--starts", "1", "--no-unaugmented"],
    ));
    assert_eq!(j1["tried"].as_array().unwrap().len(), 1, "{j1}");
    for key in ["learner_seed", "augmented", "estimated_reward", "kept_at"] {
        assert_eq!(
            j1["tried"][0][key], tried[0][key],
            "the first run is the same either way"
        );
    }
}

/// Runs `engram train` expecting a failure whose message holds every one of `needles`, and no
/// file written in the output directory.
fn refused(name: &str, sessions: &[&Path], extra: &[&str], needles: &[&str]) {
    let out_dir = scratch(&format!("{name}-out"));
    let out = engram()
        .arg("train")
        .arg("--plugin-path")
        .arg(plugins())
        .args(sessions)
        .args(["--iterations", "2000", "--out"])
        .arg(&out_dir)
        .args(extra)
        .output()
        .unwrap();
    assert!(!out.status.success(), "{name}: succeeded: {}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    for n in needles {
        assert!(err.contains(n), "{name}: `{n}` not in: {err}");
    }
    let written: Vec<_> = std::fs::read_dir(&out_dir)
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    assert!(written.is_empty(), "{name}: left {written:?}");
}

#[test]
fn zero_starts_are_refused_naming_the_flag() {
    refused(
        "zero-starts",
        &[session()],
        &["--learner", "rl-lstm", "--starts", "0"],
        &["--starts 0"],
    );
}

#[test]
fn a_file_that_is_not_mcap_is_refused_naming_it() {
    let dir = scratch("not-mcap");
    let f = dir.join("notes.mcap");
    std::fs::write(&f, b"these are not the droids").unwrap();
    refused(
        "not-mcap",
        &[&f],
        &["--learner", "rl-lstm"],
        &["notes.mcap", "not an MCAP file"],
    );
}

#[test]
fn a_session_without_a_complete_episode_is_refused() {
    let dir = scratch("cut");
    let cut = dir.join("cut.mcap");
    let bytes = std::fs::read(session()).unwrap();
    // The header and the first records only: no episode end survives.
    std::fs::write(&cut, &bytes[..bytes.len().min(600)]).unwrap();
    refused("cut", &[&cut], &["--learner", "rl-lstm"], &["cut.mcap"]);
}

#[test]
fn sessions_of_another_layout_are_refused() {
    use engram_bus::SensorHeader;
    use engram_recorder::{SessionOptions, SessionWriter};
    let dir = scratch("layout");
    // Sensors only: no motor and no episode channel.
    let sensors_only = dir.join("sensors-only.mcap");
    let options =
        SessionOptions::default().with_channels(vec![engram_bus::schema::Channel::Sensors]);
    let mut w = SessionWriter::create(&sensors_only, options).unwrap();
    for seq in 0..20 {
        let h = SensorHeader {
            seq,
            stamp_ns: seq,
            episode: 0,
            len: 3,
        };
        w.write_sensors(&h, &[0.1, 0.2, 0.3]).unwrap();
    }
    w.finish(None).unwrap();
    refused(
        "layout-topics",
        &[&sensors_only],
        &["--learner", "rl-lstm"],
        &["sensors-only.mcap", "/motor"],
    );
    // A complete session of 3 sensor values beside the 5-value one.
    let three = dir.join("three.mcap");
    let mut w = SessionWriter::create(&three, SessionOptions::default()).unwrap();
    for seq in 0..20 {
        let h = SensorHeader {
            seq,
            stamp_ns: seq,
            episode: 0,
            len: 3,
        };
        w.write_sensors(&h, &[0.1, 0.2, 0.3]).unwrap();
    }
    w.finish(None).unwrap();
    refused(
        "layout-length",
        &[session(), &three],
        &["--learner", "rl-lstm"],
        &["three.mcap", "3 values", "expected 5"],
    );
}

#[test]
fn an_unknown_learner_config_key_is_refused_naming_it() {
    refused(
        "bad-key",
        &[session()],
        &["--learner", "rl-lstm", "--set", "learner.alpah=0.1"],
        &["alpah"],
    );
}

#[test]
fn a_learner_that_matches_no_plugin_lists_what_was_found_and_rejected() {
    let dir = scratch("decoy");
    // A file named like a plugin that is not one: it must be listed as rejected, with why.
    std::fs::write(
        dir.join(format!(
            "{}engram_decoy{}",
            std::env::consts::DLL_PREFIX,
            std::env::consts::DLL_SUFFIX
        )),
        b"not a library",
    )
    .unwrap();
    refused(
        "no-plugin",
        &[session()],
        &[
            "--learner",
            "no-such-learner",
            "--plugin-path",
            dir.to_str().unwrap(),
        ],
        &["no-such-learner", "rl-lstm", "rejected", "engram_decoy"],
    );
}

fn eval(bundle: &Path, extra: &[&str]) -> Output {
    engram()
        .arg("eval")
        .arg("--plugin-path")
        .arg(plugins())
        .arg("--policy")
        .arg(bundle)
        .args(["--json"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn in_process_and_live_evaluation_of_one_bundle_give_the_same_episodes() {
    let dir = scratch("eval-same");
    let j = json(&train(&dir, "rl-lstm", &["--set", "learner.alpha=0.001"]));
    let bundle = PathBuf::from(j["bundle"].as_str().unwrap());
    let args = ["--episodes", "60", "--seed", "77"];
    let live = json(&eval(&bundle, &args));
    let fast = json(&eval(&bundle, &[&args[..], &["--in-process"]].concat()));
    assert_eq!(live["mode"], "live");
    assert_eq!(fast["mode"], "in-process");
    for key in ["episodes", "correct", "wrong", "timeout", "success_rate"] {
        assert!(live.get(key).is_some(), "no `{key}` in {live}");
    }
    assert_eq!(live["episodes"], 60);
    let per = |v: &serde_json::Value| -> Vec<(u64, u64, String, u64)> {
        v["per_episode"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| {
                (
                    e["episode"].as_u64().unwrap(),
                    e["cue"].as_u64().unwrap(),
                    e["outcome"].as_str().unwrap().to_string(),
                    e["frames"].as_u64().unwrap(),
                )
            })
            .collect()
    };
    assert_eq!(
        per(&live),
        per(&fast),
        "episode by episode, frame for frame"
    );
}

#[test]
fn a_bundle_of_another_learner_or_abi_is_refused_before_anything_runs() {
    let dir = scratch("eval-bad");
    let j = json(&train(&dir, "rl-lstm", &[]));
    let good = engram_train::Bundle::load(Path::new(j["bundle"].as_str().unwrap())).unwrap();
    let mut other = good.clone();
    other.manifest.learner.name = "someone-elses".into();
    let mut abi = good.clone();
    abi.manifest.learner.abi_version = 99;
    let mut version = good.clone();
    version.manifest.learner.version = "9.9.9".into();
    for (name, b, needles) in [
        ("other", other, vec!["someone-elses"]),
        ("abi", abi, vec!["ABI 99", "ABI 1"]),
        ("version", version, vec!["9.9.9", "0.1.0"]),
    ] {
        let path = dir.join(format!("{name}.bundle"));
        b.save(&path).unwrap();
        for mode in [&["--in-process"][..], &[][..]] {
            let out = eval(&path, &[&["--episodes", "3"][..], mode].concat());
            assert!(!out.status.success(), "{name} {mode:?}: {}", text(&out));
            let err = String::from_utf8_lossy(&out.stderr);
            for n in &needles {
                assert!(err.contains(n), "{name} {mode:?}: `{n}` not in {err}");
            }
        }
    }
    // Not a bundle at all, and a damaged one.
    let junk = dir.join("junk.bundle");
    std::fs::write(&junk, b"PK\x03\x04 a zip file").unwrap();
    let out = eval(&junk, &["--episodes", "3"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a policy bundle"));
    let mut bytes = good.to_bytes();
    let n = bytes.len();
    bytes[n / 2] ^= 1;
    let flipped = dir.join("flipped.bundle");
    std::fs::write(&flipped, bytes).unwrap();
    let out = eval(&flipped, &["--episodes", "3"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("CRC"),
        "{}",
        text(&out)
    );
}

#[test]
fn eval_plot_draws_the_maze_with_the_paths_live_and_in_process_and_checks_the_file_first() {
    let dir = scratch("eval-plot");
    let j = json(&train(&dir, "rl-lstm", &["--set", "learner.alpha=0.001"]));
    let bundle = PathBuf::from(j["bundle"].as_str().unwrap());
    for mode in [&[][..], &["--in-process"][..]] {
        let png = dir.join(format!("maze{}.png", mode.len()));
        let png_arg = png.to_str().unwrap();
        let r = json(&eval(
            &bundle,
            &[&["--episodes", "20", "--plot", png_arg][..], mode].concat(),
        ));
        assert_eq!(r["episodes"], 20);
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", png.display());
        // The default maze is 2.7 m across with its border: 260 px per metre + 32 px margins.
        let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        assert_eq!(width, 734);
        assert!(
            bytes.len() > 5_000,
            "{} bytes: no paths drawn?",
            bytes.len()
        );
    }
    // A plot that cannot be written fails at once (not after a million episodes), naming it.
    let started = std::time::Instant::now();
    let out = eval(
        &bundle,
        &[
            "--episodes",
            "1000000",
            "--plot",
            "/nonexistent-dir/maze.png",
        ],
    );
    assert!(!out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("/nonexistent-dir/maze.png"),
        "{}",
        text(&out)
    );
    assert!(started.elapsed() < Duration::from_secs(60), "it ran first");
}

/// `input` as a robot would have recorded it: the cue of every `episode` message unknown, and
/// no `/true_pose` (nor the scene drawn from it); every other message and the metadata as they
/// were, re-encoded one by one. With `flip`, the cues are swapped instead (on ↔ off): a
/// trainer that read them would learn the opposite.
fn blinded(input: &Path, output: &Path, flip: bool) {
    use engram_bus::schema::{Channel, Message};
    use engram_recorder::{SessionMetadata, SessionOptions, SessionWriter};
    let data = engram_replay::read_session(input).unwrap();
    let metadata = SessionMetadata::from_map(&data.metadata["engram"]);
    let channels: Vec<Channel> = Channel::ALL
        .into_iter()
        .filter(|c| *c != Channel::TruePose)
        .collect();
    let options = SessionOptions::default()
        .with_channels(channels)
        .with_metadata(metadata);
    let mut w = SessionWriter::create(output, options).unwrap();
    let mut episodes = 0;
    for m in &data.messages {
        match m {
            Message::TruePose(_) => continue,
            Message::Episode(e) => {
                let mut e = *e;
                e.cue = match (flip, e.cue) {
                    (true, 0) => 1,
                    (true, 1) => 0,
                    _ => u32::MAX,
                };
                episodes += 1;
                w.write_message(&Message::Episode(e)).unwrap();
            }
            m => w.write_message(m).unwrap(),
        }
    }
    w.finish(None).unwrap();
    assert!(episodes >= 24, "starts and ends of 12 episodes: {episodes}");
    let copy = engram_replay::read_session(output).unwrap();
    assert!(!copy.topics.iter().any(|t| t == "/true_pose"));
    assert!(copy.messages.iter().all(|m| match m {
        Message::Episode(e) => flip || e.cue == u32::MAX,
        _ => true,
    }));
}

/// The checkpoint and training figures of a bundle (not the session hashes, which differ).
fn learned(bundle: &Path) -> (Vec<u8>, String) {
    let b = engram_train::Bundle::load(bundle).unwrap();
    (
        b.checkpoint,
        serde_json::to_string(&b.manifest.training).unwrap(),
    )
}

#[test]
fn training_reads_nothing_a_robot_cannot_know() {
    let dir = scratch("blind");
    let (blind, flipped) = (dir.join("blind.mcap"), dir.join("flipped.mcap"));
    blinded(session(), &blind, false);
    blinded(session(), &flipped, true);
    let args = ["--seed", "2", "--iterations", "40000"];
    let mut runs = Vec::new();
    for (name, file) in [
        ("original", session()),
        ("blind", &blind),
        ("flipped", &flipped),
    ] {
        let out = scratch(&format!("blind-{name}"));
        let j = json(
            &engram()
                .arg("train")
                .arg("--plugin-path")
                .arg(plugins())
                .arg(file)
                .args(["--learner", "rl-lstm", "--json", "--out"])
                .arg(&out)
                .args(args)
                .output()
                .unwrap(),
        );
        runs.push((name, learned(Path::new(j["bundle"].as_str().unwrap()))));
    }
    for (name, r) in &runs[1..] {
        assert!(
            r == &runs[0].1,
            "{name}: another network than from the session itself: training read the cue or the true pose"
        );
    }
}

#[test]
fn a_blinded_simulator_session_trains_to_98_percent_live() {
    // The paper's workflow with nothing a robot cannot know: no cue, no true pose.
    let dir = scratch("blind-live");
    let blind = dir.join("blind.mcap");
    blinded(session(), &blind, false);
    let out = scratch("blind-live-out");
    let j = json(
        &engram()
            .arg("train")
            .arg("--plugin-path")
            .arg(plugins())
            .arg(&blind)
            .args([
                "--learner",
                "rl-lstm",
                "--json",
                "--iterations",
                "100000",
                "--out",
            ])
            .arg(&out)
            .output()
            .unwrap(),
    );
    assert!(j["estimated_reward"].as_f64().unwrap() > 0.95, "{j}");
    let bundle = PathBuf::from(j["bundle"].as_str().unwrap());
    let live = json(&eval(&bundle, &["--episodes", "300"]));
    assert_eq!(live["mode"], "live");
    let rate = live["success_rate"].as_f64().unwrap();
    assert!(rate >= 0.98, "{rate}: {live}");
}

#[test]
fn a_session_whose_episodes_all_got_the_same_reward_is_refused_saying_why() {
    use engram_bus::schema::Message;
    use engram_recorder::{SessionMetadata, SessionOptions, SessionWriter};
    let dir = scratch("same-reward");
    let same = dir.join("same.mcap");
    let data = engram_replay::read_session(session()).unwrap();
    let options = SessionOptions::default()
        .with_metadata(SessionMetadata::from_map(&data.metadata["engram"]));
    let mut w = SessionWriter::create(&same, options).unwrap();
    for m in &data.messages {
        match m {
            // A person who pressed "+" at every goal.
            Message::Episode(e) if e.kind == engram_bus::EpisodeKind::End as u32 => {
                let mut e = *e;
                e.reward = 1.0;
                w.write_message(&Message::Episode(e)).unwrap();
            }
            m => w.write_message(m).unwrap(),
        }
    }
    w.finish(None).unwrap();
    refused(
        "same-reward",
        &[&same],
        &["--learner", "rl-lstm"],
        &[
            "same.mcap",
            "all 12 episodes",
            "reward 1",
            "nothing can be learned",
        ],
    );
    // A person who never ended an episode.
    let endless = dir.join("endless.mcap");
    let options = SessionOptions::default()
        .with_metadata(SessionMetadata::from_map(&data.metadata["engram"]));
    let mut w = SessionWriter::create(&endless, options).unwrap();
    for m in &data.messages {
        match m {
            Message::Episode(e) if e.kind == engram_bus::EpisodeKind::End as u32 => {}
            m => w.write_message(m).unwrap(),
        }
    }
    w.finish(None).unwrap();
    refused(
        "endless",
        &[&endless],
        &["--learner", "rl-lstm"],
        &[
            "endless.mcap",
            "without an end",
            "engram reward R --end-episode",
        ],
    );
}
