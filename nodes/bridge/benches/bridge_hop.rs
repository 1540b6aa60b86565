//! One-hop latency across the bridge: a `sensors` frame published on pipeline A's bus →
//! received by a subscriber on pipeline B's bus, with A's bridge and B's bridge (two Zenoh
//! sessions over TCP on loopback) in between; beside it the same frame's hop on A's own bus.
//!
//! `cargo bench -p engram-bridge --bench bridge_hop` (`HOP_FRAMES`: measured frames, default
//! 5,000).
//!
//! One process holds both bridges (each in its own thread, each with its own bus handle and
//! Zenoh session) and both ends, so both stamps come from one clock. Frames go one at a time
//! (the next after the last arrived), as in lockstep; each carries the 5 values of the T-maze.
//! The first frame, which waits for the bridges to join, is not measured, nor are 200 warm-up
//! frames. Ends with an episode end that stops both bridges; no shared memory is left.

use std::time::{Duration, Instant};

use engram_bridge::{BridgeConfig, BridgeOptions};
use engram_bus::{topics, Bus, ClockMode, EpisodeEvent, SensorHeader};

const WARMUP: usize = 200;

fn bridge(side: &str, peer: &str, endpoint: &str, out: bool, network: &str) -> BridgeConfig {
    let (topics_out, topics_in) = if out {
        (vec!["sensors".into(), "episode".into()], vec![])
    } else {
        (vec![], vec!["sensors".into(), "episode".into()])
    };
    BridgeConfig {
        listen: if out { vec![endpoint.into()] } else { vec![] },
        connect: if out { vec![] } else { vec![endpoint.into()] },
        topics_out,
        topics_in,
        network_name: network.into(),
        side: side.into(),
        peer: peer.into(),
        ..Default::default()
    }
}

fn percentile(sorted: &[Duration], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i].as_secs_f64() * 1e6
}

fn main() {
    let frames: usize = std::env::var("HOP_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5_000);
    let pid = std::process::id();
    let (a, b) = (format!("hopa{pid}"), format!("hopb{pid}"));
    let network = format!("hop{pid}");
    let endpoint = format!("tcp/127.0.0.1:{}", 30_000 + pid % 20_000);
    let options = |wait: Vec<(String, usize)>| BridgeOptions {
        clock: ClockMode::Lockstep,
        episodes: Some(1),
        peer_timeout: Duration::from_secs(30),
        wait_for: wait,
        recorder: false,
        max_values: 5,
        follows_peer: false,
    };

    let bus_a = Bus::open(&a, "bench-a").unwrap();
    let bus_b = Bus::open(&b, "bench-b").unwrap();
    let sensors = bus_a
        .slice_topic::<SensorHeader>(topics::SENSORS)
        .unwrap()
        .publisher(5)
        .unwrap();
    let episodes = bus_a
        .topic::<EpisodeEvent>(topics::EPISODE)
        .unwrap()
        .publisher()
        .unwrap();
    let local = bus_a
        .slice_topic::<SensorHeader>(topics::SENSORS)
        .unwrap()
        .subscriber()
        .unwrap();
    let far = bus_b
        .slice_topic::<SensorHeader>(topics::SENSORS)
        .unwrap()
        .subscriber()
        .unwrap();

    let threads = [
        {
            let (a, cfg, o) = (
                a.clone(),
                bridge("a", "b", &endpoint, true, &network),
                options(vec![]),
            );
            std::thread::spawn(move || {
                let bus = Bus::open(&a, "bridge").unwrap();
                engram_bridge::run(&bus, &cfg, &o).map(|_| ())
            })
        },
        {
            let (b, cfg) = (b.clone(), bridge("b", "a", &endpoint, false, &network));
            let o = options(vec![("sensors".into(), 1)]);
            std::thread::spawn(move || {
                let bus = Bus::open(&b, "bridge").unwrap();
                engram_bridge::run(&bus, &cfg, &o).map(|_| ())
            })
        },
    ];
    // The publisher waits for A's bridge like a source (it subscribes at once).
    engram_bus::wait_for_subscribers(&[("sensors".into(), 2)], Duration::from_secs(30), |_| {
        Some(
            bus_a
                .slice_topic::<SensorHeader>(topics::SENSORS)
                .unwrap()
                .subscriber_count(),
        )
    })
    .unwrap();

    let values = [0.1f32, 0.2, 0.3, 0.4, 1.0];
    let mut bridged = Vec::with_capacity(frames);
    let mut on_bus = Vec::with_capacity(frames);
    let joined = Instant::now();
    for seq in 0..(frames + WARMUP + 1) as u64 {
        let header = SensorHeader {
            seq,
            stamp_ns: seq * 200_000_000,
            episode: 0,
            len: 5,
        };
        let sent = Instant::now();
        sensors.send(&header, &values).unwrap();
        let l = local.recv(Some(Duration::from_secs(30))).unwrap();
        let local_at = Instant::now();
        assert_eq!(l.header().seq, seq);
        let f = far.recv(Some(Duration::from_secs(30))).unwrap();
        let far_at = Instant::now();
        assert_eq!((f.header().seq, f.values()), (seq, &values[..]));
        if seq == 0 {
            println!(
                "bridges joined; first frame across after {:?}",
                joined.elapsed()
            );
        }
        if seq as usize > WARMUP {
            bridged.push(far_at - sent);
            on_bus.push(local_at - sent);
        }
    }
    episodes
        .send(&EpisodeEvent {
            seq: (frames + WARMUP) as u64,
            kind: 1,
            ..Default::default()
        })
        .unwrap();
    for t in threads {
        t.join().unwrap().unwrap();
    }
    bridged.sort();
    on_bus.sort();
    println!("{frames} frames, one at a time (µs):");
    println!("| hop | p10 | median | p90 | p99 |");
    println!("|---|---:|---:|---:|---:|");
    for (name, d) in [
        ("local bus (A → A)", &on_bus),
        ("across the bridge (A → B)", &bridged),
    ] {
        println!(
            "| {name} | {:.1} | {:.1} | {:.1} | {:.1} |",
            percentile(d, 0.1),
            percentile(d, 0.5),
            percentile(d, 0.9),
            percentile(d, 0.99)
        );
    }
    drop((sensors, episodes, local, far, bus_a, bus_b));
    for p in [&a, &b] {
        let _ = engram_bus::runtime::sweep(p, None);
        assert!(
            engram_bus::runtime::pipeline_files(p).is_empty(),
            "{p} left files"
        );
    }
}
