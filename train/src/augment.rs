//! [`Augmentation`]: more episodes from the same 12 — the recorded trajectories seen again
//! through a fresh realisation of the sensor noise, a little faster or slower, from a start
//! further up or down the stem (issue #10; docs/paper-result-notes.md measures each part).
//!
//! A perturbed copy of an episode is made from its recorded frames:
//! Which channels are IR distances, which wall each looks at and which one is the light come
//! from the session's recorded [`SensorLayout`] (names and ranges), not from channel numbers:
//! readings are mapped from the layout's `[min, max]` to [0, 1] for the sensor model and back.
//!
//! 1. *resampled noise*: each IR channel through a centred temporal median
//!    of `median_frames` frames, which removes the recorded reflection bursts, spikes and
//!    dropouts but keeps the edges of real openings, plus fresh Gaussian jitter (`jitter`),
//!    then fresh bursts (one wrong value held 2–8 frames, `burst_probability` per channel and
//!    frame), spikes and dropouts — the simulator's noise model, drawn anew;
//! 2. *time warp*: each frame dropped with probability `warp`, or doubled with the same;
//! 3. *start shift*: the first k frames dropped, or the first frame repeated −k times,
//!    k ~ U(−shift..=shift);
//! 4. *pose and corridor*: through the IR model (inverse distance over 0.1–0.8 m) the wall
//!    distances of the IR sensors whose names say `left` or `right` get a slow lateral weave (≤ `weave` m, heading ≤ `heading` rad, period 20–60
//!    frames) and a width offset (±`width` m); the light reading above ambient is scaled by
//!    U(1 − `light_gain`, 1 + `light_gain`) (another lamp brightness).
//!
//! The light channel otherwise keeps its recorded values; the behaviors,
//! feasibility masks and rewards stay the recorded ones, and the events are re-extracted by
//! ARAVQ with the frozen model vectors, so a copy is cut into steps exactly like the original.
//! Nothing here is a new exploration run: every copy is derived from the recorded sensors.

use engram_replay::Episode as Recorded;

use crate::layout::{Role, SensorLayout, Side};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How perturbed copies of the recorded episodes are made and used.
#[derive(Debug, Clone, PartialEq)]
pub struct Augmentation {
    /// Perturbed copies of every recorded episode added to each training pass, with fresh noise
    /// each pass. Default 0 (off).
    pub copies: usize,
    /// Fixed perturbed copies of every recorded episode the estimate also judges. Default 0.
    pub estimate_copies: usize,
    /// Distinct sets of training copies, each made when first needed and then cycled through,
    /// pass after pass (making copies costs ~10× the learning on them, so they are not made
    /// anew each pass). Default 64.
    pub pool: usize,
    /// Frames of the temporal median that removes the recorded noise. Default 9.
    pub median_frames: usize,
    /// σ of the fresh Gaussian jitter. Default 0.03 (the simulator's).
    pub jitter: f64,
    /// Probability per channel and frame that a burst starts. Default 0.02.
    pub burst_probability: f64,
    /// Probability per channel and frame of a spike (a random value). Default 0.02.
    pub spike_probability: f64,
    /// Probability per channel and frame of a dropout (0). Default 0.01.
    pub dropout_probability: f64,
    /// Probability of dropping, and of doubling, each frame. Default 0.1.
    pub warp: f64,
    /// Largest start shift, frames. Default 8.
    pub shift: i64,
    /// Largest amplitude of a slow lateral weave in the corridor, m (through the IR model, on
    /// the IR sensors that look left or right, front or rear by their names). Default 0.03.
    pub weave: f64,
    /// Largest heading amplitude of the weave, rad. Default 0.1.
    pub heading: f64,
    /// Largest change of the corridor width per copy, m (both walls). Default 0.06.
    pub width: f64,
    /// The IR model's range, m: a reading r ∈ [0, 1] (the layout's range mapped to it) is the
    /// inverse distance scaled to it. Default (0.1, 0.8), a Sharp GP2D12's (and the
    /// simulator's); only the ratio of the two matters for the perturbation.
    pub ir_range: (f64, f64),
    /// The light channel's (the layout's `light`) reading above `light_ambient` is scaled by
    /// U(1−g, 1+g) per copy, g = `light_gain`. Default 0.2.
    pub light_gain: f64,
    /// See `light_gain`, in the light's range mapped to [0, 1]. Default 0.05.
    pub light_ambient: f64,
}

impl Default for Augmentation {
    fn default() -> Self {
        Self {
            copies: 0,
            estimate_copies: 0,
            pool: 64,
            median_frames: 9,
            jitter: 0.03,
            burst_probability: 0.02,
            spike_probability: 0.02,
            dropout_probability: 0.01,
            warp: 0.1,
            shift: 8,
            weave: 0.03,
            heading: 0.1,
            width: 0.06,
            ir_range: (0.1, 0.8),
            light_gain: 0.2,
            light_ambient: 0.05,
        }
    }
}

impl Augmentation {
    /// The recipe: 16 copies per pass (issue #10), 32 fixed copies for the estimate (issue #19:
    /// with 8, networks that transfer at 96.5 % and 100 % both estimated 1.0 on robot
    /// sessions; docs/selection.md).
    pub fn recommended() -> Self {
        Self {
            copies: 16,
            estimate_copies: 32,
            ..Self::default()
        }
    }

    /// A perturbed copy of `episode`'s frames (module docs), its channels read by `layout`,
    /// drawn from `rng`.
    pub fn perturb(
        &self,
        episode: &Recorded,
        layout: &SensorLayout,
        rng: &mut ChaCha8Rng,
    ) -> Recorded {
        let frames = &episode.frames;
        let channels = layout.range_channels();
        // To [0, 1] by the layout's range and back.
        let unit = |k: usize, v: f32| {
            let (lo, hi) = layout.range(k);
            f64::from((v - lo) / (hi - lo))
        };
        let value = |k: usize, u: f64| {
            let (lo, hi) = layout.range(k);
            (lo + u.clamp(0.0, 1.0) as f32 * (hi - lo)).clamp(lo, hi)
        };
        let mut base = frames.clone();
        let half = self.median_frames.min(63) / 2;
        let draw = |rng: &mut ChaCha8Rng, max: f64| {
            if max > 0.0 {
                rng.random_range(0.0..max)
            } else {
                0.0
            }
        };
        let (amp, hamp) = (draw(rng, self.weave), draw(rng, self.heading));
        let period = rng.random_range(20.0..60.0f64);
        let phase = rng.random_range(0.0..std::f64::consts::TAU);
        let widen = if self.width > 0.0 {
            rng.random_range(-self.width..self.width)
        } else {
            0.0
        };
        if let Some(l) = layout.cue_channel() {
            let gain = if self.light_gain > 0.0 {
                rng.random_range(1.0 - self.light_gain..1.0 + self.light_gain)
            } else {
                1.0
            };
            for f in base.iter_mut().filter(|f| l < f.values.len()) {
                let v = unit(l, f.values[l]);
                f.values[l] = value(l, self.light_ambient + (v - self.light_ambient) * gain);
            }
        }
        let (near, far) = self.ir_range;
        let geometry = amp > 0.0 || hamp > 0.0 || widen != 0.0;
        let mut column = [0.0f32; 64];
        for (i, frame) in base.iter_mut().enumerate() {
            let (lo, hi) = (i.saturating_sub(half), (i + half + 1).min(frames.len()));
            for &k in &channels {
                if k >= frame.values.len() {
                    continue;
                }
                let n = hi - lo;
                for (c, f) in column.iter_mut().zip(&frames[lo..hi]) {
                    *c = f.values[k];
                }
                let window = &mut column[..n];
                window.sort_unstable_by(f32::total_cmp);
                let mut m = unit(k, window[n / 2]);
                let Role::Range { side, rear } = layout.role(k) else {
                    continue;
                };
                if let (true, true, true, Some(side)) = (geometry, m > 0.02, far > near, side) {
                    // To a distance through the IR model, moved, and back.
                    let d = 1.0 / (m * (1.0 / near - 1.0 / far) + 1.0 / far);
                    let t = i as f64 * std::f64::consts::TAU / period + phase;
                    let (dy, th) = (amp * t.sin(), hamp * t.cos());
                    // +dy: toward the left wall; +th: nose left (front-left nearer).
                    let dd = match (side, rear) {
                        (Side::Left, false) => -dy - 0.06 * th,
                        (Side::Left, true) => -dy + 0.06 * th,
                        (Side::Right, false) => dy + 0.06 * th,
                        (Side::Right, true) => dy - 0.06 * th,
                    };
                    let d2 = (d + dd + widen).clamp(near, far);
                    m = (1.0 / d2 - 1.0 / far) / (1.0 / near - 1.0 / far);
                }
                let u1 = rng.random::<f64>().max(1e-12);
                let u2 = rng.random::<f64>();
                let g = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                frame.values[k] = value(k, m + self.jitter * g);
            }
        }
        let mut out = Vec::with_capacity(base.len() + 16);
        let shift = if self.shift > 0 {
            rng.random_range(-self.shift..=self.shift)
        } else {
            0
        };
        if let Some(first) = base.first() {
            for _ in 0..(-shift).max(0) {
                out.push(first.clone());
            }
        }
        let mut bursts = vec![(0u32, 0.0f32); channels.len()];
        for frame in base.iter().skip(shift.max(0) as usize) {
            let u = rng.random::<f64>();
            let reps = if u < self.warp {
                0
            } else if u < 2.0 * self.warp {
                2
            } else {
                1
            };
            for _ in 0..reps {
                let mut g = frame.clone();
                for (b, &k) in bursts.iter_mut().zip(&channels) {
                    if k >= g.values.len() {
                        continue;
                    }
                    if b.0 == 0 && rng.random_bool(self.burst_probability.clamp(0.0, 1.0)) {
                        *b = (
                            rng.random_range(2..=8u32),
                            value(k, f64::from(rng.random::<f32>())),
                        );
                    }
                    if b.0 > 0 {
                        b.0 -= 1;
                        g.values[k] = b.1;
                        continue;
                    }
                    let u = rng.random::<f64>();
                    if u < self.spike_probability {
                        g.values[k] = value(k, f64::from(rng.random::<f32>()));
                    } else if u < self.spike_probability + self.dropout_probability {
                        g.values[k] = value(k, 0.0);
                    }
                }
                out.push(g);
            }
        }
        if out.is_empty() {
            out = frames.clone();
        }
        Recorded {
            frames: out,
            steps: Vec::new(),
            ..episode.clone()
        }
    }
}

/// The generator of one training run's copies: `seed` and a stream per purpose.
pub(crate) fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use engram_replay::Frame;

    fn episode(n: usize) -> Recorded {
        Recorded {
            index: 0,
            outcome: Some(engram_bus::Outcome::Correct),
            reward: 1.0,
            rewards: vec![],
            cue: Some(1),
            steps: vec![],
            frames: (0..n as u64)
                .map(|seq| Frame {
                    seq,
                    stamp_ns: seq,
                    values: vec![0.5, 0.5, 0.1, 0.1, 0.7],
                    behavior: Some(0),
                    feasible: Some(1),
                })
                .collect(),
        }
    }

    #[test]
    fn a_copy_keeps_the_light_and_the_recorded_behaviors_and_is_reproducible() {
        let a = Augmentation::default();
        let e = episode(100);
        let layout = SensorLayout::simulator();
        let x = a.perturb(&e, &layout, &mut rng(1, 0));
        let y = a.perturb(&e, &layout, &mut rng(1, 0));
        assert_eq!(x, y, "same seed, same copy");
        assert_ne!(x.frames, e.frames);
        let light = x.frames[0].values[4];
        assert!(
            x.frames.iter().all(|f| f.values[4] == light),
            "one light gain per copy"
        );
        assert!((light - 0.7).abs() <= 0.2 * 0.65 + 1e-6, "{light}");
        assert!(x
            .frames
            .iter()
            .all(|f| f.values.iter().all(|v| (0.0..=1.0).contains(v))));
        assert!(x.frames.iter().all(|f| f.behavior == Some(0)));
        let n = x.frames.len() as i64;
        assert!(
            (n - 100).abs() < 40,
            "warp and shift change the length a little: {n}"
        );
    }

    #[test]
    fn the_layout_says_which_channel_is_the_light_and_which_get_noise() {
        // A 9-value robot: 8 IR, the light last, in [0, 4]; and a tenth channel nobody names.
        let names = [
            "ir_left_front",
            "ir_left_rear",
            "ir_right_front",
            "ir_right_rear",
            "ir_front_left",
            "ir_front_right",
            "ir_front",
            "ir_rear",
            "light",
            "battery",
        ];
        let layout = SensorLayout {
            sensors: names
                .iter()
                .map(|n| crate::layout::SensorChannel {
                    name: n.to_string(),
                    min: 0.0,
                    max: if *n == "light" { 4.0 } else { 1.0 },
                })
                .collect(),
            roles: Vec::new(),
        };
        let mut e = episode(100);
        for f in &mut e.frames {
            f.values = vec![0.5, 0.5, 0.1, 0.1, 0.3, 0.3, 0.2, 0.6, 2.8, 0.77];
        }
        let x = Augmentation::default().perturb(&e, &layout, &mut rng(3, 0));
        let light = x.frames[0].values[8];
        assert!(x.frames.iter().all(|f| f.values[8] == light), "one gain");
        assert_ne!(light, 2.8, "the light (channel 8) got a gain");
        assert!((0.0..=4.0).contains(&light));
        assert!(
            x.frames.iter().all(|f| f.values[9] == 0.77),
            "not a sensor it knows"
        );
        for k in 0..8 {
            assert!(
                x.frames
                    .iter()
                    .any(|f| f.values[k] != e.frames[0].values[k]),
                "IR channel {k} got noise"
            );
        }
    }
}
