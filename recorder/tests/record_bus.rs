//! The recorder node on a real (iceoryx2) bus: every published message ends up in the file.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use engram_bus::schema::{Channel, Message, Topic};
use engram_bus::{
    topics, ActionValues, Bus, EpisodeEvent, EventHeader, MotorCommand, Odometry, Publisher,
    SensorHeader, SlicePublisher,
};
use engram_recorder::{run_recorder, RecorderOptions, StopReason};

fn unique(tag: &str) -> String {
    use std::sync::atomic::AtomicU32;
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "rec{tag}{}x{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A new temporary directory, removed with the session in it when the test ends (also when it
/// fails), and the session's path `<dir>/<name>.mcap` in it.
fn temp_session(name: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::TempDir::with_prefix("engram-test-").unwrap();
    let path = dir.path().join(format!("{name}.mcap"));
    (dir, path)
}

/// A publisher of fixed-size messages `T` on `topic`.
fn publisher<T: Topic>(bus: &Bus, topic: &str) -> Publisher<T> {
    bus.topic::<T>(topic).unwrap().publisher().unwrap()
}

/// A publisher of `[f32]` payloads (5 values before it grows) with the header `H` on `topic`.
fn slice_publisher<H: Topic>(bus: &Bus, topic: &str) -> SlicePublisher<H> {
    bus.slice_topic::<H>(topic).unwrap().publisher(5).unwrap()
}

/// Starts the recorder in a thread and waits until it is subscribed.
fn start(
    options: RecorderOptions,
) -> (
    Arc<AtomicBool>,
    std::thread::JoinHandle<Result<engram_recorder::RecordSummary, engram_recorder::RecorderError>>,
) {
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel();
    let mut options = options;
    options.stop = Some(stop.clone());
    let tx = std::sync::Mutex::new(tx);
    options.on_ready = Some(Arc::new(move || {
        let _ = tx.lock().unwrap().send(());
    }));
    let handle = std::thread::spawn(move || run_recorder(options));
    rx.recv_timeout(Duration::from_secs(20))
        .expect("recorder became ready");
    (stop, handle)
}

#[test]
fn every_published_message_is_in_the_file_in_stamp_order() {
    let pipeline = unique("a");
    let (_dir, path) = temp_session(&pipeline);
    let (stop, handle) = start(RecorderOptions::new(&pipeline, &path));

    let bus = Bus::open(&pipeline, "publisher").unwrap();
    let sensors = slice_publisher::<SensorHeader>(&bus, topics::SENSORS);
    let odometry = publisher::<Odometry>(&bus, topics::ODOMETRY);
    let events = slice_publisher::<EventHeader>(&bus, topics::EVENTS);
    let actions = publisher::<ActionValues>(&bus, topics::ACTIONS);
    let motor = publisher::<MotorCommand>(&bus, topics::MOTOR);
    let episode = publisher::<EpisodeEvent>(&bus, topics::EPISODE);

    let n = 200u64;
    let mut published = Vec::new();
    for seq in 0..n {
        let stamp_ns = seq * 200_000_000;
        if seq % 50 == 0 {
            let m = EpisodeEvent {
                seq,
                stamp_ns,
                episode: (seq / 50) as u32,
                kind: 0,
                ..Default::default()
            };
            episode.send(&m).unwrap();
            published.push(Message::Episode(m));
        }
        let values = [seq as f32, 0.1, 0.2, 0.3, 1.0];
        let h = SensorHeader {
            seq,
            stamp_ns,
            episode: (seq / 50) as u32,
            len: 5,
        };
        sensors.send(&h, &values).unwrap();
        published.push(Message::Sensors {
            header: h,
            values: values.to_vec(),
        });
        let o = Odometry {
            seq,
            stamp_ns,
            x: seq as f64,
            ..Default::default()
        };
        odometry.send(&o).unwrap();
        published.push(Message::Odometry(o));
        let is_event = (seq % 10 == 0) as u8;
        let e = EventHeader {
            seq,
            stamp_ns,
            winner: (seq % 3) as i32,
            model_count: 3,
            is_event,
            len: 2,
            ..Default::default()
        };
        events.send(&e, &[0.5, 0.25]).unwrap();
        published.push(Message::Events {
            header: e,
            model_vector: vec![0.5, 0.25],
        });
        if is_event == 1 {
            let a = ActionValues {
                seq,
                stamp_ns,
                action: 1,
                n_actions: 3,
                values: [0.1, 0.9, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
                ..Default::default()
            };
            actions.send(&a).unwrap();
            published.push(Message::Actions(a));
        }
        let m = MotorCommand {
            seq,
            stamp_ns,
            behavior: 1,
            feasible_mask: 0b111,
            decision: is_event as u32,
            left: 0.1,
            right: 0.2,
            ..Default::default()
        };
        motor.send(&m).unwrap();
        published.push(Message::Motor(m));
        if seq % 50 == 49 {
            let m = EpisodeEvent {
                seq,
                stamp_ns,
                episode: (seq / 50) as u32,
                kind: 1,
                outcome: 1,
                reward: 1.0,
                frames: 50,
                cue: 1,
            };
            episode.send(&m).unwrap();
            published.push(Message::Episode(m));
        }
        // Keep under the subscriber buffer (256) between the recorder's wake-ups.
        if seq % 20 == 0 {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    std::thread::sleep(Duration::from_millis(200));
    stop.store(true, Ordering::Relaxed);
    let summary = handle.join().unwrap().unwrap();
    assert_eq!(summary.stopped_by, StopReason::StopFlag);
    assert_eq!(
        summary.total_messages(),
        published.len() as u64,
        "{summary:#?}"
    );
    assert_eq!(summary.missing(), 0);
    assert_eq!(summary.topics["sensors"].written, n);
    assert_eq!(summary.topics["actions"].written, n / 10);

    let bytes = std::fs::read(&path).unwrap();
    let recorded: Vec<Message> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            Message::decode(Channel::from_name(&m.channel.topic).unwrap(), &m.data).unwrap()
        })
        .collect();
    // Published order is (stamp, topic rank) order already: the file must match it exactly.
    assert_eq!(recorded.len(), published.len());
    for (i, (a, b)) in recorded.iter().zip(&published).enumerate() {
        assert_eq!(a, b, "message {i}");
    }
}

#[test]
fn a_gap_in_a_dense_topic_is_reported_as_missing() {
    let pipeline = unique("b");
    let (_dir, path) = temp_session(&pipeline);
    let mut options = RecorderOptions::new(&pipeline, &path);
    options.channels = vec![Channel::Sensors];
    options.idle_timeout = Some(Duration::from_millis(300));
    let (_stop, handle) = start(options);
    let bus = Bus::open(&pipeline, "publisher").unwrap();
    let sensors = slice_publisher::<SensorHeader>(&bus, topics::SENSORS);
    for seq in (0..10).chain(15..20) {
        let h = SensorHeader {
            seq,
            stamp_ns: seq,
            episode: 0,
            len: 1,
        };
        sensors.send(&h, &[1.0]).unwrap();
    }
    let summary = handle.join().unwrap().unwrap();
    assert_eq!(summary.stopped_by, StopReason::Idle);
    let st = &summary.topics["sensors"];
    assert_eq!((st.written, st.gaps, st.missing), (15, 1, 5), "{st:?}");
}

#[test]
fn a_realtime_run_at_1_khz_for_10_s_records_every_message_or_reports_each_drop() {
    let pipeline = unique("c");
    let (_dir, path) = temp_session(&pipeline);
    let (stop, handle) = start(RecorderOptions::new(&pipeline, &path));
    let bus = Bus::open(&pipeline, "publisher").unwrap();
    let sensors = slice_publisher::<SensorHeader>(&bus, topics::SENSORS);
    let events = slice_publisher::<EventHeader>(&bus, topics::EVENTS);
    let motor = publisher::<MotorCommand>(&bus, topics::MOTOR);
    let period = Duration::from_millis(1);
    let frames = 10_000u64;
    let start_t = std::time::Instant::now();
    for seq in 0..frames {
        // Absolute deadlines, so the rate stays 1 kHz however long a send takes.
        let due = start_t + period * seq as u32;
        if let Some(wait) = due.checked_duration_since(std::time::Instant::now()) {
            std::thread::sleep(wait);
        }
        let stamp_ns = seq * 1_000_000;
        sensors
            .send(
                &SensorHeader {
                    seq,
                    stamp_ns,
                    episode: 0,
                    len: 5,
                },
                &[0.1, 0.2, 0.3, 0.4, 1.0],
            )
            .unwrap();
        events
            .send(
                &EventHeader {
                    seq,
                    stamp_ns,
                    len: 2,
                    ..Default::default()
                },
                &[0.5, 0.5],
            )
            .unwrap();
        motor
            .send(&MotorCommand {
                seq,
                stamp_ns,
                ..Default::default()
            })
            .unwrap();
    }
    let elapsed = start_t.elapsed();
    std::thread::sleep(Duration::from_millis(300));
    stop.store(true, Ordering::Relaxed);
    let summary = handle.join().unwrap().unwrap();
    println!(
        "published {frames} frames × 3 topics in {elapsed:?}; recorder: {:#?}",
        summary.topics
    );
    for topic in ["sensors", "events", "motor"] {
        let st = &summary.topics[topic];
        assert_eq!(st.first_seq, Some(0), "{topic}");
        assert_eq!(
            st.last_seq,
            Some(frames - 1),
            "{topic}: the newest message always arrives"
        );
        assert_eq!(
            st.written + st.missing,
            frames,
            "{topic}: every message is recorded or reported: {st:?}"
        );
        assert_eq!(st.encode_errors, 0);
    }
    // On an idle machine nothing is lost at 1 kHz; report it rather than fail on a loaded one.
    if summary.missing() > 0 {
        println!(
            "note: {} messages were dropped (and reported) under load",
            summary.missing()
        );
    }
    let bytes = std::fs::read(&path).unwrap();
    let n = mcap::MessageStream::new(&bytes).unwrap().count() as u64;
    assert_eq!(n, summary.total_messages());
}
