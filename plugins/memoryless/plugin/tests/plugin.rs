//! The built cdylib (this crate's `libengram_memoryless_plugin.so`) loads through engram-plugin's loader and behaves exactly like the
//! in-process learner (same seed, same steps, same values and checkpoint).

use std::path::PathBuf;

use engram_memoryless::Memoryless;
use engram_plugin::{Learner, LearnerPlugin};

/// The `.so` cargo built for this test run: next to the test binary in `deps/`.
fn library() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap();
    let name = format!(
        "{}engram_memoryless_plugin{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    let path = deps.join(&name);
    assert!(path.exists(), "{} not built", path.display());
    path
}

#[test]
fn the_plugin_loads_and_matches_the_in_process_learner() {
    let plugin = LearnerPlugin::load(library()).unwrap();
    assert_eq!(plugin.info().name, "memoryless");
    assert_eq!(plugin.info().version, env!("CARGO_PKG_VERSION"));
    let spec = engram_plugin::LearnerSpec {
        n_actions: 3,
        n_categories: 4,
        vector_len: 3,
        seed: 11,
    };
    let mut loaded = plugin.create(&spec, "alpha = 0.2").unwrap();
    let mut local = Memoryless::new(&spec, "alpha = 0.2").unwrap();
    let length = 5;
    for episode in 0..20u32 {
        let cue = episode % 2;
        let turn = 1 + (episode / 2) % 2;
        loaded.begin_episode().unwrap();
        local.begin_episode();
        for pos in 0..=length {
            let last = pos == length;
            let tr = engram_plugin::Transition {
                observation: engram_plugin::Observation {
                    category: if pos == 0 {
                        cue
                    } else if last {
                        3
                    } else {
                        2
                    },
                    vector: &[0.0; 3],
                },
                feasible: if last { 0b110 } else { 0b001 },
                action: if last { turn } else { 0 },
                reward: if last && turn == 1 + cue { 4.0 } else { 0.0 },
                terminal: last,
            };
            let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
            let ta = loaded.learn(&tr, &mut a).unwrap();
            let tb = local.learn(&tr, &mut b).unwrap();
            assert_eq!((a, ta), (b, tb), "episode {episode} position {pos}");
        }
    }
    assert_eq!(loaded.save().unwrap(), local.save().unwrap());
    // Errors come back as messages, and the learner stays usable.
    loaded.begin_episode().unwrap();
    let bad = engram_plugin::Observation {
        category: 7,
        vector: &[0.0; 3],
    };
    let e = loaded.action_values(&bad, 1, &mut [0.0; 3]).unwrap_err();
    assert!(e.to_string().contains("category 7"), "{e}");
    let e = loaded.load(b"not a checkpoint").unwrap_err();
    assert!(e.to_string().contains("bad magic"), "{e}");
    loaded
        .action_values(
            &engram_plugin::Observation {
                category: 0,
                vector: &[0.0; 3],
            },
            1,
            &mut [0.0; 3],
        )
        .unwrap();
}

#[test]
fn the_library_and_the_built_in_share_one_vtable() {
    let file = LearnerPlugin::load(library()).unwrap();
    let vtable = engram_memoryless::engram_learner_vtable();
    // SAFETY: a static vtable of this build.
    let linked =
        unsafe { LearnerPlugin::from_vtable(vtable, std::path::Path::new("linked")) }.unwrap();
    assert_eq!(file.info().name, linked.info().name);
    assert_eq!(file.info().version, linked.info().version);
    assert_eq!(file.info().abi_version, linked.info().abi_version);
}
