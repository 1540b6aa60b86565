//! In-process checks of the typed channels (cross-process runs are in the workspace `tests/`).

use std::time::Duration;

use engram_bus::{topics, Bus, BusError, EpisodeEvent, SensorHeader};

fn pipeline(tag: &str) -> String {
    format!("t{}-{tag}", std::process::id())
}

#[test]
fn a_fixed_size_message_arrives_unchanged() {
    let bus = Bus::open(&pipeline("fixed"), "test").unwrap();
    let topic = bus.topic::<EpisodeEvent>(topics::EPISODE).unwrap();
    let subscriber = topic.subscriber().unwrap();
    let publisher = topic.publisher().unwrap();
    let msg = EpisodeEvent {
        seq: 7,
        episode: 3,
        reward: 1.0,
        ..Default::default()
    };
    assert_eq!(publisher.send(&msg).unwrap(), 1);
    let got = subscriber.recv(Some(Duration::from_secs(1))).unwrap();
    assert_eq!(got, msg);
    assert!(subscriber.try_recv().unwrap().is_none());
}

#[test]
fn a_slice_message_carries_header_and_values() {
    let bus = Bus::open(&pipeline("slice"), "test").unwrap();
    let topic = bus.slice_topic::<SensorHeader>(topics::SENSORS).unwrap();
    let subscriber = topic.subscriber().unwrap();
    let publisher = topic.publisher(5).unwrap();
    let header = SensorHeader {
        seq: 1,
        stamp_ns: 200,
        episode: 0,
        len: 5,
    };
    publisher.send(&header, &[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
    // Longer than the initial size: the publisher grows its segment.
    let long: Vec<f32> = (0..1000).map(|i| i as f32).collect();
    publisher
        .send(
            &SensorHeader {
                len: 1000,
                ..header
            },
            &long,
        )
        .unwrap();
    let first = subscriber.recv(Some(Duration::from_secs(1))).unwrap();
    assert_eq!(*first.header(), header);
    assert_eq!(first.values(), &[1.0, 2.0, 3.0, 4.0, 5.0]);
    let second = subscriber.recv(Some(Duration::from_secs(1))).unwrap();
    assert_eq!(second.values(), &long[..]);
}

#[test]
fn a_receive_with_nothing_sent_times_out_naming_the_topic() {
    let bus = Bus::open(&pipeline("timeout"), "test").unwrap();
    let subscriber = bus
        .topic::<EpisodeEvent>(topics::EPISODE)
        .unwrap()
        .subscriber()
        .unwrap();
    match subscriber.recv(Some(Duration::from_millis(50))) {
        Err(BusError::Timeout { topic, .. }) => assert!(topic.ends_with("/episode"), "{topic}"),
        other => panic!("expected a timeout, got {other:?}"),
    }
}

#[test]
fn topics_lists_the_services_of_its_pipeline_only() {
    let name = pipeline("list");
    let bus = Bus::open(&name, "test").unwrap();
    let _t = bus.topic::<EpisodeEvent>(topics::EPISODE).unwrap();
    let found = topics::list(&name).unwrap();
    let services: Vec<_> = found.iter().map(|t| t.service.as_str()).collect();
    assert!(
        services.contains(&format!("engram/{name}/episode").as_str()),
        "{services:?}"
    );
    assert!(services
        .iter()
        .all(|s| s.starts_with(&format!("engram/{name}/"))));
}

#[test]
fn bad_pipeline_names_are_refused() {
    assert!(engram_bus::validate_pipeline_name("Has Space").is_err());
    assert!(engram_bus::validate_pipeline_name("").is_err());
    assert!(engram_bus::validate_pipeline_name("tmaze-1").is_ok());
}

#[test]
fn a_subscriber_counts_exactly_the_messages_its_full_buffer_lost_on_any_topic() {
    let name = pipeline("loss");
    let options = engram_bus::BusOptions {
        buffer: 4,
        ..Default::default()
    };
    let bus = Bus::with_options(&name, "test", options).unwrap();
    // `episode` has no message per frame: a seq gap says nothing there, the counter does.
    let topic = bus.topic::<EpisodeEvent>(topics::EPISODE).unwrap();
    let subscriber = topic.subscriber().unwrap();
    subscriber.count_losses_from_start();
    let late = topic.subscriber().unwrap(); // counts from the first sample it takes
    let publisher = topic.publisher().unwrap();
    for seq in 0..10 {
        publisher
            .send(&EpisodeEvent {
                seq,
                ..Default::default()
            })
            .unwrap();
    }
    let mut got = Vec::new();
    while let Some(m) = subscriber.try_recv().unwrap() {
        got.push(m.seq);
    }
    assert_eq!(got.len(), 4, "{got:?}");
    assert_eq!(subscriber.lost(), 6, "10 sent, 4 taken: {got:?}");
    while late.try_recv().unwrap().is_some() {}
    assert_eq!(
        late.lost(),
        0,
        "what came before its first sample is not its loss"
    );
    for seq in 10..20 {
        publisher
            .send(&EpisodeEvent {
                seq,
                ..Default::default()
            })
            .unwrap();
    }
    let mut taken = 0;
    while late.try_recv().unwrap().is_some() {
        taken += 1;
    }
    assert_eq!((taken, late.lost()), (4, 6), "later gaps count");
    // Slices count the same way.
    let slices = bus.slice_topic::<SensorHeader>(topics::SENSORS).unwrap();
    let sub = slices.subscriber().unwrap();
    let publ = slices.publisher(1).unwrap();
    for seq in 0..3 {
        let h = SensorHeader {
            seq,
            len: 1,
            ..Default::default()
        };
        publ.send(&h, &[1.0]).unwrap();
        assert_eq!(sub.try_recv().unwrap().unwrap().header().seq, seq);
    }
    assert_eq!(sub.lost(), 0, "nothing lost when taken in time");
}

#[test]
fn the_source_runs_at_most_a_window_of_frames_ahead_of_the_recorder() {
    let name = pipeline("gate");
    // Buffers of 10 samples: a window of 3 frames (2 × (3 + 1) = 8 unread at most on `episode`).
    let options = engram_bus::BusOptions {
        buffer: 10,
        ..Default::default()
    };
    let bus = Bus::with_options(&name, "test", options).unwrap();
    let mut gate = engram_bus::RecorderGate::open(&bus).unwrap();
    assert_eq!(gate.window(), 3);
    assert_eq!(engram_bus::lockstep::window(256), 126);
    assert_eq!(engram_bus::lockstep::window(4), 0);
    let mut ack = engram_bus::RecorderAck::open(&bus).unwrap();
    for seq in 0..=2 {
        gate.wait(seq, Duration::from_millis(50)).unwrap();
    }
    match gate.wait(3, Duration::from_millis(50)) {
        Err(BusError::RecorderStalled { seq: 0, .. }) => {}
        other => panic!("frame 0 not acknowledged yet: {other:?}"),
    }
    ack.ack(3, 10).unwrap();
    ack.ack(2, 10).unwrap(); // older: not sent again
    gate.wait(6, Duration::from_millis(50)).unwrap();
    assert!(gate.wait(7, Duration::from_millis(50)).is_err());
}

#[test]
fn a_pipeline_is_swept_only_once_no_process_has_its_bus_open() {
    use engram_bus::runtime::{pipeline_files, sweep, Sweep};
    let name = pipeline("sweep");
    let bus = Bus::open(&name, "test").unwrap();
    let _topic = bus.topic::<EpisodeEvent>(topics::EPISODE).unwrap();
    assert!(!pipeline_files(&name).is_empty());
    match sweep(&name, None).unwrap() {
        Sweep::InUse(nodes) => assert!(
            nodes.iter().any(|n| n.pid == std::process::id()),
            "{nodes:?}"
        ),
        other => panic!("swept a live pipeline: {other:?}"),
    }
    drop(_topic);
    drop(bus);
    assert!(matches!(sweep(&name, None).unwrap(), Sweep::Removed(_)));
    assert!(
        pipeline_files(&name).is_empty(),
        "{:?}",
        pipeline_files(&name)
    );
    // Nor are its lock files left in the runtime directory.
    assert!(!engram_bus::runtime::lock_path(&name).exists());
    assert!(!engram_bus::runtime::users_path(&name).exists());
    // And it can be joined again at once.
    let again = Bus::open(&name, "test").unwrap();
    assert!(engram_bus::runtime::users_path(&name).exists());
    drop(again);
    assert!(matches!(sweep(&name, None).unwrap(), Sweep::Removed(_)));
}

#[test]
fn of_several_processes_leaving_at_once_the_last_one_sweeps() {
    use engram_bus::runtime::{pipeline_files, sweep};
    use std::sync::{Arc, Barrier};
    for round in 0..10 {
        let name = pipeline(&format!("leave{round}"));
        let joined = Arc::new(Barrier::new(4));
        let leave = Arc::new(Barrier::new(4));
        let threads: Vec<_> = (0..4)
            .map(|i| {
                let (name, joined, leave) = (name.clone(), joined.clone(), leave.clone());
                std::thread::spawn(move || {
                    let bus = Bus::open(&name, &format!("n{i}")).unwrap();
                    let _t = bus.topic::<EpisodeEvent>(topics::EPISODE).unwrap();
                    joined.wait();
                    leave.wait();
                    drop(_t);
                    drop(bus);
                    sweep(&name, None).unwrap()
                })
            })
            .collect();
        let results: Vec<_> = threads.into_iter().map(|t| t.join().unwrap()).collect();
        assert!(
            pipeline_files(&name).is_empty(),
            "round {round}: nobody swept: {results:?}, left {:?}",
            pipeline_files(&name)
        );
    }
}

#[test]
fn the_last_bus_of_a_pipeline_to_close_leaves_nothing_behind() {
    use engram_bus::runtime::pipeline_files;
    let name = pipeline("last");
    let first = Bus::open(&name, "first").unwrap();
    let second = Bus::open(&name, "second").unwrap();
    let topic = first.topic::<EpisodeEvent>(topics::EPISODE).unwrap();
    let publisher = topic.publisher().unwrap();
    drop(publisher);
    drop(topic);
    drop(first);
    // Another bus of the pipeline is open: its files stay.
    assert!(!pipeline_files(&name).is_empty());
    drop(second);
    // No sweep called: closing the last bus removed the management segment and the rest.
    assert!(
        pipeline_files(&name).is_empty(),
        "{:?}",
        pipeline_files(&name)
    );
}

#[test]
fn a_message_of_every_topic_crosses_the_bus_through_the_runtime_chosen_ports() {
    use engram_bus::schema::{Channel, Message};
    use engram_bus::{AnyPublisher, AnySubscriber};
    let bus = Bus::open(&pipeline("any"), "test").unwrap();
    for ch in Channel::ALL {
        let sub = AnySubscriber::open(&bus, ch).unwrap();
        let publisher = AnyPublisher::open(&bus, ch, 4).unwrap();
        assert_eq!((sub.channel(), publisher.channel()), (ch, ch));
        // A message of this topic with a non-zero frame and, for a slice topic, a payload.
        let mut bytes = Vec::new();
        let mut m = default_of(ch);
        let (seq, stamp, episode) = m.frame_mut();
        (*seq, *stamp, *episode) = (41, 42_000, 3);
        if let Message::Sensors { header, values } = &mut m {
            *values = vec![0.5, 1.5, 2.5, 3.5, 4.5, 5.5]; // past the first segment's 4
            header.len = 6;
        }
        assert_eq!(publisher.send(&m).unwrap(), 1, "{ch}");
        assert_eq!(sub.recv(Some(Duration::from_secs(1))).unwrap(), m, "{ch}");
        publisher.send(&m).unwrap();
        let got = sub
            .try_recv_encoded(&mut bytes)
            .unwrap()
            .expect("one waiting");
        assert_eq!((got.seq, got.stamp_ns), (41, 42_000));
        got.cdr.unwrap();
        assert_eq!(Message::decode(ch, &bytes).unwrap(), m, "{ch}");
        assert!(sub.try_recv().unwrap().is_none());
        assert_eq!(sub.lost(), 0);
    }
}

fn default_of(ch: engram_bus::schema::Channel) -> engram_bus::schema::Message {
    use engram_bus::schema::{Message, Topic, TopicFn};
    struct Default;
    impl TopicFn for Default {
        type Output = Message;
        fn call<T: Topic>(self) -> Message {
            T::default().into_message(Vec::new())
        }
    }
    ch.dispatch(Default)
}

#[test]
fn a_publisher_refuses_a_message_of_another_topic() {
    use engram_bus::schema::Channel;
    use engram_bus::AnyPublisher;
    let bus = Bus::open(&pipeline("wrong"), "test").unwrap();
    let publisher = AnyPublisher::open(&bus, Channel::Motor, 1).unwrap();
    let err = publisher.send(&default_of(Channel::Episode)).unwrap_err();
    assert!(matches!(
        err,
        BusError::WrongTopic {
            topic: "motor",
            got: "episode"
        }
    ));
}

#[test]
fn an_iceoryx2_failure_keeps_iceoryx2s_error_as_its_source() {
    let bus = Bus::open(&pipeline("source"), "test").unwrap();
    let _episode = bus.topic::<EpisodeEvent>("mixed").unwrap();
    // The same service with another message type: iceoryx2 refuses to open it.
    let Err(err) = bus.topic::<engram_bus::Odometry>("mixed") else {
        panic!("a second type on one topic must be refused");
    };
    assert!(matches!(err, BusError::Open { .. }), "{err}");
    let source = std::error::Error::source(&err).expect("the iceoryx2 error");
    assert!(!source.to_string().is_empty());
    assert!(err.to_string().contains("engram/"), "{err}");
}
