//! Replay round trip over the bus, inspect and the episode reader on a session of known contents.

mod common;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use engram_bus::schema::{Channel, Message};
use engram_recorder::{run_recorder, RecordSummary, RecorderError, RecorderOptions};
use engram_replay::{
    inspect, read_episodes, read_messages, run_replay, Ending, ReplayOptions, ReplaySource, Speed,
};

fn pipeline(tag: &str) -> String {
    format!("rt{tag}{}", std::process::id())
}

fn start_recorder(
    pipeline: &str,
    out: &std::path::Path,
    idle: Duration,
) -> std::thread::JoinHandle<Result<RecordSummary, RecorderError>> {
    let (tx, rx) = mpsc::channel();
    let tx = Mutex::new(tx);
    let mut options = RecorderOptions::new(pipeline, out);
    options.idle_timeout = Some(idle);
    options.on_ready = Some(Arc::new(move || {
        let _ = tx.lock().unwrap().send(());
    }));
    let handle = std::thread::spawn(move || run_recorder(options));
    rx.recv_timeout(Duration::from_secs(20))
        .expect("recorder ready");
    handle
}

#[test]
fn a_session_replayed_at_max_into_a_recorder_gives_the_same_messages_in_the_same_order() {
    let msgs = common::messages(4, 40);
    let dir = common::temp_dir();
    let original = dir.path().join("rt-original.mcap");
    std::fs::write(&original, common::session_bytes(&msgs, 64)).unwrap();

    let p = pipeline("a");
    let second = dir.path().join("rt-second.mcap");
    let recorder = start_recorder(&p, &second, Duration::from_millis(500));
    let mut options = ReplayOptions::new(&original, &p);
    options.speed = Speed::Max;
    let summary = run_replay(options).unwrap();
    assert_eq!(summary.total(), msgs.len() as u64);
    assert_eq!(summary.damage, None);
    let rec = recorder.join().unwrap().unwrap();
    assert_eq!(rec.missing(), 0, "{rec:#?}");

    let (replayed, ending, bad) = read_messages(&second).unwrap();
    assert_eq!((ending, bad), (Ending::Complete, 0));
    assert_eq!(replayed.len(), msgs.len());
    for (i, (a, b)) in replayed.iter().zip(&msgs).enumerate() {
        assert_eq!(a, b, "message {i}");
    }
}

#[test]
fn replay_keeps_the_timing_scaled_by_rate_and_publishes_only_the_chosen_topics() {
    // 2 episodes × 10 frames at 5 Hz: 3.8 s of session; at rate 20 that is 0.19 s.
    let msgs = common::messages(2, 10);
    let dir = common::temp_dir();
    let file = dir.path().join("rt-rate.mcap");
    std::fs::write(&file, common::session_bytes(&msgs, 64)).unwrap();
    let p = pipeline("b");
    let out = dir.path().join("rt-rate-out.mcap");
    let recorder = start_recorder(&p, &out, Duration::from_millis(400));
    let mut options = ReplayOptions::new(&file, &p);
    options.speed = Speed::Rate(20.0);
    options.channels = vec![Channel::Sensors, Channel::Episode];
    let t = Instant::now();
    let summary = run_replay(options).unwrap();
    let took = t.elapsed();
    assert!(took >= Duration::from_millis(185), "took {took:?}");
    assert!(took < Duration::from_secs(3), "took {took:?}");
    assert_eq!(summary.published.len(), 2, "{summary:?}");
    assert_eq!(summary.published["sensors"], 20);
    assert_eq!(summary.published["episode"], 4);
    recorder.join().unwrap().unwrap();
    let (got, _, _) = read_messages(&out).unwrap();
    let want: Vec<_> = msgs
        .iter()
        .filter(|m| matches!(m.topic(), Channel::Sensors | Channel::Episode))
        .cloned()
        .collect();
    assert_eq!(got, want);
}

#[test]
fn a_looping_replay_shifts_seq_stamp_and_episode_so_they_keep_increasing() {
    let msgs = common::messages(1, 5);
    let dir = common::temp_dir();
    let file = dir.path().join("rt-loop.mcap");
    std::fs::write(&file, common::session_bytes(&msgs, 64)).unwrap();
    let mut source = ReplaySource::open(&file, true).unwrap();
    assert_eq!(source.len(), 5);
    let frames: Vec<_> = (0..12).map(|_| source.next_frame().unwrap()).collect();
    for w in frames.windows(2) {
        assert!(w[1].sensors.seq > w[0].sensors.seq);
        assert!(w[1].sensors.stamp_ns > w[0].sensors.stamp_ns);
    }
    assert_eq!(frames[5].sensors.episode, 1);
    assert_eq!(
        frames[5].episode[0].kind, 0,
        "episode start comes with the first frame"
    );
    assert_eq!(
        frames[4].episode[0].kind, 1,
        "episode end comes with the last frame"
    );
    assert!(frames[0].odometry.is_some());
    let mut once = ReplaySource::open(&file, false).unwrap();
    assert_eq!(std::iter::from_fn(|| once.next_frame()).count(), 5);

    // run_replay with --loop stops on the stop flag.
    let p = pipeline("c");
    let stop = Arc::new(AtomicBool::new(false));
    let mut options = ReplayOptions::new(&file, &p);
    options.speed = Speed::Rate(50.0);
    options.looping = true;
    options.stop = Some(stop.clone());
    // Timed from when the publishers exist: opening six topics takes a while on a loaded box.
    let (tx, rx) = mpsc::channel();
    let tx = Mutex::new(tx);
    options.on_ready = Some(Arc::new(move || {
        let _ = tx.lock().unwrap().send(());
    }));
    let h = std::thread::spawn(move || run_replay(options));
    rx.recv_timeout(Duration::from_secs(20))
        .expect("replay ready");
    std::thread::sleep(Duration::from_millis(400));
    stop.store(true, Ordering::Relaxed);
    let summary = h.join().unwrap().unwrap();
    assert!(summary.passes >= 2, "{summary:?}");
    assert!(summary.interrupted);
}

#[test]
fn inspect_and_episodes_describe_the_session() {
    let msgs = common::messages(3, 30);
    let dir = common::temp_dir();
    let file = dir.path().join("rt-inspect.mcap");
    std::fs::write(&file, common::session_bytes(&msgs, 64)).unwrap();
    let ins = inspect(&file).unwrap();
    assert_eq!(ins.status, "complete");
    assert_eq!(ins.profile, "ros2");
    assert_eq!(ins.messages, msgs.len() as u64);
    let sensors = ins.channels.iter().find(|c| c.topic == "/sensors").unwrap();
    assert_eq!(
        (sensors.messages, sensors.schema.as_str()),
        (90, "engram_msgs/msg/SensorFrame")
    );
    assert_eq!(ins.episodes.len(), 3);
    // Episode 2 of the fixture goes wrong; each has an event every 5 of its 30 frames.
    let outcomes: Vec<_> = ins
        .episodes
        .iter()
        .map(|e| e.outcome.clone().unwrap())
        .collect();
    assert_eq!(outcomes, ["correct", "correct", "wrong"]);
    assert_eq!(ins.episodes[2].reward, -0.5);
    assert!(ins.episodes.iter().all(|e| e.events == 6 && e.frames == 30));
    assert_eq!(ins.events_per_episode, 6.0);
    assert_eq!(ins.model_vectors.count, 3);
    assert_eq!(ins.model_vectors.vectors[&2], vec![1.0, 0.5]);
    assert_eq!(ins.metadata["engram"]["aravq.delta"], "0.3");
    assert!(
        (ins.duration_s - 89.0 * 0.2).abs() < 1e-9,
        "{}",
        ins.duration_s
    );
    let text = ins.to_text();
    assert!(
        text.contains("/sensors") && text.contains("wrong") && text.contains("model vectors: 3"),
        "{text}"
    );
    let json = ins.to_json();
    assert_eq!(json["episodes"][2]["outcome"], "wrong");
    assert_eq!(
        json["channels"].as_array().unwrap().len(),
        engram_bus::schema::Channel::ALL.len()
    );

    let episodes = read_episodes(&file, true).unwrap();
    assert_eq!(episodes.len(), 3);
    let e = &episodes[1];
    assert_eq!(e.cue, Some(1));
    assert_eq!(e.frames.len(), 30);
    assert_eq!(e.steps.len(), 6);
    for (k, s) in e.steps.iter().enumerate() {
        assert_eq!(s.seq, 30 + 5 * k as u64);
        assert_eq!(s.started, (k % 3) as u32);
        assert_eq!(
            s.action,
            (k % 3) as u32,
            "the behavior on the step's last frame"
        );
        assert_eq!(s.feasible, 0b101);
        assert_eq!(s.category, (k % 3) as u32);
    }
    assert_eq!(e.steps.last().unwrap().reward, 1.0);
    assert_eq!(e.steps.iter().map(|s| s.reward).sum::<f32>(), 1.0);
}

#[test]
fn strict_readers_refuse_a_damaged_file_and_lenient_ones_read_its_whole_part() {
    let msgs = common::messages(2, 30);
    let bytes = common::session_bytes(&msgs, 20);
    let dir = common::temp_dir();
    let file = dir.path().join("rt-cut.mcap");
    std::fs::write(&file, &bytes[..bytes.len() / 3]).unwrap();
    let err = read_episodes(&file, true).unwrap_err();
    assert!(err.to_string().contains("is damaged at byte"), "{err}");
    assert!(err.to_string().contains("engram recover"), "{err}");
    let eps = read_episodes(&file, false).unwrap();
    assert!(!eps.is_empty());
    let mut options = ReplayOptions::new(&file, pipeline("d"));
    options.strict = true;
    options.speed = Speed::Max;
    assert!(run_replay(options).is_err());
    let _: &[Message] = &msgs;
}
