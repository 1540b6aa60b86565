//! The C header `include/engram_plugin.h` matches the Rust ABI: a plugin written in C against
//! it compiles warning-free, loads through the Rust host and works, and every size, offset and
//! constant it sees equals the Rust side's.

mod common;
#[path = "../../../tests/common/skip.rs"]
mod skip;

use std::mem::{offset_of, size_of};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use engram_plugin::abi::*;
use engram_plugin::{LearnerPlugin, LearnerSpec, Observation, PluginError, Transition};

fn c_compiler() -> String {
    std::env::var("CC").unwrap_or_else(|_| "cc".into())
}

/// Compiles `tests/c/c_plugin.c` into a shared library, once per test binary.
fn c_plugin() -> &'static Path {
    static PATH: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PATH.get_or_init(|| {
        let sdk = Path::new(env!("CARGO_MANIFEST_DIR"));
        let out = common::scratch("c-plugin").join(format!(
            "{}c_halfway{}",
            std::env::consts::DLL_PREFIX,
            std::env::consts::DLL_SUFFIX
        ));
        let mut command = Command::new(c_compiler());
        command
            .args([
                "-std=c11",
                "-Wall",
                "-Wextra",
                "-Wpedantic",
                "-Werror",
                "-shared",
                "-fPIC",
            ])
            .arg("-I")
            .arg(sdk.join("include"))
            .arg("-o")
            .arg(&out)
            .arg(sdk.join("tests/c/c_plugin.c"));
        common::run_with_watchdog(command, Duration::from_secs(120));
        out
    })
}

#[test]
fn the_header_layout_matches_the_rust_abi() {
    type Layout = unsafe extern "C" fn(*mut usize, usize) -> usize;
    // SAFETY: the library is our own test plugin; it is leaked like every plugin.
    let library = Box::leak(Box::new(
        unsafe { libloading::Library::new(c_plugin()) }.unwrap(),
    ));
    // SAFETY: the signature is the one c_plugin.c defines.
    let layout = unsafe { library.get::<Layout>(b"engram_test_layout") }.unwrap();
    let mut c = [0usize; 64];
    // SAFETY: the buffer holds `c.len()` values.
    let n = unsafe { layout(c.as_mut_ptr(), c.len()) };
    let rust = [
        size_of::<EngramLearnerSpec>(),
        offset_of!(EngramLearnerSpec, n_actions),
        offset_of!(EngramLearnerSpec, n_categories),
        offset_of!(EngramLearnerSpec, vector_len),
        offset_of!(EngramLearnerSpec, reserved),
        offset_of!(EngramLearnerSpec, seed),
        size_of::<EngramObservation>(),
        offset_of!(EngramObservation, category),
        offset_of!(EngramObservation, vector_len),
        offset_of!(EngramObservation, vector),
        size_of::<EngramTransition>(),
        offset_of!(EngramTransition, observation),
        offset_of!(EngramTransition, feasible),
        offset_of!(EngramTransition, action),
        offset_of!(EngramTransition, reward),
        offset_of!(EngramTransition, terminal),
        size_of::<EngramBuffer>(),
        offset_of!(EngramBuffer, data),
        offset_of!(EngramBuffer, len),
        size_of::<EngramPluginVTable>(),
        offset_of!(EngramPluginVTable, struct_size),
        offset_of!(EngramPluginVTable, abi_version),
        offset_of!(EngramPluginVTable, max_actions),
        offset_of!(EngramPluginVTable, name),
        offset_of!(EngramPluginVTable, version),
        offset_of!(EngramPluginVTable, description),
        offset_of!(EngramPluginVTable, create),
        offset_of!(EngramPluginVTable, destroy),
        offset_of!(EngramPluginVTable, begin_episode),
        offset_of!(EngramPluginVTable, action_values),
        offset_of!(EngramPluginVTable, learn),
        offset_of!(EngramPluginVTable, save),
        offset_of!(EngramPluginVTable, load),
        offset_of!(EngramPluginVTable, free_error),
        offset_of!(EngramPluginVTable, free_buffer),
        offset_of!(EngramPluginVTable, export_c),
        size_of::<EngramCExport>(),
        offset_of!(EngramCExport, source),
        offset_of!(EngramCExport, notes),
        ABI_VERSION as usize,
        MAX_ACTIONS as usize,
        ENGRAM_OK as usize,
        ENGRAM_ERR_LEARNER as usize,
        ENGRAM_ERR_PANIC as usize,
        ENGRAM_ERR_INVALID_ARGUMENT as usize,
        ENGRAM_ERR_POISONED as usize,
        ENGRAM_ERR_UNSUPPORTED as usize,
    ];
    assert_eq!(&c[..n], &rust[..], "C header (left) vs Rust ABI (right)");
}

#[test]
fn a_plugin_written_in_c_loads_and_learns_through_the_rust_host() {
    let plugin = LearnerPlugin::load(c_plugin()).expect("load the C plugin");
    let info = plugin.info();
    assert_eq!(info.name, "c-halfway");
    assert_eq!(info.version, "0.1.0");
    assert_eq!(info.max_actions, 32);

    let spec = LearnerSpec {
        n_actions: 2,
        n_categories: 3,
        vector_len: 1,
        seed: 0,
    };
    let mut learner = plugin.create(&spec, "").expect("create");
    learner.begin_episode().expect("begin_episode");
    // A C plugin of the first vtable layout has no exporter: the host says so, no error.
    assert_eq!(learner.export_c().expect("export_c"), None);
    let vector = [1.0];
    let observation = Observation {
        category: 0,
        vector: &vector,
    };
    let step = Transition {
        observation,
        feasible: 0b11,
        action: 1,
        reward: 8.0,
        terminal: true,
    };
    let mut values = [0.0; 2];
    assert_eq!(learner.learn(&step, &mut values).expect("learn"), 8.0);
    assert_eq!(learner.learn(&step, &mut values).expect("learn"), 4.0);
    assert_eq!(values, [0.0, 4.0]);
    learner
        .action_values(&observation, 0b11, &mut values)
        .expect("action_values");
    assert_eq!(values, [0.0, 6.0]);

    let checkpoint = learner.save().expect("save");
    assert_eq!(checkpoint.len(), 8);
    let mut restored = plugin.create(&spec, "halve=0").expect("create");
    restored.load(&checkpoint).expect("load");
    restored
        .action_values(&observation, 0b11, &mut values)
        .expect("action_values");
    assert_eq!(values, [0.0, 6.0]);
    let error = restored.load(&checkpoint[..3]).unwrap_err();
    assert_eq!(
        error.to_string(),
        "learner c-halfway failed in load (code 1): checkpoint has the wrong length"
    );

    let error = plugin.create(&spec, "verbose").unwrap_err();
    assert!(
        matches!(
            &error,
            PluginError::Call {
                code: ENGRAM_ERR_LEARNER,
                op: "create",
                ..
            }
        ),
        "{error:?}"
    );
    assert!(error
        .to_string()
        .ends_with("takes no configuration except halve=0"));
}

#[test]
fn the_header_compiles_as_cpp() {
    let Some(cxx) = ["c++", "g++", "clang++"]
        .into_iter()
        .find(|c| Command::new(c).arg("--version").output().is_ok())
    else {
        skip::skip(
            "the C++ check of the plugin header",
            "no C++ compiler (c++, g++, clang++)",
            "apt-get install g++",
        );
        return;
    };
    let sdk = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = common::scratch("cpp-header");
    let source = dir.join("header.cpp");
    std::fs::write(
        &source,
        "#include \"engram_plugin.h\"\nstatic_assert(sizeof(EngramLearnerSpec) == 24, \"spec\");\n",
    )
    .unwrap();
    let mut command = Command::new(cxx);
    command
        .args([
            "-std=c++11",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-fsyntax-only",
            "-I",
        ])
        .arg(sdk.join("include"))
        .arg(&source);
    common::run_with_watchdog(command, Duration::from_secs(120));
}
