//! `engram export --policy BUNDLE --c DIR` (issue 25), end to end through the binary: a trained
//! rl-lstm bundle becomes three C99 files that the host's `cc` builds warning-free; a bundle of
//! a learner with no exporter (memoryless) is refused with its name and nothing is written.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::stdout_and_stderr;

fn engram() -> Command {
    let mut c = common::engram();
    c.env_remove("ENGRAM_PLUGIN_PATH");
    c
}

/// Two recorded exploration episodes, then `engram train --learner NAME`: the bundle.
fn bundle(dir: &Path, learner: &str) -> PathBuf {
    let session = dir.join("exploration.mcap");
    if !session.exists() {
        let out = engram()
            .arg("run")
            .arg(common::config())
            .args(["--episodes", "2", "--json", "--record"])
            .arg(&session)
            .args([
                "--set",
                &format!("pipeline.name={}", common::unique("cexport")),
            ])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stdout_and_stderr(&out));
    }
    let out = engram()
        .arg("train")
        .arg(&session)
        .args(["--learner", learner])
        .args(["--iterations", "2000", "--augment", "0", "--json", "--out"])
        .arg(dir.join(learner))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stdout_and_stderr(&out));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    PathBuf::from(j["bundle"].as_str().unwrap())
}

#[test]
fn export_writes_c_that_builds_and_refuses_a_learner_without_an_exporter() {
    let dir = tempfile::tempdir().unwrap();
    let rl = bundle(dir.path(), "rl-lstm");
    let c_dir = dir.path().join("c");
    let out = engram()
        .args(["export", "--json", "--policy"])
        .arg(&rl)
        .arg("--c")
        .arg(&c_dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stdout_and_stderr(&out));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["files"].as_array().unwrap().len(), 3, "{j}");
    assert!(j["libm"].to_string().contains("sqrtf"), "{j}");
    let header = std::fs::read_to_string(c_dir.join("engram_policy.h")).unwrap();
    assert!(
        header.contains("void engram_policy_step(const float *sensors, engram_policy_motor *out);")
    );
    assert!(header.contains("#define ENGRAM_N_SENSORS 5"));
    if Command::new("cc").arg("--version").output().is_ok() {
        let o = Command::new("cc")
            .args([
                "-std=c99",
                "-O2",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-pedantic",
                "-c",
            ])
            .arg(c_dir.join("engram_policy.c"))
            .arg("-o")
            .arg(dir.path().join("engram_policy.o"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    } else {
        common::skip(
            "the exported C builds with the host's cc",
            "no `cc` on PATH",
            "install gcc",
        );
    }

    let m = bundle(dir.path(), "memoryless");
    let refused = dir.path().join("refused");
    let out = engram()
        .args(["export", "--policy"])
        .arg(&m)
        .arg("--c")
        .arg(&refused)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("memoryless") && err.contains("cannot be exported to C"),
        "{err}"
    );
    assert!(!refused.exists(), "nothing written");
}
