//! The JSON view (`message_to_json`) of every topic, against the output engram gave before the
//! view was derived from the field lists (the messages of `bus/src/schema/testdata/cdr-v1.txt`).

use engram_bus::schema::{Channel, Message};
use engram_replay::message_to_json;

const EXPECTED: [&str; 11] = [
    r#"{"episode":2,"seq":4,"stamp":{"nanosec":200000007,"sec":1},"values":[0.10000000149011612,0.20000000298023224,-0.30000001192092896,0.4000000059604645,1.0]}"#,
    r#"{"episode":0,"seq":0,"stamp":{"nanosec":0,"sec":0},"values":[]}"#,
    r#"{"episode":1,"omega":-0.2,"seq":4,"stamp":{"nanosec":5,"sec":0},"theta":3.0,"v":0.1,"x":1.5,"y":-2.0}"#,
    r#"{"allocated":true,"episode":1,"is_event":true,"model_count":3,"model_vector":[0.5,0.25],"seq":4,"stable":false,"stamp":{"nanosec":5,"sec":0},"winner":-1}"#,
    r#"{"allocated":false,"episode":7,"is_event":false,"model_count":4,"model_vector":[],"seq":9,"stable":true,"stamp":{"nanosec":0,"sec":3},"winner":2}"#,
    r#"{"action":2,"episode":1,"seq":4,"stamp":{"nanosec":5,"sec":0},"values":[0.10000000149011612,0.20000000298023224,0.30000001192092896]}"#,
    r#"{"action":0,"episode":1,"seq":5,"stamp":{"nanosec":6,"sec":0},"values":[]}"#,
    r#"{"behavior":2,"decision":true,"episode":1,"feasible_mask":5,"left":0.5,"right":-0.5,"seq":9,"stamp":{"nanosec":1,"sec":3}}"#,
    r#"{"behavior":0,"decision":false,"episode":1,"feasible_mask":7,"left":0.10000000149011612,"right":0.10000000149011612,"seq":10,"stamp":{"nanosec":200000001,"sec":3}}"#,
    r#"{"cue":4294967295,"episode":1,"frames":40,"kind":1,"outcome":2,"reward":-0.5,"seq":4,"stamp":{"nanosec":5,"sec":0}}"#,
    r#"{"cue":1,"episode":0,"frames":0,"kind":0,"outcome":0,"reward":0.0,"seq":0,"stamp":{"nanosec":0,"sec":0}}"#,
];

/// The messages of the CDR golden file of engram-bus, decoded.
fn samples() -> Vec<Message> {
    include_str!("../../bus/src/schema/testdata/cdr-v1.txt")
        .lines()
        .map(|line| {
            let (topic, hex) = line
                .strip_prefix("CDR ")
                .and_then(|l| l.split_once(' '))
                .expect("CDR <topic> <hex>");
            let bytes: Vec<u8> = (0..hex.len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
                .collect();
            Message::decode(Channel::from_name(topic).unwrap(), &bytes).unwrap()
        })
        .collect()
}

#[test]
fn the_json_view_of_every_topic_is_unchanged() {
    let samples = samples();
    assert_eq!(samples.len(), EXPECTED.len());
    for (m, want) in samples.iter().zip(EXPECTED) {
        let got = serde_json::to_string(&message_to_json(m)).unwrap();
        assert_eq!(got, want, "{}", m.topic());
    }
}
