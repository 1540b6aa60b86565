//! Lockstep throughput with `engram view` attached: no view; a view with a Foxglove-protocol
//! client subscribed to every topic and the scene and reading everything; a view whose client
//! has left.
//!
//! `cargo bench -p engram --bench view` runs an endless lockstep pipeline per case, measures its
//! frames/s over a window (the `sensors` seq from `engram echo` at both ends), rounds of the
//! three cases interleaved so all see the same machine load, and prints every figure and the
//! medians. `VIEW_RUNS` (default 5) and `VIEW_WINDOW_S` (default 5) change the size.

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

fn engram() -> Command {
    Command::new(env!("CARGO_BIN_EXE_engram"))
}

fn env_u64(key: &str, default: u64) -> u64 {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.len() % 2 == 1 {
        s[s.len() / 2]
    } else {
        (s[s.len() / 2 - 1] + s[s.len() / 2]) / 2.0
    }
}

/// The seq of the next `sensors` frame, if the pipeline is up.
fn seq(pipeline: &str) -> Option<u64> {
    let out = engram()
        .args(["echo", "sensors", "--pipeline", pipeline, "--count", "1"])
        .output()
        .ok()?;
    String::from_utf8_lossy(&out.stdout)
        .split("seq: ")
        .nth(1)?
        .split(['\n', ','])
        .next()?
        .trim()
        .parse()
        .ok()
}

/// True once every topic's service exists (`engram topics`, which joins nothing).
fn up(pipeline: &str) -> bool {
    let out = engram()
        .args(["topics", "--pipeline", pipeline])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    [
        "sensors", "odometry", "events", "actions", "motor", "episode",
    ]
    .iter()
    .all(|t| text.contains(&format!("engram/{pipeline}/{t} ")))
}

fn stop(mut child: Child) {
    // SAFETY: kill(2) on a child this bench started.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let _ = child.wait();
}

/// A client subscribed to every channel that reads until `stop`; counts the frames.
fn client(url: &str, stop: Arc<AtomicBool>, frames: Arc<AtomicU64>) -> std::thread::JoinHandle<()> {
    let mut request = url.into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1".parse().unwrap(),
    );
    let stream = TcpStream::connect(url.trim_start_matches("ws://")).unwrap();
    let (mut ws, _) = tungstenite::client(request, stream).unwrap();
    // Short reads from here on, so the reader sees `stop` (the handshake needs no timeout).
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    // Every topic (channels 1..=7) and the scene's four channels, as Foxglove's 3D panel with
    // the plots would.
    let all: Vec<String> = (1..=11)
        .map(|c| format!("{{\"id\":{c},\"channelId\":{c}}}"))
        .collect();
    ws.send(Message::text(format!(
        "{{\"op\":\"subscribe\",\"subscriptions\":[{}]}}",
        all.join(",")
    )))
    .unwrap();
    std::thread::spawn(move || {
        while !stop.load(Ordering::SeqCst) {
            match ws.read() {
                Ok(Message::Binary(_)) => {
                    frames.fetch_add(1, Ordering::Relaxed);
                }
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                Err(_) => break,
            }
        }
        let _ = ws.close(None);
    })
}

#[derive(Clone, Copy, PartialEq)]
enum Case {
    NoView,
    Client,
    ClientLeft,
}

/// One case: frames/s of an endless lockstep run over `window`, and the frames the client got.
fn measure(case: Case, window: Duration, round: u64) -> (f64, u64) {
    let pipeline = format!("bview{}-{round}", std::process::id());
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/sim-tmaze.toml");
    let run = engram()
        .arg("run")
        .arg(config)
        .args([
            "--set",
            &format!("pipeline.name={pipeline}"),
            "--episodes",
            "0",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Only once the launcher owns the name and its nodes are up may anyone else join (a bus
    // joined before would make the launcher refuse the name as in use).
    let started = Instant::now();
    while !up(&pipeline) {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the pipeline did not come up"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    while seq(&pipeline).is_none() {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the pipeline did not come up"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let mut view = None;
    let stop_client = Arc::new(AtomicBool::new(false));
    let frames = Arc::new(AtomicU64::new(0));
    let mut reader = None;
    if case != Case::NoView {
        let mut child = engram()
            .args(["view", "--pipeline", &pipeline, "--port", "0"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let url = line
            .split_whitespace()
            .find(|w| w.starts_with("ws://"))
            .unwrap()
            .to_string();
        reader = Some(client(&url, stop_client.clone(), frames.clone()));
        view = Some(child);
        if case == Case::ClientLeft {
            std::thread::sleep(Duration::from_secs(1));
            stop_client.store(true, Ordering::SeqCst);
            reader.take().unwrap().join().unwrap();
        }
    }
    std::thread::sleep(Duration::from_millis(500));
    let (t0, s0) = (Instant::now(), seq(&pipeline).unwrap());
    std::thread::sleep(window);
    let (t1, s1) = (Instant::now(), seq(&pipeline).unwrap());
    let got = frames.load(Ordering::Relaxed);
    stop_client.store(true, Ordering::SeqCst);
    if let Some(r) = reader {
        r.join().unwrap();
    }
    if let Some(v) = view {
        stop(v);
    }
    stop(run);
    ((s1 - s0) as f64 / (t1 - t0).as_secs_f64(), got)
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` passes nothing: run once, small.
    let quick = !std::env::args().any(|a| a == "--bench");
    let runs = if quick { 1 } else { env_u64("VIEW_RUNS", 5) };
    let window = Duration::from_secs(if quick {
        1
    } else {
        env_u64("VIEW_WINDOW_S", 5)
    });
    let cases = [
        (Case::NoView, "no view"),
        (Case::Client, "view + client reading every topic"),
        (Case::ClientLeft, "view, its client gone"),
    ];
    let mut fps: Vec<Vec<f64>> = vec![Vec::new(); cases.len()];
    for round in 0..runs {
        for (i, (case, name)) in cases.iter().enumerate() {
            let (f, got) = measure(*case, window, round * 10 + i as u64);
            println!("round {round}: {name:<36} {f:>8.0} frames/s (client got {got} messages)");
            fps[i].push(f);
        }
    }
    let base = median(&fps[0]);
    println!(
        "medians over {runs} rounds, {} s windows:",
        window.as_secs()
    );
    for (i, (_, name)) in cases.iter().enumerate() {
        let m = median(&fps[i]);
        println!(
            "  {name:<36} {m:>8.0} frames/s  ({:.2} × no view)",
            m / base
        );
    }
}
