//! [`serve`]: an [`EmulatedRobot`] on a pty or a TCP port, paced by its frame rate;
//! [`serve_onboard`]: the same robot driving itself with its onboard policy.

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use engram_sim::SimConfig;

use super::hostile::{After, Hostile};
use super::{fault_burst, EmulatedRobot, EmulatorOptions, EmulatorReport, OnboardPolicy};
use crate::decoder::Decoder;
use crate::protocol::{Message, MotorCommand, RobotDecision};
use crate::pty::Pty;
use crate::SerialError;

/// Where the emulator serves.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Serve {
    /// A pty whose slave is linked at this path.
    Pty(PathBuf),
    /// A TCP listener at `host:port` (one host at a time).
    Tcp(String),
}

/// The robot's end of the link.
trait Port {
    /// Reads what arrived, waiting at most `timeout`; 0 = nothing.
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> usize;
    /// Writes a whole frame or nothing (false: dropped, nobody reads).
    fn write(&mut self, bytes: &[u8]) -> bool;
    /// A new host attached since the last call (its stream starts afresh).
    fn fresh(&mut self) -> bool {
        false
    }
}

fn poll(fd: i32, events: i16, timeout: Duration) -> bool {
    let mut p = libc::pollfd {
        fd,
        events,
        revents: 0,
    };
    // SAFETY: one valid pollfd.
    let n = unsafe { libc::poll(&mut p, 1, timeout.as_millis().min(i32::MAX as u128) as i32) };
    n == 1 && p.revents & events != 0
}

struct PtyPort {
    pty: Pty,
    /// A frame was cut short: the next write starts with a delimiter so the host resyncs.
    resync: bool,
}

impl Port for PtyPort {
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> usize {
        if !poll(self.pty.fd(), libc::POLLIN, timeout) {
            return 0;
        }
        // SAFETY: buf is valid for buf.len() bytes.
        let n = unsafe { libc::read(self.pty.fd(), buf.as_mut_ptr().cast(), buf.len()) };
        n.max(0) as usize
    }

    fn write(&mut self, bytes: &[u8]) -> bool {
        let mut data = Vec::with_capacity(bytes.len() + 1);
        if self.resync {
            data.push(0);
        }
        data.extend_from_slice(bytes);
        let mut at = 0;
        while at < data.len() {
            // SAFETY: the slice is valid for its length.
            let n =
                unsafe { libc::write(self.pty.fd(), data[at..].as_ptr().cast(), data.len() - at) };
            if n > 0 {
                at += n as usize;
                continue;
            }
            // Full: nobody reads. Wait a little, then give the frame up.
            if !poll(self.pty.fd(), libc::POLLOUT, Duration::from_millis(20)) {
                self.resync = at > 0;
                return false;
            }
        }
        self.resync = false;
        true
    }
}

struct TcpPort {
    listener: std::net::TcpListener,
    client: Option<std::net::TcpStream>,
    decoder_reset: bool,
}

impl Port for TcpPort {
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> usize {
        use std::io::Read;
        if self.client.is_none() {
            use std::os::fd::AsRawFd;
            if poll(self.listener.as_raw_fd(), libc::POLLIN, timeout) {
                if let Ok((s, _)) = self.listener.accept() {
                    let _ = s.set_nodelay(true);
                    self.client = Some(s);
                    self.decoder_reset = true;
                }
            }
            return 0;
        }
        let c = self.client.as_mut().expect("a client");
        let _ = c.set_read_timeout(Some(timeout.max(Duration::from_millis(1))));
        match c.read(buf) {
            Ok(0) => {
                self.client = None;
                0
            }
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                0
            }
            Err(_) => {
                self.client = None;
                0
            }
        }
    }

    fn fresh(&mut self) -> bool {
        std::mem::take(&mut self.decoder_reset)
    }

    fn write(&mut self, bytes: &[u8]) -> bool {
        use std::io::Write;
        let Some(c) = self.client.as_mut() else {
            return false;
        };
        if c.write_all(bytes).is_err() {
            self.client = None;
            return false;
        }
        true
    }
}

/// Serves `config`'s world at `serve` until `stop()` is true; goal lines go to `out`.
pub fn serve(
    config: SimConfig,
    serve: &Serve,
    options: EmulatorOptions,
    out: &mut dyn Write,
    stop: &dyn Fn() -> bool,
) -> Result<EmulatorReport, SerialError> {
    serve_with(config, serve, options, None, out, stop)
}

/// Serves `config`'s world at `serve` with `policy` on the robot, until `stop()` is true: the
/// robot drives itself from its first frame, host or no host, paced by `options.speed`
/// (`lockstep` does not apply: nothing answers its frames). Once a host connected, each frame
/// is followed by the robot's decision at it ([`Message::Decision`]; motors off, behavior
/// 255, while it waits at a goal). A goal stops it until a host begins the next episode:
/// then the world is reset, `policy.reset()` called and the reset acknowledged, as
/// [`serve`]'s robot does. A host's motor commands and stops are ignored (counted).
pub fn serve_onboard(
    config: SimConfig,
    serve: &Serve,
    options: EmulatorOptions,
    policy: &mut dyn OnboardPolicy,
    out: &mut dyn Write,
    stop: &dyn Fn() -> bool,
) -> Result<EmulatorReport, SerialError> {
    if options.lockstep || options.hostile {
        return Err(SerialError::InvalidConfig {
            key: "--onboard".into(),
            reason: "a robot that drives itself keeps its own clock: not with --lockstep or \
                     --hostile"
                .into(),
        });
    }
    serve_with(config, serve, options, Some(policy), out, stop)
}

fn serve_with(
    config: SimConfig,
    serve: &Serve,
    options: EmulatorOptions,
    mut policy: Option<&mut dyn OnboardPolicy>,
    out: &mut dyn Write,
    stop: &dyn Fn() -> bool,
) -> Result<EmulatorReport, SerialError> {
    if !(options.speed.is_finite() && options.speed > 0.0 && options.speed <= 1000.0) {
        return Err(SerialError::InvalidConfig {
            key: "--speed".into(),
            reason: format!("must be in (0, 1000], got {}", options.speed),
        });
    }
    let mut port: Box<dyn Port> = match serve {
        Serve::Pty(path) => {
            let pty = Pty::open(path)?;
            let _ = writeln!(
                out,
                "serving on {} -> {}",
                path.display(),
                pty.slave_path().display()
            );
            Box::new(PtyPort { pty, resync: false })
        }
        Serve::Tcp(addr) => {
            let listener = std::net::TcpListener::bind(addr)
                .map_err(|e| SerialError::Emulator(format!("listening on {addr}: {e}")))?;
            let local = listener
                .local_addr()
                .map_err(|e| SerialError::Emulator(e.to_string()))?;
            let _ = writeln!(out, "serving on tcp://{local}");
            Box::new(TcpPort {
                listener,
                client: None,
                decoder_reset: false,
            })
        }
    };
    let _ = out.flush();
    if options.hostile && options.lockstep {
        return Err(SerialError::InvalidConfig {
            key: "--hostile".into(),
            reason: "the hostile cycle keeps the clock's time (bursts, silences): not with \
                     --lockstep"
                .into(),
        });
    }
    let mut robot = EmulatedRobot::new(config, options);
    if let Some(p) = policy.as_mut() {
        robot = robot.self_driving();
        p.reset();
        robot.report.policy_resets += 1;
    }
    let mut hostile = robot
        .options
        .hostile
        .then(|| Hostile::new(robot.hello(), robot.options.hostile_cycles));
    let mut decoder = Decoder::new();
    let mut msgs = Vec::new();
    let mut buf = [0u8; 4096];
    let period = robot.wall_period();
    let mut next = Instant::now() + period;
    let lockstep = robot.options.lockstep;
    let watchdog = robot.options.watchdog;
    let mut last_sent = Instant::now();
    while !stop() {
        let now = Instant::now();
        // In lockstep a moving robot's next frame waits for the last one's command (or the
        // watchdog), not for the clock.
        let paced = !(lockstep && robot.streaming() && !robot.at_goal());
        let due = if paced {
            now >= next
        } else {
            robot.answered() || now >= last_sent + watchdog
        };
        if due {
            let (frame, goal) = robot.tick(now);
            if let Some(g) = goal {
                let _ = writeln!(out, "{g}");
                let _ = out.flush();
            }
            // A robot that drives itself: its policy steps every frame of an episode (the
            // frame sensed at a goal, and those while it waits there, belong to none).
            let decision = policy.as_mut().map(|p| {
                if robot.at_goal() {
                    // Its own decision: motors off (the watchdog is fed by it as by a step).
                    robot.last_command = Some(now);
                    robot.stopped_by_watchdog = false;
                    let off = MotorCommand::off(frame.seq);
                    RobotDecision {
                        seq: frame.seq,
                        behavior: off.behavior,
                        ..Default::default()
                    }
                } else {
                    let step = p.step(&frame);
                    robot.drive(&step, now);
                    step.decision(frame.seq)
                }
            });
            let mut silence = None;
            if robot.streaming() {
                let mut frame = frame;
                let seq = frame.seq;
                let mut after = After::Nothing;
                if let Some(h) = hostile.as_mut() {
                    let (a, ended) = h.frame(&mut frame);
                    after = a;
                    if ended {
                        let _ = writeln!(out, "hostile cycle={}", h.report.cycles);
                        let _ = out.flush();
                    }
                }
                let faults = robot
                    .options
                    .faults_every
                    .is_some_and(|n| n > 0 && seq % n == n - 1);
                if faults {
                    port.write(&fault_burst(&frame));
                }
                let mut wire = Message::Sensors(frame).to_wire();
                if let Some(d) = decision {
                    // Right after its frame, in the same write: the host reads them together.
                    Message::Decision(d).encode(&mut wire);
                }
                let went = port.write(&wire);
                if went {
                    last_sent = Instant::now();
                    robot.sent(seq, last_sent);
                } else {
                    robot.report.frames_dropped += 1;
                }
                if let Some(h) = hostile.as_mut() {
                    h.sent(went);
                    match after {
                        After::Nothing => {}
                        After::Burst(n) => {
                            // As fast as the link takes them; a second at most (a pty whose
                            // reader stalls makes each write wait).
                            let t = Instant::now();
                            let mut k = 0;
                            while k < n && t.elapsed() < Duration::from_secs(1) {
                                if !port.write(&wire) {
                                    break;
                                }
                                k += 1;
                            }
                            h.burst_done(k, t.elapsed());
                        }
                        After::Silence(d) => silence = Some(d),
                    }
                }
            }
            next += period;
            // Far behind (the machine stalled, or lockstep ran ahead of the clock): skip the
            // missed frames instead of bursting.
            if next < now {
                next = now + period;
            }
            if let Some(d) = silence {
                next = Instant::now() + d;
            }
            continue;
        }
        let until = if paced { next } else { last_sent + watchdog };
        let n = port.read(
            &mut buf,
            until
                .saturating_duration_since(now)
                .min(Duration::from_millis(100)),
        );
        if port.fresh() {
            decoder.reset();
        }
        if n == 0 {
            continue;
        }
        decoder.push(&buf[..n], &mut msgs);
        let now = Instant::now();
        for m in msgs.drain(..) {
            let connects = robot.report.connects;
            let begun = robot.report.episodes_begun;
            let answers = robot.handle(m, now);
            if robot.report.episodes_begun != begun {
                if let Some(p) = policy.as_mut() {
                    // The person carried it back: `engram_policy_reset()` before the ack.
                    p.reset();
                    robot.report.policy_resets += 1;
                }
            }
            for answer in answers {
                port.write(&answer.to_wire());
            }
            if robot.report.connects != connects {
                if let Some(h) = hostile.as_mut() {
                    h.restart();
                }
            }
        }
    }
    let mut report = robot.report(*decoder.counters());
    report.hostile = hostile.map(|h| h.report);
    Ok(report)
}
