//! [`RateWatch`]: holds a robot to the frame rate its hello announces, and counts where it
//! does not.
//!
//! - **Faster than announced.** Frames pass through a token bucket that fills at
//!   [`RATE_TOLERANCE`] × the announced rate and holds at most [`BURST`] frames (a serial link
//!   or a busy host bunches a few frames; that is not a fast robot). A frame that finds the
//!   bucket empty is a *fast frame*: counted, warned about once, and — with
//!   [`FastFrames::Drop`], the default — dropped before it reaches the bus, so in realtime the
//!   pipeline keeps to the announced rate and the freshest in-rate frame is the one used.
//!   Dropping, not pacing: a queue of paced frames would grow without bound behind a robot
//!   that sends 4,000× its rate, and every frame in it would be stale.
//!   [`FastFrames::Pass`] counts them and passes them on (an emulator that runs faster than
//!   real time, `--speed` or `--lockstep`, announces its robot-time rate).
//! - **Slower than announced.** A frame more than [`LATE_PERIODS`] periods after the previous
//!   one is *late*; more than [`GAP_PERIODS`] periods of silence is a *gap* (counted once, with
//!   the longest). A reconnect starts afresh: its silence is the link's, counted as a
//!   disconnect.
//!
//! Pure: the caller gives the arrival times.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

/// Frames up to this factor faster than announced pass (jitter, a clock a little fast).
pub const RATE_TOLERANCE: f64 = 1.25;
/// Frames that may come at once after the bucket filled.
pub const BURST: f64 = 4.0;
/// A frame more than this many periods after the previous one is late.
pub const LATE_PERIODS: f64 = 1.5;
/// More than this many periods without a frame is a gap.
pub const GAP_PERIODS: f64 = 3.0;

/// What happens to frames faster than the announced rate (`source.fast_frames`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FastFrames {
    /// Counted and dropped: the pipeline keeps to the announced rate. Default.
    #[default]
    Drop,
    /// Counted and passed on (an emulator faster than real time).
    Pass,
}

/// What a [`RateWatch`] counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RateCounters {
    /// Frames faster than the announced rate.
    pub fast_frames: u64,
    /// Of those, dropped ([`FastFrames::Drop`]).
    pub dropped_fast: u64,
    /// Frames more than [`LATE_PERIODS`] (and at most [`GAP_PERIODS`]) periods after the last.
    pub late_frames: u64,
    /// Silences longer than [`GAP_PERIODS`] periods.
    pub gaps: u64,
    /// The longest of them, ms.
    pub longest_gap_ms: u64,
}

/// Whether a frame goes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Publish it.
    Pass,
    /// Faster than announced: drop it.
    Drop,
}

/// The rate check of one robot source.
#[derive(Debug, Clone)]
pub struct RateWatch {
    mode: FastFrames,
    period: Duration,
    tokens: f64,
    last: Option<Instant>,
    counters: RateCounters,
    warned: bool,
    warn_due: bool,
}

impl RateWatch {
    /// A watch for a robot that announced `rate_hz` (a non-positive or non-finite rate is not
    /// checked: every frame passes and nothing is counted).
    pub fn new(rate_hz: f32, mode: FastFrames) -> Self {
        let mut w = Self {
            mode,
            period: Duration::ZERO,
            tokens: BURST,
            last: None,
            counters: RateCounters::default(),
            warned: false,
            warn_due: false,
        };
        w.set_rate(rate_hz);
        w
    }

    /// The robot (re)announced `rate_hz`: a fresh start at that rate; the counts stay.
    pub fn set_rate(&mut self, rate_hz: f32) {
        self.period = if rate_hz.is_finite() && rate_hz > 0.0 {
            Duration::from_secs_f64(1.0 / rate_hz as f64)
        } else {
            Duration::ZERO
        };
        self.reset();
    }

    /// A new connection: the bucket full, no previous frame.
    pub fn reset(&mut self) {
        self.tokens = BURST;
        self.last = None;
    }

    /// The announced period (zero: not checked).
    pub fn period(&self) -> Duration {
        self.period
    }

    /// A frame arrived at `at`.
    pub fn frame(&mut self, at: Instant) -> Verdict {
        if self.period.is_zero() {
            return Verdict::Pass;
        }
        let p = self.period.as_secs_f64();
        if let Some(last) = self.last {
            let dt = at.saturating_duration_since(last).as_secs_f64();
            self.tokens = (self.tokens + dt / p * RATE_TOLERANCE).min(BURST);
            if dt > GAP_PERIODS * p {
                self.counters.gaps += 1;
                self.counters.longest_gap_ms = self.counters.longest_gap_ms.max((dt * 1e3) as u64);
            } else if dt > LATE_PERIODS * p {
                self.counters.late_frames += 1;
            }
        }
        self.last = Some(at);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            return Verdict::Pass;
        }
        self.counters.fast_frames += 1;
        if !self.warned {
            self.warned = true;
            self.warn_due = true;
        }
        match self.mode {
            FastFrames::Drop => {
                self.counters.dropped_fast += 1;
                Verdict::Drop
            }
            FastFrames::Pass => Verdict::Pass,
        }
    }

    /// True once, after the first fast frame: the caller warns then.
    pub fn take_warning(&mut self) -> bool {
        std::mem::take(&mut self.warn_due)
    }

    /// What was counted.
    pub fn counters(&self) -> RateCounters {
        self.counters
    }

    /// The mode.
    pub fn mode(&self) -> FastFrames {
        self.mode
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn a_robot_at_its_rate_with_jitter_passes_every_frame() {
        let mut w = RateWatch::new(5.0, FastFrames::Drop);
        let t0 = Instant::now();
        let mut t = t0;
        for i in 0..1000u64 {
            // ±40 ms of jitter around 200 ms.
            t += ms(160 + (i * 37) % 81);
            assert_eq!(w.frame(t), Verdict::Pass, "frame {i}");
        }
        assert_eq!(w.counters(), RateCounters::default());
        assert!(!w.take_warning());
    }

    #[test]
    fn a_burst_at_4000_times_the_rate_keeps_the_bucket_and_drops_the_rest() {
        let mut w = RateWatch::new(5.0, FastFrames::Drop);
        let t0 = Instant::now();
        w.frame(t0);
        // 4 tokens were there, one spent: 3 left, then 20,000 frames/s for 2,000 frames
        // (0.1 s: 0.625 tokens more).
        let mut passed = 0;
        for i in 1..=2000u64 {
            if w.frame(t0 + Duration::from_micros(50 * i)) == Verdict::Pass {
                passed += 1;
            }
        }
        assert_eq!(passed, 3);
        let c = w.counters();
        assert_eq!((c.fast_frames, c.dropped_fast), (1997, 1997));
        assert!(w.take_warning());
        assert!(!w.take_warning(), "warned once");
        // Back at the rate: passes again.
        assert_eq!(w.frame(t0 + ms(100) + ms(200)), Verdict::Pass);
    }

    #[test]
    fn pass_mode_counts_and_passes() {
        let mut w = RateWatch::new(5.0, FastFrames::Pass);
        let t0 = Instant::now();
        for i in 0..100u64 {
            assert_eq!(w.frame(t0 + ms(i)), Verdict::Pass);
        }
        let c = w.counters();
        assert_eq!((c.fast_frames, c.dropped_fast), (96, 0));
    }

    #[test]
    fn late_frames_and_gaps_are_counted_and_a_reconnect_starts_afresh() {
        let mut w = RateWatch::new(10.0, FastFrames::Drop);
        let t0 = Instant::now();
        w.frame(t0);
        w.frame(t0 + ms(100));
        w.frame(t0 + ms(300)); // 2 periods: late
        w.frame(t0 + ms(1300)); // 10 periods: a gap
        w.frame(t0 + ms(1600)); // exactly 3 periods: late, not a gap
        w.reset();
        w.frame(t0 + ms(9000)); // after a reconnect: nothing
        let c = w.counters();
        assert_eq!((c.late_frames, c.gaps, c.longest_gap_ms), (2, 1, 1000));
        assert_eq!(c.fast_frames, 0);
    }

    #[test]
    fn an_unusable_rate_checks_nothing() {
        let mut w = RateWatch::new(f32::NAN, FastFrames::Drop);
        let t0 = Instant::now();
        for _ in 0..10 {
            assert_eq!(w.frame(t0), Verdict::Pass);
        }
        assert_eq!(w.counters(), RateCounters::default());
    }

    proptest! {
        /// Over any arrival pattern, what passes never exceeds the bucket's bound:
        /// BURST + tolerance × rate × elapsed; and every frame is counted once.
        #[test]
        fn what_passes_stays_within_the_bound(gaps_us in prop::collection::vec(0u64..500_000, 1..500)) {
            let mut w = RateWatch::new(5.0, FastFrames::Drop);
            let t0 = Instant::now();
            let (mut t, mut passed) = (t0, 0u64);
            for g in &gaps_us {
                t += Duration::from_micros(*g);
                if w.frame(t) == Verdict::Pass { passed += 1; }
            }
            let elapsed = (t - t0).as_secs_f64();
            prop_assert!(passed as f64 <= BURST + RATE_TOLERANCE * 5.0 * elapsed + 1e-9);
            prop_assert_eq!(passed + w.counters().dropped_fast, gaps_us.len() as u64);
        }
    }
}
