//! `engram demo --robot-emulator`: the paper's workflow on the robot path, with no simulator
//! ground truth anywhere in training or selection.
//!
//! Per seed S, exactly what a user does by hand with a robot (README, "On a robot"):
//! 1. `engram robot-emulator --pty P` — the robot (the simulator behind the wire protocol, a
//!    child process on a pseudo-terminal, seed S);
//! 2. `engram run configs/hardware-serial.toml --set source.port=P --episodes 12 --record F`
//!    — exploration, every node its own process, the frames over the pty;
//! 3. a scripted person watches the robot: at each `goal …` line the emulator prints (what a
//!    person sees), it ends the episode with the reward the goal deserves, as
//!    `engram reward R --end-episode` does; the host never learns the lamp, the goal or the
//!    pose;
//! 4. `engram train F --learner rl-lstm` with the defaults;
//! 5. `engram eval --policy B configs/hardware-serial.toml --set source.port=P` on a fresh
//!    emulator of seed S + 1000, episodes ended by the scripted person again.
//!
//! The emulator runs in lockstep (`--lockstep`: each frame goes out when the host's motor
//! command for the last one came back), so 1,000 live episodes take about a minute, not hours;
//! the host's pipeline is the robot path unchanged (realtime clock, wire protocol, the person's
//! episode ends).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use engram_bus::{topics, Bus, BusError, EpisodeEvent, EpisodeKind, Outcome, SensorHeader};

use engram_pipeline::PipelineConfig;

/// How the emulated robot runs.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatedRobot {
    /// IR sensors it announces: 4 or 8 (then the light is the ninth value).
    pub ir_sensors: usize,
    /// The robot drives itself with this exported policy (a shared library,
    /// `engram robot-emulator --onboard`), at [`ONBOARD_SPEED`] times real time; `None`: the
    /// host drives it, in lockstep.
    pub onboard: Option<PathBuf>,
}

/// Robot time per wall time of a self-driving emulated robot: nothing answers its frames, so
/// no lockstep; its highest `--speed` (5,000 frames/s of a 5 Hz robot), which the host's
/// source and recorder keep up with (a frame the link cannot take is dropped, the robot drives
/// on regardless).
pub const ONBOARD_SPEED: u32 = 1000;

/// A running `engram robot-emulator` child, killed (and reaped) on drop, and the person who
/// watches it.
pub struct Robot {
    child: Child,
    person: Option<std::thread::JoinHandle<Result<()>>>,
    stop: Arc<AtomicBool>,
    pty: PathBuf,
}

impl Robot {
    /// Starts the emulator on a pty at `pty` for `config`'s world (written to `config_file`),
    /// seed `seed`, and a person that ends the episodes of pipeline `pipeline` at each goal.
    pub fn start(
        robot: &EmulatedRobot,
        config_file: &Path,
        pty: &Path,
        seed: u64,
        pipeline: &str,
    ) -> Result<Self> {
        let exe = std::env::current_exe().context("finding the engram executable")?;
        let mut command = Command::new(exe);
        // Killed with us, however we die (kill -9 of the demo leaves no robot serving).
        crate::launcher::stop_with_launcher(&mut command);
        command
            .arg("robot-emulator")
            .arg(config_file)
            .arg("--pty")
            .arg(pty)
            .args(["--ir-sensors", &robot.ir_sensors.to_string()])
            .args(["--set", &format!("pipeline.seed={seed}")]);
        match &robot.onboard {
            Some(lib) => command
                .arg("--onboard")
                .arg(lib)
                .args(["--speed", &ONBOARD_SPEED.to_string()]),
            None => command.args(["--lockstep", "--speed", "20"]),
        };
        let mut child = command
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .context("starting `engram robot-emulator`")?;
        let mut lines = BufReader::new(child.stdout.take().expect("piped"));
        let mut first = String::new();
        lines
            .read_line(&mut first)
            .context("reading the emulator's first line")?;
        if !first.starts_with("serving on") {
            let _ = child.kill();
            let _ = child.wait();
            anyhow::bail!("the robot emulator did not start: {first:?}");
        }
        let stop = Arc::new(AtomicBool::new(false));
        let person = {
            let (stop, pipeline) = (stop.clone(), pipeline.to_string());
            std::thread::spawn(move || watch(lines, &pipeline, &stop))
        };
        Ok(Self {
            child,
            person: Some(person),
            stop,
            pty: pty.to_path_buf(),
        })
    }

    /// Stops the emulator and the person; the person's error, if it failed.
    pub fn stop(mut self) -> Result<()> {
        self.halt()
    }

    fn halt(&mut self) -> Result<()> {
        self.stop.store(true, Ordering::SeqCst);
        // SIGTERM: the emulator prints its report and removes its pty link.
        // SAFETY: kill(2) on our own child's pid.
        unsafe {
            libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM);
        }
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if self.child.try_wait()?.is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_file(&self.pty);
        match self.person.take().map(|p| p.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => anyhow::bail!("the scripted person panicked"),
            None => Ok(()),
        }
    }
}

impl Drop for Robot {
    fn drop(&mut self) {
        let _ = self.halt();
    }
}

/// A goal line of the emulator: `goal episode=E outcome=O reward=R frames=F`.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// The robot's episode.
    pub episode: u32,
    /// correct, wrong or timeout.
    pub outcome: Outcome,
    /// The reward the goal deserves.
    pub reward: f32,
}

impl Goal {
    /// The goal `line` tells of ([`engram_serial::emulator::GoalReached::parse_line`]), `None`
    /// for any other line.
    pub fn parse(line: &str) -> Option<Self> {
        let g = engram_serial::emulator::GoalReached::parse_line(line)?;
        Some(Self {
            episode: g.episode,
            outcome: [Outcome::Correct, Outcome::Wrong, Outcome::Timeout]
                .into_iter()
                .find(|o| o.name() == g.outcome_name())?,
            reward: g.reward,
        })
    }
}

/// The scripted person: reads the emulator's lines; at each goal ends the episode on the bus
/// of `pipeline` with the goal's reward, as `engram reward R --end-episode --outcome O` would,
/// at the newest frame the pipeline published. One bus connection for the whole run (a
/// process per episode would wait for each to be taken).
fn watch(lines: impl BufRead + Send + 'static, pipeline: &str, stop: &AtomicBool) -> Result<()> {
    let (tx, rx) = std::sync::mpsc::channel::<Goal>();
    // Lines are read on their own thread so that the person keeps up with the frames.
    std::thread::spawn(move || {
        for line in lines.lines() {
            let Ok(line) = line else { break };
            if let Some(g) = Goal::parse(&line) {
                if tx.send(g).is_err() {
                    break;
                }
            }
        }
    });
    let mut person: Option<Person> = None;
    while !stop.load(Ordering::SeqCst) {
        let goal = match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(g) => g,
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => continue,
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        };
        if person.is_none() {
            // A robot that drives itself (`--onboard`) may reach its first goal before the
            // pipeline is up: the person waits for it to exist before looking.
            let until = Instant::now() + Duration::from_secs(60);
            while engram_bus::runtime::pipeline_files(pipeline).is_empty()
                && Instant::now() < until
                && !stop.load(Ordering::SeqCst)
            {
                std::thread::sleep(Duration::from_millis(50));
            }
            person = Some(Person::open(pipeline)?);
        }
        person.as_mut().expect("opened").end(&goal, stop)?;
    }
    Ok(())
}

/// A person's connection to a pipeline's bus: sees the frames, publishes episode ends.
struct Person {
    sensors: engram_bus::SliceSubscriber<SensorHeader>,
    episode: engram_bus::Publisher<EpisodeEvent>,
    _bus: Bus,
    pipeline: String,
}

impl Person {
    fn open(pipeline: &str) -> Result<Self> {
        let bus = Bus::open(pipeline, "person")?;
        let sensors = bus
            .slice_topic::<SensorHeader>(topics::SENSORS)?
            .subscriber()?;
        let episode = bus.topic::<EpisodeEvent>(topics::EPISODE)?.publisher()?;
        Ok(Self {
            sensors,
            episode,
            _bus: bus,
            pipeline: pipeline.to_string(),
        })
    }

    /// Ends the robot's episode at `goal`: an `End` at the newest frame, sent again until a
    /// frame of the next episode shows the pipeline took it. False when the pipeline's
    /// episode is not the goal's (a goal line of an episode already ended) or it stopped.
    fn end(&mut self, goal: &Goal, stop: &AtomicBool) -> Result<bool> {
        // Long enough for a pipeline that is still starting its nodes (a self-driving robot's
        // first goal can come before its first frame is published).
        let wait = Instant::now() + Duration::from_secs(30);
        // The newest frame: what the person sees now.
        let frame = loop {
            match self.sensors.recv(Some(Duration::from_millis(20))) {
                Ok(f) => {
                    let mut newest = *f.header();
                    while let Some(f) = self.sensors.try_recv()? {
                        newest = *f.header();
                    }
                    break newest;
                }
                Err(BusError::Timeout { .. }) if Instant::now() < wait => {
                    if stop.load(Ordering::SeqCst) {
                        return Ok(false);
                    }
                }
                Err(BusError::Timeout { .. }) | Err(BusError::Shutdown) => return Ok(false),
                Err(e) => return Err(e.into()),
            }
        };
        if frame.episode != goal.episode {
            return Ok(false);
        }
        let msg = EpisodeEvent {
            seq: frame.seq,
            stamp_ns: frame.stamp_ns,
            episode: frame.episode,
            kind: EpisodeKind::End as u32,
            outcome: goal.outcome as u32,
            cue: u32::MAX,
            reward: goal.reward,
            frames: 0,
        };
        for _ in 0..20 {
            self.episode.send(&msg)?;
            let sent = Instant::now();
            while sent.elapsed() < Duration::from_millis(500) {
                match self.sensors.recv(Some(Duration::from_millis(20))) {
                    Ok(f) if f.header().episode > goal.episode => return Ok(true),
                    Ok(_) | Err(BusError::Timeout { .. }) => {}
                    Err(BusError::Shutdown) => return Ok(false),
                    Err(e) => return Err(e.into()),
                }
                if stop.load(Ordering::SeqCst) {
                    return Ok(false);
                }
            }
        }
        anyhow::bail!(
            "the pipeline `{}` did not take the end of episode {} in 10 s",
            self.pipeline,
            goal.episode
        )
    }
}

/// The robot demo's pipeline config: `base` (the built-in hardware-serial config, or the
/// user's) with the port, name, seed and episodes set.
pub fn robot_config(
    base: &PipelineConfig,
    pty: &Path,
    name: &str,
    seed: u64,
    episodes: u32,
) -> PipelineConfig {
    let mut c = base.clone();
    c.source.port = pty.to_path_buf();
    c.pipeline.name = name.to_string();
    c.pipeline.seed = seed;
    c.pipeline.episodes = episodes;
    // The emulator runs in lockstep at --speed 20 and announces its robot-time rate: its
    // frames come faster than announced by design (still counted in the robot's report).
    c.source.fast_frames = engram_serial::FastFrames::Pass;
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_person_reads_the_emulators_goal_lines() {
        assert_eq!(
            Goal::parse("goal episode=3 outcome=wrong reward=-0.5 frames=120"),
            Some(Goal {
                episode: 3,
                outcome: Outcome::Wrong,
                reward: -0.5
            })
        );
        assert_eq!(
            Goal::parse("goal episode=0 outcome=timeout reward=0 frames=600").map(|g| g.outcome),
            Some(Outcome::Timeout)
        );
        assert_eq!(Goal::parse("serving on /tmp/p -> /dev/pts/3"), None);
    }
}
