//! Loader tests against purpose-built fixture plugins (`plugins/test-plugins/*`): a good
//! plugin works end to end, every broken one gives a clear error, and the host keeps running.

mod common;

use common::{fixture, scratch};
use engram_plugin::abi::{ENGRAM_ERR_PANIC, ENGRAM_ERR_POISONED};
use engram_plugin::{
    discover, resolve, LearnerPlugin, LearnerSpec, Observation, PluginError, Transition,
};

fn spec(n_actions: usize) -> LearnerSpec {
    LearnerSpec {
        n_actions,
        n_categories: 4,
        vector_len: 3,
        seed: 1,
    }
}

const VECTOR: [f32; 3] = [0.1, 0.2, 0.3];

fn observation() -> Observation<'static> {
    Observation {
        category: 2,
        vector: &VECTOR,
    }
}

fn transition(action: u32, reward: f32) -> Transition<'static> {
    Transition {
        observation: observation(),
        feasible: 0b11,
        action,
        reward,
        terminal: false,
    }
}

/// Proof the host is still fine: the good plugin loads and answers.
fn host_still_works() {
    let plugin = LearnerPlugin::load(fixture("constant")).expect("good plugin loads");
    let mut learner = plugin.create(&spec(2), "5").expect("create");
    let mut values = [0.0; 2];
    learner
        .action_values(&observation(), 0b11, &mut values)
        .expect("action_values");
    assert_eq!(values, [5.0, 6.0]);
}

#[test]
fn a_good_plugin_describes_itself_and_runs_every_call() {
    let path = fixture("constant");
    let plugin = LearnerPlugin::load(&path).expect("load");
    let info = plugin.info();
    assert_eq!(info.name, "test-constant");
    assert_eq!(info.version, "1.2.3");
    assert_eq!(
        info.description,
        "loader test fixture: action k is worth base + k"
    );
    assert_eq!(info.max_actions, 8);
    assert_eq!(info.abi_version, engram_plugin::abi::ABI_VERSION);
    assert_eq!(info.path, path);

    let mut learner = plugin.create(&spec(3), "2.5").expect("create");
    learner.begin_episode().expect("begin_episode");
    let mut values = [0.0; 3];
    learner
        .action_values(&observation(), 0b111, &mut values)
        .expect("action_values");
    assert_eq!(values, [2.5, 3.5, 4.5]);
    // td = reward - value(action) = 10 - 3.5; every value moves by it.
    let td = learner
        .learn(&transition(1, 10.0), &mut values)
        .expect("learn");
    assert_eq!(td, 6.5);
    assert_eq!(values, [2.5, 3.5, 4.5], "values before the update");
    learner
        .action_values(&observation(), 0b111, &mut values)
        .expect("action_values");
    assert_eq!(values, [9.0, 10.0, 11.0]);

    let checkpoint = learner.save().expect("save");
    let mut restored = plugin.create(&spec(3), "").expect("create");
    restored.load(&checkpoint).expect("load");
    restored
        .action_values(&observation(), 0b111, &mut values)
        .expect("action_values");
    assert_eq!(values, [9.0, 10.0, 11.0]);

    let error = plugin
        .create(&spec(2), "")
        .expect("create")
        .load(&checkpoint)
        .unwrap_err();
    assert_eq!(
        error.to_string(),
        "learner test-constant failed in load (code 1): checkpoint is for 3 actions, this \
         learner has 2"
    );
}

#[test]
fn the_host_checks_arguments_before_calling_the_plugin() {
    let plugin = LearnerPlugin::load(fixture("constant")).expect("load");
    let error = plugin.create(&spec(9), "").unwrap_err();
    assert_eq!(
        error.to_string(),
        "learner test-constant supports 1..=8 actions, the spec asks for 9"
    );
    let error = plugin.create(&spec(2), "not a number").unwrap_err();
    assert!(
        error.to_string().starts_with(
            "learner test-constant failed in create (code 1): config must be a number"
        ),
        "{error}"
    );
    let mut learner = plugin.create(&spec(2), "").expect("create");
    let error = learner
        .action_values(&observation(), 0b11, &mut [0.0; 3])
        .unwrap_err();
    assert_eq!(
        error.to_string(),
        "values has length 3, the learner's spec needs 2"
    );
    let short = Observation {
        category: 0,
        vector: &VECTOR[..2],
    };
    let error = learner
        .action_values(&short, 0b11, &mut [0.0; 2])
        .unwrap_err();
    assert_eq!(
        error.to_string(),
        "observation vector has length 2, the learner's spec needs 3"
    );
}

#[test]
fn a_plugin_of_another_abi_version_is_refused_before_its_entry_is_called() {
    let path = fixture("wrong-abi");
    let error = LearnerPlugin::load(&path).unwrap_err();
    assert!(
        matches!(
            error,
            PluginError::AbiMismatch {
                found: 999,
                expected: 1,
                ..
            }
        ),
        "{error:?}"
    );
    assert_eq!(
        error.to_string(),
        format!(
            "plugin {} has ABI version 999, this host needs 1",
            path.display()
        )
    );
    host_still_works();
}

#[test]
fn a_plugin_without_its_entry_symbol_is_refused() {
    let path = fixture("no-entry");
    let error = LearnerPlugin::load(&path).unwrap_err();
    assert_eq!(
        error.to_string(),
        format!(
            "plugin {} has no symbol engram_plugin_entry",
            path.display()
        )
    );
    host_still_works();
}

#[test]
fn a_library_that_is_not_a_plugin_is_refused() {
    let path = fixture("not-a-plugin");
    let error = LearnerPlugin::load(&path).unwrap_err();
    assert_eq!(
        error.to_string(),
        format!(
            "not an engram learner plugin: {} has no symbol engram_plugin_abi_version",
            path.display()
        )
    );
    // A system library too, where there is one at a known place.
    for libm in [
        "/lib/x86_64-linux-gnu/libm.so.6",
        "/usr/lib/libm.so.6",
        "/lib64/libm.so.6",
    ] {
        if std::path::Path::new(libm).is_file() {
            let error = LearnerPlugin::load(libm).unwrap_err();
            assert!(matches!(error, PluginError::NotAPlugin { .. }), "{error:?}");
        }
    }
    host_still_works();
}

#[test]
fn a_file_that_is_no_library_at_all_is_refused() {
    let dir = scratch("no-library");
    let path = dir.join("libengram_text.so");
    std::fs::write(&path, "just text\n").expect("write");
    let error = LearnerPlugin::load(&path).unwrap_err();
    assert!(matches!(error, PluginError::Open { .. }), "{error:?}");
    assert!(
        error
            .to_string()
            .starts_with(&format!("cannot open plugin {}: ", path.display())),
        "{error}"
    );
    let error = LearnerPlugin::load(dir.join("missing.so")).unwrap_err();
    assert!(matches!(error, PluginError::Open { .. }), "{error:?}");
    host_still_works();
}

#[test]
fn a_truncated_vtable_is_refused_without_reading_past_its_size() {
    let path = fixture("bad-vtable");
    let error = LearnerPlugin::load(&path).unwrap_err();
    assert_eq!(
        error.to_string(),
        format!(
            "plugin {} has a bad vtable: struct_size is 16 bytes, ABI version 1 needs at least {}",
            path.display(),
            engram_plugin::abi::VTABLE_V1_SIZE
        )
    );
    host_still_works();
}

#[test]
fn a_panic_in_any_call_is_an_error_and_the_host_keeps_running() {
    let plugin = LearnerPlugin::load(fixture("panicky")).expect("load");
    let s = spec(2);
    let panic_message = |op: &str| format!("panic in {op}: deliberate panic in {op}");

    let error = plugin.create(&s, "create").unwrap_err();
    match &error {
        PluginError::Call {
            code, message, op, ..
        } => {
            assert_eq!((*code, *op), (ENGRAM_ERR_PANIC, "create"));
            assert_eq!(message, &panic_message("create"));
        }
        other => panic!("expected a call error, got {other:?}"),
    }

    type Call = fn(&mut engram_plugin::LoadedLearner) -> Result<(), PluginError>;
    let calls: [(&str, Call); 5] = [
        ("begin_episode", |l| l.begin_episode()),
        ("action_values", |l| {
            l.action_values(&observation(), 0b11, &mut [0.0; 2])
        }),
        ("learn", |l| {
            l.learn(&transition(0, 1.0), &mut [0.0; 2]).map(drop)
        }),
        ("save", |l| l.save().map(drop)),
        ("load", |l| l.load(b"anything")),
    ];
    for (op, call) in calls {
        let mut learner = plugin.create(&s, op).expect("create");
        // Every other call works before the panic.
        for (other, other_call) in calls {
            if other != op {
                other_call(&mut learner).unwrap_or_else(|e| panic!("{other} before {op}: {e}"));
            }
        }
        let error = call(&mut learner).unwrap_err();
        match &error {
            PluginError::Call { code, message, .. } => {
                assert_eq!(*code, ENGRAM_ERR_PANIC, "{op}: {error}");
                assert_eq!(message, &panic_message(op));
            }
            other => panic!("{op}: expected a call error, got {other:?}"),
        }
        // The learner is poisoned: its state may be half-updated.
        let error = learner.begin_episode().unwrap_err();
        assert!(
            matches!(
                error,
                PluginError::Call {
                    code: ENGRAM_ERR_POISONED,
                    ..
                }
            ),
            "{op}: {error:?}"
        );
        assert!(error.to_string().contains(&panic_message(op)), "{error}");
    }

    // A panic in the learner's Drop, during destroy, is caught inside the plugin.
    drop(plugin.create(&s, "destroy").expect("create"));
    host_still_works();
}

#[test]
fn discovery_lists_loadable_learners_and_reports_broken_plugins() {
    let dir = scratch("discover");
    for (name, file) in [
        ("constant", "libtest_plugin_constant.so"),
        ("panicky", "libtest_plugin_panicky.so"),
        ("wrong-abi", "libengram_future.so"),
        ("not-a-plugin", "libunrelated.so"),
        ("not-a-plugin", "libengram_impostor.so"),
    ] {
        std::fs::copy(fixture(name), dir.join(file)).expect("copy fixture");
    }
    std::fs::write(dir.join("README.txt"), "not a library").expect("write");

    // A later directory with a second copy of a learner: shadowed by the first.
    let later = dir.join("later");
    std::fs::create_dir(&later).expect("mkdir");
    std::fs::copy(
        fixture("constant"),
        later.join("libengram_constant_copy.so"),
    )
    .expect("copy");

    let search = vec![dir.join("does-not-exist"), dir.clone(), dir.clone(), later];
    let found = discover(&search);
    let names: Vec<&str> = found
        .plugins
        .iter()
        .map(|p| p.info().name.as_str())
        .collect();
    assert_eq!(names, ["test-constant", "test-panicky"]);
    let mut rejected: Vec<(String, String)> = found
        .rejected
        .iter()
        .map(|r| {
            let file = r.path.file_name().unwrap().to_string_lossy().into_owned();
            (file, r.error.to_string())
        })
        .collect();
    rejected.sort();
    assert_eq!(rejected.len(), 3, "{rejected:?}");
    assert_eq!(rejected[0].0, "libengram_constant_copy.so");
    assert_eq!(
        rejected[0].1,
        format!(
            "plugin {} is shadowed: learner test-constant is already provided by {}",
            dir.join("later/libengram_constant_copy.so").display(),
            dir.join("libtest_plugin_constant.so").display()
        )
    );
    let rejected = &rejected[1..];
    assert_eq!(rejected[0].0, "libengram_future.so");
    assert!(
        rejected[0].1.contains("has ABI version 999"),
        "{rejected:?}"
    );
    assert_eq!(rejected[1].0, "libengram_impostor.so");
    assert!(
        rejected[1].1.starts_with("not an engram learner plugin"),
        "{rejected:?}"
    );

    // Resolve by name, by path, and fail clearly.
    let by_name = resolve("test-panicky", &search).expect("by name");
    assert_eq!(by_name.info().path, dir.join("libtest_plugin_panicky.so"));
    let path = dir.join("libtest_plugin_constant.so");
    let by_path = resolve(path.to_str().unwrap(), &[]).expect("by path");
    assert_eq!(by_path.info().name, "test-constant");
    let error = resolve("rl-lstm", &search).unwrap_err();
    assert!(matches!(error, PluginError::NotFound { .. }), "{error:?}");
    let text = error.to_string();
    assert!(
        text.starts_with("no learner plugin named \"rl-lstm\" in ["),
        "{text}"
    );
    assert!(
        text.contains("(found: [\"test-constant\", \"test-panicky\"])"),
        "{text}"
    );
}

#[test]
fn learners_of_one_plugin_are_independent_and_can_move_threads() {
    let plugin = LearnerPlugin::load(fixture("constant")).expect("load");
    let mut a = plugin.create(&spec(2), "0").expect("create");
    let b = plugin.create(&spec(2), "0").expect("create");
    a.learn(&transition(0, 4.0), &mut [0.0; 2]).expect("learn");
    let handle = std::thread::spawn(move || {
        let mut b = b;
        let mut values = [0.0; 2];
        b.action_values(&observation(), 0b11, &mut values)
            .expect("action_values");
        values
    });
    assert_eq!(handle.join().expect("thread"), [0.0, 1.0]);
    let mut values = [0.0; 2];
    a.action_values(&observation(), 0b11, &mut values)
        .expect("action_values");
    assert_eq!(values, [4.0, 5.0]);
}
