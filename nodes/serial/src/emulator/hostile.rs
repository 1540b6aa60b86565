//! [`Hostile`]: the emulator as the hardware a host must survive (`--hostile`). It repeats a
//! cycle of [`CYCLE_FRAMES`] paced frames:
//!
//! | frame in cycle | what goes out |
//! |---|---|
//! | 0 ..= 9 | the frame as sensed |
//! | 10 | every value NaN |
//! | 11 | every value +inf |
//! | 12 | every value −inf |
//! | 13 | every value far out of its announced range (`max + 10 × (max − min)`) |
//! | 14 | the frame, then [`BURST_FRAMES`] copies of it back to back (thousands of times the announced rate) |
//! | 15 | the frame, then [`SILENCE_PERIODS`] announced periods of silence (robot time, not `--speed`'s) |
//!
//! and prints `hostile cycle=N` when cycle N is over (at the first frame after its silence).
//! After `max_cycles` cycles (if set) it sends only the frames as sensed. The cycle and its
//! counts start afresh at each host's connect, so they are what the host connected now saw
//! (the frames of an earlier connection left in a pty's buffer reach a new host before its
//! hello, and a host skips those). Every frame it does send is counted in [`HostileReport`],
//! so a test can hold a host's counts against it.

use std::time::Duration;

use serde::Serialize;

use crate::protocol::{Hello, SensorFrame};

/// Paced frames per cycle.
pub const CYCLE_FRAMES: u32 = 16;
/// Copies of frame 14 sent back to back.
pub const BURST_FRAMES: u32 = 2000;
/// Announced frame periods of silence after frame 15.
pub const SILENCE_PERIODS: u32 = 5;

/// What the hostile robot sent (only frames that went out are counted).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct HostileReport {
    /// Cycles over (their silence ended).
    pub cycles: u64,
    /// Frames of NaN values.
    pub nan_frames: u64,
    /// Frames of +inf values.
    pub pos_inf_frames: u64,
    /// Frames of −inf values.
    pub neg_inf_frames: u64,
    /// Frames of out-of-range values.
    pub out_of_range_frames: u64,
    /// Copies sent in bursts.
    pub burst_frames: u64,
    /// The fastest burst, frames per second (wall).
    pub burst_rate_hz: f64,
    /// Silences kept.
    pub silences: u64,
}

/// What to do after the frame [`Hostile::frame`] prepared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum After {
    /// Nothing: the next frame at its time.
    Nothing,
    /// Send this many copies of the frame back to back.
    Burst(u32),
    /// Send nothing for this long (wall).
    Silence(Duration),
}

/// The hostile cycle's state.
#[derive(Debug, Clone)]
pub struct Hostile {
    hello: Hello,
    max_cycles: Option<u64>,
    at: u32,
    silence: Duration,
    /// A silence is being kept: the next frame ends the cycle.
    in_silence: bool,
    /// What went out.
    pub report: HostileReport,
}

/// Which corruption frame `at` of the cycle carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Nan,
    PosInf,
    NegInf,
    OutOfRange,
}

impl Hostile {
    /// The cycle for a robot announcing `hello`, `max_cycles` times (`None`: without end).
    pub fn new(hello: Hello, max_cycles: Option<u64>) -> Self {
        let silence = Duration::from_secs_f64(SILENCE_PERIODS as f64 / hello.rate_hz as f64);
        Self {
            hello,
            max_cycles,
            at: 0,
            silence,
            in_silence: false,
            report: HostileReport::default(),
        }
    }

    /// A host connected: the cycle and the counts start afresh.
    pub fn restart(&mut self) {
        self.at = 0;
        self.in_silence = false;
        self.report = HostileReport::default();
    }

    fn over(&self) -> bool {
        self.max_cycles.is_some_and(|n| self.report.cycles >= n)
    }

    fn kind(&self) -> Option<Kind> {
        if self.over() {
            return None;
        }
        match self.at {
            10 => Some(Kind::Nan),
            11 => Some(Kind::PosInf),
            12 => Some(Kind::NegInf),
            13 => Some(Kind::OutOfRange),
            _ => None,
        }
    }

    /// Prepares the next paced frame (its values corrupted when the cycle says so); returns
    /// what to do after sending it, and whether a cycle just ended.
    pub fn frame(&mut self, frame: &mut SensorFrame) -> (After, bool) {
        let ended = std::mem::take(&mut self.in_silence);
        if ended {
            self.report.cycles += 1;
        }
        if let Some(kind) = self.kind() {
            for (v, s) in frame.values.iter_mut().zip(&self.hello.sensors) {
                *v = match kind {
                    Kind::Nan => f32::NAN,
                    Kind::PosInf => f32::INFINITY,
                    Kind::NegInf => f32::NEG_INFINITY,
                    Kind::OutOfRange => s.max + 10.0 * (s.max - s.min),
                };
            }
        }
        let after = match self.at {
            _ if self.over() => After::Nothing,
            14 => After::Burst(BURST_FRAMES),
            15 => After::Silence(self.silence),
            _ => After::Nothing,
        };
        (after, ended)
    }

    /// The prepared frame went out (or not): counts it and moves on.
    pub fn sent(&mut self, went_out: bool) {
        if went_out {
            match self.kind() {
                Some(Kind::Nan) => self.report.nan_frames += 1,
                Some(Kind::PosInf) => self.report.pos_inf_frames += 1,
                Some(Kind::NegInf) => self.report.neg_inf_frames += 1,
                Some(Kind::OutOfRange) => self.report.out_of_range_frames += 1,
                None => {}
            }
        }
        if self.at == 15 && !self.over() {
            self.in_silence = true;
            // A silence after a frame nobody got is none the host could see.
            self.report.silences += went_out as u64;
        }
        self.at = (self.at + 1) % CYCLE_FRAMES;
    }

    /// A burst of `sent` copies took `took`.
    pub fn burst_done(&mut self, sent: u32, took: Duration) {
        self.report.burst_frames += sent as u64;
        let rate = sent as f64 / took.as_secs_f64().max(1e-9);
        self.report.burst_rate_hz = self.report.burst_rate_hz.max(rate);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{SensorSpec, WireOdometry};

    #[test]
    fn a_cycle_corrupts_four_frames_bursts_once_and_falls_silent_once() {
        let hello = Hello {
            rate_hz: 5.0,
            sensors: vec![
                SensorSpec {
                    name: "a".into(),
                    min: 0.0,
                    max: 1.0,
                },
                SensorSpec {
                    name: "b".into(),
                    min: -2.0,
                    max: 2.0,
                },
            ],
        };
        let mut h = Hostile::new(hello, Some(2));
        let mut afters = Vec::new();
        let mut cycles_seen = 0;
        // Two cycles, then only sensed frames.
        for _ in 0..CYCLE_FRAMES * 4 {
            let mut f = SensorFrame {
                seq: 0,
                stamp_us: 0,
                odometry: WireOdometry::default(),
                values: vec![0.5, 0.5],
            };
            let (after, ended) = h.frame(&mut f);
            cycles_seen += ended as u32;
            if f.values[0].is_nan() {
                assert!(f.values[1].is_nan());
            }
            if f.values[0] > 1.0 && f.values[0].is_finite() {
                assert_eq!(f.values, [11.0, 42.0]);
            }
            afters.push(after);
            h.sent(true);
        }
        assert_eq!(cycles_seen, 2);
        let r = h.report;
        assert_eq!(
            (
                r.nan_frames,
                r.pos_inf_frames,
                r.neg_inf_frames,
                r.out_of_range_frames
            ),
            (2, 2, 2, 2)
        );
        assert_eq!((r.cycles, r.silences), (2, 2));
        assert_eq!(afters[14], After::Burst(BURST_FRAMES));
        assert_eq!(afters[15], After::Silence(Duration::from_secs(1)));
        assert_eq!(
            afters.iter().filter(|a| **a == After::Nothing).count(),
            CYCLE_FRAMES as usize * 4 - 4
        );
        h.restart();
        assert_eq!(h.report, HostileReport::default());
    }
}
