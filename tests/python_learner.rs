//! Learners written in Python (`--learner python:module:Class`), through the Python-embedding
//! plugin (`plugins/python-learner`, built by `cargo test --workspace` next to this test) and the
//! one learner path: `engram train` trains one and `engram eval` drives it live from its bundle;
//! a Python exception is the call's error with its traceback and exit code 1; a bad class is
//! refused before any episode, naming the method and what was expected.
//!
//! The plugin's Python needs numpy: these tests run it in the venv `.ci/python-venv` makes
//! (`ENGRAM_PYTHON`, through `VIRTUAL_ENV`); without it they are skipped (`tests/common/skip.rs`).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Where cargo put the plugins of this build (`target/<profile>`, the parent of `deps/`).
fn plugins() -> PathBuf {
    let exe = PathBuf::from(env!("CARGO_BIN_EXE_engram"));
    exe.parent().unwrap().to_path_buf()
}

/// The venv with numpy, or `None` after a skip.
fn venv() -> Option<PathBuf> {
    let how = "eval \"$(bash .ci/python-venv)\" (a venv with numpy), then cargo test --workspace";
    let Some(python) = std::env::var_os("ENGRAM_PYTHON") else {
        common::skip("Python learners", "ENGRAM_PYTHON is not set", how);
        return None;
    };
    let python = PathBuf::from(python);
    let probe = Command::new(&python)
        .args(["-c", "import numpy"])
        .output()
        .expect("ENGRAM_PYTHON runs");
    if !probe.status.success() {
        common::skip("Python learners", "ENGRAM_PYTHON has no numpy", how);
        return None;
    }
    let plugin = plugins().join(format!(
        "{}engram_python_learner{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    ));
    // `cargo test --workspace` builds the plugin's rlib for its tests, not always its cdylib
    // (CI, 2026-12-24: a fresh clone had none), and a `.so` left from before may be stale:
    // build it once, in this binary's profile (a no-op when it is up to date).
    static BUILT: OnceLock<Result<(), String>> = OnceLock::new();
    let built = BUILT.get_or_init(|| {
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "-p", "engram-python-learner"]);
        if plugins().file_name().is_some_and(|p| p == "release") {
            cmd.arg("--release");
        }
        let out = cmd.output().map_err(|e| format!("cargo build: {e}"))?;
        if !out.status.success() || !plugin.is_file() {
            return Err(format!(
                "cargo build -p engram-python-learner did not make {}: {}",
                plugin.display(),
                String::from_utf8_lossy(&out.stderr)
            ));
        }
        Ok(())
    });
    if let Err(e) = built {
        panic!("{e}");
    }
    // `.venv/bin/python` → `.venv`.
    Some(python.parent()?.parent()?.to_path_buf())
}

/// `engram` with the venv active and the example and the test learners importable.
fn engram(venv: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_engram"));
    let path = std::env::join_paths([
        root().join("examples/python-learner"),
        root().join("tests/python/learners"),
    ])
    .unwrap();
    c.env("VIRTUAL_ENV", venv).env("PYTHONPATH", path);
    c
}

fn text(out: &Output) -> String {
    common::stdout_and_stderr(out)
}

/// Twelve recorded exploration episodes (the demo's amount), recorded once for every test.
fn session(venv: &Path) -> &'static Path {
    static SESSION: OnceLock<PathBuf> = OnceLock::new();
    SESSION.get_or_init(|| {
        let file = common::process_scratch("pysession").join("exploration.mcap");
        let out = engram(venv)
            .arg("run")
            .arg(root().join("configs/sim-tmaze.toml"))
            .args(["--episodes", "12", "--json", "--record"])
            .arg(&file)
            .args(["--set", &format!("pipeline.name=pyl{}", std::process::id())])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out));
        file
    })
}

fn train(venv: &Path, out_dir: &Path, learner: &str, extra: &[&str]) -> Output {
    engram(venv)
        .arg("train")
        .arg("--plugin-path")
        .arg(plugins())
        .arg(session(venv))
        .args(["--learner", learner, "--iterations", "4000", "--json"])
        .arg("--out")
        .arg(out_dir)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn a_python_learner_trains_through_engram_train_and_drives_a_live_run() {
    let Some(venv) = venv() else { return };
    let dir = common::scratch("py-train");
    let out = train(
        &venv,
        &dir,
        "python:tmaze_q:KLastQ",
        &["--set", "learner.k=8"],
    );
    assert!(out.status.success(), "{}", text(&out));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(j["iterations"], 4000);
    let bundle = PathBuf::from(j["bundle"].as_str().unwrap());
    let b = engram_train::Bundle::load(&bundle).unwrap();
    assert_eq!(b.manifest.learner.name, "python");
    assert!(
        b.manifest.learner_config.contains("tmaze_q:KLastQ")
            && b.manifest.learner_config.contains("k = 8"),
        "{}",
        b.manifest.learner_config
    );
    assert!(!b.checkpoint.is_empty());
    // The live pipeline (processes over the bus): the policy node embeds Python, from the
    // bundle alone.
    let out = engram(&venv)
        .arg("eval")
        .arg("--plugin-path")
        .arg(plugins())
        .arg("--policy")
        .arg(&bundle)
        .args(["--episodes", "6", "--seed", "41", "--json"])
        .args([
            "--set",
            &format!("pipeline.name=pyeval{}", std::process::id()),
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let e: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(e["mode"], "live", "{e}");
    assert_eq!(e["episodes"], 6, "{e}");
    let ended = ["correct", "wrong", "timeout"].map(|k| e[k].as_u64().unwrap_or(0));
    assert_eq!(ended.iter().sum::<u64>(), 6, "{e}");
}

#[test]
fn a_python_exception_in_learn_is_the_error_with_its_traceback_and_exit_1() {
    let Some(venv) = venv() else { return };
    let dir = common::scratch("py-raise");
    let out = train(&venv, &dir, "python:bad_learners:RaisesInLearn", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    for needle in [
        "`learn` raised an exception",
        "Traceback (most recent call last)",
        "bad_learners.py",
        "RuntimeError: boom in learn at category",
    ] {
        assert!(err.contains(needle), "no {needle:?} in:\n{err}");
    }
    assert!(!dir.join("policy.bundle").exists(), "a bundle was written");
}

/// `engram train --learner python:SPEC` fails with exit 1, its stderr holding every needle,
/// before any episode (no learning curve, no bundle).
fn refused(venv: &Path, name: &str, spec: &str, needles: &[&str]) {
    let dir = common::scratch(&format!("py-{name}"));
    let out = train(venv, &dir, &format!("python:{spec}"), &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{name}: {}", text(&out));
    for n in needles {
        assert!(err.contains(n), "{name}: no {n:?} in:\n{err}");
    }
    let written: Vec<_> = std::fs::read_dir(&dir)
        .map(|d| d.filter_map(Result::ok).map(|e| e.path()).collect())
        .unwrap_or_default();
    assert!(written.is_empty(), "{name}: wrote {written:?}");
}

#[test]
fn a_bad_python_learner_is_refused_before_any_episode_naming_the_method() {
    let Some(venv) = venv() else { return };
    let cases: [(&str, &str, &[&str]); 10] = [
        (
            "no-module",
            "no_such_module:Q",
            &[
                "cannot import the module `no_such_module`",
                "ModuleNotFoundError",
                "sys.path",
            ],
        ),
        (
            "no-class",
            "bad_learners:Missing",
            &["the module `bad_learners` has no class `Missing`"],
        ),
        (
            "no-method",
            "bad_learners:NoLearn",
            &["lacks the method `learn`", "learn(self, transition)"],
        ),
        (
            "shape",
            "bad_learners:WrongShape",
            &[
                "`action_values` returned an array of shape [4]",
                "n_actions = 3 float32",
            ],
        ),
        (
            "dtype",
            "bad_learners:WrongDtype",
            &[
                "`action_values` returned an array of dtype int64",
                "float32",
            ],
        ),
        (
            "list",
            "bad_learners:NotAnArray",
            &["`action_values` returned a `list`", "1-D numpy array"],
        ),
        (
            "save",
            "bad_learners:SaveNotBytes",
            &["`save` returned a `str`: expected bytes"],
        ),
        (
            "init",
            "bad_learners:RaisesInInit",
            &[
                "`__init__(spec, config)` raised",
                "ValueError: bad config text",
            ],
        ),
        (
            "begin",
            "bad_learners:RaisesInBeginEpisode",
            &[
                "`begin_episode` raised an exception",
                "KeyError: 'no episode state'",
            ],
        ),
        ("colon", "bad_learners", &["is not `module:Class`"]),
    ];
    for (name, spec, needles) in cases {
        refused(&venv, name, spec, needles);
    }
}

#[test]
fn a_bad_return_of_learn_is_an_error_naming_learn_and_what_it_must_return() {
    let Some(venv) = venv() else { return };
    let dir = common::scratch("py-learn-return");
    let out = train(
        &venv,
        &dir,
        "python:bad_learners:LearnReturnsValuesOnly",
        &[],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        err.contains("`learn` returned a `ndarray`: expected a tuple (values, td_error)"),
        "{err}"
    );
}

#[test]
fn a_pipeline_config_naming_a_python_learner_runs_it_in_the_live_policy_node() {
    let Some(venv) = venv() else { return };
    let plugin_path = format!("learner.plugin_path=[{:?}]", plugins().to_str().unwrap());
    let out = engram(&venv)
        .arg("run")
        .arg(root().join("configs/sim-tmaze.toml"))
        .args(["--episodes", "2", "--json"])
        .args(["--set", "policy.kind=learner"])
        .args(["--set", "learner.name=\"python:tmaze_q:KLastQ\""])
        .args(["--set", &plugin_path])
        .args(["--set", "learner.online=true"])
        .args([
            "--set",
            &format!("pipeline.name=pyrun{}", std::process::id()),
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(s["episodes"].as_array().map(Vec::len), Some(2), "{s}");
    assert!(common::note(&s, "policy", "decisions") > 0, "{s}");
    assert!(
        common::note(&s, "policy", "updates") > 0,
        "online learning through Python: {s}"
    );
}

#[test]
fn a_python_learner_slower_than_the_frame_period_is_counted_as_overruns_in_realtime() {
    let Some(venv) = venv() else { return };
    let plugin_path = format!("learner.plugin_path=[{:?}]", plugins().to_str().unwrap());
    // 50 Hz: a 20 ms frame period, and the learner takes 60 ms for every event.
    let out = engram(&venv)
        .arg("run")
        .arg(root().join("configs/sim-tmaze.toml"))
        .args(["--episodes", "1", "--json"])
        .args(["--set", "pipeline.clock=\"realtime\""])
        .args(["--set", "sim.rate_hz=50.0"])
        .args(["--set", "policy.kind=learner"])
        .args(["--set", "learner.name=\"python:bad_learners:Slow\""])
        .args(["--set", &plugin_path])
        .args([
            "--set",
            &format!("pipeline.name=pyslow{}", std::process::id()),
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let decisions = common::note(&s, "policy", "decisions");
    let overruns = common::note(&s, "policy", "overruns");
    assert!(decisions > 0, "{s}");
    assert_eq!(overruns, decisions, "every answer took 60 ms > 20 ms: {s}");
    assert!(
        common::note(&s, "policy", "slowest_event_us") >= 60_000,
        "{s}"
    );
}

#[test]
fn engram_demo_runs_a_python_learner_from_exploration_to_the_live_evaluation() {
    let Some(venv) = venv() else { return };
    let dir = common::scratch("py-demo");
    let out = engram(&venv)
        .arg("demo")
        .args(["--learner", "python:tmaze_q:KLastQ", "--learner-config", ""])
        .arg("--plugin-path")
        .arg(plugins())
        .args(["--iterations", "5000", "--eval-episodes", "4", "--json"])
        .arg("--out")
        .arg(&*dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let seeds: serde_json::Value = serde_json::from_slice(
        out.stdout
            .split(|b| *b == b'\n')
            .find(|l| l.starts_with(b"["))
            .expect("the --json line"),
    )
    .unwrap();
    assert_eq!(seeds[0]["evaluation"]["episodes"], 4, "{seeds}");
    assert!(dir.join("policy.bundle").exists());
}
