//! [`SensorGuard`]: the one rule for sensor values a sensor cannot have, applied by every source
//! (simulator, replayed session, robot) before a frame goes on `sensors`.
//!
//! A value is **faulty** when it is NaN, +inf, −inf, or outside the channel's announced
//! `[min, max]` by more than [`RANGE_MARGIN`] of the range's width (a robot's hello announces
//! it; the simulator's channels are `[0, 1]`; a channel with no announced range is only checked
//! for finiteness). The rule:
//!
//! - a faulty value is replaced by **the channel's last good value**; before the channel had a
//!   good value, by the midpoint of its announced range (0 without one): the value that leans
//!   to neither end, so a frame of garbage at start does not look like a wall or an open side;
//! - it is counted per channel and kind ([`ChannelFaults`]), and the frame counts as held;
//! - the frame itself is kept: its seq, stamp and the other channels' values are true, and a
//!   pipeline in lockstep must answer every seq.
//!
//! So nothing downstream (ARAVQ, the executor, the learner, the recorder) sees a non-finite
//! number, and what was replaced is never silent: the source's report, the recording's metadata
//! (the cumulative [`FaultTally`] on [`crate::topics::SENSOR_FAULTS`]) and `engram inspect`
//! say how many values of which channel were held.
//!
//! ```
//! use engram_bus::guard::{SensorGuard, SensorRange};
//!
//! let mut guard = SensorGuard::new(vec![SensorRange::new(0.0, 1.0); 2]);
//! let mut frame = [0.25, f32::NAN];
//! guard.apply(&mut frame);
//! assert_eq!(frame, [0.25, 0.5]); // no good value yet: the midpoint
//! let mut frame = [f32::INFINITY, 0.75];
//! guard.apply(&mut frame);
//! assert_eq!(frame, [0.25, 0.75]); // the last good value
//! let mut frame = [1.05, 7.0]; // 1.05 is within the margin; 7 is not
//! guard.apply(&mut frame);
//! assert_eq!(frame, [1.05, 0.75]);
//! assert_eq!(guard.faults()[0].pos_inf, 1);
//! assert_eq!(guard.faults()[1].nan + guard.faults()[1].out_of_range, 2);
//! assert_eq!(guard.held_frames(), 3);
//! ```

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

use crate::NodeReport;

/// How far outside its announced `[min, max]` a value may lie, as a fraction of `max − min`,
/// before it counts as one a sensor cannot have: 10 %. Calibration drift and noise put real
/// readings a little outside the datasheet's range; a reading 10 % of the whole range beyond
/// it is a broken wire, a glitching driver or a decoding error.
pub const RANGE_MARGIN: f32 = 0.1;

/// Channels the bus tally ([`FaultTally`]) holds counts for: the most sensors a robot may
/// announce. Channels past it are still guarded and counted in the source's report.
pub const MAX_CHANNELS: usize = 64;

/// A channel's announced range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorRange {
    /// Smallest value the sensor gives.
    pub min: f32,
    /// Largest value the sensor gives.
    pub max: f32,
}

impl SensorRange {
    /// `[min, max]`.
    pub fn new(min: f32, max: f32) -> Self {
        Self { min, max }
    }

    /// The value used before a channel had a good one.
    pub fn midpoint(&self) -> f32 {
        self.min + (self.max - self.min) / 2.0
    }

    /// `v` lies within the range widened by [`RANGE_MARGIN`] on each side.
    pub fn accepts(&self, v: f32) -> bool {
        let m = (self.max - self.min) * RANGE_MARGIN;
        v >= self.min - m && v <= self.max + m
    }

    fn usable(&self) -> bool {
        self.min.is_finite() && self.max.is_finite() && self.min <= self.max
    }
}

/// What is wrong with a value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// Not a number.
    Nan,
    /// +inf.
    PosInf,
    /// −inf.
    NegInf,
    /// Finite, but outside the announced range by more than [`RANGE_MARGIN`].
    OutOfRange,
}

/// The fault of `v` in a channel of `range` (`None`: no announced range), if any.
pub fn classify(v: f32, range: Option<&SensorRange>) -> Option<Fault> {
    if v.is_nan() {
        Some(Fault::Nan)
    } else if v == f32::INFINITY {
        Some(Fault::PosInf)
    } else if v == f32::NEG_INFINITY {
        Some(Fault::NegInf)
    } else if range.is_some_and(|r| !r.accepts(v)) {
        Some(Fault::OutOfRange)
    } else {
        None
    }
}

/// One channel's faulty values, by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ChannelFaults {
    /// NaN values.
    pub nan: u64,
    /// +inf values.
    pub pos_inf: u64,
    /// −inf values.
    pub neg_inf: u64,
    /// Finite values beyond the announced range by more than [`RANGE_MARGIN`].
    pub out_of_range: u64,
}

impl ChannelFaults {
    /// All faulty values of the channel (each one was held).
    pub fn total(&self) -> u64 {
        self.nan + self.pos_inf + self.neg_inf + self.out_of_range
    }

    fn add(&mut self, f: Fault) {
        match f {
            Fault::Nan => self.nan += 1,
            Fault::PosInf => self.pos_inf += 1,
            Fault::NegInf => self.neg_inf += 1,
            Fault::OutOfRange => self.out_of_range += 1,
        }
    }

    /// `(kind, count)` in a fixed order; the kinds are the report's and the metadata's keys.
    pub fn kinds(&self) -> [(&'static str, u64); 4] {
        [
            ("nan", self.nan),
            ("pos_inf", self.pos_inf),
            ("neg_inf", self.neg_inf),
            ("out_of_range", self.out_of_range),
        ]
    }
}

/// The guard of one source: the announced ranges, each channel's last good value and the
/// counts. Pure: no bus, no clock.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorGuard {
    ranges: Vec<SensorRange>,
    last_good: Vec<f32>,
    faults: Vec<ChannelFaults>,
    frames: u64,
    held_frames: u64,
}

impl SensorGuard {
    /// A guard for channels with these announced ranges (channel i has `ranges[i]`; channels
    /// past the end, and ranges that are not finite with `min ≤ max`, are checked for
    /// finiteness only).
    pub fn new(ranges: Vec<SensorRange>) -> Self {
        Self {
            ranges,
            last_good: Vec::new(),
            faults: Vec::new(),
            frames: 0,
            held_frames: 0,
        }
    }

    /// A guard that knows no ranges yet: it refuses non-finite values only.
    pub fn finite_only() -> Self {
        Self::new(Vec::new())
    }

    /// Sets the announced ranges (a robot's hello came); counts and last good values stay.
    pub fn set_ranges(&mut self, ranges: Vec<SensorRange>) {
        self.ranges = ranges;
    }

    /// The announced ranges.
    pub fn ranges(&self) -> &[SensorRange] {
        &self.ranges
    }

    fn range(&self, i: usize) -> Option<&SensorRange> {
        self.ranges.get(i).filter(|r| r.usable())
    }

    /// Applies the rule to one frame in place; returns how many values it replaced.
    pub fn apply(&mut self, values: &mut [f32]) -> usize {
        if self.last_good.len() < values.len() {
            for i in self.last_good.len()..values.len() {
                let start = self.range(i).map_or(0.0, SensorRange::midpoint);
                self.last_good.push(start);
            }
            self.faults.resize(values.len(), ChannelFaults::default());
        }
        self.frames += 1;
        let mut held = 0;
        for (i, v) in values.iter_mut().enumerate() {
            match classify(*v, self.range(i)) {
                None => self.last_good[i] = *v,
                Some(f) => {
                    self.faults[i].add(f);
                    *v = self.last_good[i];
                    held += 1;
                }
            }
        }
        if held > 0 {
            self.held_frames += 1;
        }
        held
    }

    /// Frames the guard looked at.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Frames in which at least one value was held.
    pub fn held_frames(&self) -> u64 {
        self.held_frames
    }

    /// Per channel, the faulty values seen (as long as the longest frame).
    pub fn faults(&self) -> &[ChannelFaults] {
        &self.faults
    }

    /// All values held.
    pub fn held_values(&self) -> u64 {
        self.faults.iter().map(ChannelFaults::total).sum()
    }

    /// Notes the counts into `report`: `held_frames`, `held_values`, and for each channel with
    /// faults `faults.<name>.<kind>` (`nan`, `pos_inf`, `neg_inf`, `out_of_range`); `names`
    /// are the channels' names (a missing name is the channel's index).
    pub fn note(&self, report: &mut NodeReport, names: &[String]) {
        report.note("held_frames", self.held_frames);
        report.note("held_values", self.held_values());
        for (i, f) in self.faults.iter().enumerate() {
            let name = names.get(i).cloned().unwrap_or_else(|| i.to_string());
            for (kind, n) in f.kinds() {
                if n > 0 {
                    report.note(&format!("faults.{name}.{kind}"), n);
                }
            }
        }
    }

    /// The counts as the bus carries them to the recorder.
    pub fn tally(&self) -> FaultTally {
        let mut t = FaultTally {
            frames: self.frames,
            held_frames: self.held_frames,
            channels: self.faults.len().min(MAX_CHANNELS) as u32,
            ..FaultTally::default()
        };
        for (i, f) in self.faults.iter().take(MAX_CHANNELS).enumerate() {
            t.nan[i] = f.nan;
            t.pos_inf[i] = f.pos_inf;
            t.neg_inf[i] = f.neg_inf;
            t.out_of_range[i] = f.out_of_range;
        }
        t
    }
}

/// A source's cumulative guard counts on [`crate::topics::SENSOR_FAULTS`]: published after
/// every frame in which the guard held a value (and once at the start), so the newest one
/// is the whole story and a lost one loses nothing. The recorder writes the newest into the
/// recording's metadata.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("engram::FaultTally")]
#[repr(C)]
pub struct FaultTally {
    /// Frames the guard looked at.
    pub frames: u64,
    /// Frames with at least one value held.
    pub held_frames: u64,
    /// Channels counted below.
    pub channels: u32,
    /// Zero.
    pub _reserved: u32,
    /// NaN values per channel.
    pub nan: [u64; MAX_CHANNELS],
    /// +inf values per channel.
    pub pos_inf: [u64; MAX_CHANNELS],
    /// −inf values per channel.
    pub neg_inf: [u64; MAX_CHANNELS],
    /// Out-of-range values per channel.
    pub out_of_range: [u64; MAX_CHANNELS],
}
const _: () = assert!(core::mem::size_of::<FaultTally>() == 24 + 4 * 8 * MAX_CHANNELS);

impl Default for FaultTally {
    fn default() -> Self {
        Self {
            frames: 0,
            held_frames: 0,
            channels: 0,
            _reserved: 0,
            nan: [0; MAX_CHANNELS],
            pos_inf: [0; MAX_CHANNELS],
            neg_inf: [0; MAX_CHANNELS],
            out_of_range: [0; MAX_CHANNELS],
        }
    }
}

impl FaultTally {
    /// Channel `i`'s counts.
    pub fn channel(&self, i: usize) -> ChannelFaults {
        ChannelFaults {
            nan: self.nan[i],
            pos_inf: self.pos_inf[i],
            neg_inf: self.neg_inf[i],
            out_of_range: self.out_of_range[i],
        }
    }

    /// The metadata map's entries: `sensor_faults.frames`, `sensor_faults.held_frames`, and
    /// `sensor_faults.<i>.<kind>` for every counted channel and kind (zeros included, so a
    /// reader can tell "none" from "not counted").
    pub fn to_entries(&self) -> Vec<(String, String)> {
        let mut out = vec![
            ("sensor_faults.frames".to_string(), self.frames.to_string()),
            (
                "sensor_faults.held_frames".to_string(),
                self.held_frames.to_string(),
            ),
            (
                "sensor_faults.channels".to_string(),
                self.channels.to_string(),
            ),
        ];
        for i in 0..(self.channels as usize).min(MAX_CHANNELS) {
            for (kind, n) in self.channel(i).kinds() {
                out.push((format!("sensor_faults.{i}.{kind}"), n.to_string()));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn unit(n: usize) -> SensorGuard {
        SensorGuard::new(vec![SensorRange::new(0.0, 1.0); n])
    }

    #[test]
    fn each_kind_is_counted_on_its_channel_and_held() {
        let mut g = unit(3);
        let mut f = [0.2, 0.4, 0.6];
        assert_eq!(g.apply(&mut f), 0);
        let mut f = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
        assert_eq!(g.apply(&mut f), 3);
        assert_eq!(f, [0.2, 0.4, 0.6]);
        let mut f = [-0.5, 0.5, 1.2];
        assert_eq!(g.apply(&mut f), 2);
        assert_eq!(f, [0.2, 0.5, 0.6]);
        let faults = g.faults();
        assert_eq!(
            faults[0],
            ChannelFaults {
                nan: 1,
                out_of_range: 1,
                ..Default::default()
            }
        );
        assert_eq!(
            faults[1],
            ChannelFaults {
                pos_inf: 1,
                ..Default::default()
            }
        );
        assert_eq!(
            faults[2],
            ChannelFaults {
                neg_inf: 1,
                out_of_range: 1,
                ..Default::default()
            }
        );
        assert_eq!((g.frames(), g.held_frames(), g.held_values()), (3, 2, 5));
    }

    #[test]
    fn the_margin_is_ten_percent_of_the_range_on_each_side() {
        let r = SensorRange::new(-1.0, 3.0);
        assert!(r.accepts(-1.4) && r.accepts(3.4));
        assert!(!r.accepts(-1.41) && !r.accepts(3.41));
        assert_eq!(classify(3.5, Some(&r)), Some(Fault::OutOfRange));
        assert_eq!(classify(1e30, None), None, "no range: finite passes");
        assert_eq!(classify(f32::NAN, None), Some(Fault::Nan));
    }

    #[test]
    fn before_a_good_value_the_midpoint_stands_in_and_without_a_range_zero() {
        let mut g = SensorGuard::new(vec![SensorRange::new(2.0, 4.0)]);
        let mut f = [f32::NAN, f32::NAN];
        g.apply(&mut f);
        assert_eq!(f, [3.0, 0.0]);
        // A range that is not one is not used.
        let mut g = SensorGuard::new(vec![SensorRange::new(f32::NAN, 1.0)]);
        let mut f = [5.0];
        assert_eq!(g.apply(&mut f), 0);
    }

    #[test]
    fn ranges_set_later_keep_the_counts_and_longer_frames_grow_the_channels() {
        let mut g = SensorGuard::finite_only();
        let mut f = [f32::NAN];
        g.apply(&mut f);
        g.set_ranges(vec![SensorRange::new(0.0, 1.0); 2]);
        let mut f = [9.0, 0.5];
        assert_eq!(g.apply(&mut f), 1);
        assert_eq!(f, [0.0, 0.5]);
        assert_eq!(g.faults().len(), 2);
        assert_eq!(g.faults()[0].total(), 2);
    }

    #[test]
    fn the_report_and_the_tally_carry_the_same_counts() {
        let mut g = unit(2);
        g.apply(&mut [f32::NAN, 0.5]);
        g.apply(&mut [0.5, f32::NEG_INFINITY]);
        g.apply(&mut [0.5, 0.5]);
        let mut r = NodeReport::new("x");
        g.note(&mut r, &["left".into()]);
        let notes: Vec<_> = r.notes.iter().map(|(k, v)| format!("{k}={v}")).collect();
        assert_eq!(
            notes,
            [
                "held_frames=2",
                "held_values=2",
                "faults.left.nan=1",
                "faults.1.neg_inf=1"
            ]
        );
        let t = g.tally();
        assert_eq!((t.frames, t.held_frames, t.channels), (3, 2, 2));
        assert_eq!(t.channel(0).nan, 1);
        assert_eq!(t.channel(1).neg_inf, 1);
        let e = t.to_entries();
        assert_eq!(e.len(), 3 + 2 * 4);
        assert!(e.contains(&("sensor_faults.1.neg_inf".into(), "1".into())));
    }

    proptest! {
        /// Whatever bit patterns come in, what goes out is finite, within the widened range,
        /// and each value is either the one that came or the channel's last good one.
        #[test]
        fn any_bit_patterns_leave_every_value_finite_and_in_range(
            frames in prop::collection::vec(prop::collection::vec(any::<u32>(), 3), 1..60)
        ) {
            let mut g = SensorGuard::new(vec![SensorRange::new(0.0, 1.0), SensorRange::new(-5.0, 5.0)]);
            let mut held_total = 0u64;
            let mut last: Vec<Option<f32>> = vec![None; 3];
            for bits in frames {
                let raw: Vec<f32> = bits.iter().map(|b| f32::from_bits(*b)).collect();
                let mut v = raw.clone();
                held_total += g.apply(&mut v) as u64;
                for i in 0..3 {
                    prop_assert!(v[i].is_finite());
                    if let Some(r) = g.ranges().get(i) {
                        prop_assert!(r.accepts(v[i]));
                    }
                    if v[i].to_bits() == raw[i].to_bits() {
                        last[i] = Some(v[i]);
                    } else {
                        let start = [0.5, 0.0, 0.0][i];
                        prop_assert_eq!(v[i], last[i].unwrap_or(start));
                    }
                }
            }
            prop_assert_eq!(g.held_values(), held_total);
        }
    }
}
