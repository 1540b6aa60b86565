//! `engram view` serves a running pipeline over the Foxglove WebSocket protocol: clients that
//! speak `foxglove.websocket.v1` get the channels and decode the live messages (a Rust client
//! always; Python's `websockets` + `mcap-ros2-support` when ENGRAM_PYTHON is set); a client
//! that stops reading is dropped for and never holds the pipeline back.

mod common;

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::*;
use engram_bus::schema::{Channel, Message as BusMessage};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

/// `engram view` of `pipeline` on a free port: the child and its `ws://` URL (from its first
/// line). Its stdout is drained to a buffer the caller gets back from [`stop_view`].
fn start_view(pipeline: &str) -> (Child, String, std::thread::JoinHandle<String>) {
    let mut child = engram()
        .args(["view", "--pipeline", pipeline, "--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    out.read_line(&mut first).unwrap();
    let url = first
        .split_whitespace()
        .find(|w| w.starts_with("ws://"))
        .unwrap_or_else(|| panic!("no ws:// address in {first:?}"))
        .to_string();
    let rest = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut out, &mut s).unwrap();
        s
    });
    (child, url, rest)
}

/// Ctrl-C to the view; its exit status and summary.
fn stop_view(
    mut child: Child,
    rest: std::thread::JoinHandle<String>,
) -> (std::process::ExitStatus, String) {
    signal(child.id() as i32, libc::SIGINT);
    let status = wait_exit(&mut child, Duration::from_secs(20));
    (status, rest.join().unwrap())
}

/// A figure after `label` in the view's summary, e.g. `sent` in "… 12 messages sent, …".
fn figure_before(summary: &str, label: &str) -> u64 {
    summary
        .split(label)
        .next()
        .and_then(|s| s.split_whitespace().last())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no `{label}` figure in {summary}"))
}

fn connect(url: &str, subprotocol: Option<&str>) -> tungstenite::Result<WebSocket<TcpStream>> {
    let mut request = url.into_client_request().unwrap();
    if let Some(p) = subprotocol {
        request
            .headers_mut()
            .insert("Sec-WebSocket-Protocol", p.parse().unwrap());
    }
    let addr = url.trim_start_matches("ws://");
    let stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    tungstenite::client(request, stream)
        .map(|(ws, _)| ws)
        .map_err(|e| match e {
            tungstenite::HandshakeError::Failure(e) => e,
            tungstenite::HandshakeError::Interrupted(_) => panic!("interrupted handshake"),
        })
}

fn next_text(ws: &mut WebSocket<TcpStream>) -> serde_json::Value {
    loop {
        match ws.read().unwrap() {
            Message::Text(t) => return serde_json::from_str(&t).unwrap(),
            Message::Binary(_) => continue,
            other => panic!("unexpected {other:?}"),
        }
    }
}

/// An endless lockstep run of pipeline `name`: as fast as the machine allows.
fn endless_lockstep(name: &str) -> Child {
    engram()
        .arg("run")
        .arg(config())
        .args(["--set", &format!("pipeline.name={name}"), "--episodes", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The seq of the next `sensors` frame on the bus (via `engram echo`); fails the test, with
/// what the run said, if none comes within 30 s.
fn current_seq(name: &str, run: &mut Child) -> u64 {
    let mut echo = engram()
        .args(["echo", "sensors", "--pipeline", name, "--count", "1"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while echo.try_wait().unwrap().is_none() {
        if started.elapsed() > Duration::from_secs(30) {
            let _ = echo.kill();
            let _ = echo.wait();
            let status = run.try_wait().unwrap();
            let _ = run.kill();
            let (out, err) = output_of(run);
            panic!("no sensors frame within 30 s; the run: {status:?}\n{out}\n{err}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let (text, _) = output_of(&mut echo);
    text.split("seq: ")
        .nth(1)
        .and_then(|s| s.split(['\n', ',']).next())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or_else(|| panic!("no seq in {text:?}"))
}

fn stop_run(mut run: Child, name: &str) {
    signal(run.id() as i32, libc::SIGINT);
    wait_exit(&mut run, Duration::from_secs(30));
    assert_eq!(leftovers(name), Vec::<PathBuf>::new());
}

#[test]
fn a_foxglove_client_gets_the_channels_and_decodes_live_sensor_frames() {
    let name = unique("view");
    let run = endless_run(&name, &[]);
    wait_up(&name, &["sim", "aravq", "executor"]);
    let (view, url, rest) = start_view(&name);

    // Without the subprotocol the handshake is refused.
    match connect(&url, None) {
        Err(tungstenite::Error::Http(r)) => assert_eq!(r.status(), 400),
        other => panic!("expected HTTP 400, got {:?}", other.map(|_| ())),
    }

    let mut ws = connect(&url, Some("foxglove.websocket.v1")).unwrap();
    let info = next_text(&mut ws);
    assert_eq!(info["op"], "serverInfo");
    assert_eq!(info["metadata"]["pipeline"], name.as_str());
    let adv = next_text(&mut ws);
    assert_eq!(adv["op"], "advertise");
    let channels = adv["channels"].as_array().unwrap();
    // Seven topics, then the four scene channels.
    assert_eq!(channels.len(), 11);
    let sensors = channels.iter().find(|c| c["topic"] == "/sensors").unwrap();
    assert_eq!(sensors["encoding"], "cdr");
    assert_eq!(sensors["schemaName"], "engram_msgs/msg/SensorFrame");
    let id_of = |topic: &str| channels.iter().find(|c| c["topic"] == topic).unwrap()["id"].clone();
    let maze = channels
        .iter()
        .find(|c| c["topic"] == "/scene/maze")
        .unwrap();
    assert_eq!(maze["schemaName"], "visualization_msgs/msg/MarkerArray");

    // A request the server cannot parse is answered with a warning, and nothing breaks.
    ws.send(Message::text("{\"op\": \"subscribe\"}")).unwrap();
    let warning = next_text(&mut ws);
    assert_eq!(warning["op"], "status");
    assert_eq!(warning["level"], 1);
    assert!(warning["message"]
        .as_str()
        .unwrap()
        .contains("subscriptions"));

    let subscribe = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [{"id": 42, "channelId": sensors["id"]}],
    });
    ws.send(Message::text(subscribe.to_string())).unwrap();
    let mut last = None;
    for _ in 0..20 {
        let frame = loop {
            match ws.read().unwrap() {
                Message::Binary(b) => break b,
                Message::Text(t) => panic!("unexpected {t}"),
                _ => continue,
            }
        };
        assert_eq!(frame[0], 1, "messageData opcode");
        assert_eq!(u32::from_le_bytes(frame[1..5].try_into().unwrap()), 42);
        let stamp = u64::from_le_bytes(frame[5..13].try_into().unwrap());
        let BusMessage::Sensors { header, values } =
            BusMessage::decode(Channel::Sensors, &frame[13..]).unwrap()
        else {
            panic!("not a sensors message");
        };
        assert_eq!(header.stamp_ns, stamp);
        assert_eq!(values.len(), 5);
        assert!(values.iter().all(|v| (0.0..=1.0).contains(v)), "{values:?}");
        if let Some(prev) = last {
            assert!(header.seq > prev, "seq {} after {prev}", header.seq);
        }
        last = Some(header.seq);
    }
    ws.close(None).unwrap();
    drop(ws);

    // The scene, live: the latched maze at once on subscribing (the view joined mid-episode),
    // then a transform map -> base_link per frame.
    let mut ws = connect(&url, Some("foxglove.websocket.v1")).unwrap();
    next_text(&mut ws);
    next_text(&mut ws);
    let subscribe = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [{"id": 1, "channelId": id_of("/scene/maze")},
                          {"id": 2, "channelId": id_of("/tf")}],
    });
    ws.send(Message::text(subscribe.to_string())).unwrap();
    let (mut mazes, mut transforms) = (0, 0);
    while transforms < 10 {
        let Message::Binary(frame) = ws.read().unwrap() else {
            continue;
        };
        let body = &frame[13..];
        match u32::from_le_bytes(frame[1..5].try_into().unwrap()) {
            1 => {
                // Fourteen markers: eight walls, two goals, the lamp, the label, the robot's
                // body and heading.
                assert_eq!(u32::from_le_bytes(body[4..8].try_into().unwrap()), 14);
                mazes += 1;
            }
            2 => {
                assert!(body.windows(10).any(|w| w == b"base_link\0"));
                transforms += 1;
            }
            other => panic!("subscription {other}"),
        }
        if transforms == 1 {
            assert_eq!(mazes, 1, "the latched maze comes first");
        }
    }

    // The status text is latched too (drawn only when it changes): with the source stopped,
    // so nothing new is drawn, a client that joins now still gets the current text at once.
    let sims = pids_of(&name, Some("sim"));
    assert_eq!(sims.len(), 1, "one sim node: {sims:?}");
    signal(sims[0], libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(300));
    let mut late = connect(&url, Some("foxglove.websocket.v1")).unwrap();
    next_text(&mut late);
    next_text(&mut late);
    let status = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [{"id": 7, "channelId": id_of("/scene/status")}],
    });
    late.send(Message::text(status.to_string())).unwrap();
    let latched = loop {
        match late.read() {
            Ok(Message::Binary(frame)) => break frame,
            Ok(_) => continue,
            Err(e) => {
                signal(sims[0], libc::SIGCONT);
                panic!("no latched /scene/status for a late client: {e}");
            }
        }
    };
    signal(sims[0], libc::SIGCONT);
    assert_eq!(u32::from_le_bytes(latched[1..5].try_into().unwrap()), 7);
    assert!(
        latched.windows(8).any(|w| w == b"episode "),
        "the status text: {:?}",
        String::from_utf8_lossy(&latched)
    );
    late.close(None).unwrap();
    drop(late);
    ws.close(None).unwrap();
    drop(ws);

    // A client that vanishes mid-stream (no close handshake, its socket reset) costs the view
    // nothing but its thread: the next client is served as before.
    for _ in 0..3 {
        let mut ws = connect(&url, Some("foxglove.websocket.v1")).unwrap();
        let all = serde_json::json!({
            "op": "subscribe",
            "subscriptions": (1..=6).map(|c| serde_json::json!({"id": c, "channelId": c}))
                .collect::<Vec<_>>(),
        });
        ws.send(Message::text(all.to_string())).unwrap();
        while !matches!(ws.read().unwrap(), Message::Binary(_)) {}
        let linger = libc::linger {
            l_onoff: 1,
            l_linger: 0,
        };
        // SAFETY: setsockopt on the open socket of `ws`; SO_LINGER 0 makes close() send RST.
        unsafe {
            libc::setsockopt(
                std::os::fd::AsRawFd::as_raw_fd(ws.get_ref()),
                libc::SOL_SOCKET,
                libc::SO_LINGER,
                (&linger as *const libc::linger).cast(),
                std::mem::size_of::<libc::linger>() as libc::socklen_t,
            );
        }
        drop(ws);
    }
    std::thread::sleep(Duration::from_millis(300));
    let mut ws = connect(&url, Some("foxglove.websocket.v1")).unwrap();
    assert_eq!(next_text(&mut ws)["op"], "serverInfo");
    ws.close(None).unwrap();
    drop(ws);

    // Python's websockets, decoding with mcap-ros2-support from the advertised schemas.
    if let Some(python) = std::env::var_os("ENGRAM_PYTHON") {
        let has = Command::new(&python)
            .args(["-c", "import websockets, mcap_ros2"])
            .status()
            .unwrap();
        assert!(
            has.success(),
            "ENGRAM_PYTHON lacks websockets or mcap-ros2-support: pip install websockets mcap-ros2-support"
        );
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/foxglove_client.py");
        let out = Command::new(&python)
            .arg(script)
            .arg(&url)
            .args(["--messages", "50"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        let seen: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(seen["pipeline"], name.as_str());
        assert!(seen["counts"]["/sensors"].as_u64().unwrap() >= 50, "{seen}");
        assert!(
            seen["counts"]["/odometry"].as_u64().unwrap() >= 50,
            "{seen}"
        );
        assert!(seen["counts"]["/tf"].as_u64().unwrap() >= 50, "{seen}");
        assert!(
            seen["counts"]["/scene/maze"].as_u64().unwrap() >= 1,
            "{seen}"
        );
    } else {
        common::skip(
            "tests/view.rs: Python's websockets client decodes the Foxglove stream",
            "ENGRAM_PYTHON is not set",
            "eval \"$(.ci/python-venv)\"",
        );
    }

    // The run ends; the view sees its launcher go and ends too, leaving nothing behind.
    let mut run = run;
    signal(run.id() as i32, libc::SIGINT);
    wait_exit(&mut run, Duration::from_secs(30));
    let mut view = view;
    let status = wait_exit(&mut view, Duration::from_secs(20));
    let summary = rest.join().unwrap();
    assert!(status.success(), "{summary}");
    assert!(
        summary.contains(&format!("pipeline {name} stopped")),
        "{summary}"
    );
    assert_eq!(leftovers(&name), Vec::<PathBuf>::new());
    // The Rust client, the scene's, the late one of the status, the three that vanished, the
    // one after them, and Python's.
    let clients = if std::env::var_os("ENGRAM_PYTHON").is_some() {
        8
    } else {
        7
    };
    assert_eq!(figure_before(&summary, "clients"), clients, "{summary}");
    assert!(figure_before(&summary, "messages sent") >= 20, "{summary}");
}

#[test]
fn a_client_that_stops_reading_is_dropped_for_and_never_holds_the_pipeline_back() {
    let name = unique("viewslow");
    let mut run = endless_lockstep(&name);
    wait_up(&name, &["sim", "aravq", "executor"]);
    let (view, url, rest) = start_view(&name);
    let mut ws = connect(&url, Some("foxglove.websocket.v1")).unwrap();
    // A small receive buffer, so the kernel holds little of what the client does not read.
    let small: libc::c_int = 4096;
    // SAFETY: setsockopt on the open socket of `ws` with a c_int option of its size.
    let rc = unsafe {
        libc::setsockopt(
            std::os::fd::AsRawFd::as_raw_fd(ws.get_ref()),
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            (&small as *const libc::c_int).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    assert_eq!(rc, 0);
    let subscribe = serde_json::json!({
        "op": "subscribe",
        "subscriptions": (1..=6).map(|c| serde_json::json!({"id": c, "channelId": c}))
            .collect::<Vec<_>>(),
    });
    ws.send(Message::text(subscribe.to_string())).unwrap();
    // From here on the client reads nothing: its socket, the view's unsent bytes and its queue
    // fill up within a second of lockstep frames.
    let started = Instant::now();
    let before = current_seq(&name, &mut run);
    std::thread::sleep(Duration::from_secs(6));
    let after = current_seq(&name, &mut run);
    // The pipeline goes on (debug build, two loaded cores: hundreds of frames a second).
    assert!(
        after > before + 300,
        "frames {before} → {after} in {:?} with a stalled client",
        started.elapsed()
    );
    let (status, summary) = stop_view(view, rest);
    assert!(status.success(), "{summary}");
    assert!(
        figure_before(&summary, "dropped for slow clients") > 0,
        "{summary}"
    );
    drop(ws);
    stop_run(run, &name);
}

#[test]
fn a_port_in_use_or_a_bad_pipeline_name_is_a_clear_error() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let out = engram()
        .args(["view", "--pipeline", "tmaze", "--port", &port])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("cannot listen on 127.0.0.1:{port}")),
        "{err}"
    );
    let out = engram()
        .args(["view", "--pipeline", "No Such", "--port", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("`No Such`"), "{err}");
}

#[test]
fn run_with_view_serves_the_pipeline_while_it_runs_and_a_taken_port_stops_the_run() {
    let name = unique("runview");
    let mut run = endless_run(&name, &["--view", "0"]);
    let mut err = BufReader::new(run.stderr.take().unwrap());
    let mut line = String::new();
    while !line.contains("ws://") {
        line.clear();
        assert!(err.read_line(&mut line).unwrap() > 0, "no view address");
    }
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("ws://"))
        .unwrap()
        .to_string();
    let drain = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut err, &mut s).unwrap();
        s
    });
    let mut ws = connect(&url, Some("foxglove.websocket.v1")).unwrap();
    assert_eq!(next_text(&mut ws)["metadata"]["pipeline"], name.as_str());
    assert_eq!(next_text(&mut ws)["op"], "advertise");
    ws.send(Message::text(
        r#"{"op":"subscribe","subscriptions":[{"id":5,"channelId":2}]}"#,
    ))
    .unwrap();
    let frame = loop {
        if let Message::Binary(b) = ws.read().unwrap() {
            break b;
        }
    };
    assert!(matches!(
        BusMessage::decode(Channel::Odometry, &frame[13..]).unwrap(),
        BusMessage::Odometry(_)
    ));
    drop(ws);
    signal(run.id() as i32, libc::SIGINT);
    wait_exit(&mut run, Duration::from_secs(30));
    let err = drain.join().unwrap();
    assert!(err.contains("1 clients"), "{err}");
    assert_eq!(leftovers(&name), Vec::<PathBuf>::new());

    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    // An endless run: only the view's failure can end it.
    let mut run = endless_run(&name, &["--view", &port]);
    let status = wait_exit(&mut run, Duration::from_secs(30));
    assert_eq!(status.code(), Some(1));
    let (_, err) = output_of(&mut run);
    assert!(
        err.contains("node view") && err.contains(&format!("cannot listen on 127.0.0.1:{port}")),
        "{err}"
    );
    assert_eq!(leftovers(&name), Vec::<PathBuf>::new());
}

#[test]
fn the_view_subscribes_only_to_the_topics_a_client_watches() {
    let name = unique("view-subs");
    let mut run = endless_run(&name, &[]);
    wait_up(&name, &["sim", "aravq", "executor", "explore"]);
    // Frames flow: every node of the pipeline has subscribed (and the echo has gone again).
    current_seq(&name, &mut run);
    let bus = engram_bus::Bus::open(&name, "test").unwrap();
    let count = |c| engram_bus::subscriber_count(&bus, c).unwrap();
    let (sensors, episode) = (count(Channel::Sensors), count(Channel::Episode));
    assert_eq!(sensors, 3, "aravq, executor, policy");
    let (view, url, rest) = start_view(&name);

    // No client: the view is a subscriber of `episode` only (for the latched maze), so a
    // pipeline nobody watches pays for nothing else.
    wait_for(Duration::from_secs(10), "the view on episode", || {
        count(Channel::Episode) == episode + 1
    });
    assert_eq!(count(Channel::Sensors), sensors);

    let mut ws = connect(&url, Some("foxglove.websocket.v1")).unwrap();
    next_text(&mut ws);
    let adv = next_text(&mut ws);
    let id = adv["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["topic"] == "/sensors")
        .unwrap()["id"]
        .clone();
    let sub = serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": id}]});
    ws.send(Message::text(sub.to_string())).unwrap();
    while !matches!(ws.read().unwrap(), Message::Binary(_)) {}
    assert_eq!(count(Channel::Sensors), sensors + 1, "watched: subscribed");
    ws.close(None).unwrap();
    drop(ws);
    // Gone within the client thread's poll and the bus thread's.
    wait_for(
        Duration::from_secs(10),
        "the view to let sensors go",
        || count(Channel::Sensors) == sensors,
    );

    drop(bus);
    let (status, summary) = stop_view(view, rest);
    assert!(status.success(), "{summary}");
    stop_run(run, &name);
}
