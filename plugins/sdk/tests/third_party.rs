//! The example third-party plugin (`examples/third-party-learner/`, outside the workspace,
//! written from the SDK's public API only) builds with cargo and loads through the host.
//!
//! Bounded for CI: the build (a debug build of the SDK and the example, a few small crates) runs
//! under a watchdog of 15 minutes and takes well under a minute on a warm machine.

mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use engram_plugin::{
    discover, resolve, search_path_from, LearnerPlugin, LearnerSpec, Observation, Transition,
};

/// Builds the example into `<target>/third-party-learner` and returns its library's path.
fn build_example() -> PathBuf {
    let manifest =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/third-party-learner/Cargo.toml");
    let target = common::target_dir().join("third-party-learner");
    let profile = common::profile_dir();
    let profile = profile
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("debug");
    let mut command = common::cargo();
    command
        .args(["build", "--quiet", "--manifest-path"])
        .arg(&manifest)
        .arg("--target-dir")
        .arg(&target);
    match profile {
        "debug" => {}
        "release" => {
            command.arg("--release");
        }
        other => {
            command.args(["--profile", other]);
        }
    }
    common::run_with_watchdog(command, Duration::from_secs(900));
    let library = target.join(profile).join(format!(
        "{}engram_tabular_q{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    ));
    assert!(library.is_file(), "{} was not built", library.display());
    library
}

fn step(category: u32, action: u32, reward: f32, terminal: bool) -> Transition<'static> {
    Transition {
        observation: Observation {
            category,
            vector: &[0.0, 0.0],
        },
        feasible: 0b11,
        action,
        reward,
        terminal,
    }
}

#[test]
fn the_third_party_example_builds_loads_and_learns() {
    let library = build_example();
    let plugin = LearnerPlugin::load(&library).expect("load the example");
    assert_eq!(plugin.info().name, "tabular-q");
    assert_eq!(plugin.info().max_actions, 32);

    // Found by name through ENGRAM_PLUGIN_PATH-style search, and listed by discovery.
    let dir = library.parent().unwrap().to_owned();
    let search = search_path_from(&[], Some(dir.clone().into_os_string()), None);
    assert_eq!(search, std::slice::from_ref(&dir));
    assert!(discover(&search).find("tabular-q").is_some());
    let found = resolve("tabular-q", &search).expect("resolve by name");
    assert_eq!(found.info().path, library);

    // A two-step chain: category 0, action 0 leads to category 1, where action 1 pays 1.
    let spec = LearnerSpec {
        n_actions: 2,
        n_categories: 2,
        vector_len: 2,
        seed: 3,
    };
    let mut learner = plugin
        .create(&spec, "alpha = 0.5\ngamma = 0.9\n")
        .expect("create");
    for _ in 0..40 {
        learner.begin_episode().unwrap();
        let mut values = [0.0; 2];
        learner.learn(&step(0, 0, 0.0, false), &mut values).unwrap();
        learner.learn(&step(1, 1, 1.0, true), &mut values).unwrap();
    }
    let mut at_start = [0.0; 2];
    learner
        .action_values(&step(0, 0, 0.0, false).observation, 0b11, &mut at_start)
        .unwrap();
    let mut at_end = [0.0; 2];
    learner
        .action_values(&step(1, 0, 0.0, false).observation, 0b11, &mut at_end)
        .unwrap();
    assert!((at_end[1] - 1.0).abs() < 1e-3, "{at_end:?}");
    assert!((at_start[0] - 0.9).abs() < 1e-3, "{at_start:?}");
    assert_eq!(
        (at_start[1], at_end[0]),
        (0.0, 0.0),
        "untaken actions stay at 0"
    );

    let checkpoint = learner.save().expect("save");
    let mut restored = plugin.create(&spec, "").expect("create");
    restored.load(&checkpoint).expect("load");
    let mut values = [0.0; 2];
    restored
        .action_values(&step(0, 0, 0.0, false).observation, 0b11, &mut values)
        .unwrap();
    assert_eq!(values, at_start);

    let error = plugin.create(&spec, "beta = 2").unwrap_err();
    assert!(
        error.to_string().contains("unknown key \"beta\""),
        "{error}"
    );
}
