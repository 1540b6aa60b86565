//! A bundle finds its learner (issue 20): `engram train --learner ./path/libx.so` records the
//! file in the bundle; `engram eval` and `engram run --policy` look on the search path first,
//! then at the recorded file (used only if it holds the same name, version and ABI), say on
//! stderr which one they loaded, and otherwise name the learner, the directories searched, the
//! recorded file and why it was not used, and the `--plugin-path` to add. These tests run the
//! built binary on the loader's fixture plugins (`plugins/test-plugins`), copied into
//! temporary directories that are neither on the search path nor left behind.

mod common;
// The loader's fixture plugins, built as engram-plugin's own tests build them.
#[path = "../plugins/sdk/tests/common/mod.rs"]
mod sdk;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::stdout_and_stderr;
use tempfile::TempDir;

/// `engram` with no plugin directories from the caller's environment.
fn engram() -> Command {
    let mut c = common::engram();
    c.env_remove("ENGRAM_PLUGIN_PATH");
    c
}

/// The file name the constant fixture is trained from.
fn plugin_file() -> String {
    format!(
        "{}engram_test_constant{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    )
}

/// Two recorded exploration episodes: the cheapest session training accepts.
fn session(dir: &Path, tag: &str) -> PathBuf {
    let file = dir.join("exploration.mcap");
    let out = engram()
        .arg("run")
        .arg(common::config())
        .args(["--episodes", "2", "--json", "--record"])
        .arg(&file)
        .args(["--set", &format!("pipeline.name={}", common::unique(tag))])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stdout_and_stderr(&out));
    file
}

/// `engram train` of `learner` (a name or a path) into `dir/out`; returns the bundle.
fn train(session: &Path, learner: &Path, dir: &Path) -> PathBuf {
    let out = engram()
        .arg("train")
        .arg(session)
        .arg("--learner")
        .arg(learner)
        .args(["--iterations", "2000", "--augment", "0", "--json", "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stdout_and_stderr(&out));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    PathBuf::from(j["bundle"].as_str().unwrap())
}

fn eval(bundle: &Path, extra: &[&str]) -> Output {
    engram()
        .arg("eval")
        .arg("--policy")
        .arg(bundle)
        .args(["--episodes", "20", "--in-process"])
        .args(extra)
        .output()
        .unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Fails unless `out` failed with every one of `needles` in its stderr.
fn refused(what: &str, out: &Output, needles: &[&str]) {
    assert!(
        !out.status.success(),
        "{what}: succeeded: {}",
        stdout_and_stderr(out)
    );
    let err = stderr(out);
    for n in needles {
        assert!(err.contains(n), "{what}: `{n}` not in: {err}");
    }
}

#[test]
fn a_bundle_loads_its_recorded_learner_file_and_refuses_it_once_it_holds_another() {
    let tmp = TempDir::new().unwrap();
    let lib = tmp.path().join("lib");
    std::fs::create_dir(&lib).unwrap();
    let so = lib.join(plugin_file());
    std::fs::copy(sdk::fixture("constant"), &so).unwrap();
    let bundle = train(&session(tmp.path(), "bl-a"), &so, tmp.path());
    let so_text = so.display().to_string();

    // Recorded: the absolute file, with the name, version and ABI it already had.
    let manifest = engram_train::Bundle::load(&bundle).unwrap().manifest;
    assert_eq!(manifest.learner.name, "test-constant");
    assert_eq!(manifest.learner.version, "1.2.3");
    assert_eq!(
        manifest.learner.origin,
        Some(engram_train::LearnerOrigin::File(so.clone()))
    );

    // No flag: not on the search path, so the recorded file, and the line says so.
    let loaded =
        format!("engram: learner test-constant 1.2.3 from {so_text} (recorded in the bundle)");
    let out = eval(&bundle, &[]);
    assert!(out.status.success(), "{}", stdout_and_stderr(&out));
    assert!(
        stderr(&out).contains(&loaded),
        "{}",
        stdout_and_stderr(&out)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("/20 correct"), "{text}");
    assert!(
        !text.contains("engram: learner"),
        "the line is on stderr: {text}"
    );
    // --json: stdout stays one JSON document; the line goes to stderr.
    let out = eval(&bundle, &["--json"]);
    assert!(out.status.success(), "{}", stdout_and_stderr(&out));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", stdout_and_stderr(&out)));
    assert_eq!(j["episodes"], 20);
    assert!(
        stderr(&out).contains(&loaded),
        "{}",
        stdout_and_stderr(&out)
    );
    // Live: the policy node hosts the learner and says it, once.
    let out = engram()
        .arg("eval")
        .arg("--policy")
        .arg(&bundle)
        .args(["--episodes", "2", "--json"])
        .args([
            "--set",
            &format!("pipeline.name={}", common::unique("bl-live")),
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stdout_and_stderr(&out));
    serde_json::from_slice::<serde_json::Value>(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", stdout_and_stderr(&out)));
    assert_eq!(stderr(&out).matches(&loaded).count(), 1, "{}", stderr(&out));

    // Another learner in the recorded file: refused, naming both.
    std::fs::copy(sdk::fixture("panicky"), &so).unwrap();
    refused(
        "another learner",
        &eval(&bundle, &[]),
        &[
            "trained with learner `test-constant` 1.2.3 (ABI 1)",
            &format!("{so_text}, now holds learner `test-panicky` 0.0.1 (ABI 1)"),
            "refused",
        ],
    );
    // The same name in another version: refused, naming both versions.
    std::fs::copy(sdk::fixture("constant"), &so).unwrap();
    let mut newer = engram_train::Bundle::load(&bundle).unwrap();
    newer.manifest.learner.version = "9.9.9".into();
    let newer_path = tmp.path().join("newer.bundle");
    newer.save(&newer_path).unwrap();
    refused(
        "another version",
        &eval(&newer_path, &[]),
        &[
            "trained with learner `test-constant` 9.9.9 (ABI 1)",
            &format!("{so_text}, now holds learner `test-constant` 1.2.3 (ABI 1)"),
            "refused",
        ],
    );
    // A plugin file of another ABI there: not used, with the loader's reason.
    std::fs::copy(sdk::fixture("wrong-abi"), &so).unwrap();
    refused(
        "another ABI",
        &eval(&bundle, &[]),
        &[&format!("{so_text}, cannot be used"), "ABI version"],
    );

    // Gone: the error names the learner, the dirs searched, the file and the flag to add.
    std::fs::remove_file(&so).unwrap();
    let out = eval(&bundle, &[]);
    let exe_dir = Path::new(env!("CARGO_BIN_EXE_engram")).parent().unwrap();
    refused(
        "missing",
        &out,
        &[
            "`test-constant` 1.2.3",
            &format!(
                "the plugin search path (the built-ins, then {})",
                exe_dir.display()
            ),
            "has no learner `test-constant`",
            &format!("{so_text}, is missing"),
            "--plugin-path DIR",
        ],
    );
    // ... and `run --policy` gives the same reason.
    let out = engram()
        .arg("run")
        .arg(common::config())
        .arg("--policy")
        .arg(&bundle)
        .args(["--episodes", "1"])
        .args([
            "--set",
            &format!("pipeline.name={}", common::unique("bl-run")),
        ])
        .output()
        .unwrap();
    refused(
        "run",
        &out,
        &[&format!("{so_text}, is missing"), "--plugin-path DIR"],
    );

    // The fix the error names: a directory holding the learner, on the search path.
    let elsewhere = tmp.path().join("elsewhere");
    std::fs::create_dir(&elsewhere).unwrap();
    let moved = elsewhere.join(plugin_file());
    std::fs::copy(sdk::fixture("constant"), &moved).unwrap();
    let out = eval(&bundle, &["--plugin-path", elsewhere.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stdout_and_stderr(&out));
    let line = format!(
        "engram: learner test-constant 1.2.3 from {} (on the plugin search path)",
        moved.display()
    );
    assert!(stderr(&out).contains(&line), "{}", stdout_and_stderr(&out));
}

#[test]
fn the_search_path_comes_before_the_recorded_file_and_a_built_in_says_so() {
    let tmp = TempDir::new().unwrap();
    let session = session(tmp.path(), "bl-b");
    // Trained from a file in one directory, found by name in another: the search path wins,
    // and the recorded file (here: another learner) is never opened.
    let lib = tmp.path().join("lib");
    let path_dir = tmp.path().join("on-path");
    std::fs::create_dir(&lib).unwrap();
    std::fs::create_dir(&path_dir).unwrap();
    let so = lib.join(plugin_file());
    std::fs::copy(sdk::fixture("constant"), &so).unwrap();
    let bundle = train(&session, &so, tmp.path());
    std::fs::copy(sdk::fixture("constant"), path_dir.join(plugin_file())).unwrap();
    std::fs::copy(sdk::fixture("panicky"), &so).unwrap();
    let out = eval(&bundle, &["--plugin-path", path_dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stdout_and_stderr(&out));
    assert!(
        stderr(&out).contains(&format!(
            "from {} (on the plugin search path)",
            path_dir.join(plugin_file()).display()
        )),
        "{}",
        stdout_and_stderr(&out)
    );

    // A built-in: recorded as such, found by name, said so.
    let builtin_dir = tmp.path().join("builtin");
    std::fs::create_dir(&builtin_dir).unwrap();
    let bundle = train(&session, Path::new("memoryless"), &builtin_dir);
    let manifest = engram_train::Bundle::load(&bundle).unwrap().manifest;
    assert_eq!(
        manifest.learner.origin,
        Some(engram_train::LearnerOrigin::BuiltIn)
    );
    let out = eval(&bundle, &[]);
    assert!(out.status.success(), "{}", stdout_and_stderr(&out));
    let line = format!(
        "engram: learner memoryless {} (built-in)",
        manifest.learner.version
    );
    assert!(stderr(&out).contains(&line), "{}", stdout_and_stderr(&out));
}
