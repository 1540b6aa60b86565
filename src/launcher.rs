//! `engram run`: spawns each node as its own process, supervises them, prints a line per
//! episode, and cleans the pipeline's shared memory up afterwards — also after a crash.

use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use engram_bus::runtime::{PipelineLock, Sweep};
use engram_bus::{shutdown, topics, Bus, EpisodeEvent, EpisodeKind, NodeReport, Outcome};
use serde::Serialize;

use engram_pipeline::topology::{self, NodeKind};
use engram_pipeline::PipelineConfig;

/// One finished episode, as printed.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeLine {
    /// Episode number.
    pub episode: u32,
    /// The episode's cue code (the task's); `None` when the host cannot know it (a robot's
    /// episode, ended by a person).
    pub cue: Option<u32>,
    /// The cue in the task's words (`lamp on`), `?` when not known.
    pub cue_name: String,
    /// Goal reached, in the task's words ("right", "left" in the T-maze), "none" (a timeout), or
    /// "unknown" (on a robot, or a task that cannot tell).
    pub goal: String,
    /// How it ended (serialized as `correct`, `wrong`, `timeout`, `aborted`).
    pub outcome: Outcome,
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
    /// Wall time from the first frame to the end, s (after a rejoin: of each start, added up,
    /// without the waits for the peer).
    pub seconds: f64,
    /// Frames per second through all processes.
    pub frames_per_second: f64,
    /// Each node's report (counts and digests of what it published).
    pub nodes: Vec<NodeReport>,
    /// Files of the pipeline that had to be removed after the run (0 after a clean run).
    pub leftovers_removed: usize,
    /// CPU time (user + system) the nodes used, s: a cost figure that machine load does not
    /// inflate the way it does wall time.
    pub node_cpu_seconds: f64,
    /// Ctrl-C (or SIGTERM) stopped the run before its episodes were done.
    pub interrupted: bool,
    /// What the recorder took against what was published, when recording (after a rejoin:
    /// of the last file).
    pub recording: Option<RecordingCheck>,
    /// Times the half's nodes were started again after its bridge lost the peer
    /// (`bridge.rejoin_ms`); `nodes` are the reports of the last start.
    pub rejoins: u32,
    /// The files recorded, one per start of the nodes (`session.mcap`, `session.1.mcap`, …).
    pub recordings: Vec<PathBuf>,
}

/// A recorded topic: what the nodes published and what the file holds.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RecordedTopic {
    /// Messages the pipeline's nodes published.
    pub published: u64,
    /// Messages the recorder wrote.
    pub recorded: u64,
    /// Messages the bus dropped before the recorder took them (its count).
    pub lost: u64,
}

/// What a recording holds against what was published.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RecordingCheck {
    /// The file.
    pub file: PathBuf,
    /// By topic.
    pub topics: std::collections::BTreeMap<String, RecordedTopic>,
    /// Messages published but not in the file, all topics: the bus dropped them or they came
    /// after the recorder stopped.
    pub lost: u64,
}

impl RecordingCheck {
    /// `sensors 3, episode 1`: the topics that lost messages.
    pub fn describe_losses(&self) -> String {
        self.topics
            .iter()
            .filter_map(|(t, c)| {
                let n = c.lost.max(c.published.saturating_sub(c.recorded));
                (n > 0).then(|| format!("{t} {n}"))
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Compares what the nodes published with what the recorder reports it wrote.
fn check_recording(file: &std::path::Path, nodes: &[NodeReport]) -> Option<RecordingCheck> {
    let recorder = nodes.iter().find(|n| n.node == "recorder")?;
    let mut check = RecordingCheck {
        file: file.to_path_buf(),
        ..Default::default()
    };
    for n in nodes.iter().filter(|n| n.node != "recorder") {
        for t in &n.published {
            check.topics.entry(t.topic.clone()).or_default().published += t.count;
        }
    }
    for r in &recorder.recorded {
        let entry = check.topics.entry(r.topic.clone()).or_default();
        entry.recorded = r.written;
        entry.lost = r.lost;
    }
    check.lost = check
        .topics
        .values()
        .map(|c| c.lost.max(c.published.saturating_sub(c.recorded)))
        .sum();
    Some(check)
}

struct Running {
    kind: String,
    child: Child,
}

fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit status {c}"),
        (None, Some(s)) => format!(
            "signal {s}{}",
            if s == libc::SIGKILL { " (SIGKILL)" } else { "" }
        ),
        _ => "unknown status".into(),
    }
}

fn terminate(children: &mut [Running]) {
    for c in children.iter_mut() {
        // Only children still running: a reaped child's pid may belong to someone else now.
        if let Ok(None) = c.child.try_wait() {
            // SIGTERM lets a node drop its ports, which removes its shared memory.
            // SAFETY: kill(2) on our own live child's pid; no memory is touched.
            unsafe { libc::kill(c.child.id() as libc::pid_t, libc::SIGTERM) };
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

/// `engram clean`: removes what a pipeline left behind, refused while any process of it runs
/// (its launcher, or nodes and tools started by hand). Returns how many files were removed.
pub fn clean(pipeline: &str) -> Result<usize> {
    engram_bus::validate_pipeline_name(pipeline)?;
    // A launcher owns the name: refused, naming it.
    let lock = PipelineLock::acquire(pipeline)?;
    let removed = match engram_bus::runtime::sweep(pipeline, Some(&lock))? {
        Sweep::Removed(n) => n,
        Sweep::InUse(nodes) => return Err(in_use(pipeline, &nodes).into()),
        // Not with the lock held; said as what it would mean.
        Sweep::Locked(_) => return Err(in_use(pipeline, &[]).into()),
    };
    crate::scratch::remove_orphaned_run_dirs(pipeline);
    Ok(removed)
}

fn in_use(pipeline: &str, nodes: &[engram_bus::runtime::LiveNode]) -> engram_bus::BusError {
    let nodes = if nodes.is_empty() {
        "a process that is joining it".to_string()
    } else {
        nodes
            .iter()
            .map(|n| n.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    engram_bus::BusError::InUse {
        pipeline: pipeline.to_string(),
        nodes,
    }
}

/// Options of `engram run` beyond the config.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Print nothing per episode (for `--json`).
    pub quiet: bool,
    /// Record every topic into this MCAP file.
    pub record: Option<PathBuf>,
    /// Serve the pipeline for Foxglove at this address while it runs (`engram view`, its
    /// lines on stderr).
    pub view: Option<std::net::SocketAddr>,
}

/// User + system CPU time of this process's children that have been waited for, s.
fn children_cpu_seconds() -> f64 {
    // SAFETY: getrusage fills the struct it is given; zeroed is a valid rusage.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) } != 0 {
        return 0.0;
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 / 1e6;
    secs(usage.ru_utime) + secs(usage.ru_stime)
}

/// Makes a spawned node stop when its launcher dies, however it dies: the kernel sends it
/// SIGTERM (`PR_SET_PDEATHSIG`), and a launcher already gone before the child got there makes the
/// spawn fail.
pub(crate) fn stop_with_launcher(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    let launcher = std::process::id() as libc::pid_t;
    // SAFETY: the closure runs in the child between fork and exec and calls only
    // async-signal-safe functions (prctl, getppid); it allocates nothing.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM, 0, 0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::getppid() != launcher {
                return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
            }
            Ok(())
        });
    }
}

fn line_for(msg: &EpisodeEvent, task: &dyn engram_task::Task) -> EpisodeLine {
    let outcome = msg.outcome().unwrap_or(Outcome::None);
    // A robot's cue is not known to the host: which goal a person rewarded is not either.
    let cue = (msg.cue != u32::MAX).then_some(msg.cue);
    let goal = match (outcome, cue) {
        (Outcome::Correct | Outcome::Wrong, Some(c)) => task
            .goal_name(c, outcome == Outcome::Correct)
            .unwrap_or_else(|| "unknown".into()),
        (Outcome::Correct | Outcome::Wrong, None) => "unknown".into(),
        _ => "none".into(),
    };
    EpisodeLine {
        episode: msg.episode,
        cue,
        cue_name: cue.map_or_else(|| "?".into(), |c| task.cue_name(c)),
        goal,
        outcome,
        reward: msg.reward,
        frames: msg.frames,
    }
}

/// Runs the pipeline of `config`; returns when the source finished its episodes, a node died,
/// or Ctrl-C.
pub fn run(config: &PipelineConfig, options: &RunOptions) -> Result<RunSummary> {
    shutdown::install_handler();
    let pipeline = config.pipeline.name.clone();
    // One owner per name: a second launcher of a live pipeline is refused here, naming the first.
    let lock = PipelineLock::acquire(&pipeline)?;
    // A dead run of this name may have left files: remove them, unless processes of the
    // pipeline started by hand still run (then it is not ours to take).
    if let Sweep::InUse(nodes) = engram_bus::runtime::sweep(&pipeline, Some(&lock))? {
        bail!(in_use(&pipeline, &nodes));
    }
    crate::scratch::remove_orphaned_run_dirs(&pipeline);
    let dir = crate::scratch::run_dir(&pipeline, std::process::id());
    {
        use std::os::unix::fs::DirBuilderExt;
        std::fs::DirBuilder::new()
            .mode(0o700)
            .create(&dir)
            .with_context(|| format!("creating {}", dir.display()))?;
    }
    let result = supervise(config, options, &pipeline, &dir, &lock);
    let _ = std::fs::remove_dir_all(&dir);
    drop(lock);
    result
}

/// Where a half that rejoined its peer goes on: the episodes done so far and where the source
/// resumes; also what a half hands a fresh run of its peer (`engram_bridge::handover`).
use engram_bridge::Progress;

/// What one round (one start of the half's nodes) gave.
struct Round {
    lines: Vec<EpisodeLine>,
    /// The last episode started and not ended (the one a lost peer interrupted).
    open: Option<EpisodeEvent>,
    /// The highest episode number seen.
    last_episode: Option<u32>,
    seconds: f64,
    nodes: Vec<NodeReport>,
    failure: Option<String>,
    /// The bridge lost its peer (`engram node bridge` exit 5).
    peer_lost: bool,
    interrupted: bool,
    removed: usize,
    /// The progress a surviving peer handed this fresh half (its source started from it).
    handed: Option<Progress>,
}

/// `session.mcap` → `session.1.mcap` (the first of `.1`, `.2`, … that does not exist): where a
/// half that rejoined records, so the part before stays.
pub fn next_recording(first: &std::path::Path) -> PathBuf {
    let stem = first
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = first
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    (1u32..)
        .map(|k| first.with_file_name(format!("{stem}.{k}{ext}")))
        .find(|p| !p.exists())
        .expect("some number is free")
}

/// How long a recorder may still take after the bridge that ends its half's run left: it has
/// every message by then (the bridge lingered), it only closes its file.
const RECORDER_GRACE: Duration = Duration::from_secs(2);

fn supervise(
    config: &PipelineConfig,
    options: &RunOptions,
    pipeline: &str,
    dir: &std::path::Path,
    lock: &PipelineLock,
) -> Result<RunSummary> {
    let pipeline = pipeline.to_string();
    let task = config.task_impl()?;
    // A robot announces its sensor layout first: every node reads it from the config.
    let resolved;
    let config = if config.source.kind.is_hardware() {
        resolved = engram_pipeline::resolve::with_robot_layout(config)?;
        &resolved
    } else if config.source.kind == engram_pipeline::SourceKind::Replay {
        // A session recorded on a robot replays with the robot's layout.
        resolved = engram_pipeline::resolve::with_session_layout(config)?;
        &resolved
    } else {
        config
    };

    let kinds = topology::pipeline_kinds(config, options.record.is_some());
    if kinds.contains(&NodeKind::Recorder) && options.record.is_none() {
        bail!("pipeline.nodes lists the recorder: run with --record FILE.mcap");
    }
    // The node whose end is the run's end: the source, or on a half without one, its bridge
    // (it stops after the last episode's end came through).
    let source_here = kinds.last() == Some(&topology::source_kind(config));
    let source = if source_here {
        topology::source_kind(config).name()
    } else if kinds.contains(&NodeKind::Bridge) {
        NodeKind::Bridge.name()
    } else {
        bail!("pipeline.nodes lists neither the source nor a bridge: nothing would end the run")
    };
    let rejoin_ms = if kinds.contains(&NodeKind::Bridge) {
        config.bridge.rejoin_ms
    } else {
        0
    };

    let mut progress = Progress::default();
    let mut lines = Vec::new();
    let mut frames = 0u64;
    let mut seconds = 0.0;
    let mut removed = 0;
    let mut rejoins = 0u32;
    let mut recordings = Vec::new();
    let last = loop {
        // After a rejoin: the remaining episodes (a half without the source follows its
        // peer's), resumed where the last round stopped, its bridge waiting for the peer.
        let mut round_config = config.clone();
        let mut record = options.record.clone();
        if rejoins > 0 {
            let c = &mut round_config;
            if config.pipeline.episodes > 0 {
                c.pipeline.episodes = if source_here {
                    config.pipeline.episodes - progress.completed
                } else {
                    0
                };
            }
            c.bridge.join_timeout_ms = rejoin_ms;
            // The source's barrier waits for the bridge, which waits for the peer: the
            // bridge's wait ends first, with its message.
            c.pipeline.peer_timeout_ms = c
                .pipeline
                .peer_timeout_ms
                .max(rejoin_ms + 5000)
                .min(engram_pipeline::MAX_PEER_TIMEOUT_MS);
            record = record.map(|f| next_recording(&f));
        } else if rejoin_ms > 0 {
            // A half that rejoins never replaces a recording: the file of a run of this half
            // that died stays too.
            record = record.map(|f| if f.exists() { next_recording(&f) } else { f });
        }
        if let Some(f) = &record {
            if Some(f) != options.record.as_ref() {
                eprintln!(
                    "engram: recording to {} ({} exists)",
                    f.display(),
                    recordings
                        .last()
                        .or(options.record.as_ref())
                        .map(|p: &PathBuf| p.display().to_string())
                        .unwrap_or_default()
                );
            }
            recordings.push(f.clone());
        }
        let config_path = round_config.write(&dir.join(if rejoins == 0 {
            "pipeline.toml".to_string()
        } else {
            format!("pipeline.{rejoins}.toml")
        }))?;
        // A fresh start of the source's half asks a surviving peer how far the episodes got;
        // after a rejoin every half offers its own count to a peer that starts afresh.
        let handover =
            (rejoins == 0 && source_here && rejoin_ms > 0).then(|| dir.join("handover.txt"));
        let offer = (rejoins > 0).then_some(progress);
        let round = run_round(
            &round_config,
            &config_path,
            record.as_deref(),
            options,
            &pipeline,
            dir,
            lock,
            &kinds,
            source,
            progress,
            (handover.as_deref(), offer),
        )?;
        if let Some(h) = round.handed {
            progress = h;
        }
        removed += round.removed;
        seconds += round.seconds;
        let round_frames = round_frames(&round, source);
        frames += round_frames;
        lines.extend(round.lines.iter().cloned());
        let done = config.pipeline.episodes > 0
            && source_here
            && progress.completed + round.lines.len() as u32 >= config.pipeline.episodes;
        let rejoin = round.peer_lost && rejoin_ms > 0 && !round.interrupted && !done;
        if !rejoin {
            break (round, record);
        }
        // The episode the loss cut short counts as aborted, with the frames it had.
        progress.completed += round.lines.len() as u32;
        if let Some(open) = round.open {
            let counted: u64 = round.lines.iter().map(|l| l.frames as u64).sum();
            let aborted = EpisodeEvent {
                kind: EpisodeKind::End as u32,
                outcome: Outcome::Aborted as u32,
                reward: 0.0,
                frames: round_frames.saturating_sub(counted) as u32,
                ..open
            };
            print_line(options, task.as_ref(), &aborted, &mut lines);
        }
        progress.next_episode = round
            .last_episode
            .map_or(progress.next_episode, |e| e + 1)
            .max(progress.next_episode);
        progress.next_seq += round_frames;
        rejoins += 1;
        eprintln!(
            "engram: {pipeline}: the peer was lost after {} of {} episodes; this half's nodes \
             stopped and its shared memory is removed; starting them again, waiting up to {} ms \
             for the peer to rejoin (rejoin {rejoins})",
            progress.completed,
            match config.pipeline.episodes {
                0 => "unlimited".to_string(),
                n => n.to_string(),
            },
            rejoin_ms
        );
    };
    let (round, record) = last;
    let node_cpu_seconds = children_cpu_seconds();
    if let Some(f) = round.failure {
        bail!("{f}; the pipeline was stopped and its shared memory removed");
    }
    let recording = record
        .as_deref()
        .and_then(|file| check_recording(file, &round.nodes));
    Ok(RunSummary {
        pipeline,
        episodes: lines,
        frames,
        seconds,
        frames_per_second: frames as f64 / seconds.max(1e-9),
        nodes: round.nodes,
        leftovers_removed: removed,
        node_cpu_seconds,
        interrupted: round.interrupted,
        recording,
        rejoins,
        recordings,
    })
}

/// Frames the source published in `round` (also those of an episode cut short): the source's
/// report, or the episodes' frames without one.
fn round_frames(round: &Round, source: &str) -> u64 {
    round
        .nodes
        .iter()
        .find(|n| n.node == source)
        .and_then(|n| n.published.iter().find(|t| t.topic == topics::SENSORS))
        .map(|t| t.count)
        .unwrap_or_else(|| round.lines.iter().map(|l| l.frames as u64).sum())
}

/// The frames of the episode `end` ends. A source's own end counts them; an end a person gave
/// (`engram reward --end-episode`) cannot know them and carries 0: then they are the frames
/// from the episode's start to the frame the person saw (`end.seq`), seqs being consecutive
/// within a source's session.
fn frames_of_end(start: Option<&EpisodeEvent>, end: &EpisodeEvent) -> u32 {
    match start {
        Some(s) if end.frames == 0 && s.episode == end.episode && end.seq >= s.seq => {
            (end.seq - s.seq + 1).min(u32::MAX as u64) as u32
        }
        _ => end.frames,
    }
}

/// `episode` messages in the order of their episodes and frames, a start before an end at
/// its frame. A person's end and the source's start come from two publishers, and a
/// subscriber does not order two publishers' messages: a launcher slow to read (CI,
/// 2026-12-20) took episode 3's end before its start and printed `frames 0`.
fn in_frame_order(batch: &mut [EpisodeEvent]) {
    batch.sort_by_key(|m| (m.episode, m.seq, m.kind() == Some(EpisodeKind::End)));
}

/// The episode ends a run prints: each once, with its frames.
#[derive(Debug, Default)]
struct EndBook {
    /// The start of the running episode.
    open: Option<EpisodeEvent>,
    /// The last episode ended.
    ended: Option<u32>,
}

impl EndBook {
    /// `msg` as it is to be shown (an end with its frames, [`frames_of_end`]), or `None` for
    /// an end of an episode already ended: a person's end sent again because it saw no frame
    /// of the next episode in time is one end.
    fn take(&mut self, msg: &EpisodeEvent) -> Option<EpisodeEvent> {
        let mut msg = *msg;
        match msg.kind() {
            Some(EpisodeKind::Start) => self.open = Some(msg),
            Some(EpisodeKind::End) if self.ended.is_some_and(|e| e >= msg.episode) => return None,
            Some(EpisodeKind::End) => {
                msg.frames = frames_of_end(self.open.as_ref(), &msg);
                self.open = None;
                self.ended = Some(msg.episode);
            }
            _ => {}
        }
        Some(msg)
    }
}

/// Prints (unless quiet) and keeps the line of an episode's end.
fn print_line(
    options: &RunOptions,
    task: &dyn engram_task::Task,
    msg: &EpisodeEvent,
    lines: &mut Vec<EpisodeLine>,
) {
    if msg.kind() == Some(EpisodeKind::End) {
        let l = line_for(msg, task);
        if !options.quiet {
            println!(
                "episode {:>3}  {:<8}  goal {:<5}  {:<7}  reward {:+.2}  frames {}",
                l.episode, l.cue_name, l.goal, l.outcome, l.reward, l.frames
            );
        }
        lines.push(l);
    }
}

/// One start of the half's nodes: spawns them, supervises them until the source (or the
/// bridge) is done, a node dies or Ctrl-C, stops them and removes the pipeline's shared memory.
#[allow(clippy::too_many_arguments)]
fn run_round(
    config: &PipelineConfig,
    config_path: &std::path::Path,
    record: Option<&std::path::Path>,
    options: &RunOptions,
    pipeline: &str,
    dir: &std::path::Path,
    lock: &PipelineLock,
    kinds: &[NodeKind],
    source: &str,
    progress: Progress,
    (handover, offer): (Option<&std::path::Path>, Option<Progress>),
) -> Result<Round> {
    let exe = std::env::current_exe().context("finding the engram executable")?;
    for kind in kinds {
        // A report of an earlier round is not this round's.
        let _ = std::fs::remove_file(dir.join(format!("{kind}.json")));
    }

    let bus = Bus::with_options(pipeline, "launcher", config.bus_options())?;
    let episode_sub = bus.topic::<EpisodeEvent>(topics::EPISODE)?.subscriber()?;
    // On a robot, a person at this terminal can end episodes with a key.
    let mut person = if config.source.kind.is_hardware() && !options.quiet {
        crate::keys::Person::join(&bus, config)?
    } else {
        None
    };

    let mut children = Vec::new();
    let mut failure: Option<String> = None;
    let mut interrupted = false;
    let mut handed = None;
    let mut progress = progress;
    let mut config_path = config_path.to_path_buf();
    for kind in kinds {
        if *kind == topology::source_kind(config) {
            if let Some(file) = handover {
                // The source starts where a surviving peer's count stopped: ask its bridge.
                match await_handover(file, &mut children, config, pipeline)? {
                    Handover::Got(h) => {
                        handed = h;
                        if let Some(h) = h {
                            progress = h;
                            let mut c = config.clone();
                            c.pipeline.episodes -= h.completed.min(c.pipeline.episodes);
                            config_path = c.write(&dir.join("pipeline.handover.toml"))?;
                        }
                    }
                    Handover::Failed(f) => {
                        failure = Some(f);
                        break;
                    }
                    Handover::Interrupted => {
                        interrupted = true;
                        break;
                    }
                }
            }
        }
        let mut cmd = Command::new(&exe);
        cmd.arg("node")
            .arg(kind.name())
            .arg("--config")
            .arg(&config_path)
            .arg("--report")
            .arg(dir.join(format!("{kind}.json")))
            .arg("--launched");
        if let Some(out) = record {
            cmd.arg("--recording");
            if *kind == NodeKind::Recorder {
                cmd.arg("--output").arg(out);
            }
        }
        let resumable = matches!(kind, NodeKind::Sim | NodeKind::Robot);
        if resumable && (progress.next_episode, progress.next_seq) != (0, 0) {
            cmd.arg("--first-episode")
                .arg(progress.next_episode.to_string())
                .arg("--first-seq")
                .arg(progress.next_seq.to_string());
        }
        if *kind == NodeKind::Bridge {
            if let Some(p) = offer {
                cmd.arg("--offer").arg(p.encode());
            }
            if let Some(f) = handover {
                cmd.arg("--handover").arg(f);
            }
        }
        stop_with_launcher(&mut cmd);
        let child = cmd
            .spawn()
            .with_context(|| format!("starting node {kind}"))?;
        children.push(Running {
            kind: kind.to_string(),
            child,
        });
    }

    if let Some(addr) = options.view {
        // One more subscriber, outside the frame protocol; supervised like a node, so a view
        // that cannot start (its port taken) stops the run with its reason.
        let mut cmd = Command::new(&exe);
        cmd.args(["view", "--pipeline", pipeline])
            .arg("--config")
            .arg(config_path)
            .arg("--port")
            .arg(addr.port().to_string())
            .arg("--host")
            .arg(addr.ip().to_string())
            .stdout(std::io::stderr());
        stop_with_launcher(&mut cmd);
        let child = cmd.spawn().context("starting engram view")?;
        children.push(Running {
            kind: "view".into(),
            child,
        });
    }

    // Timing starts at the first frame (the first episode start), not at process spawn.
    let mut start: Option<Instant> = None;
    let mut lines = Vec::new();
    let mut book = EndBook::default();
    let mut last_episode: Option<u32> = None;
    let mut peer_lost = false;
    let task = config.task_impl()?;
    let mut saw = |msg: &EpisodeEvent, lines: &mut Vec<EpisodeLine>| {
        let Some(msg) = book.take(msg) else { return };
        last_episode = Some(last_episode.map_or(msg.episode, |e| e.max(msg.episode)));
        print_line(options, task.as_ref(), &msg, lines);
    };
    'supervise: while failure.is_none() && !interrupted {
        match episode_sub.recv(Some(Duration::from_millis(50))) {
            Ok(first) => {
                start.get_or_insert_with(Instant::now);
                // All that is queued, in order ([`in_frame_order`]).
                let mut batch = vec![first];
                while let Some(m) = episode_sub.try_recv()? {
                    batch.push(m);
                }
                in_frame_order(&mut batch);
                for msg in &batch {
                    if let Some(p) = person.as_mut() {
                        p.saw(msg);
                    }
                    saw(msg, &mut lines)
                }
            }
            Err(engram_bus::BusError::Timeout { .. }) => {}
            Err(engram_bus::BusError::Shutdown) => {
                interrupted = true;
                break;
            }
            Err(e) => return Err(e.into()),
        }
        if let Some(p) = person.as_mut() {
            p.poll()?;
        }
        for c in children.iter_mut() {
            if let Some(status) = c.child.try_wait()? {
                if c.kind == source && status.success() {
                    break 'supervise;
                }
                // The recorder stops by itself 100 ms after the last episode's end; a source
                // still leaving then (its exit can take longer on a loaded machine; a robot
                // source learns of the last end a frame later) must not turn the recorder's
                // normal exit into a failure.
                if c.kind == NodeKind::Recorder.name() && status.success() {
                    continue;
                }
                peer_lost = c.kind == NodeKind::Bridge.name()
                    && status.code() == Some(crate::exit::PEER_LOST as i32);
                failure = Some(format!(
                    "node {} (pid {}) died with {}{}",
                    c.kind,
                    c.child.id(),
                    describe(status),
                    if peer_lost {
                        " (its peer was lost)"
                    } else {
                        ""
                    }
                ));
                break 'supervise;
            }
        }
    }
    while let Ok(Some(msg)) = episode_sub.try_recv() {
        saw(&msg, &mut lines);
    }
    let seconds = start.map(|s| s.elapsed().as_secs_f64()).unwrap_or(0.0);
    if failure.is_none() && !interrupted {
        // The recorder and a bridge stop by themselves after the last episode (the recorder
        // may still be writing, the bridge still forwarding the last frame). After a bridge
        // that ended the run, the recorder only closes its file: on a half that joined late
        // or rejoined it does not know the episodes' count and is stopped.
        let deadline = Instant::now()
            + if source == NodeKind::Bridge.name() {
                RECORDER_GRACE
            } else {
                Duration::from_secs(20)
            };
        for r in children
            .iter_mut()
            .filter(|c| c.kind == "recorder" || (c.kind == "bridge" && source != "bridge"))
        {
            while Instant::now() < deadline {
                match r.child.try_wait() {
                    Ok(Some(status)) if !status.success() => {
                        failure = Some(format!("node {} died with {}", r.kind, describe(status)));
                        break;
                    }
                    Ok(Some(_)) => break,
                    _ => std::thread::sleep(Duration::from_millis(10)),
                }
            }
        }
    }
    terminate(&mut children);
    // Every port before the bus: a port alive keeps the launcher's iceoryx2 node (and its
    // management segment) from being removed by the sweep.
    drop(person);
    drop(episode_sub);
    drop(bus);
    let removed = match engram_bus::runtime::sweep(pipeline, Some(lock)) {
        Ok(Sweep::Removed(n)) => n,
        // Something attached by hand (echo, record) still runs: it cleans up when it leaves.
        _ => 0,
    };

    let mut nodes = Vec::new();
    for kind in kinds {
        if let Ok(text) = std::fs::read_to_string(dir.join(format!("{kind}.json"))) {
            if let Ok(r) = serde_json::from_str::<NodeReport>(&text) {
                nodes.push(r);
            }
        }
    }
    Ok(Round {
        lines,
        open: book.open,
        last_episode,
        seconds,
        nodes,
        failure,
        peer_lost,
        interrupted,
        removed,
        handed,
    })
}

/// What the bridge of a fresh source half said about its peer's progress.
enum Handover {
    /// The peer's progress (`None`: it had none, a fresh start of both).
    Got(Option<Progress>),
    /// A node died meanwhile (the bridge found no peer, …).
    Failed(String),
    /// Ctrl-C.
    Interrupted,
}

/// Waits until the bridge wrote `file` (it does once it joined its peer), watching the nodes
/// started so far and Ctrl-C.
fn await_handover(
    file: &std::path::Path,
    children: &mut [Running],
    config: &PipelineConfig,
    pipeline: &str,
) -> Result<Handover> {
    let _ = std::fs::remove_file(file);
    loop {
        match engram_bridge::handover::read_file(file) {
            Ok(Some(h)) => {
                let n = config.pipeline.episodes;
                if let Some(p) = h {
                    eprintln!(
                        "engram: {pipeline}: the peer's half ended {} of {} episodes before this                          half started; the source goes on with episode {}",
                        p.completed,
                        match n {
                            0 => "unlimited".to_string(),
                            n => n.to_string(),
                        },
                        p.next_episode
                    );
                    if n > 0 && p.completed >= n {
                        return Ok(Handover::Failed(format!(
                            "the peer's half handed over {} ended episodes of the {n} this run                              was to end: nothing is left to run",
                            p.completed
                        )));
                    }
                }
                return Ok(Handover::Got(h));
            }
            Ok(None) => {}
            Err(e) => bail!("reading the peer's progress: {e}"),
        }
        if shutdown::requested() {
            return Ok(Handover::Interrupted);
        }
        for c in children.iter_mut() {
            if let Some(status) = c.child.try_wait()? {
                return Ok(Handover::Failed(format!(
                    "node {} (pid {}) died with {} before the peer joined",
                    c.kind,
                    c.child.id(),
                    describe(status)
                )));
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rejoined_half_records_into_the_next_free_name() {
        let dir = std::env::temp_dir().join(format!("engram-next-rec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let first = dir.join("session.mcap");
        assert_eq!(next_recording(&first), dir.join("session.1.mcap"));
        std::fs::write(dir.join("session.1.mcap"), b"").unwrap();
        assert_eq!(next_recording(&first), dir.join("session.2.mcap"));
        assert_eq!(next_recording(&dir.join("log")), dir.join("log.1"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn ends_taken_out_of_order_or_twice_are_shown_once_with_their_frames() {
        let ev = |episode, seq, kind: EpisodeKind| EpisodeEvent {
            seq,
            episode,
            kind: kind as u32,
            ..Default::default()
        };
        // Queued as two publishers may hand them over: the person's end of episode 3 and
        // again of 2 before the source's start of 3.
        let mut batch = vec![
            ev(3, 141, EpisodeKind::End),
            ev(2, 99, EpisodeKind::End),
            ev(3, 100, EpisodeKind::Start),
        ];
        let mut book = EndBook {
            ended: Some(2),
            ..Default::default()
        };
        in_frame_order(&mut batch);
        let shown: Vec<_> = batch
            .iter()
            .filter_map(|m| book.take(m))
            .filter(|m| m.kind() == Some(EpisodeKind::End))
            .map(|m| (m.episode, m.frames))
            .collect();
        assert_eq!(shown, [(3, 42)]);
        // An end at the start's own frame still comes after it.
        let mut one = vec![ev(4, 7, EpisodeKind::End), ev(4, 7, EpisodeKind::Start)];
        in_frame_order(&mut one);
        assert_eq!(one[0].kind(), Some(EpisodeKind::Start));
    }

    #[test]
    fn a_persons_end_counts_the_frames_from_the_start_to_the_frame_seen() {
        let start = EpisodeEvent {
            seq: 100,
            episode: 3,
            kind: EpisodeKind::Start as u32,
            ..Default::default()
        };
        // `engram reward --end-episode` at frame 141: 42 frames, not 0.
        let person = EpisodeEvent {
            seq: 141,
            episode: 3,
            kind: EpisodeKind::End as u32,
            frames: 0,
            ..Default::default()
        };
        assert_eq!(frames_of_end(Some(&start), &person), 42);
        // A source's own count stands; so does 0 without the start or of another episode.
        let counted = EpisodeEvent {
            frames: 7,
            ..person
        };
        assert_eq!(frames_of_end(Some(&start), &counted), 7);
        assert_eq!(frames_of_end(None, &person), 0);
        let other = EpisodeEvent {
            episode: 4,
            ..person
        };
        assert_eq!(frames_of_end(Some(&start), &other), 0);
    }
}
