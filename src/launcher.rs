//! `engram run`: spawns each node as its own process, supervises them, prints a line per
//! episode, and cleans the pipeline's shared memory up afterwards — also after a crash.

use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use engram_bus::{shutdown, topics, Bus, EpisodeEvent, EpisodeKind, NodeReport, Outcome};
use serde::Serialize;

use crate::config::PipelineConfig;

/// One finished episode, as printed.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeLine {
    /// Episode number.
    pub episode: u32,
    /// Lamp on.
    pub light: bool,
    /// Goal reached: "right", "left" or "none".
    pub goal: String,
    /// correct / wrong / timeout / aborted.
    pub outcome: String,
    /// Reward at the end.
    pub reward: f32,
    /// Frames in the episode.
    pub frames: u32,
}

/// What a run produced.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Pipeline name.
    pub pipeline: String,
    /// Episodes in order.
    pub episodes: Vec<EpisodeLine>,
    /// Frames over all episodes.
    pub frames: u64,
    /// Wall time, s.
    pub seconds: f64,
    /// Frames per second through all processes.
    pub frames_per_second: f64,
    /// Each node's report (counts and digests of what it published).
    pub nodes: Vec<NodeReport>,
    /// Files of the pipeline that had to be removed after the run (0 after a clean run).
    pub leftovers_removed: usize,
}

struct Running {
    kind: String,
    child: Child,
}

fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit status {c}"),
        (None, Some(s)) => format!("signal {s}{}", if s == 9 { " (SIGKILL)" } else { "" }),
        _ => "unknown status".into(),
    }
}

fn terminate(children: &mut [Running]) {
    for c in children.iter_mut() {
        // Only children still running: a reaped child's pid may belong to someone else now.
        if let Ok(None) = c.child.try_wait() {
            // SIGTERM lets a node drop its ports, which removes its shared memory.
            // SAFETY: kill(2) on our own live child's pid; no memory is touched.
            unsafe { libc_kill(c.child.id() as i32, 15) };
        }
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    for c in children.iter_mut() {
        loop {
            match c.child.try_wait() {
                Ok(Some(_)) => break,
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(10))
                }
                _ => {
                    let _ = c.child.kill();
                    let _ = c.child.wait();
                    break;
                }
            }
        }
    }
}

extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

/// Removes what a pipeline left in shared memory and the iceoryx2 directories: first through
/// iceoryx2 (the stale ports of dead nodes), then any file with the pipeline's prefix (the
/// per-prefix management segment iceoryx2 keeps by design). Only call this when no process of
/// the pipeline runs. Returns how many files the sweep removed.
pub fn clean_pipeline(pipeline: &str) -> usize {
    if let Ok(bus) = Bus::open(pipeline, "cleanup") {
        let _ = bus.node().try_cleanup_dead_nodes();
    }
    let prefix = engram_bus::file_prefix(pipeline);
    let mut removed = 0;
    for dir in leftover_dirs() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix)
                && std::fs::remove_file(e.path()).is_ok()
            {
                removed += 1;
            }
        }
    }
    removed
}

/// Directories where iceoryx2 puts a pipeline's files.
pub fn leftover_dirs() -> Vec<PathBuf> {
    vec![
        PathBuf::from("/dev/shm"),
        PathBuf::from("/tmp/iceoryx2/nodes"),
        PathBuf::from("/tmp/iceoryx2/services"),
        PathBuf::from("/tmp/iceoryx2"),
    ]
}

/// Files of `pipeline` present now.
pub fn leftovers(pipeline: &str) -> Vec<PathBuf> {
    let prefix = engram_bus::file_prefix(pipeline);
    let mut found = Vec::new();
    for dir in leftover_dirs() {
        if let Ok(entries) = std::fs::read_dir(&dir) {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    found.push(e.path());
                }
            }
        }
    }
    found
}

/// Options of `engram run` beyond the config.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Print nothing per episode (for `--json`).
    pub quiet: bool,
    /// Record every topic into this MCAP file.
    pub record: Option<PathBuf>,
}

fn line_for(msg: &EpisodeEvent) -> EpisodeLine {
    let outcome = msg.outcome().unwrap_or(Outcome::None);
    let light = msg.cue == 1;
    let goal = match outcome {
        Outcome::Correct => {
            if light {
                "right"
            } else {
                "left"
            }
        }
        Outcome::Wrong => {
            if light {
                "left"
            } else {
                "right"
            }
        }
        _ => "none",
    };
    EpisodeLine {
        episode: msg.episode,
        light,
        goal: goal.to_string(),
        outcome: outcome.name().to_string(),
        reward: msg.reward,
        frames: msg.frames,
    }
}

/// Runs the pipeline of `config`; returns when the source finished its episodes, a node died,
/// or Ctrl-C.
pub fn run(config: &PipelineConfig, options: &RunOptions) -> Result<RunSummary> {
    shutdown::install_handler();
    let pipeline = config.pipeline.name.clone();
    if !leftovers(&pipeline).is_empty() {
        // A previous run of this name crashed with its launcher; nothing of it can be alive if
        // its nodes are dead, which iceoryx2 checks before it removes anything.
        clean_pipeline(&pipeline);
    }
    let dir = std::env::temp_dir().join(format!("engram-run-{pipeline}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let config_path = config.write(&dir.join("pipeline.toml"))?;
    let exe = std::env::current_exe().context("finding the engram executable")?;

    let bus = Bus::with_options(&pipeline, "launcher", config.bus_options())?;
    let episode_sub = bus.topic::<EpisodeEvent>(topics::EPISODE)?.subscriber()?;

    let mut kinds = vec!["aravq", "executor", crate::node::policy_kind(config)];
    if options.record.is_some() {
        kinds.push("recorder");
    }
    let source = crate::node::source_kind(config);
    kinds.push(source); // last: it waits for the others to listen
    let mut children = Vec::new();
    for kind in &kinds {
        let mut cmd = Command::new(&exe);
        cmd.arg("node")
            .arg(kind)
            .arg("--config")
            .arg(&config_path)
            .arg("--report")
            .arg(dir.join(format!("{kind}.json")))
            .arg("--launched");
        if let Some(out) = &options.record {
            cmd.arg("--recording");
            if *kind == "recorder" {
                cmd.arg("--output").arg(out);
            }
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("starting node {kind}"))?;
        children.push(Running {
            kind: kind.to_string(),
            child,
        });
    }

    // Timing starts at the first frame (the first episode start), not at process spawn.
    let mut start: Option<Instant> = None;
    let mut lines = Vec::new();
    let mut failure: Option<String> = None;
    let print = |msg: &EpisodeEvent, lines: &mut Vec<EpisodeLine>| {
        if msg.kind() == Some(EpisodeKind::End) {
            let l = line_for(msg);
            if !options.quiet {
                println!(
                    "episode {:>3}  light {:<3}  goal {:<5}  {:<7}  reward {:+.2}  frames {}",
                    l.episode,
                    if l.light { "on" } else { "off" },
                    l.goal,
                    l.outcome,
                    l.reward,
                    l.frames
                );
            }
            lines.push(l);
        }
    };
    'supervise: loop {
        match episode_sub.recv(Some(Duration::from_millis(50))) {
            Ok(msg) => {
                start.get_or_insert_with(Instant::now);
                print(&msg, &mut lines)
            }
            Err(engram_bus::BusError::Timeout { .. }) => {}
            Err(engram_bus::BusError::Shutdown) => {
                failure = Some("interrupted".into());
                break;
            }
            Err(e) => return Err(e.into()),
        }
        for c in children.iter_mut() {
            if let Some(status) = c.child.try_wait()? {
                if c.kind == source && status.success() {
                    break 'supervise;
                }
                failure = Some(format!(
                    "node {} (pid {}) died with {}",
                    c.kind,
                    c.child.id(),
                    describe(status)
                ));
                break 'supervise;
            }
        }
    }
    while let Ok(Some(msg)) = episode_sub.try_recv() {
        print(&msg, &mut lines);
    }
    let seconds = start.map(|s| s.elapsed().as_secs_f64()).unwrap_or(0.0);
    if failure.is_none() {
        // The recorder stops by itself after the last episode (it may still be writing).
        let deadline = Instant::now() + Duration::from_secs(20);
        if let Some(r) = children.iter_mut().find(|c| c.kind == "recorder") {
            while Instant::now() < deadline {
                match r.child.try_wait() {
                    Ok(Some(status)) if !status.success() => {
                        failure = Some(format!("node recorder died with {}", describe(status)));
                        break;
                    }
                    Ok(Some(_)) => break,
                    _ => std::thread::sleep(Duration::from_millis(10)),
                }
            }
        }
    }
    terminate(&mut children);
    drop(episode_sub);
    drop(bus);
    let removed = clean_pipeline(&pipeline);

    let mut nodes = Vec::new();
    for kind in &kinds {
        if let Ok(text) = std::fs::read_to_string(dir.join(format!("{kind}.json"))) {
            if let Ok(r) = serde_json::from_str::<NodeReport>(&text) {
                nodes.push(r);
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    if let Some(f) = failure {
        bail!("{f}; the pipeline was stopped and its shared memory removed");
    }
    let frames: u64 = lines.iter().map(|l| l.frames as u64).sum();
    Ok(RunSummary {
        pipeline,
        episodes: lines,
        frames,
        seconds,
        frames_per_second: frames as f64 / seconds.max(1e-9),
        nodes,
        leftovers_removed: removed,
    })
}
