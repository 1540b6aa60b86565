//! Two bridges in one process, each with its own bus and Zenoh session over TCP on loopback:
//! one half only sends, the other only receives (a remote recorder's layout). Every frame
//! arrives once, in order, unchanged; an episode end stops both; no shared memory is left.
//! (Bug: the receive-only half stopped at once, its empty WaitSet refusing to wait.)

use std::time::Duration;

use engram_bridge::{BridgeConfig, BridgeOptions};
use engram_bus::{topics, Bus, ClockMode, EpisodeEvent, SensorHeader};

fn half(side: &str, peer: &str, endpoint: &str, sends: bool, network: &str) -> BridgeConfig {
    let topics = vec!["sensors".to_string(), "episode".to_string()];
    BridgeConfig {
        listen: if sends { vec![endpoint.into()] } else { vec![] },
        connect: if sends { vec![] } else { vec![endpoint.into()] },
        topics_out: if sends { topics.clone() } else { vec![] },
        topics_in: if sends { vec![] } else { topics },
        network_name: network.into(),
        side: side.into(),
        peer: peer.into(),
        ..Default::default()
    }
}

#[test]
fn a_receive_only_half_gets_every_frame_in_order() {
    let pid = std::process::id();
    let (a, b) = (format!("owa{pid}"), format!("owb{pid}"));
    let network = format!("ow{pid}");
    let endpoint = format!("tcp/127.0.0.1:{}", 40_000 + pid % 20_000);
    let options = |wait: Vec<(String, usize)>| BridgeOptions {
        clock: ClockMode::Lockstep,
        episodes: Some(1),
        peer_timeout: Duration::from_secs(30),
        wait_for: wait,
        recorder: false,
        max_values: 5,
        follows_peer: false,
    };
    let bus_a = Bus::open(&a, "test-a").unwrap();
    let bus_b = Bus::open(&b, "test-b").unwrap();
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
    let far = bus_b
        .slice_topic::<SensorHeader>(topics::SENSORS)
        .unwrap()
        .subscriber()
        .unwrap();
    let far_episodes = bus_b
        .topic::<EpisodeEvent>(topics::EPISODE)
        .unwrap()
        .subscriber()
        .unwrap();
    let sender = {
        let (a, cfg, o) = (
            a.clone(),
            half("a", "b", &endpoint, true, &network),
            options(vec![]),
        );
        std::thread::spawn(move || engram_bridge::run(&Bus::open(&a, "bridge").unwrap(), &cfg, &o))
    };
    let receiver = {
        let (b, cfg) = (b.clone(), half("b", "a", &endpoint, false, &network));
        let o = options(vec![("sensors".into(), 1), ("episode".into(), 1)]);
        std::thread::spawn(move || engram_bridge::run(&Bus::open(&b, "bridge").unwrap(), &cfg, &o))
    };
    engram_bus::wait_for_subscribers(&[("sensors".into(), 1)], Duration::from_secs(30), |_| {
        Some(
            bus_a
                .slice_topic::<SensorHeader>(topics::SENSORS)
                .unwrap()
                .subscriber_count(),
        )
    })
    .unwrap();
    // All at once: they queue in the sending bridge's buffer until the halves have joined.
    for seq in 0..50u64 {
        let h = SensorHeader {
            seq,
            stamp_ns: seq * 1000,
            episode: 0,
            len: 2,
        };
        sensors.send(&h, &[seq as f32, 1.0]).unwrap();
    }
    for seq in 0..50u64 {
        let s = far.recv(Some(Duration::from_secs(30))).unwrap();
        assert_eq!((s.header().seq, s.values()), (seq, &[seq as f32, 1.0][..]));
    }
    let end = EpisodeEvent {
        seq: 49,
        kind: 1,
        frames: 50,
        ..Default::default()
    };
    episodes.send(&end).unwrap();
    assert_eq!(
        far_episodes.recv(Some(Duration::from_secs(30))).unwrap(),
        end
    );
    let sent = sender.join().unwrap().unwrap();
    let got = receiver.join().unwrap().unwrap();
    let note = |r: &engram_bus::NodeReport, k: &str| {
        r.notes.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone())
    };
    assert_eq!(note(&sent, "sent").as_deref(), Some("51"));
    assert_eq!(note(&got, "received").as_deref(), Some("51"));
    assert_eq!(got.published.iter().map(|t| t.count).sum::<u64>(), 51);
    drop((sensors, episodes, far, far_episodes, bus_a, bus_b));
    for p in [&a, &b] {
        let _ = engram_bus::runtime::sweep(p, None);
        assert!(
            engram_bus::runtime::pipeline_files(p).is_empty(),
            "{p} left files"
        );
    }
}
