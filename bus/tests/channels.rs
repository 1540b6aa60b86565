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
