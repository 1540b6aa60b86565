//! A bridge hop against Zenoh's own ping-pong, between two processes (two hosts, or two network
//! namespaces joined by a veth pair: `examples/across.sh` runs both in one go).
//!
//! ```text
//! across zenoh-pong <endpoint> <frames>     # terminal 1 (listens)
//! across zenoh-ping <endpoint> <frames>     # terminal 2 (connects): prints the round trips
//! across bridge-pong <endpoint> <frames>    # terminal 1
//! across bridge-ping <endpoint> <frames>    # terminal 2
//! ```
//!
//! `zenoh-*` is the equivalent of Zenoh's `z_ping` / `z_pong` with this build's `zenoh` crate:
//! the ping puts a payload the size of a bridged `sensors` frame (lossless), the pong's
//! callback puts it back at once, the ping waits for it, one at a time. `bridge-*` is the same
//! round trip through engram: the ping's bus gets a `sensors` frame (5 values), its bridge sends
//! it, the pong's bridge republishes it on the pong's bus, an echo thread answers with a
//! `motor` command of the same seq, which crosses back the same way to the ping's bus. Both
//! buses run lockstep's waits (`bus.yield_us` = 500). Half a round trip is one hop; 500 warm-up
//! round trips are not counted. Express: on for Zenoh's ping-pong (as `z_ping`'s default), off
//! for the bridge (its default, `express = false`); `ACROSS_EXPRESS=1` or `0` sets it for both
//! sides of either. `ACROSS_BRIDGE_YIELD_US=0` makes both bridges block at once on their waits,
//! as they did before issue 24.

use std::time::{Duration, Instant};

use engram_bridge::{BridgeConfig, BridgeOptions};
use engram_bus::{topics, Bus, BusOptions, ClockMode, EpisodeEvent, MotorCommand, SensorHeader};
use zenoh::qos::CongestionControl;
use zenoh::Wait;

/// Round trips before the measured ones.
const WARMUP: usize = 500;
/// Bytes of the Zenoh ping: a bridged `sensors` frame of 5 values (CDR, 64 bytes, plus its
/// type attachment, which the ping does not carry).
const PING_BYTES: usize = 64;
/// Lockstep's receive wait (`bus.yield_us` default in lockstep).
const YIELD: Duration = Duration::from_micros(500);

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage =
        "usage: across zenoh-ping|zenoh-pong|bridge-ping|bridge-pong <tcp/addr:port> <frames>";
    let (role, endpoint, frames) = match &args[1..] {
        [r, e, n] => (r.as_str(), e.clone(), n.parse::<usize>().expect(usage)),
        _ => panic!("{usage}"),
    };
    // Zenoh's ping-pong is express by default (as z_ping's), the bridge is not (its default).
    let express = match std::env::var("ACROSS_EXPRESS").as_deref() {
        Ok("1") => true,
        Ok("0") => false,
        _ => role.starts_with("zenoh"),
    };
    match role {
        "zenoh-ping" => report(&zenoh_ping(&endpoint, frames, express)),
        "zenoh-pong" => zenoh_pong(&endpoint, frames, express),
        "bridge-ping" => report(&bridge_ping(&endpoint, frames, express)),
        "bridge-pong" => bridge_pong(&endpoint, frames, express),
        _ => panic!("{usage}"),
    }
}

fn session(endpoint: &str, listens: bool) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    let key = if listens {
        "listen/endpoints"
    } else {
        "connect/endpoints"
    };
    c.insert_json5(key, &format!("[{endpoint:?}]")).unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    c.insert_json5("connect/timeout_ms", "-1").unwrap();
    zenoh::open(c).wait().unwrap()
}

fn zenoh_ping(endpoint: &str, frames: usize, express: bool) -> Vec<Duration> {
    let session = session(endpoint, false);
    let back = session.declare_subscriber("across/pong").wait().unwrap();
    let out = session
        .declare_publisher("across/ping")
        .congestion_control(CongestionControl::Block)
        .express(express)
        .wait()
        .unwrap();
    while !out.matching_status().wait().unwrap().matching() {
        std::thread::sleep(Duration::from_millis(10));
    }
    let payload = vec![7u8; PING_BYTES];
    let mut rtts = Vec::with_capacity(frames);
    for i in 0..WARMUP + frames {
        let sent = Instant::now();
        out.put(payload.clone()).wait().unwrap();
        back.recv().unwrap();
        if i >= WARMUP {
            rtts.push(sent.elapsed());
        }
    }
    drop((out, back));
    session.close().wait().unwrap();
    rtts
}

fn zenoh_pong(endpoint: &str, frames: usize, express: bool) {
    let session = session(endpoint, true);
    let out = session
        .declare_publisher("across/pong")
        .congestion_control(CongestionControl::Block)
        .express(express)
        .wait()
        .unwrap();
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    let answered = std::sync::atomic::AtomicUsize::new(0);
    let _sub = session
        .declare_subscriber("across/ping")
        .callback(move |sample| {
            out.put(sample.payload().clone()).wait().unwrap();
            let n = answered.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if n == WARMUP + frames {
                let _ = done_tx.send(());
            }
        })
        .wait()
        .unwrap();
    done_rx.recv().unwrap();
    // Let the last answer leave before the session closes.
    std::thread::sleep(Duration::from_millis(200));
    session.close().wait().unwrap();
}

fn lockstep_bus(pipeline: &str, node: &str) -> Bus {
    let options = BusOptions {
        yield_for: YIELD,
        ..Default::default()
    };
    Bus::with_options(pipeline, node, options).unwrap()
}

fn bridge_config(endpoint: &str, listens: bool, express: bool) -> BridgeConfig {
    let (side, peer) = if listens {
        ("pong", "ping")
    } else {
        ("ping", "pong")
    };
    let strings = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    BridgeConfig {
        listen: if listens {
            vec![endpoint.into()]
        } else {
            vec![]
        },
        connect: if listens {
            vec![]
        } else {
            vec![endpoint.into()]
        },
        topics_out: strings(if listens {
            &["motor"]
        } else {
            &["sensors", "episode"]
        }),
        topics_in: strings(if listens {
            &["sensors", "episode"]
        } else {
            &["motor"]
        }),
        network_name: "across".into(),
        side: side.into(),
        peer: peer.into(),
        express,
        ..Default::default()
    }
}

/// Runs the bridge of `config` on `pipeline` in a thread of its own (its own bus handle, as in
/// a half); its first reader of `wait_for` makes it ready.
fn spawn_bridge(
    pipeline: &str,
    config: BridgeConfig,
    wait_for: &str,
) -> std::thread::JoinHandle<()> {
    let pipeline = pipeline.to_string();
    let options = BridgeOptions {
        clock: ClockMode::Lockstep,
        episodes: Some(1),
        peer_timeout: Duration::from_secs(60),
        wait_for: vec![(wait_for.to_string(), 1)],
        recorder: false,
        max_values: 5,
        follows_peer: false,
        offer: None,
        handover: None,
    };
    // `ACROSS_BRIDGE_YIELD_US=0`: the bridge blocks at once (as before issue 24), its ends
    // still yield.
    let yield_for = std::env::var("ACROSS_BRIDGE_YIELD_US")
        .ok()
        .and_then(|v| v.parse().ok())
        .map_or(YIELD, Duration::from_micros);
    std::thread::spawn(move || {
        let bus_options = BusOptions {
            yield_for,
            ..Default::default()
        };
        let bus = Bus::with_options(&pipeline, "bridge", bus_options).unwrap();
        engram_bridge::run(&bus, &config, &options).unwrap();
    })
}

fn bridge_ping(endpoint: &str, frames: usize, express: bool) -> Vec<Duration> {
    let pipeline = format!("xping{}", std::process::id());
    let bus = lockstep_bus(&pipeline, "ping");
    let sensors = bus
        .slice_topic::<SensorHeader>(topics::SENSORS)
        .unwrap()
        .publisher(5)
        .unwrap();
    let episodes = bus
        .topic::<EpisodeEvent>(topics::EPISODE)
        .unwrap()
        .publisher()
        .unwrap();
    let motor = bus
        .topic::<MotorCommand>(topics::MOTOR)
        .unwrap()
        .subscriber()
        .unwrap();
    let bridge = spawn_bridge(&pipeline, bridge_config(endpoint, false, express), "motor");
    // The bridge subscribes to `sensors` once the peer is there, as for a source.
    engram_bus::wait_for_subscribers(&[("sensors".into(), 1)], Duration::from_secs(60), |_| {
        Some(
            bus.slice_topic::<SensorHeader>(topics::SENSORS)
                .unwrap()
                .subscriber_count(),
        )
    })
    .unwrap();
    let values = [0.1f32, 0.2, 0.3, 0.4, 1.0];
    let mut rtts = Vec::with_capacity(frames);
    for seq in 0..(WARMUP + frames) as u64 {
        let header = SensorHeader {
            seq,
            stamp_ns: seq * 200_000_000,
            episode: 0,
            len: 5,
        };
        let sent = Instant::now();
        sensors.send(&header, &values).unwrap();
        let m = motor.recv(Some(Duration::from_secs(30))).unwrap();
        if seq as usize >= WARMUP {
            rtts.push(sent.elapsed());
        }
        assert_eq!(m.seq, seq);
    }
    episodes
        .send(&EpisodeEvent {
            seq: (WARMUP + frames) as u64,
            kind: 1,
            ..Default::default()
        })
        .unwrap();
    bridge.join().unwrap();
    drop((sensors, episodes, motor, bus));
    let _ = engram_bus::runtime::sweep(&pipeline, None);
    rtts
}

fn bridge_pong(endpoint: &str, frames: usize, express: bool) {
    let pipeline = format!("xpong{}", std::process::id());
    let bus = lockstep_bus(&pipeline, "echo");
    let sensors = bus
        .slice_topic::<SensorHeader>(topics::SENSORS)
        .unwrap()
        .subscriber()
        .unwrap();
    let motor = bus
        .topic::<MotorCommand>(topics::MOTOR)
        .unwrap()
        .publisher()
        .unwrap();
    let bridge = spawn_bridge(&pipeline, bridge_config(endpoint, true, express), "sensors");
    for _ in 0..WARMUP + frames {
        let s = sensors.recv(Some(Duration::from_secs(60))).unwrap();
        let h = *s.header();
        motor
            .send(&MotorCommand {
                seq: h.seq,
                stamp_ns: h.stamp_ns,
                episode: h.episode,
                ..Default::default()
            })
            .unwrap();
    }
    bridge.join().unwrap();
    drop((sensors, motor, bus));
    let _ = engram_bus::runtime::sweep(&pipeline, None);
}

fn percentile(sorted: &[Duration], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i].as_secs_f64() * 1e6
}

/// Prints one line: the round trip's p10 / median / p90 / p99 and one hop (half the median
/// round trip), µs.
fn report(rtts: &[Duration]) {
    let mut sorted = rtts.to_vec();
    sorted.sort();
    let p = |q| percentile(&sorted, q);
    println!(
        "{} round trips, µs: p10 {:.1} median {:.1} p90 {:.1} p99 {:.1}; one hop {:.1}",
        sorted.len(),
        p(0.1),
        p(0.5),
        p(0.9),
        p(0.99),
        p(0.5) / 2.0
    );
}
