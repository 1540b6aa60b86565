//! The built cdylib (`libengram_python_learner.so`), loaded through engram-plugin's loader like
//! any plugin, runs Python learners on several threads at once and from threads other than the
//! one that started the interpreter, without deadlocking on the GIL; a learner's `save` bytes
//! `load` into another that then acts the same.
//!
//! Its Python needs numpy: the venv `.ci/python-venv` makes (`ENGRAM_PYTHON`); without it the
//! test is skipped (`tests/common/skip.rs`, a failure under `ENGRAM_REQUIRE_ALL=1`).

#[path = "../../../tests/common/skip.rs"]
mod skip;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::mpsc;
use std::time::Duration;

use engram_plugin::{LearnerPlugin, LearnerSpec, Observation, Transition};

/// The `.so` cargo built for this test run: next to the test binary's `deps/`.
fn library() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let name = format!(
        "{}engram_python_learner{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    let path = exe.parent().unwrap().join(&name);
    assert!(path.exists(), "{} not built", path.display());
    path
}

/// The venv's site-packages (numpy), or `None` after a skip.
fn site_packages() -> Option<String> {
    let how = "eval \"$(bash .ci/python-venv)\" (a venv with numpy)";
    let Some(python) = std::env::var_os("ENGRAM_PYTHON") else {
        skip::skip(
            "the Python learner plugin's threads",
            "ENGRAM_PYTHON is not set",
            how,
        );
        return None;
    };
    let out = Command::new(python)
        .args([
            "-c",
            "import numpy, sysconfig; print(sysconfig.get_paths()['purelib'])",
        ])
        .output()
        .expect("ENGRAM_PYTHON runs");
    if !out.status.success() {
        skip::skip(
            "the Python learner plugin's threads",
            "ENGRAM_PYTHON has no numpy",
            how,
        );
        return None;
    }
    Some(String::from_utf8(out.stdout).unwrap().trim().to_owned())
}

fn config(site: &str) -> String {
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/python-learner");
    format!(
        "class = \"tmaze_q:KLastQ\"\npython_path = [{:?}, {site:?}]\nconfig = \"k = 5\"\n",
        example.to_str().unwrap()
    )
}

/// A T-maze-like episode: the cue's category first, corridor events, the junction.
fn episode(e: u32) -> Vec<Transition<'static>> {
    let cue = e % 2;
    let turn = 1 + (e / 2) % 2;
    let mut steps: Vec<Transition<'static>> = (0..4)
        .map(|p| Transition::of_category(if p == 0 { cue } else { 2 }, 0b001, 0, 0.0, false))
        .collect();
    let reward = if turn == 1 + cue { 1.0 } else { -0.5 };
    steps.push(Transition::of_category(3, 0b110, turn, reward, true));
    steps
}

#[test]
fn learners_on_several_threads_share_the_interpreter_without_deadlock() {
    let Some(site) = site_packages() else { return };
    let plugin = LearnerPlugin::load(library()).unwrap();
    assert_eq!(plugin.info().name, "python");
    let spec = LearnerSpec {
        n_actions: 3,
        n_categories: 4,
        vector_len: 0,
        seed: 1,
    };
    let (done, results) = mpsc::channel();
    for t in 0..4u32 {
        let (plugin, spec, config, done) =
            (plugin.clone(), spec.clone(), config(&site), done.clone());
        std::thread::spawn(move || {
            let mut learner = plugin.create(&spec, &config).unwrap();
            let mut values = [0.0f32; 3];
            for e in 0..200 {
                learner.begin_episode().unwrap();
                for step in episode(e + t) {
                    learner.learn(&step, &mut values).unwrap();
                }
            }
            let bytes = learner.save().unwrap();
            // Another learner, made here, loads the bytes and acts as the first one does.
            let mut copy = plugin.create(&spec, &config).unwrap();
            copy.load(&bytes).unwrap();
            let mut acted = Vec::new();
            for l in [&mut learner, &mut copy] {
                l.begin_episode().unwrap();
                let mut v = [0.0f32; 3];
                for c in [1, 2, 2, 2, 3] {
                    let o = Observation {
                        category: c,
                        vector: &[],
                    };
                    l.action_values(&o, 0b111, &mut v).unwrap();
                }
                acted.push(v);
            }
            done.send((t, acted)).unwrap();
        });
    }
    drop(done);
    for _ in 0..4 {
        let (t, acted) = results
            .recv_timeout(Duration::from_secs(120))
            .expect("every thread finishes (no deadlock on the GIL)");
        assert_eq!(
            acted[0], acted[1],
            "thread {t}: the loaded copy acts the same"
        );
        // Cue 1 seen 4 events back: turning right (2) was rewarded, left (1) punished.
        assert!(acted[0][2] > acted[0][1], "thread {t}: {:?}", acted[0]);
    }
}

#[test]
fn a_class_name_that_is_not_module_colon_class_is_refused_at_create() {
    let plugin = LearnerPlugin::load(library()).unwrap();
    let spec = LearnerSpec {
        n_actions: 3,
        n_categories: 4,
        vector_len: 0,
        seed: 1,
    };
    let e = plugin.create(&spec, "class = \"nocolon\"").unwrap_err();
    assert!(e.to_string().contains("is not `module:Class`"), "{e}");
    let e = plugin.create(&spec, "").unwrap_err();
    assert!(e.to_string().contains("python:module:Class"), "{e}");
}
