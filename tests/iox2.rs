//! iceoryx2's own CLI (`iox2`, crate `iceoryx2-cli` 0.10) sees a running pipeline with the
//! config `engram iox2-config` prints — and without it sees none of engram's services.
//!
//! Needs the `iox2` binaries: `$ENGRAM_IOX2` (the path of `iox2`), else
//! `target/tools/bin/iox2` (`.ci/run` installs them there: `cargo install iceoryx2-cli
//! --version =0.10.0 --locked --root target/tools`), else `iox2` on `PATH`; skipped when none.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use common::*;

/// The `iox2` binary, if there is one.
fn iox2() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("ENGRAM_IOX2") {
        return Some(PathBuf::from(p));
    }
    let local = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/tools/bin/iox2");
    if local.is_file() {
        return Some(local);
    }
    std::env::var_os("PATH").and_then(|path| {
        std::env::split_paths(&path)
            .map(|d| d.join("iox2"))
            .find(|p| p.is_file())
    })
}

/// `iox2 ARGS` run in `dir` (where it looks for `config/iceoryx2.toml`), its directory first on
/// `PATH` (`iox2` runs `iox2-service` and `iox2-node` from there).
fn run_iox2(iox2: &Path, dir: &Path, args: &[&str]) -> Output {
    let bin = iox2.parent().unwrap();
    let path = std::env::join_paths(std::iter::once(bin.to_path_buf()).chain(
        std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default()),
    ))
    .unwrap();
    let out = Command::new(iox2)
        .args(args)
        .current_dir(dir)
        .env("PATH", path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "iox2 {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn iceoryx2s_own_cli_lists_and_measures_a_running_pipeline_with_the_generated_config() {
    let Some(iox2) = iox2() else {
        common::skip(
            "tests/iox2.rs: iceoryx2's own CLI lists and measures a running pipeline",
            "no iox2 binary in ENGRAM_IOX2, target/tools/bin or PATH",
            "cargo install iceoryx2-cli --version =0.10.0 --locked --root target/tools",
        );
        return;
    };
    let name = unique("iox2");
    let mut run = endless_run(&name, &[]);
    wait_up(&name, &["sim", "aravq", "executor"]);

    let with = scratch(&format!("iox2-with-{}", std::process::id()));
    let without = scratch(&format!("iox2-without-{}", std::process::id()));
    let config = engram()
        .args(["iox2-config", "--pipeline", &name])
        .output()
        .unwrap();
    assert!(config.status.success());
    std::fs::create_dir_all(with.join("config")).unwrap();
    std::fs::write(with.join("config/iceoryx2.toml"), &config.stdout).unwrap();

    let services = |dir: &Path| {
        let out = run_iox2(&iox2, dir, &["service", "list", "--format", "JSON"]);
        String::from_utf8(out.stdout).unwrap()
    };
    // Every topic of the pipeline, as both of its services. Wait until the policy, the last
    // node to open its topics, has made them all.
    let mut listed = String::new();
    wait_for(Duration::from_secs(30), "iox2 lists every topic", || {
        listed = services(&with);
        engram_bus::topics::ALL
            .iter()
            .all(|t| listed.matches(&format!("\"engram/{name}/{t}\"")).count() == 2)
    });
    assert!(
        listed.contains("PublishSubscribe") && listed.contains("Event"),
        "{listed}"
    );
    // With iceoryx2's defaults it sees none of them.
    let default = services(&without);
    assert!(!default.contains(&format!("engram/{name}/")), "{default}");

    // The sensor rate: the run samples at 50 Hz.
    let topic = format!("engram/{name}/sensors");
    let hz = run_iox2(&iox2, &with, &["service", "hz", &topic, "--timeout", "2"]);
    let text = String::from_utf8(hz.stdout).unwrap();
    let rate: f64 = text
        .rsplit("rate_hz:")
        .next()
        .and_then(|r| r.split(',').next())
        .and_then(|r| r.trim().parse().ok())
        .unwrap_or_else(|| panic!("no rate in {text}"));
    assert!((25.0..75.0).contains(&rate), "sensors at {rate} Hz: {text}");

    // Raw samples: the 64-byte `Odometry` behind engram's 8-byte per-publisher counter.
    let odometry = format!("engram/{name}/odometry");
    let sub = run_iox2(
        &iox2,
        &with,
        &[
            "service",
            "subscribe",
            &odometry,
            "--max-messages",
            "2",
            "--timeout",
            "10000",
        ],
    );
    let text = String::from_utf8(sub.stdout).unwrap();
    assert_eq!(text.matches("payload_len: 64").count(), 2, "{text}");
    assert_eq!(text.matches("user_header_len: 8").count(), 2, "{text}");

    // The nodes of the pipeline, by name.
    let nodes = run_iox2(&iox2, &with, &["node", "list"]);
    let nodes = String::from_utf8(nodes.stdout).unwrap();
    for node in ["sim", "aravq", "executor"] {
        assert!(nodes.contains(&format!("Some(\"{node}\")")), "{nodes}");
    }

    signal(run.id() as i32, libc::SIGINT);
    wait_exit(&mut run, Duration::from_secs(30));
    assert_eq!(leftovers(&name), Vec::<PathBuf>::new());
}
