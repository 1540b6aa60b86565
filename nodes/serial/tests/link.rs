//! The host side ([`Robot`]) against the emulator on a real pty and a real TCP socket, and
//! against a hand-made robot that sends garbage: frames flow, commands come back, the watchdog
//! stops the motors, a link that dies is reported and reconnected, every bad frame is counted.

use std::io::{Read, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use engram_serial::emulator::{serve, EmulatorOptions, EmulatorReport, Serve};
use engram_serial::{Endpoint, LinkEvent, Message, MotorCommand, Robot, RobotOptions};

struct Emulator {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<EmulatorReport>>,
}

impl Emulator {
    fn start(at: Serve, options: EmulatorOptions) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let config = engram_sim::SimConfig {
            rate_hz: 50.0,
            physics_hz: 500.0,
            ..Default::default()
        };
        let thread = std::thread::spawn(move || {
            let mut out = Vec::new();
            serve(config, &at, options, &mut out, &|| {
                s.load(Ordering::Relaxed)
            })
            .unwrap()
        });
        Self {
            stop,
            thread: Some(thread),
        }
    }
    fn finish(mut self) -> EmulatorReport {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().unwrap().join().unwrap()
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A scratch directory, removed with what is in it when dropped, also when the test fails.
/// (This crate has no `tempfile`; the root tests use `tempfile::TempDir`.)
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Where the emulator links its pty for test `name`: in a scratch directory that the caller
/// keeps until the end of the test, declared before the emulator so it goes after it.
fn pty_path(name: &str) -> (Scratch, PathBuf) {
    let dir = std::env::temp_dir().join(format!("engram-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("pty");
    (Scratch(dir), path)
}

fn wait_for(path: &std::path::Path) {
    let t = Instant::now();
    while !path.exists() {
        assert!(t.elapsed() < Duration::from_secs(5), "no pty at {path:?}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn quick() -> RobotOptions {
    RobotOptions {
        hello_timeout: Duration::from_millis(800),
        backoff_min: Duration::from_millis(20),
        backoff_max: Duration::from_millis(200),
        silence_timeout: Duration::from_millis(500),
    }
}

fn frames(robot: &mut Robot, n: usize) -> Vec<engram_serial::SensorFrame> {
    let t = Instant::now();
    let mut out = Vec::new();
    while out.len() < n {
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "{:?}",
            robot.counters()
        );
        if let Some(f) = robot.next_frame(Duration::from_millis(100)) {
            out.push(f);
        }
    }
    out
}

#[test]
fn over_a_pty_frames_flow_commands_return_and_the_watchdog_stops_the_motors() {
    let (_dir, path) = pty_path("pty-flow");
    let emu = Emulator::start(Serve::Pty(path.clone()), EmulatorOptions::default());
    wait_for(&path);
    let endpoint = Endpoint::Serial {
        port: path.clone(),
        baud: 115_200,
    };
    let hello = Robot::probe(&endpoint, &quick()).unwrap();
    assert_eq!(hello.len(), 5);
    assert_eq!(hello.rate_hz, 50.0);
    let mut robot = Robot::new(endpoint, quick(), Some(hello));
    for f in frames(&mut robot, 20) {
        assert_eq!(f.values.len(), 5);
        assert!(robot.command(MotorCommand {
            seq: f.seq,
            behavior: 0,
            left: 0.1,
            right: 0.1,
        }));
    }
    // Commands stop; frames go on; after the watchdog's 500 ms the robot stands still.
    let t = Instant::now();
    while t.elapsed() < Duration::from_millis(800) {
        robot.next_frame(Duration::from_millis(50));
    }
    let last = frames(&mut robot, 3);
    assert!(
        last[2].odometry.v.abs() < 0.02,
        "still moving: {:?}",
        last[2].odometry
    );
    let report = emu.finish();
    assert!(report.commands >= 20, "{report:?}");
    assert_eq!(report.watchdog_stops, 1, "{report:?}");
    assert!(report.latency_samples >= 19, "{report:?}");
    // Only the version-1 connects the host sends beside its own (to name an old robot).
    assert_eq!(report.decode.skipped(), report.decode.wrong_version);
    assert_eq!(report.decode.last_wrong_version, 1);
    assert!(!path.exists(), "the emulator removes its link");
}

#[test]
fn a_port_in_use_by_another_host_is_refused_without_disturbing_it() {
    let (_dir, path) = pty_path("pty-in-use");
    let emu = Emulator::start(Serve::Pty(path.clone()), EmulatorOptions::default());
    wait_for(&path);
    let endpoint = Endpoint::Serial {
        port: path.clone(),
        baud: 115_200,
    };
    // Seen once in a full workspace run: this first probe found the fresh pty locked for a
    // moment (cause not found; no engram process was left). Retried, so the test is about
    // the second host below.
    let t = Instant::now();
    let hello = loop {
        match Robot::probe(&endpoint, &quick()) {
            Ok(h) => break h,
            Err(e) if t.elapsed() < Duration::from_secs(3) => {
                eprintln!("first probe: {e}; again");
                std::thread::sleep(Duration::from_millis(100));
            }
            Err(e) => panic!("{e}"),
        }
    };
    let mut first = Robot::new(endpoint.clone(), quick(), Some(hello));
    frames(&mut first, 5);
    // A second host (another pipeline's probe): refused at once, naming the port; the first
    // host's frames go on (the probe never reached the robot, so it sent no stop).
    let e = Robot::probe(&endpoint, &quick()).unwrap_err().to_string();
    assert!(
        e.contains("in use") && e.contains(path.to_str().unwrap()),
        "{e}"
    );
    frames(&mut first, 10);
    drop(first);
    // Closed: the port is free again.
    Robot::probe(&endpoint, &quick()).unwrap();
    emu.finish();
}

#[test]
fn a_pty_closed_mid_run_is_reported_and_reconnected() {
    let (_dir, path) = pty_path("pty-lost");
    let emu = Emulator::start(Serve::Pty(path.clone()), EmulatorOptions::default());
    wait_for(&path);
    let endpoint = Endpoint::Serial {
        port: path.clone(),
        baud: 115_200,
    };
    let mut robot = Robot::new(endpoint, quick(), None);
    frames(&mut robot, 5);
    emu.finish(); // unplugged
    let t = Instant::now();
    let mut events = Vec::new();
    while !events.iter().any(|e| matches!(e, LinkEvent::Lost(_))) {
        assert!(t.elapsed() < Duration::from_secs(5), "{events:?}");
        robot.next_frame(Duration::from_millis(50));
        events.extend(robot.take_events());
    }
    // Still unplugged: attempts fail with backoff, never a panic.
    let t = Instant::now();
    while t.elapsed() < Duration::from_millis(300) {
        assert!(robot.next_frame(Duration::from_millis(50)).is_none());
    }
    events.extend(robot.take_events());
    assert!(
        events.iter().any(|e| matches!(e, LinkEvent::RetryIn(..))),
        "{events:?}"
    );
    let emu = Emulator::start(Serve::Pty(path.clone()), EmulatorOptions::default());
    frames(&mut robot, 5);
    let (link, _) = robot.counters();
    assert_eq!((link.connects, link.disconnects), (2, 1), "{link:?}");
    assert!(link.failed_attempts >= 1);
    assert_eq!(link.layout_changes, 0);
    emu.finish();
}

fn free_port() -> String {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().to_string()
}

#[test]
fn a_tcp_reset_is_reported_and_reconnected() {
    let addr = free_port();
    let emu = Emulator::start(Serve::Tcp(addr.clone()), EmulatorOptions::default());
    let endpoint = Endpoint::Tcp {
        address: addr.clone(),
    };
    let mut robot = Robot::new(endpoint, quick(), None);
    frames(&mut robot, 5);
    emu.finish();
    let emu = Emulator::start(Serve::Tcp(addr), EmulatorOptions::default());
    frames(&mut robot, 5);
    let (link, _) = robot.counters();
    assert_eq!((link.connects, link.disconnects), (2, 1), "{link:?}");
    emu.finish();
}

#[test]
fn an_unreachable_robot_is_a_clear_error() {
    let e = Robot::probe(
        &Endpoint::Serial {
            port: "/nonexistent/ttyUSB9".into(),
            baud: 115_200,
        },
        &quick(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("/nonexistent/ttyUSB9"), "{e}");
}

/// A robot made by hand on TCP: it answers a connect with `hello`, then sends `stream`.
fn fake_robot(hello: Message, stream: Vec<u8>) -> (String, JoinHandle<()>) {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap().to_string();
    let t = std::thread::spawn(move || {
        let (mut s, _) = l.accept().unwrap();
        let mut b = [0u8; 64];
        let _ = s.read(&mut b); // the connect
        s.write_all(&hello.to_wire()).unwrap();
        s.write_all(&stream).unwrap();
        std::thread::sleep(Duration::from_millis(300));
    });
    (addr, t)
}

fn frame(seq: u32, n: usize) -> Message {
    Message::Sensors(engram_serial::SensorFrame {
        seq,
        stamp_us: 0,
        values: vec![0.5; n],
        odometry: Default::default(),
    })
}

fn hello(n: usize) -> engram_serial::Hello {
    engram_serial::Hello {
        rate_hz: 5.0,
        sensors: (0..n)
            .map(|i| engram_serial::SensorSpec {
                name: format!("s{i}"),
                min: 0.0,
                max: 1.0,
            })
            .collect(),
    }
}

#[test]
fn garbage_bad_crcs_short_frames_other_versions_and_a_changed_sensor_count_are_counted_and_skipped()
{
    let mut s = Vec::new();
    frame(0, 5).encode(&mut s);
    s.extend_from_slice(b"\xde\xad\xbe\xef line noise \x00");
    let mut bad = frame(1, 5).to_wire();
    bad[8] = bad[8].wrapping_add(1).max(1);
    s.extend_from_slice(&bad);
    engram_serial::cobs::encode(&[1, 3, 0], &mut s); // short
    s.push(0);
    let mut v9 = frame(2, 5).payload();
    v9[0] = 9;
    let n = v9.len();
    let crc = crc32fast::hash(&v9[..n - 4]);
    v9[n - 4..].copy_from_slice(&crc.to_le_bytes());
    engram_serial::cobs::encode(&v9, &mut s);
    s.push(0);
    frame(3, 7).encode(&mut s); // the sensor count changed mid-run
    frame(4, 5).encode(&mut s);
    let (addr, robot_thread) = fake_robot(Message::Hello(hello(5)), s);
    let mut robot = Robot::new(Endpoint::Tcp { address: addr }, quick(), None);
    let got: Vec<u32> = frames(&mut robot, 2).iter().map(|f| f.seq).collect();
    assert_eq!(got, [0, 4]);
    let (link, decode) = robot.counters();
    assert_eq!(decode.skipped(), 4, "{decode:?}");
    assert!(
        decode.bad_crc + decode.bad_cobs >= 2,
        "garbage and the damaged frame: {decode:?}"
    );
    assert_eq!(decode.short, 1, "{decode:?}");
    assert_eq!((decode.wrong_version, decode.last_wrong_version), (1, 9));
    assert_eq!(link.layout_mismatch, 1, "{link:?}");
    robot_thread.join().unwrap();
}

#[test]
fn a_robot_of_the_previous_protocol_version_is_refused_naming_both_versions() {
    // A version-1 robot: it decodes only version-1 frames, and answers a connect with its hello.
    let mut v1 = Message::Hello(hello(5)).payload();
    v1[0] = engram_serial::protocol::PREVIOUS_VERSION;
    let n = v1.len();
    let crc = crc32fast::hash(&v1[..n - 4]);
    v1[n - 4..].copy_from_slice(&crc.to_le_bytes());
    let mut wire = Vec::new();
    engram_serial::cobs::encode(&v1, &mut wire);
    wire.push(0);
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap().to_string();
    let t = std::thread::spawn(move || {
        let (mut s, _) = l.accept().unwrap();
        s.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
        let mut d = engram_serial::Decoder::new();
        let mut b = [0u8; 256];
        let mut out = Vec::new();
        let mut answered = 0;
        let deadline = Instant::now() + Duration::from_millis(900);
        while Instant::now() < deadline {
            let n = s.read(&mut b).unwrap_or(0);
            d.push(&b[..n], &mut out);
            // Every version-1 frame is "another version" to this crate's decoder.
            let v1_connects = d.counters().wrong_version;
            while answered < v1_connects {
                let _ = s.write_all(&wire);
                answered += 1;
            }
        }
        answered
    });
    let e = Robot::probe(&Endpoint::Tcp { address: addr }, &quick()).unwrap_err();
    assert!(
        e.to_string()
            .contains("protocol version 1; engram speaks version 2"),
        "{e}"
    );
    assert!(t.join().unwrap() >= 1, "the host sent a version-1 connect");
}

/// A robot made by hand on TCP that sends `stale` frames of episode 0 (values 0) after it got
/// an episode reset, then the acknowledgement, then frames of episode 1 (values 1). It ignores
/// the first reset request (lost on the way): the host must ask again.
fn stale_robot(stale: u32) -> (String, JoinHandle<u32>) {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap().to_string();
    let t = std::thread::spawn(move || {
        let (mut s, _) = l.accept().unwrap();
        s.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
        let mut d = engram_serial::Decoder::new();
        let mut b = [0u8; 256];
        let mut msgs = Vec::new();
        let (mut episode, mut seq, mut requests) = (0u32, 0u32, 0u32);
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            let n = s.read(&mut b).unwrap_or(0);
            if n == 0 && msgs.is_empty() && seq > 0 {
                // Streams as a robot does, 50 Hz.
                let mut f = frame(seq, 5);
                if let Message::Sensors(f) = &mut f {
                    f.values = vec![episode as f32; 5];
                }
                if s.write_all(&f.to_wire()).is_err() {
                    break;
                }
                seq += 1;
                continue;
            }
            d.push(&b[..n], &mut msgs);
            for m in msgs.drain(..) {
                match m {
                    Message::Connect => {
                        s.write_all(&Message::Hello(hello(5)).to_wire()).unwrap();
                        seq = seq.max(1);
                    }
                    Message::Episode { episode: e } => {
                        requests += 1;
                        if requests == 1 {
                            continue; // lost
                        }
                        if e != episode {
                            for _ in 0..stale {
                                let mut f = frame(seq, 5);
                                if let Message::Sensors(f) = &mut f {
                                    f.values = vec![episode as f32; 5];
                                }
                                s.write_all(&f.to_wire()).unwrap();
                                seq += 1;
                            }
                            episode = e;
                        }
                        s.write_all(&Message::EpisodeAck { episode: e }.to_wire())
                            .unwrap();
                    }
                    _ => {}
                }
            }
        }
        requests
    });
    (addr, t)
}

#[test]
fn frames_between_an_episode_reset_and_its_acknowledgement_are_never_the_new_episodes() {
    let (addr, t) = stale_robot(4);
    let mut robot = Robot::new(Endpoint::Tcp { address: addr }, quick(), None);
    for f in frames(&mut robot, 3) {
        assert_eq!(f.values, [0.0; 5]);
    }
    robot.begin_episode(1);
    assert!(robot.resetting());
    let after = frames(&mut robot, 20);
    assert!(!robot.resetting());
    for f in &after {
        assert_eq!(f.values, [1.0; 5], "a frame of episode 0 passed: {f:?}");
    }
    let (link, _) = robot.counters();
    assert_eq!(link.acks, 1, "{link:?}");
    // The 4 stale frames, and the frames it streamed while the first request was lost.
    assert!(link.before_ack >= 4, "{link:?}");
    drop(robot);
    assert!(t.join().unwrap() >= 2, "the lost request was sent again");
}

#[test]
fn a_robot_that_comes_back_with_another_layout_has_its_frames_skipped() {
    let mut s = Vec::new();
    frame(0, 5).encode(&mut s);
    Message::Hello(hello(7)).encode(&mut s); // rebooted with another firmware
    frame(1, 7).encode(&mut s);
    frame(2, 7).encode(&mut s);
    let (addr, t) = fake_robot(Message::Hello(hello(5)), s);
    let mut robot = Robot::new(Endpoint::Tcp { address: addr }, quick(), None);
    assert_eq!(frames(&mut robot, 1)[0].seq, 0);
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(200) {
        assert!(robot.next_frame(Duration::from_millis(20)).is_none());
    }
    let (link, _) = robot.counters();
    assert_eq!(
        (link.layout_changes, link.layout_mismatch),
        (1, 2),
        "{link:?}"
    );
    assert!(robot
        .take_events()
        .iter()
        .any(|e| matches!(e, LinkEvent::LayoutChanged(m) if m.contains("7 sensors"))));
    t.join().unwrap();
}

/// The first host holds the robot while a driver thread keeps it reading (and reconnecting);
/// the emulator is stopped and started again `reps` times, and at each restart a second host
/// tries the port twice: while the robot is gone and at once when it is back (racing the
/// first host's reconnect). Two threads spin meanwhile: the race runs under load.
fn race_while_reconnecting(serve: Serve, endpoint: Endpoint, wait: impl Fn(), reps: u64) {
    use std::sync::atomic::AtomicU64;
    let mut emu = Emulator::start(serve.clone(), EmulatorOptions::default());
    wait();
    let mut first = Robot::new(endpoint.clone(), quick(), None);
    first.claim("pipeline first").unwrap();
    frames(&mut first, 3);
    let stop = Arc::new(AtomicBool::new(false));
    let connects = Arc::new(AtomicU64::new(1));
    let (s, c) = (stop.clone(), connects.clone());
    let driver = std::thread::spawn(move || {
        while !s.load(Ordering::Relaxed) {
            first.next_frame(Duration::from_millis(20));
            c.store(first.counters().0.connects, Ordering::Relaxed);
        }
        first
    });
    let load: Vec<_> = (0..2)
        .map(|_| {
            let s = stop.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !s.load(Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();
    let refused = |when: &str| {
        let e = Robot::probe(&endpoint, &quick())
            .expect_err("the second host must be refused")
            .to_string();
        assert!(
            e.contains("in use by pid") && e.contains("pipeline first"),
            "{when}: {e}"
        );
    };
    for rep in 0..reps {
        emu.finish();
        refused(&format!("rep {rep}, robot gone"));
        emu = Emulator::start(serve.clone(), EmulatorOptions::default());
        refused(&format!("rep {rep}, robot back"));
        let t = Instant::now();
        while connects.load(Ordering::Relaxed) < rep + 2 {
            assert!(
                t.elapsed() < Duration::from_secs(10),
                "rep {rep}: no reconnect"
            );
            refused(&format!("rep {rep}, first reconnecting"));
        }
    }
    stop.store(true, Ordering::Relaxed);
    let first = driver.join().unwrap();
    for l in load {
        l.join().unwrap();
    }
    let (link, _) = first.counters();
    assert_eq!(link.connects, reps + 1, "{link:?}");
    // The first host still has the robot; once it lets go, the port is free.
    drop(first);
    Robot::probe(&endpoint, &quick()).unwrap();
    emu.finish();
}

#[test]
fn a_second_host_is_refused_while_the_first_reconnects_over_a_pty_every_time() {
    let (_dir, path) = pty_path("pty-race");
    let endpoint = Endpoint::Serial {
        port: path.clone(),
        baud: 115_200,
    };
    race_while_reconnecting(Serve::Pty(path.clone()), endpoint, || wait_for(&path), 30);
}

#[test]
fn a_second_host_is_refused_while_the_first_reconnects_over_tcp_every_time() {
    let addr = free_port();
    let endpoint = Endpoint::Tcp {
        address: addr.clone(),
    };
    race_while_reconnecting(Serve::Tcp(addr), endpoint, || (), 30);
}
