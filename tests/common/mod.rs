//! Shared by the workspace tests that run the built `engram` binary.
#![allow(dead_code)] // each test binary uses a different part

mod skip;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub fn engram() -> Command {
    Command::new(env!("CARGO_BIN_EXE_engram"))
}

pub fn config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/sim-tmaze.toml")
}

/// A pipeline name unique to this test process.
pub fn unique(tag: &str) -> String {
    format!("t{}-{tag}", std::process::id())
}

/// Shared memory and iceoryx2 records of this user's pipeline that exist now.
pub fn leftovers(pipeline: &str) -> Vec<PathBuf> {
    engram_bus::runtime::pipeline_files(pipeline)
}

/// A scratch directory (`$TMPDIR/engram-test-<name>-XXXXXX`), removed with everything in it
/// when dropped, also when the test fails: keep it alive for the whole test (`let dir = …`).
/// Derefs to its path.
pub struct Scratch(tempfile::TempDir);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.path()
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        self.0.path()
    }
}

impl AsRef<std::ffi::OsStr> for Scratch {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.path().as_os_str()
    }
}

/// A fresh scratch directory for test `name`, readable and writable by everyone (a second
/// user's test writes there too).
pub fn scratch(name: &str) -> Scratch {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::Builder::new()
        .prefix(&format!("engram-test-{name}-"))
        .tempdir()
        .unwrap();
    std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o777)).unwrap();
    Scratch(dir)
}

/// A scratch directory like [`scratch`]'s that lasts until the test process exits, for a
/// fixture that several tests share (a `static`, which is never dropped): removed then, by an
/// `atexit` handler (libtest ends by `exit`, after a failed test too).
pub fn process_scratch(name: &str) -> PathBuf {
    static DIRS: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());
    static REGISTER: std::sync::Once = std::sync::Once::new();
    extern "C" fn remove_dirs() {
        for d in DIRS.lock().unwrap_or_else(|e| e.into_inner()).iter() {
            let _ = std::fs::remove_dir_all(d);
        }
    }
    // SAFETY: atexit(3) with a function that takes and returns nothing, as it requires.
    REGISTER.call_once(|| assert_eq!(unsafe { libc::atexit(remove_dirs) }, 0));
    let dir = scratch(name).0.keep();
    DIRS.lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(dir.clone());
    dir
}

#[allow(unused_imports)] // each test binary uses a different part
pub use skip::{skip, skipped_checks_file, REQUIRE_ALL};

/// The command lines of every process, by pid.
fn processes() -> Vec<(i32, Vec<String>)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmd
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        out.push((pid, args));
    }
    out
}

/// A finished command's stdout, then its stderr, for assertion messages.
pub fn stdout_and_stderr(o: &std::process::Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Pids of the processes one of whose arguments contains `needle`.
pub fn pids_with_arg(needle: &str) -> Vec<i32> {
    processes()
        .into_iter()
        .filter(|(_, args)| args.iter().any(|a| a.contains(needle)))
        .map(|(pid, _)| pid)
        .collect()
}

/// Pids of the nodes `kind` (`None`: every kind) that a launcher of `pipeline` started.
pub fn pids_of(pipeline: &str, kind: Option<&str>) -> Vec<i32> {
    let marker = format!("/run-{pipeline}-");
    processes()
        .into_iter()
        .filter(|(_, args)| {
            args.get(1).is_some_and(|a| a == "node")
                && kind.is_none_or(|k| args.get(2).is_some_and(|a| a == k))
                && args.iter().any(|a| a.contains(&marker))
        })
        .map(|(pid, _)| pid)
        .collect()
}

pub fn signal(pid: i32, sig: i32) {
    // SAFETY: kill(2) on a pid this test started; no memory is touched.
    assert_eq!(unsafe { libc::kill(pid, sig) }, 0, "kill({pid}, {sig})");
}

/// Waits until `ready()` holds, failing the test after `limit`.
pub fn wait_for(limit: Duration, what: &str, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < limit, "{what}: not within {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits for `child` to exit, failing the test after `limit`.
pub fn wait_exit(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("process {} did not exit within {limit:?}", child.id());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `engram run` of the shipped config as pipeline `name`, realtime at 50 Hz without end, output
/// to pipes: a pipeline that is surely running while a test looks at it.
pub fn endless_run(name: &str, extra: &[&str]) -> Child {
    engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}")])
        .args([
            "--set",
            "pipeline.clock=realtime",
            "--set",
            "sim.rate_hz=50",
        ])
        .args(["--set", "sim.physics_hz=500", "--episodes", "0"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until pipeline `name` runs `kinds` and has its shared memory.
pub fn wait_up(name: &str, kinds: &[&str]) {
    wait_for(Duration::from_secs(30), "the pipeline comes up", || {
        kinds.iter().all(|k| !pids_of(name, Some(k)).is_empty()) && !leftovers(name).is_empty()
    });
}

/// What a finished child wrote: (stdout, stderr).
pub fn output_of(child: &mut Child) -> (String, String) {
    let mut out = String::new();
    let mut err = String::new();
    if let Some(o) = child.stdout.as_mut() {
        std::io::Read::read_to_string(o, &mut out).unwrap();
    }
    if let Some(e) = child.stderr.as_mut() {
        std::io::Read::read_to_string(e, &mut err).unwrap();
    }
    (out, err)
}

/// (count, digest) of what `node` published on `topic`, from a run's JSON summary.
pub fn published(s: &serde_json::Value, node: &str, topic: &str) -> Option<(u64, u64)> {
    s["nodes"].as_array()?.iter().find(|n| n["node"] == node)?["published"]
        .as_array()?
        .iter()
        .find(|t| t["topic"] == topic)
        .map(|t| (t["count"].as_u64().unwrap(), t["digest"].as_u64().unwrap()))
}

/// `engram inspect --json` of `file`: its JSON, or why there is none (the error and stderr).
pub fn try_inspect(file: &Path) -> Result<serde_json::Value, String> {
    let out = engram()
        .arg("inspect")
        .arg(file)
        .arg("--json")
        .output()
        .unwrap();
    serde_json::from_slice(&out.stdout)
        .map_err(|e| format!("{e}: {}", String::from_utf8_lossy(&out.stderr)))
}

/// Messages per topic in a session, from `engram inspect --json`, with its status.
pub fn inspect(file: &Path) -> serde_json::Value {
    try_inspect(file).unwrap_or_else(|e| panic!("inspect {}: {e}", file.display()))
}

/// Messages on `topic` in an inspection.
pub fn recorded(inspection: &serde_json::Value, topic: &str) -> u64 {
    inspection["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["topic"] == format!("/{topic}"))
        .map(|c| c["messages"].as_u64().unwrap())
        .unwrap_or(0)
}

/// Messages each topic got from every node of a run's JSON summary.
pub fn published_per_topic(s: &serde_json::Value) -> std::collections::BTreeMap<String, u64> {
    let mut published = std::collections::BTreeMap::new();
    for n in s["nodes"].as_array().unwrap() {
        for t in n["published"].as_array().unwrap() {
            *published
                .entry(t["topic"].as_str().unwrap().to_string())
                .or_default() += t["count"].as_u64().unwrap();
        }
    }
    published
}

/// Waits until the recorder wrote a chunk into `file`: frames flow through the pipeline.
pub fn wait_for_a_chunk(file: &Path) {
    let size = || std::fs::metadata(file).map(|m| m.len()).unwrap_or(0);
    wait_for(Duration::from_secs(30), "the recording starts", || {
        size() > 0
    });
    let first = size();
    wait_for(
        Duration::from_secs(30),
        "the recorder writes a chunk",
        || size() > first,
    );
}

/// Waits until the session being recorded at `file` holds a `/sensors` frame in a whole chunk:
/// the source is connected and streaming. (A first chunk alone may hold only what the pipeline
/// records before its source connects: CI, 2026-12-25, a test unplugged a robot the pipeline
/// had not yet opened.)
pub fn wait_for_recorded_frames(file: &Path) {
    wait_for(
        Duration::from_secs(60),
        "the recording to hold sensor frames",
        || try_inspect(file).is_ok_and(|i| i["channels"].is_array() && recorded(&i, "sensors") > 0),
    );
}

/// The note `key` of node `node`'s report in `engram run --json`'s summary, as a number;
/// panics naming what is missing.
pub fn note(summary: &serde_json::Value, node: &str, key: &str) -> u64 {
    let n = summary["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["node"] == node)
        .unwrap_or_else(|| panic!("no report of {node}: {summary}"));
    n["notes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|kv| kv[0] == key)
        .and_then(|kv| kv[1].as_str()?.parse().ok())
        .unwrap_or_else(|| panic!("{node} has no note {key}: {n}"))
}
