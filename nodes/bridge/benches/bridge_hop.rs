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

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::{Duration, Instant};

use engram_bus::{topics, EpisodeEvent, SensorHeader};

const WARMUP: usize = 200;

fn percentile(sorted: &[Duration], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i].as_secs_f64() * 1e6
}

fn main() {
    let frames: usize = std::env::var("HOP_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5_000);
    let pair = common::Pair::new("hop", 30_000);
    let ends = pair.ends("bench");
    let (sensors, episodes, far) = (&ends.sensors, &ends.episodes, &ends.far);
    let local = ends
        .bus_a
        .slice_topic::<SensorHeader>(topics::SENSORS)
        .unwrap()
        .subscriber()
        .unwrap();

    let threads = pair.start(vec![("sensors".into(), 1)]);
    // The publisher waits for A's bridge like a source (it subscribes at once).
    common::wait_for_sensors_subscribers(&ends.bus_a, 2);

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
    drop((local, ends));
    pair.assert_nothing_left();
}
