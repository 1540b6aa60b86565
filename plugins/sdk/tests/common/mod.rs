//! Shared by the integration tests: where the target directory is, building fixture crates
//! with a watchdog, and a scratch directory.
#![allow(dead_code)] // each test binary uses a different part

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The directory cargo put this test binary's profile in (`target/debug`): the test binary is
/// `target/debug/deps/<name>-<hash>`.
pub fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    let deps = exe.parent().expect("test binary has a directory");
    deps.parent().expect("deps has a parent").to_owned()
}

/// The target directory (`target`).
pub fn target_dir() -> PathBuf {
    profile_dir()
        .parent()
        .expect("profile dir has a parent")
        .to_owned()
}

/// Cargo's profile arguments matching this test binary's profile.
fn profile_args() -> Vec<String> {
    match profile_dir().file_name().and_then(|n| n.to_str()) {
        Some("debug") | None => vec![],
        Some("release") => vec!["--release".into()],
        Some(other) => vec!["--profile".into(), other.into()],
    }
}

/// A scratch directory under the target directory, emptied first, private to this process.
///
/// Those of earlier, finished test processes are removed (they hold megabytes of library
/// copies); on systems without `/proc` they stay until `cargo clean`.
pub fn scratch(name: &str) -> PathBuf {
    let root = target_dir().join("engram-plugin-tests");
    if let Ok(entries) = std::fs::read_dir(&root) {
        for entry in entries.flatten() {
            let file = entry.file_name();
            let Some(pid) = file
                .to_str()
                .and_then(|f| f.strip_prefix(name))
                .and_then(|f| f.strip_prefix('-'))
                .and_then(|pid| pid.parse::<u32>().ok())
            else {
                continue;
            };
            let finished =
                Path::new("/proc").is_dir() && !Path::new("/proc").join(pid.to_string()).exists();
            if finished {
                let _ = std::fs::remove_dir_all(entry.path());
            }
        }
    }
    let dir = root.join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// Runs `command` to completion, killing it after `limit` (a watchdog: a stuck build must
/// fail the test, not hang CI).
pub fn run_with_watchdog(mut command: Command, limit: Duration) {
    let description = format!("{command:?}");
    let mut child = command
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {description}: {e}"));
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait for child") {
            assert!(status.success(), "{description} failed: {status}");
            return;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{description} did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The cargo that runs these tests.
pub fn cargo() -> Command {
    Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
}

/// Builds the loader fixture crates (`plugins/test-plugins/*`, a workspace of their own, outside
/// engram's) into `<target>/test-plugins/<profile>`, once per test binary, and returns that
/// directory. The first build compiles the SDK for them (a few seconds); later ones are no-ops
/// (and keep the fixtures fresh after edits).
pub fn fixtures() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        // Found from this file, so the root tests can include it too (`#[path]`).
        let manifest = Path::new(env!("CARGO_MANIFEST_DIR"))
            .ancestors()
            .map(|d| d.join("plugins/test-plugins/Cargo.toml"))
            .find(|m| m.is_file())
            .expect("plugins/test-plugins/Cargo.toml above the crate");
        let target = target_dir().join("test-plugins");
        let mut command = cargo();
        command
            .args(["build", "--quiet", "--workspace", "--manifest-path"])
            .arg(&manifest)
            .args(profile_args())
            .arg("--target-dir")
            .arg(&target);
        run_with_watchdog(command, Duration::from_secs(900));
        target.join(profile_dir().file_name().expect("a profile directory"))
    })
}

/// The shared library of fixture crate `test-plugin-<name>`.
pub fn fixture(name: &str) -> PathBuf {
    let file = format!(
        "{}test_plugin_{}{}",
        std::env::consts::DLL_PREFIX,
        name.replace('-', "_"),
        std::env::consts::DLL_SUFFIX
    );
    let path = fixtures().join(file);
    assert!(path.is_file(), "fixture {} was not built", path.display());
    path
}
