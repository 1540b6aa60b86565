//! [`Augmentation`]: more episodes from the same 12 — the recorded trajectories seen again
//! through a fresh realisation of the sensor noise, a little faster or slower, from a start
//! further up or down the stem (issue #10; docs/paper-result-notes.md measures each part).
//!
//! A perturbed copy of an episode is made from its recorded frames:
//! 1. *resampled noise*: each noisy channel (the IR sensors) through a centred temporal median
//!    of `median_frames` frames, which removes the recorded reflection bursts, spikes and
//!    dropouts but keeps the edges of real openings, plus fresh Gaussian jitter (`jitter`),
//!    then fresh bursts (one wrong value held 2–8 frames, `burst_probability` per channel and
//!    frame), spikes and dropouts — the simulator's noise model, drawn anew;
//! 2. *time warp*: each frame dropped with probability `warp`, or doubled with the same;
//! 3. *start shift*: the first k frames dropped, or the first frame repeated −k times,
//!    k ~ U(−shift..=shift);
//! 4. *pose and corridor*: through the IR model (inverse distance over 0.1–0.8 m) the wall
//!    distances get a slow lateral weave (≤ `weave` m, heading ≤ `heading` rad, period 20–60
//!    frames) and a width offset (±`width` m); the light reading above ambient is scaled by
//!    U(1 − `light_gain`, 1 + `light_gain`) (another lamp brightness).
//!
//! The light channel otherwise keeps its recorded values; the behaviors,
//! feasibility masks and rewards stay the recorded ones, and the events are re-extracted by
//! ARAVQ with the frozen model vectors, so a copy is cut into steps exactly like the original.
//! Nothing here is a new exploration run: every copy is derived from the recorded sensors.

use engram_replay::Episode as Recorded;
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
    /// The sensor channels that get noise. Default 0–3 (the T-maze's four IR sensors).
    pub channels: Vec<usize>,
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
    /// Largest amplitude of a slow lateral weave in the corridor, m (through the IR model:
    /// channels 0, 1 on the left, 2, 3 on the right, front then back). Default 0.03.
    pub weave: f64,
    /// Largest heading amplitude of the weave, rad. Default 0.1.
    pub heading: f64,
    /// Largest change of the corridor width per copy, m (both walls). Default 0.06.
    pub width: f64,
    /// The IR model's range, m: a reading r ∈ [0, 1] is the inverse distance scaled to it.
    /// Default (0.1, 0.8), the simulator's.
    pub ir_range: (f64, f64),
    /// The light channel, whose reading above `light_ambient` is scaled by U(1−g, 1+g) per
    /// copy, g = `light_gain`. Default Some(4).
    pub light_channel: Option<usize>,
    /// See `light_channel`. Default 0.2.
    pub light_gain: f64,
    /// See `light_channel`. Default 0.05 (the simulator's ambient light).
    pub light_ambient: f64,
}

impl Default for Augmentation {
    fn default() -> Self {
        Self {
            copies: 0,
            estimate_copies: 0,
            pool: 64,
            channels: vec![0, 1, 2, 3],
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
            light_channel: Some(4),
            light_gain: 0.2,
            light_ambient: 0.05,
        }
    }
}

impl Augmentation {
    /// The recipe of issue #10: 16 copies per pass, 8 fixed copies for the estimate.
    pub fn recommended() -> Self {
        Self {
            copies: 16,
            estimate_copies: 8,
            ..Self::default()
        }
    }

    /// A perturbed copy of `episode`'s frames (module docs), drawn from `rng`.
    pub fn perturb(&self, episode: &Recorded, rng: &mut ChaCha8Rng) -> Recorded {
        let frames = &episode.frames;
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
        if let Some(l) = self.light_channel {
            let gain = if self.light_gain > 0.0 {
                rng.random_range(1.0 - self.light_gain..1.0 + self.light_gain)
            } else {
                1.0
            };
            for f in base.iter_mut().filter(|f| l < f.values.len()) {
                let v = f64::from(f.values[l]);
                f.values[l] =
                    (self.light_ambient + (v - self.light_ambient) * gain).clamp(0.0, 1.0) as f32;
            }
        }
        let (near, far) = self.ir_range;
        let geometry = amp > 0.0 || hamp > 0.0 || widen != 0.0;
        let mut column = [0.0f32; 64];
        for (i, frame) in base.iter_mut().enumerate() {
            let (lo, hi) = (i.saturating_sub(half), (i + half + 1).min(frames.len()));
            for &k in &self.channels {
                if k >= frame.values.len() {
                    continue;
                }
                let n = hi - lo;
                for (c, f) in column.iter_mut().zip(&frames[lo..hi]) {
                    *c = f.values[k];
                }
                let window = &mut column[..n];
                window.sort_unstable_by(f32::total_cmp);
                let mut m = f64::from(window[n / 2]);
                if geometry && m > 0.02 && k < 4 && far > near {
                    // To a distance through the IR model, moved, and back.
                    let d = 1.0 / (m * (1.0 / near - 1.0 / far) + 1.0 / far);
                    let t = i as f64 * std::f64::consts::TAU / period + phase;
                    let (dy, th) = (amp * t.sin(), hamp * t.cos());
                    // +dy: toward the left wall; +th: nose left (front-left nearer).
                    let dd = match k {
                        0 => -dy - 0.06 * th,
                        1 => -dy + 0.06 * th,
                        2 => dy + 0.06 * th,
                        _ => dy - 0.06 * th,
                    };
                    let d2 = (d + dd + widen).clamp(near, far);
                    m = (1.0 / d2 - 1.0 / far) / (1.0 / near - 1.0 / far);
                }
                let u1 = rng.random::<f64>().max(1e-12);
                let u2 = rng.random::<f64>();
                let g = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                frame.values[k] = (m + self.jitter * g).clamp(0.0, 1.0) as f32;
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
        let mut bursts = vec![(0u32, 0.0f32); self.channels.len()];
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
                for (b, &k) in bursts.iter_mut().zip(&self.channels) {
                    if k >= g.values.len() {
                        continue;
                    }
                    if b.0 == 0 && rng.random_bool(self.burst_probability.clamp(0.0, 1.0)) {
                        *b = (rng.random_range(2..=8u32), rng.random::<f32>());
                    }
                    if b.0 > 0 {
                        b.0 -= 1;
                        g.values[k] = b.1;
                        continue;
                    }
                    let u = rng.random::<f64>();
                    if u < self.spike_probability {
                        g.values[k] = rng.random::<f32>();
                    } else if u < self.spike_probability + self.dropout_probability {
                        g.values[k] = 0.0;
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
            cue: Some(true),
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
        let x = a.perturb(&e, &mut rng(1, 0));
        let y = a.perturb(&e, &mut rng(1, 0));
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
}
