//! The messages of wire protocol version [`PROTOCOL_VERSION`] and their byte layout
//! (`PROTOCOL.md` is the normative description; this file implements it).
//!
//! ```text
//! on the wire:  COBS( payload ) 0x00
//! payload:      version u8 | type u8 | body … | crc32 u32 LE (IEEE, over version..body)
//! ```
//! Every number is little-endian; floats are IEEE-754 binary32.

use crate::cobs;

/// The protocol version this crate speaks (byte 0 of every payload). 2: the robot acknowledges
/// an episode reset (`episode_ack`); PROTOCOL.md "Versions" has what changed and how to migrate.
pub const PROTOCOL_VERSION: u8 = 2;
/// The version before: the host sends its connect in this version too, so a robot that still
/// speaks it answers and is refused by name instead of staying silent.
pub const PREVIOUS_VERSION: u8 = 1;
/// Most sensor values a robot can announce.
pub const MAX_SENSORS: usize = 64;
/// Longest sensor name, bytes (UTF-8).
pub const MAX_NAME_LEN: usize = 32;
/// Largest payload (version … crc) a receiver accepts: a hello of [`MAX_SENSORS`] sensors with
/// the longest names fits.
pub const MAX_PAYLOAD: usize = 2 + 5 + MAX_SENSORS * (9 + MAX_NAME_LEN) + 4;
const _: () = assert!(MAX_PAYLOAD == 2635);
/// Largest frame on the wire (COBS-encoded payload, delimiter not included).
pub const MAX_FRAME: usize = cobs::max_encoded_len(MAX_PAYLOAD);
/// Highest frame rate a robot can announce, Hz.
pub const MAX_RATE_HZ: f32 = 1000.0;

/// Message type codes (byte 1 of a payload).
pub mod code {
    /// Host → robot: please announce yourself.
    pub const CONNECT: u8 = 0x01;
    /// Robot → host: the sensor layout and frame rate.
    pub const HELLO: u8 = 0x02;
    /// Robot → host: one sensor frame with odometry.
    pub const SENSORS: u8 = 0x03;
    /// Host → robot: wheel speeds.
    pub const MOTOR: u8 = 0x04;
    /// Host → robot: motors off now.
    pub const STOP: u8 = 0x05;
    /// Host → robot: a new episode begins (the robot was put back at the start).
    pub const EPISODE: u8 = 0x06;
    /// Robot → host: the reset to an episode is done; every later frame is of that episode.
    pub const EPISODE_ACK: u8 = 0x07;
    /// Robot → host: what a robot that drives itself decided at a frame (its onboard policy).
    pub const DECISION: u8 = 0x08;
}

/// One sensor the robot announces: its name and the range of its values.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SensorSpec {
    /// Name, 1..=[`MAX_NAME_LEN`] bytes of UTF-8 (e.g. `ir_left_front`).
    pub name: String,
    /// Smallest value the sensor gives.
    pub min: f32,
    /// Largest value the sensor gives (> `min`).
    pub max: f32,
}

/// The robot's announcement: frame rate and sensor layout, fixed until it announces again.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Hello {
    /// Sensor frames per second the robot sends.
    pub rate_hz: f32,
    /// The sensors, in the order of every frame's values.
    pub sensors: Vec<SensorSpec>,
}

impl Hello {
    /// Number of values per frame.
    pub fn len(&self) -> usize {
        self.sensors.len()
    }
    /// The announced ranges, for the source's sensor guard ([`engram_bus::guard`]).
    #[cfg(feature = "node")]
    pub fn ranges(&self) -> Vec<engram_bus::guard::SensorRange> {
        self.sensors
            .iter()
            .map(|s| engram_bus::guard::SensorRange::new(s.min, s.max))
            .collect()
    }
    /// True when no sensor is announced (never for a valid hello).
    pub fn is_empty(&self) -> bool {
        self.sensors.is_empty()
    }
    /// Checks what a valid hello must hold; the message names the offending field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= MAX_RATE_HZ) {
            return Err(format!(
                "frame rate must be in (0, {MAX_RATE_HZ}] Hz, got {}",
                self.rate_hz
            ));
        }
        if self.sensors.is_empty() || self.sensors.len() > MAX_SENSORS {
            return Err(format!(
                "sensor count must be 1..={MAX_SENSORS}, got {}",
                self.sensors.len()
            ));
        }
        for (i, s) in self.sensors.iter().enumerate() {
            if s.name.is_empty() || s.name.len() > MAX_NAME_LEN {
                return Err(format!(
                    "sensor {i}: name must be 1..={MAX_NAME_LEN} bytes, got {}",
                    s.name.len()
                ));
            }
            if !(s.min.is_finite() && s.max.is_finite() && s.min < s.max) {
                return Err(format!(
                    "sensor {i} ({}): range must be finite with min < max, got [{}, {}]",
                    s.name, s.min, s.max
                ));
            }
        }
        Ok(())
    }
}

/// Odometry as the robot integrates it from its wheel encoders (reset at each episode start).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WireOdometry {
    /// x, m.
    pub x: f32,
    /// y, m.
    pub y: f32,
    /// Heading, rad.
    pub theta: f32,
    /// Forward speed, m/s.
    pub v: f32,
    /// Turn rate, rad/s.
    pub omega: f32,
}

/// One sensor frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFrame {
    /// The robot's frame counter (wraps; the host keeps its own session seq).
    pub seq: u32,
    /// The robot's clock at the frame, µs.
    pub stamp_us: u64,
    /// One value per announced sensor, in hello order.
    pub values: Vec<f32>,
    /// The odometry at the frame.
    pub odometry: WireOdometry,
}

/// Wheel speeds from the host, answering frame `seq`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorCommand {
    /// The robot frame this command answers.
    pub seq: u32,
    /// The behavior running (for the robot's display; the speeds are what count).
    pub behavior: u8,
    /// Left wheel speed, m/s.
    pub left: f32,
    /// Right wheel speed, m/s.
    pub right: f32,
}

impl MotorCommand {
    /// Behavior byte of a command that runs no behavior (motors off).
    pub const NO_BEHAVIOR: u8 = u8::MAX;

    /// Motors off, answering frame `seq` (a frame the host does not pass on).
    pub fn off(seq: u32) -> Self {
        Self {
            seq,
            behavior: Self::NO_BEHAVIOR,
            left: 0.0,
            right: 0.0,
        }
    }
}

/// What a robot that drives itself (its policy on board) decided at one of its frames: sent
/// right after that frame, so a host that only records has the robot's own choice.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotDecision {
    /// The robot frame decided on (the `sensors` message just before).
    pub seq: u32,
    /// The behavior running after this frame (the one actually executed).
    pub behavior: u8,
    /// This frame was an event at which the policy (re)chose a behavior.
    pub decision: bool,
    /// Bit k set when behavior k was feasible at this frame.
    pub feasible: u32,
    /// Left wheel speed the robot drives with, m/s.
    pub left: f32,
    /// Right wheel speed, m/s.
    pub right: f32,
}

impl RobotDecision {
    /// Bit 0 of the flags byte: [`RobotDecision::decision`].
    pub const FLAG_DECISION: u8 = 0x01;
}

/// A message of the protocol.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// Host → robot: announce yourself (answered with [`Message::Hello`]).
    Connect,
    /// Robot → host: layout and rate.
    Hello(Hello),
    /// Robot → host: a frame.
    Sensors(SensorFrame),
    /// Host → robot: wheel speeds.
    Motor(MotorCommand),
    /// Host → robot: motors off now.
    Stop,
    /// Host → robot: episode `episode` begins; the robot stands at the start.
    Episode {
        /// The episode that begins, counting from 0.
        episode: u32,
    },
    /// Robot → host: it stands at the start of episode `episode`; every frame after this
    /// message belongs to it (version 2).
    EpisodeAck {
        /// The episode acknowledged (the one the host's [`Message::Episode`] named).
        episode: u32,
    },
    /// Robot → host: a self-driving robot's own decision at a frame (added within version 2;
    /// an older host skips it as an unknown type).
    Decision(RobotDecision),
}

/// Why a received frame was skipped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameFault {
    /// Not valid COBS.
    Cobs,
    /// Fewer bytes than version, type and CRC, or than the body of its type needs.
    Short,
    /// The CRC does not match.
    Crc,
    /// Another protocol version.
    Version(u8),
    /// A type code this version does not know.
    UnknownType(u8),
    /// Fields out of range (a hello's sensor count, a name not UTF-8, trailing bytes, …).
    Invalid,
    /// Longer than [`MAX_FRAME`] before its delimiter.
    Oversized,
}

fn put_f32(out: &mut Vec<u8>, v: f32) {
    out.extend_from_slice(&v.to_le_bytes());
}

impl Message {
    /// The payload (version, type, body, CRC) of this message.
    pub fn payload(&self) -> Vec<u8> {
        let mut p = vec![PROTOCOL_VERSION];
        match self {
            Message::Connect => p.push(code::CONNECT),
            Message::Hello(h) => {
                p.push(code::HELLO);
                put_f32(&mut p, h.rate_hz);
                p.push(h.sensors.len().min(255) as u8);
                for s in &h.sensors {
                    put_f32(&mut p, s.min);
                    put_f32(&mut p, s.max);
                    let name = &s.name.as_bytes()[..s.name.len().min(255)];
                    p.push(name.len() as u8);
                    p.extend_from_slice(name);
                }
            }
            Message::Sensors(f) => {
                p.push(code::SENSORS);
                p.extend_from_slice(&f.seq.to_le_bytes());
                p.extend_from_slice(&f.stamp_us.to_le_bytes());
                p.push(f.values.len().min(255) as u8);
                for v in f.values.iter().take(255) {
                    put_f32(&mut p, *v);
                }
                let o = f.odometry;
                for v in [o.x, o.y, o.theta, o.v, o.omega] {
                    put_f32(&mut p, v);
                }
            }
            Message::Motor(m) => {
                p.push(code::MOTOR);
                p.extend_from_slice(&m.seq.to_le_bytes());
                p.push(m.behavior);
                put_f32(&mut p, m.left);
                put_f32(&mut p, m.right);
            }
            Message::Stop => p.push(code::STOP),
            Message::Episode { episode } => {
                p.push(code::EPISODE);
                p.extend_from_slice(&episode.to_le_bytes());
            }
            Message::EpisodeAck { episode } => {
                p.push(code::EPISODE_ACK);
                p.extend_from_slice(&episode.to_le_bytes());
            }
            Message::Decision(d) => {
                p.push(code::DECISION);
                p.extend_from_slice(&d.seq.to_le_bytes());
                p.push(d.behavior);
                p.push(if d.decision {
                    RobotDecision::FLAG_DECISION
                } else {
                    0
                });
                p.extend_from_slice(&d.feasible.to_le_bytes());
                put_f32(&mut p, d.left);
                put_f32(&mut p, d.right);
            }
        }
        let crc = crc32fast::hash(&p);
        p.extend_from_slice(&crc.to_le_bytes());
        p
    }

    /// Appends this message as it goes on the wire (COBS-encoded payload, then 0x00) to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        cobs::encode(&self.payload(), out);
        out.push(0);
    }

    /// A connect in protocol version [`PREVIOUS_VERSION`], as it goes on the wire: an old
    /// robot answers it with its hello, which the host counts and names (`wrong_version`); a
    /// robot of this version skips it.
    pub fn previous_version_connect() -> Vec<u8> {
        let mut p = vec![PREVIOUS_VERSION, code::CONNECT];
        let crc = crc32fast::hash(&p);
        p.extend_from_slice(&crc.to_le_bytes());
        let mut out = Vec::new();
        cobs::encode(&p, &mut out);
        out.push(0);
        out
    }

    /// The message as it goes on the wire.
    pub fn to_wire(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.encode(&mut out);
        out
    }

    /// Parses a payload (COBS already undone): checks length, CRC, version, type and fields.
    pub fn from_payload(p: &[u8]) -> Result<Message, FrameFault> {
        if p.len() < 6 {
            return Err(FrameFault::Short);
        }
        let (data, crc) = p.split_at(p.len() - 4);
        let crc = u32::from_le_bytes(crc.try_into().expect("4 bytes"));
        if crc32fast::hash(data) != crc {
            return Err(FrameFault::Crc);
        }
        if data[0] != PROTOCOL_VERSION {
            return Err(FrameFault::Version(data[0]));
        }
        let mut r = Reader(&data[2..]);
        let msg = match data[1] {
            code::CONNECT => Message::Connect,
            code::STOP => Message::Stop,
            code::EPISODE => Message::Episode { episode: r.u32()? },
            code::EPISODE_ACK => Message::EpisodeAck { episode: r.u32()? },
            code::DECISION => {
                let seq = r.u32()?;
                let behavior = r.u8()?;
                let flags = r.u8()?;
                if flags & !RobotDecision::FLAG_DECISION != 0 {
                    return Err(FrameFault::Invalid);
                }
                Message::Decision(RobotDecision {
                    seq,
                    behavior,
                    decision: flags & RobotDecision::FLAG_DECISION != 0,
                    feasible: r.u32()?,
                    left: r.f32()?,
                    right: r.f32()?,
                })
            }
            code::MOTOR => Message::Motor(MotorCommand {
                seq: r.u32()?,
                behavior: r.u8()?,
                left: r.f32()?,
                right: r.f32()?,
            }),
            code::HELLO => {
                let rate_hz = r.f32()?;
                let n = r.u8()? as usize;
                let mut sensors = Vec::with_capacity(n.min(MAX_SENSORS));
                for _ in 0..n {
                    let min = r.f32()?;
                    let max = r.f32()?;
                    let len = r.u8()? as usize;
                    let name = std::str::from_utf8(r.bytes(len)?)
                        .map_err(|_| FrameFault::Invalid)?
                        .to_string();
                    sensors.push(SensorSpec { name, min, max });
                }
                let hello = Hello { rate_hz, sensors };
                hello.validate().map_err(|_| FrameFault::Invalid)?;
                Message::Hello(hello)
            }
            code::SENSORS => {
                let seq = r.u32()?;
                let stamp_us = r.u64()?;
                let n = r.u8()? as usize;
                if n == 0 || n > MAX_SENSORS {
                    return Err(FrameFault::Invalid);
                }
                let mut values = Vec::with_capacity(n);
                for _ in 0..n {
                    values.push(r.f32()?);
                }
                let odometry = WireOdometry {
                    x: r.f32()?,
                    y: r.f32()?,
                    theta: r.f32()?,
                    v: r.f32()?,
                    omega: r.f32()?,
                };
                Message::Sensors(SensorFrame {
                    seq,
                    stamp_us,
                    values,
                    odometry,
                })
            }
            other => return Err(FrameFault::UnknownType(other)),
        };
        if !r.0.is_empty() {
            return Err(FrameFault::Invalid);
        }
        Ok(msg)
    }
}

/// Reads little-endian fields off a body; running out is [`FrameFault::Short`].
struct Reader<'a>(&'a [u8]);

impl<'a> Reader<'a> {
    fn bytes(&mut self, n: usize) -> Result<&'a [u8], FrameFault> {
        if self.0.len() < n {
            return Err(FrameFault::Short);
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Ok(head)
    }
    fn u8(&mut self) -> Result<u8, FrameFault> {
        Ok(self.bytes(1)?[0])
    }
    fn u32(&mut self) -> Result<u32, FrameFault> {
        Ok(u32::from_le_bytes(self.bytes(4)?.try_into().expect("4")))
    }
    fn u64(&mut self) -> Result<u64, FrameFault> {
        Ok(u64::from_le_bytes(self.bytes(8)?.try_into().expect("8")))
    }
    fn f32(&mut self) -> Result<f32, FrameFault> {
        Ok(f32::from_le_bytes(self.bytes(4)?.try_into().expect("4")))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn hello(n: usize) -> Hello {
        Hello {
            rate_hz: 5.0,
            sensors: (0..n)
                .map(|i| SensorSpec {
                    name: format!("ir_{i}"),
                    min: 0.0,
                    max: 1.0,
                })
                .collect(),
        }
    }

    #[test]
    fn a_motor_command_has_the_documented_layout() {
        let m = Message::Motor(MotorCommand {
            seq: 7,
            behavior: 2,
            left: 0.5,
            right: -0.5,
        });
        let p = m.payload();
        assert_eq!(&p[..7], &[PROTOCOL_VERSION, 0x04, 7, 0, 0, 0, 2]);
        assert_eq!(&p[7..11], &0.5f32.to_le_bytes());
        assert_eq!(p.len(), 2 + 13 + 4);
        assert_eq!(Message::from_payload(&p), Ok(m));
    }

    #[test]
    fn every_fault_is_named() {
        let mut p = Message::Connect.payload();
        assert_eq!(Message::from_payload(&p[..5]), Err(FrameFault::Short));
        p[1] ^= 0x40;
        assert_eq!(Message::from_payload(&p), Err(FrameFault::Crc));
        let mut v9 = vec![9, code::CONNECT];
        v9.extend_from_slice(&crc32fast::hash(&v9).to_le_bytes());
        assert_eq!(Message::from_payload(&v9), Err(FrameFault::Version(9)));
        let mut unk = vec![PROTOCOL_VERSION, 0x7f];
        unk.extend_from_slice(&crc32fast::hash(&unk).to_le_bytes());
        assert_eq!(
            Message::from_payload(&unk),
            Err(FrameFault::UnknownType(0x7f))
        );
        let mut bad = Hello {
            rate_hz: 5.0,
            sensors: vec![SensorSpec {
                name: "x".into(),
                min: 1.0,
                max: 1.0,
            }],
        };
        assert_eq!(
            Message::from_payload(&Message::Hello(bad.clone()).payload()),
            Err(FrameFault::Invalid)
        );
        bad.sensors[0].max = 2.0;
        assert!(Message::from_payload(&Message::Hello(bad).payload()).is_ok());
    }

    #[test]
    fn an_episode_ack_has_the_documented_layout() {
        let m = Message::EpisodeAck {
            episode: 0x0102_0304,
        };
        let p = m.payload();
        assert_eq!(&p[..6], &[2, 0x07, 4, 3, 2, 1]);
        assert_eq!(p.len(), 2 + 4 + 4);
        assert_eq!(Message::from_payload(&p), Ok(m));
    }

    #[test]
    fn a_decision_has_the_documented_layout() {
        let m = Message::Decision(RobotDecision {
            seq: 7,
            behavior: 2,
            decision: true,
            feasible: 0b101,
            left: 0.25,
            right: -0.5,
        });
        let p = m.payload();
        assert_eq!(&p[..8], &[2, 0x08, 7, 0, 0, 0, 2, 1]);
        assert_eq!(&p[8..12], &5u32.to_le_bytes());
        assert_eq!(&p[12..16], &0.25f32.to_le_bytes());
        assert_eq!(p.len(), 2 + 18 + 4);
        assert_eq!(Message::from_payload(&p), Ok(m));
        // Flags beyond bit 0 are reserved: a decision with them is not this version's.
        let mut bad = p[..p.len() - 4].to_vec();
        bad[7] = 0x03;
        bad.extend_from_slice(&crc32fast::hash(&bad).to_le_bytes());
        assert_eq!(Message::from_payload(&bad), Err(FrameFault::Invalid));
    }

    #[test]
    fn the_previous_versions_connect_is_skipped_as_another_version() {
        let mut d = crate::Decoder::new();
        let mut out = Vec::new();
        d.push(&Message::previous_version_connect(), &mut out);
        assert!(out.is_empty());
        assert_eq!(
            (d.counters().wrong_version, d.counters().last_wrong_version),
            (1, PREVIOUS_VERSION)
        );
    }

    #[test]
    fn wire_sizes_as_benchmarks_md_states_them() {
        let f = Message::Sensors(SensorFrame {
            seq: 1,
            stamp_us: 2,
            values: vec![0.5; 5],
            odometry: WireOdometry::default(),
        });
        assert_eq!(f.to_wire().len(), 61);
        assert_eq!(Message::Motor(MotorCommand::default()).to_wire().len(), 21);
    }

    #[test]
    fn the_largest_hello_fits_the_largest_payload() {
        let mut h = hello(MAX_SENSORS);
        for s in &mut h.sensors {
            s.name = "n".repeat(MAX_NAME_LEN);
        }
        assert_eq!(Message::Hello(h).payload().len(), MAX_PAYLOAD);
    }
}
