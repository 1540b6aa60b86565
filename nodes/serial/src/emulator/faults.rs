//! [`fault_burst`]: one of each fault a host must survive, for testing hosts.

use crate::protocol::{Message, SensorFrame};

/// One of each fault a host must count and skip, built from `frame`: 23 bytes of line noise,
/// `frame` with a bad CRC, a short frame (a motor-command header cut after 3 bytes), `frame` in
/// the next protocol version (one this crate does not speak), and `frame` with one value less (the sensor count changed).
pub fn fault_burst(frame: &SensorFrame) -> Vec<u8> {
    let mut out = b"\xff\xfe line noise \x01\x02\x03\x04".to_vec();
    out.push(0);
    let mut p = Message::Sensors(frame.clone()).payload();
    let n = p.len();
    p[n - 1] ^= 0x5a; // the CRC no longer matches
    crate::cobs::encode(&p, &mut out);
    out.push(0);
    let mut short = vec![
        crate::PROTOCOL_VERSION,
        crate::protocol::code::MOTOR,
        1,
        2,
        3,
    ];
    let crc = crc32fast::hash(&short);
    short.extend_from_slice(&crc.to_le_bytes());
    crate::cobs::encode(&short, &mut out);
    out.push(0);
    let mut v2 = Message::Sensors(frame.clone()).payload();
    v2[0] = crate::PROTOCOL_VERSION + 1;
    let crc = crc32fast::hash(&v2[..n - 4]);
    v2[n - 4..].copy_from_slice(&crc.to_le_bytes());
    crate::cobs::encode(&v2, &mut out);
    out.push(0);
    let mut fewer = frame.clone();
    fewer.values.pop();
    Message::Sensors(fewer).encode(&mut out);
    out
}

#[cfg(test)]
mod fault_tests {
    use super::*;
    use crate::emulator::{EmulatedRobot, EmulatorOptions};
    use crate::Decoder;
    use engram_sim::SimConfig;
    use std::time::Instant;

    #[test]
    fn a_fault_burst_is_five_skipped_frames_and_one_layout_mismatch() {
        let mut r = EmulatedRobot::new(SimConfig::default(), EmulatorOptions::default());
        let (f, _) = r.tick(Instant::now());
        let mut d = Decoder::new();
        let mut out = Vec::new();
        d.push(&fault_burst(&f), &mut out);
        let c = d.counters();
        assert_eq!(
            (c.bad_crc + c.bad_cobs, c.short, c.wrong_version),
            (2, 1, 1),
            "{c:?}"
        );
        assert_eq!(out.len(), 1, "only the frame with one value less decodes");
        let Message::Sensors(fewer) = &out[0] else {
            panic!()
        };
        assert_eq!(fewer.values.len(), f.values.len() - 1);
    }
}
