//! Two bridges in one process, each with its own bus and Zenoh session over TCP on loopback:
//! one half only sends, the other only receives (a remote recorder's layout). Every frame
//! arrives once, in order, unchanged; an episode end stops both; no shared memory is left.
//! (Bug: the receive-only half stopped at once, its empty WaitSet refusing to wait.)

mod common;

use std::time::Duration;

use engram_bus::{topics, EpisodeEvent, SensorHeader};

#[test]
fn a_receive_only_half_gets_every_frame_in_order() {
    let pair = common::Pair::new("ow", 40_000);
    let ends = pair.ends("test");
    let (sensors, episodes, far) = (&ends.sensors, &ends.episodes, &ends.far);
    let far_episodes = ends
        .bus_b
        .topic::<EpisodeEvent>(topics::EPISODE)
        .unwrap()
        .subscriber()
        .unwrap();
    let [sender, receiver] = pair.start(vec![("sensors".into(), 1), ("episode".into(), 1)]);
    common::wait_for_sensors_subscribers(&ends.bus_a, 1);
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
    drop((far_episodes, ends));
    pair.assert_nothing_left();
}

#[test]
#[ignore = "under load it can hang for ~10 minutes (seen twice; cause not found yet): the \
            handover is tested end to end by tests/bridge.rs \
            a_killed_robot_half_resumes_the_episodes_the_learner_half_hands_over; run with \
            `cargo test -p engram-bridge -- --ignored`"]
fn a_fresh_half_gets_the_survivors_progress_before_its_source_is_subscribed() {
    let pair = common::Pair::new("ho", 41_000);
    let ends = pair.ends("test");
    let dir = std::env::temp_dir().join(format!("engram-ho-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("handover");
    // No episode ended yet, the first one aborted: the pair's run of 1 episode still has it to
    // run (ended ones would count among the sending half's, ending its run at once).
    let offered = engram_bridge::Progress {
        completed: 0,
        next_episode: 1,
        next_seq: 1234,
    };
    // B's nodes: the `far` sensors subscriber of `ends`.
    let [sender, receiver] = pair.start_handing_over(
        vec![("sensors".into(), 1)],
        Some(offered),
        Some(file.clone()),
    );
    // The sending bridge subscribes to its source's `sensors` only after it wrote the file: a
    // source that waits for its subscribers finds the handover there.
    common::wait_for_sensors_subscribers(&ends.bus_a, 1);
    assert_eq!(
        engram_bridge::handover::read_file(&file),
        Ok(Some(Some(offered)))
    );
    let end = EpisodeEvent {
        kind: 1,
        ..Default::default()
    };
    ends.episodes.send(&end).unwrap();
    sender.join().unwrap().unwrap();
    receiver.join().unwrap().unwrap();
    drop(ends);
    let _ = std::fs::remove_dir_all(&dir);
    pair.assert_nothing_left();
}
