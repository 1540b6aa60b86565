//! A pipeline's name and files belong to one live pipeline of one user: a second launcher (or
//! `clean`) of a live name is refused, a dead one's files are cleaned, a launcher's death stops
//! its children, no file is writable by others, tools leave nothing, and a second user can run
//! engram after root did.

mod common;

use std::os::unix::fs::MetadataExt;
use std::process::Stdio;
use std::time::{Duration, Instant};

use common::*;

#[test]
fn a_second_run_or_clean_of_a_live_pipeline_is_refused_naming_its_pid() {
    let name = unique("live");
    let mut first = endless_run(&name, &[]);
    wait_up(&name, &["sim", "executor"]);
    let before = leftovers(&name).len();

    let second = engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}"), "--episodes", "2"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success());
    assert!(
        err.contains(&format!("pipeline `{name}` is live: pid {}", first.id())),
        "{err}"
    );
    let clean = engram()
        .args(["clean", "--pipeline", &name])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&clean.stderr);
    assert!(!clean.status.success());
    assert!(err.contains(&format!("pid {}", first.id())), "{err}");
    // The first pipeline is untouched: still running, its files all there.
    assert!(first.try_wait().unwrap().is_none());
    assert!(leftovers(&name).len() >= before);
    signal(first.id() as i32, libc::SIGINT);
    wait_exit(&mut first, Duration::from_secs(20));
    assert!(leftovers(&name).is_empty());
}

#[test]
fn two_runs_of_one_name_started_together_never_mix() {
    let name = unique("together");
    let runs: Vec<_> = (0..2)
        .map(|_| {
            engram()
                .arg("run")
                .arg(config())
                .args(["--set", &format!("pipeline.name={name}"), "--episodes", "3"])
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    let mut ok = 0;
    for mut r in runs {
        let status = wait_exit(&mut r, Duration::from_secs(60));
        let (_, err) = output_of(&mut r);
        if status.success() {
            ok += 1;
        } else {
            assert!(err.contains("is live: pid"), "{err}");
        }
    }
    assert!(ok >= 1, "one of them ran");
    assert!(leftovers(&name).is_empty());
}

#[test]
fn stale_files_of_a_dead_pipeline_are_cleaned_by_the_next_run() {
    let name = unique("stale");
    let mut first = endless_run(&name, &[]);
    wait_up(&name, &["sim", "aravq", "executor", "explore"]);
    // Everyone dies at once and nobody cleans: the launcher is stopped first, then all killed.
    let launcher = first.id() as i32;
    signal(launcher, libc::SIGSTOP);
    for pid in pids_of(&name, None) {
        signal(pid, libc::SIGKILL);
    }
    signal(launcher, libc::SIGKILL);
    wait_exit(&mut first, Duration::from_secs(10));
    wait_for(Duration::from_secs(5), "the children are gone", || {
        pids_of(&name, None).is_empty()
    });
    assert!(!leftovers(&name).is_empty(), "a dead pipeline left files");

    let out = engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}"), "--episodes", "2"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(leftovers(&name).is_empty(), "{:?}", leftovers(&name));
    // Nor is its scratch folder left.
    let dir = engram_bus::runtime::runtime_dir();
    let runs: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(&format!("run-{name}-"))
        })
        .collect();
    assert!(runs.is_empty(), "{runs:?}");
}

#[test]
fn killing_the_launcher_stops_every_child_within_a_second_and_leaves_nothing() {
    let name = unique("orphans");
    let dir = scratch(&name);
    let file = dir.join("session.mcap");
    let mut launcher = endless_run(&name, &["--record", file.to_str().unwrap()]);
    let kinds = ["sim", "aravq", "executor", "explore", "recorder"];
    wait_up(&name, &kinds);
    // Frames flow: the recorder closed a chunk (it flushes every 500 ms).
    // Two chunks: under load the first can close before the first `sensors` frame is in.
    wait_for_a_chunk(&file);
    wait_for_a_chunk(&file);
    let children = pids_of(&name, None);
    assert_eq!(children.len(), kinds.len(), "{children:?}");
    let run_dir = engram_bus::runtime::runtime_dir().join(format!("run-{name}-{}", launcher.id()));
    assert!(run_dir.is_dir());

    signal(launcher.id() as i32, libc::SIGKILL);
    wait_exit(&mut launcher, Duration::from_secs(5));
    let killed = Instant::now();
    wait_for(Duration::from_secs(1), "every child stops", || {
        children.iter().all(|&pid| {
            // Gone, or a zombie of the dead launcher that init reaps.
            std::fs::read_to_string(format!("/proc/{pid}/stat"))
                .map(|s| s.contains(") Z "))
                .unwrap_or(true)
        })
    });
    println!("children gone {:?} after the launcher", killed.elapsed());
    assert!(leftovers(&name).is_empty(), "{:?}", leftovers(&name));
    assert!(
        !run_dir.exists(),
        "the launcher's scratch folder is removed"
    );
    // The recording is readable: the recorder finished it on SIGTERM.
    let inspection = inspect(&file);
    assert!(recorded(&inspection, "sensors") > 0, "{inspection}");
    assert_eq!(inspection["status"], "complete", "{inspection}");
}

#[test]
fn no_file_of_a_running_pipeline_is_writable_by_other_users() {
    let name = unique("perms");
    let mut run = endless_run(&name, &[]);
    wait_up(&name, &["sim", "aravq", "executor", "explore"]);
    let files = leftovers(&name);
    assert!(
        files
            .iter()
            .any(|f| f.to_string_lossy().ends_with(".global_mgmt")),
        "{files:?}"
    );
    for f in &files {
        let md = std::fs::symlink_metadata(f).unwrap();
        assert_eq!(md.uid(), engram_bus::runtime::uid(), "{}", f.display());
        assert_eq!(
            md.mode() & 0o022,
            0,
            "{} is writable by group or others: {:o}",
            f.display(),
            md.mode()
        );
    }
    let root = std::fs::metadata(engram_bus::runtime::runtime_dir()).unwrap();
    assert_eq!(root.mode() & 0o077, 0, "the runtime directory is private");
    signal(run.id() as i32, libc::SIGINT);
    wait_exit(&mut run, Duration::from_secs(20));
}

#[test]
fn standalone_echo_record_and_replay_leave_nothing_behind() {
    let name = unique("tools");
    let dir = scratch(&name);
    // A session to replay.
    let session = dir.join("s.mcap");
    let out = engram()
        .arg("run")
        .arg(config())
        .args([
            "--set",
            &format!("pipeline.name={name}-src"),
            "--episodes",
            "2",
        ])
        .args(["--record", session.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success());

    // Alone on their pipeline, stopped by Ctrl-C.
    for args in [
        vec!["echo", "sensors", "--pipeline", &name],
        vec!["record", "r.mcap", "--pipeline", &name],
    ] {
        let mut tool = engram()
            .args(&args)
            .current_dir(&dir)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        wait_for(Duration::from_secs(10), "the tool joins the bus", || {
            !leftovers(&name).is_empty()
        });
        std::thread::sleep(Duration::from_millis(200));
        signal(tool.id() as i32, libc::SIGINT);
        wait_exit(&mut tool, Duration::from_secs(10));
        assert!(
            leftovers(&name).is_empty(),
            "{args:?}: {:?}",
            leftovers(&name)
        );
    }
    let out = engram()
        .args([
            "replay",
            session.to_str().unwrap(),
            "--max",
            "--pipeline",
            &name,
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(
        leftovers(&name).is_empty(),
        "replay: {:?}",
        leftovers(&name)
    );

    // Attached to a running pipeline, then the pipeline stops first: the tool, last to leave,
    // cleans up.
    let mut run = endless_run(&name, &[]);
    wait_up(&name, &["sim"]);
    let mut echo = engram()
        .args(["echo", "episode", "--pipeline", &name])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    signal(run.id() as i32, libc::SIGINT);
    wait_exit(&mut run, Duration::from_secs(20));
    assert!(!leftovers(&name).is_empty(), "echo still uses the bus");
    signal(echo.id() as i32, libc::SIGINT);
    wait_exit(&mut echo, Duration::from_secs(10));
    assert!(leftovers(&name).is_empty(), "{:?}", leftovers(&name));
}

/// The unprivileged user the multi-user test runs as (created with `useradd` when missing).
const SECOND_USER: &str = "engram-ci";

#[test]
fn a_second_user_runs_engram_after_root_did() {
    if engram_bus::runtime::uid() != 0 {
        common::skip(
            "tests/ownership.rs: a second user runs engram after root did",
            "not root: the test runs a second user",
            "run the tests as root, as CI does",
        );
        return;
    }
    let exists = std::process::Command::new("id")
        .arg(SECOND_USER)
        .output()
        .is_ok_and(|o| o.status.success());
    if !exists {
        let made = std::process::Command::new("useradd")
            .args([
                "--system",
                "--no-create-home",
                "--shell",
                "/usr/sbin/nologin",
            ])
            .arg(SECOND_USER)
            .status();
        if !made.is_ok_and(|s| s.success()) {
            common::skip(
                "tests/ownership.rs: a second user runs engram after root did",
                &format!("useradd could not create the user {SECOND_USER}"),
                &format!("create it: useradd --system --no-create-home {SECOND_USER}"),
            );
            return;
        }
    }
    // Root runs first (and leaves its runtime directory behind, as any user does).
    let name = unique("users");
    let out = engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}"), "--episodes", "2"])
        .output()
        .unwrap();
    assert!(out.status.success());
    // The second user: same pipeline name, same binary and config.
    let dir = scratch(&name);
    let file = dir.join("user.mcap");
    let out = std::process::Command::new("setpriv")
        .args([
            &format!("--reuid={SECOND_USER}"),
            &format!("--regid={SECOND_USER}"),
            "--clear-groups",
        ])
        .arg(env!("CARGO_BIN_EXE_engram"))
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}"), "--episodes", "2"])
        .args(["--record", file.to_str().unwrap(), "--json"])
        .env_remove(engram_bus::runtime::RUNTIME_DIR_ENV)
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{SECOND_USER} cannot run engram after root: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(s["episodes"].as_array().unwrap().len(), 2);
    assert_ne!(
        std::fs::metadata(&file).unwrap().uid(),
        0,
        "the recording was written by {SECOND_USER}"
    );
}
