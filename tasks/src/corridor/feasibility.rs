//! [`Feasibility`]: which corridor behaviors can run, from the median-filtered IR readings.
//!
//! Its own type so that everyone who needs the mask at a frame computes it the same way: the
//! executor decides with it, and the policy stage feeds an instance of it the same sensor frames
//! so the mask a learner sees (and learns with) at an event is the executor's mask at that frame.

use super::{Behavior, ExecutorConfig};
use crate::FeasibilityFilter;

/// The median filter over the last IR frames and the feasibility mask it gives. Pure: fed one
/// frame at a time with [`Feasibility::observe`], emptied at each episode start with
/// [`Feasibility::reset`].
#[derive(Debug, Clone, PartialEq)]
pub struct Feasibility {
    open_threshold: f32,
    filter_frames: usize,
    /// Frame indices of the left-front, left-rear, right-front and right-rear IR readings.
    channels: [usize; 4],
    history: Vec<[f32; 4]>,
    filtered: [f32; 4],
}

impl Feasibility {
    /// A filter with `config`'s `open_threshold` and `filter_frames`, as at an episode start,
    /// reading the IR values at frame indices 0–3 (the simulator's layout).
    pub fn new(config: &ExecutorConfig) -> Self {
        Self::with_channels(config, [0, 1, 2, 3])
    }

    /// As [`Feasibility::new`], reading the left-front, left-rear, right-front and right-rear IR
    /// values at frame indices `channels` ([`super::ir_channels`] finds them by name).
    pub fn with_channels(config: &ExecutorConfig, channels: [usize; 4]) -> Self {
        let mut f = Self {
            open_threshold: config.open_threshold,
            filter_frames: config.filter_frames,
            channels,
            history: Vec::with_capacity(config.filter_frames + 1),
            filtered: [0.0; 4],
        };
        f.reset();
        f
    }

    /// Forgets the frames seen: the robot was carried back to the start.
    pub fn reset(&mut self) {
        self.history.clear();
        // Neither side open until a frame says so: only forward is feasible.
        self.filtered = [0.5; 4];
    }

    /// Takes a frame's sensor values (its IR readings at the filter's channels; a missing or
    /// non-finite one reads as 0).
    pub fn observe(&mut self, frame: &[f32]) {
        let mut r = [0.0f32; 4];
        for (i, &k) in self.channels.iter().enumerate() {
            r[i] = frame
                .get(k)
                .copied()
                .filter(|v| v.is_finite())
                .unwrap_or(0.0);
        }
        self.history.push(r);
        if self.history.len() > self.filter_frames {
            self.history.remove(0);
        }
        // A median, not a mean: a single spike or dropout must not open or close a side.
        let mut col = [0.0f32; 16];
        let n = self.history.len().min(col.len());
        for i in 0..4 {
            for (c, h) in col.iter_mut().zip(&self.history[self.history.len() - n..]) {
                *c = h[i];
            }
            col[..n].sort_by(|a, b| a.total_cmp(b));
            self.filtered[i] = col[n / 2];
        }
    }

    /// The filtered IR readings.
    pub fn filtered(&self) -> [f32; 4] {
        self.filtered
    }

    /// Both left sensors read open space.
    pub fn left_open(&self) -> bool {
        let t = self.open_threshold;
        self.filtered[0] < t && self.filtered[1] < t
    }

    /// Both right sensors read open space.
    pub fn right_open(&self) -> bool {
        let t = self.open_threshold;
        self.filtered[2] < t && self.filtered[3] < t
    }

    /// The feasibility mask now: bit k set when behavior k can run.
    pub fn mask(&self) -> u32 {
        let (lo, ro) = (self.left_open(), self.right_open());
        let mut mask = 0;
        // At a junction (open on both sides) there is nothing to follow straight on.
        if !(lo && ro) {
            mask |= 1 << Behavior::Forward.index();
        }
        if lo {
            mask |= 1 << Behavior::TurnLeft.index();
        }
        if ro {
            mask |= 1 << Behavior::TurnRight.index();
        }
        mask
    }
}

impl FeasibilityFilter for Feasibility {
    fn reset(&mut self) {
        Feasibility::reset(self)
    }
    fn observe(&mut self, sensors: &[f32]) {
        Feasibility::observe(self, sensors)
    }
    fn mask(&self) -> u32 {
        Feasibility::mask(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filter() -> Feasibility {
        Feasibility::new(&ExecutorConfig::default())
    }

    #[test]
    fn before_any_frame_only_forward_is_feasible() {
        assert_eq!(filter().mask(), 0b001);
    }

    #[test]
    fn an_open_side_needs_a_majority_of_the_filtered_frames() {
        let mut f = filter();
        f.observe(&[0.5, 0.5, 0.5, 0.5]);
        f.observe(&[0.0, 0.0, 0.5, 0.5]);
        assert_eq!(f.mask(), 0b001, "one open frame of two");
        f.observe(&[0.0, 0.0, 0.5, 0.5]);
        assert_eq!(f.mask(), 0b011, "two of three: left open");
    }

    #[test]
    fn both_sides_open_leaves_only_the_turns() {
        let mut f = filter();
        for _ in 0..3 {
            f.observe(&[0.0; 4]);
        }
        assert_eq!(f.mask(), 0b110);
    }

    #[test]
    fn reset_forgets_the_frames_seen() {
        let mut f = filter();
        for _ in 0..3 {
            f.observe(&[0.0; 4]);
        }
        f.reset();
        assert_eq!(f, filter());
    }

    #[test]
    fn a_non_finite_reading_counts_as_open_space() {
        let mut f = filter();
        f.observe(&[f32::NAN, f32::INFINITY, 0.5, 0.5]);
        assert_eq!(f.filtered(), [0.0, 0.0, 0.5, 0.5]);
    }
}
