//! [`Aravq`]: the extractor state and one step of eq. 1–3 per frame.

use crate::columns::{Columns, NARROW_BELOW};
use crate::{AravqConfig, AravqError, ModelSet, Novelty};

/// Frames between exact recomputations of the running sum from the buffer, so rounding in
/// the O(dim) add/subtract update can never drift (amortized cost n·dim/RESYNC per frame).
const RESYNC_EVERY: u32 = 4096;

/// What one frame produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The current winning model vector: chosen at this frame when `stable`, else the previous
    /// one kept. `None` before the buffer has filled (after `new` or `reset_episode`) and while
    /// there is no model vector.
    pub winner: Option<usize>,
    /// True when the winner changed at this frame (the first winner of an episode counts).
    pub is_event: bool,
    /// d_x ≤ ε at this frame.
    pub stable: bool,
    /// x̄ was allocated as a new model vector at this frame (its index is `winner`).
    pub allocated: bool,
    /// Stability d_x(t): mean distance of the buffered frames to their mean x̄(t).
    /// `+∞` while the buffer is still filling.
    pub d_x: f32,
    /// Novelty d_M(t) against the model vectors before this frame's allocation, per
    /// [`Novelty`]; `+∞` when there is none, and while the buffer is still filling.
    pub d_m: f32,
}

impl Step {
    pub(crate) fn filling() -> Self {
        Self {
            winner: None,
            is_event: false,
            stable: false,
            allocated: false,
            d_x: f32::INFINITY,
            d_m: f32::INFINITY,
        }
    }
}

/// The ARAVQ event extractor (Bakker et al. 2003 §II; Linåker & Niklasson 2000).
///
/// Keeps the last n scaled frames in a ring buffer with their running sum, so x̄(t) costs
/// O(dim) per frame; d_x costs O(n·dim), the winner search O(models·dim), set novelty
/// O(n·models·dim). `step` never allocates except when a model vector is added.
///
/// Below 16 components (the paper's robot has 5) the buffer and the model vectors are also
/// kept component-major, and d_x and the winner search compute 8 distances at a time, each
/// the same float as [`sq_dist`] of that pair (a lane sums the components in the same order),
/// so every result is bit for bit what the one-distance-at-a-time code gives
/// ([`crate::reference::Before`], checked by `tests/bit_identity.rs`).
#[derive(Debug, Clone)]
pub struct Aravq {
    config: AravqConfig,
    dim: usize,
    models: ModelSet,
    /// Per-dimension `min` and `1/(max-min)`; empty for the identity.
    offset: Vec<f32>,
    inv_range: Vec<f32>,
    /// `buffer_len * dim` scaled frames; slot `head` is written next.
    buffer: Vec<f32>,
    head: usize,
    filled: usize,
    /// Σ of the buffered frames, in f64 so the add/subtract update stays exact far longer.
    sum: Vec<f64>,
    since_resync: u32,
    /// Scratch: the scaled incoming frame (unused with the identity scale, which buffers the
    /// raw frame as it is).
    frame: Vec<f32>,
    /// Scratch: x̄(t).
    mean: Vec<f32>,
    winner: Option<usize>,
    rejected: u64,
    /// Frames whose x̄ was novel and stable enough to allocate, refused at the cap.
    refused: u64,
    /// dim < 16: `columns` and `buffer_columns` mirror `models` and `buffer`.
    narrow: bool,
    /// The model vectors component-major (narrow only; else empty).
    columns: Columns,
    /// The buffered frames component-major, slot i = vector i (narrow only; else empty).
    buffer_columns: Columns,
    /// Scratch: one squared distance per lane of `columns` or `buffer_columns`.
    dists: Vec<f32>,
}

/// The squared Euclidean distance of `a` and `b` (of equal length) as ARAVQ computes it: the
/// same result on every run and machine (a fixed order of additions), fast enough to be
/// vectorized. Public so a baseline (the crate's benchmark) measures the same kernel.
#[inline]
pub fn sq_dist(a: &[f32], b: &[f32]) -> f32 {
    debug_assert_eq!(a.len(), b.len());
    // Sixteen independent lanes (four SSE registers) let the compiler vectorize without
    // reassociating floats (same result on every run) and hide the add latency.
    const LANES: usize = 16;
    let mut acc = [0.0f32; LANES];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..LANES {
            let d = x[k] - y[k];
            acc[k] += d * d;
        }
    }
    let mut tail = 0.0f32;
    for (x, y) in ra.iter().zip(rb) {
        let d = x - y;
        tail += d * d;
    }
    let mut s = [0.0f32; 4];
    for k in 0..4 {
        s[k] = (acc[k] + acc[k + 4]) + (acc[k + 8] + acc[k + 12]);
    }
    ((s[0] + s[2]) + (s[1] + s[3])) + tail
}

/// Index and squared distance of the model vector nearest to `x` (lowest index on ties).
#[inline]
fn nearest(models: &ModelSet, x: &[f32]) -> Option<(usize, f32)> {
    let mut best: Option<(usize, f32)> = None;
    for (i, m) in models.iter().enumerate() {
        let d = sq_dist(x, m);
        if best.is_none_or(|(_, bd)| d < bd) {
            best = Some((i, d));
        }
    }
    best
}

impl Aravq {
    /// A fresh extractor for `dim`-component frames, with no model vector.
    pub fn new(config: AravqConfig, dim: usize) -> Result<Self, AravqError> {
        config.validate(dim)?;
        Ok(Self::build(config, ModelSet::new(dim)))
    }

    /// An extractor starting from a saved set of model vectors (frozen when
    /// `config.adapt` is false); the input dimension is `models.dim()`.
    pub fn with_models(config: AravqConfig, models: ModelSet) -> Result<Self, AravqError> {
        config.validate(models.dim())?;
        Ok(Self::build(config, models))
    }

    fn build(config: AravqConfig, models: ModelSet) -> Self {
        let dim = models.dim();
        let n = config.buffer_len;
        let (offset, inv_range) = if config.scale.is_identity() {
            (Vec::new(), Vec::new())
        } else {
            let s = &config.scale;
            let inv = s
                .min
                .iter()
                .zip(&s.max)
                .map(|(&lo, &hi)| 1.0 / (hi - lo))
                .collect();
            (s.min.clone(), inv)
        };
        let narrow = dim < NARROW_BELOW;
        let (columns, buffer_columns) = if narrow {
            (
                Columns::from_rows(dim, models.as_flat()),
                Columns::from_rows(dim, &vec![0.0; n * dim]),
            )
        } else {
            (Columns::new(dim), Columns::new(dim))
        };
        let dists = vec![0.0; columns.stride().max(buffer_columns.stride())];
        Self {
            dim,
            models,
            offset,
            inv_range,
            buffer: vec![0.0; n * dim],
            head: 0,
            filled: 0,
            sum: vec![0.0; dim],
            since_resync: 0,
            frame: vec![0.0; dim],
            mean: vec![0.0; dim],
            winner: None,
            rejected: 0,
            refused: 0,
            config,
            narrow,
            columns,
            buffer_columns,
            dists,
        }
    }

    /// Checks `raw` and scales it into the frame scratch (the identity leaves it where it
    /// is); on a bad frame counts it and returns the error.
    fn load_frame(&mut self, raw: &[f32]) -> Result<(), AravqError> {
        if raw.len() != self.dim {
            self.rejected += 1;
            return Err(AravqError::FrameLength {
                expected: self.dim,
                got: raw.len(),
            });
        }
        if let Some(index) = raw.iter().position(|x| !x.is_finite()) {
            self.rejected += 1;
            return Err(AravqError::NonFinite {
                index,
                value: raw[index],
                stage: "",
            });
        }
        if !self.offset.is_empty() {
            for (((o, &x), &lo), &inv) in self
                .frame
                .iter_mut()
                .zip(raw)
                .zip(&self.offset)
                .zip(&self.inv_range)
            {
                *o = (x - lo) * inv;
            }
            if let Some(index) = self.frame.iter().position(|x| !x.is_finite()) {
                self.rejected += 1;
                return Err(AravqError::NonFinite {
                    index,
                    value: self.frame[index],
                    stage: " after scaling",
                });
            }
        }
        Ok(())
    }

    /// Feeds one raw frame: scales it, buffers it, and applies eq. 1 (allocation), eq. 2
    /// (winner, when stable) and eq. 3 (adaptation inside the ε/2 gate).
    ///
    /// A frame of the wrong length or with a NaN/infinite component returns an error, is
    /// counted in [`Aravq::rejected`] and leaves the state untouched.
    pub fn step(&mut self, frame: &[f32]) -> Result<Step, AravqError> {
        self.load_frame(frame)?;
        let frame = if self.offset.is_empty() {
            frame
        } else {
            &self.frame[..]
        };
        let (n, dim) = (self.config.buffer_len, self.dim);

        // Buffer the frame and update the running sum in O(dim). (Stores in the loop rather
        // than a `copy_from_slice`, which is a call to memmove for a few floats.)
        let slot = &mut self.buffer[self.head * dim..(self.head + 1) * dim];
        if self.filled == n {
            for ((s, &new), old) in self.sum.iter_mut().zip(frame).zip(slot.iter_mut()) {
                *s += f64::from(new) - f64::from(*old);
                *old = new;
            }
        } else {
            for ((s, &new), old) in self.sum.iter_mut().zip(frame).zip(slot.iter_mut()) {
                *s += f64::from(new);
                *old = new;
            }
            self.filled += 1;
        }
        if self.narrow {
            self.buffer_columns.set(self.head, frame);
        }
        self.head += 1;
        if self.head == n {
            self.head = 0;
        }
        if self.filled < n {
            return Ok(Step::filling());
        }
        self.since_resync += 1;
        if self.since_resync >= RESYNC_EVERY {
            self.resync();
        }

        // x̄(t) and d_x(t).
        let inv_n = 1.0 / n as f64;
        for (m, &s) in self.mean.iter_mut().zip(&self.sum) {
            *m = (s * inv_n) as f32;
        }
        // The distances of the n frames summed in slot order, as the one-at-a-time loop did.
        let mut dx_sum = 0.0f32;
        if self.narrow {
            self.buffer_columns.sq_dists(&self.mean, &mut self.dists);
            // The roots four at a time (sqrtps, correctly rounded as sqrtss is), then the sum.
            let dists = &mut self.dists[..self.buffer_columns.stride()];
            dists.iter_mut().for_each(|d2| *d2 = d2.sqrt());
            for &d in &dists[..n] {
                dx_sum += d;
            }
        } else {
            for x in self.buffer.chunks_exact(dim) {
                dx_sum += sq_dist(x, &self.mean).sqrt();
            }
        }
        let d_x = dx_sum / n as f32;

        // d_M(t) against M(t).
        let near = if self.narrow {
            self.columns.nearest(&self.mean, &mut self.dists)
        } else {
            nearest(&self.models, &self.mean)
        };
        let d_m = match (near, self.config.novelty) {
            (None, _) => f32::INFINITY,
            (Some((_, d2)), Novelty::Mean) => d2.sqrt(),
            (Some(_), Novelty::Set) => {
                let mut total = 0.0f32;
                for x in self.buffer.chunks_exact(dim) {
                    let near_x = if self.narrow {
                        self.columns.nearest(x, &mut self.dists)
                    } else {
                        nearest(&self.models, x)
                    };
                    total += near_x.map_or(0.0, |(_, d2)| d2).sqrt();
                }
                total / n as f32
            }
        };

        // Eq. 1. With δ > 0 an allocated x̄ is strictly nearer to itself than to any older
        // vector (for set novelty too, by the triangle inequality), so it becomes the winner.
        let (eps, delta) = (self.config.epsilon, self.config.delta);
        let room = self.config.max_models == 0 || self.models.len() < self.config.max_models;
        // Defence in depth: the input was checked finite, and x̄ of finite frames is finite;
        // a model vector must never hold anything else whatever reaches this line.
        let novel = self.config.adapt
            && d_x <= eps.min(d_m - delta)
            && self.mean.iter().all(|x| x.is_finite());
        let allocated = novel && room;
        // At the cap a novel x̄ is refused (counted): no new vector; the nearest one wins and
        // adapts under the usual ε/2 gate.
        self.refused += (novel && !room) as u64;
        if allocated {
            self.models.push(&self.mean);
            if self.narrow {
                self.columns.push(&self.mean);
                if self.dists.len() < self.columns.stride() {
                    self.dists.resize(self.columns.stride(), 0.0);
                }
            }
        }

        let stable = d_x <= eps;
        let mut is_event = false;
        if stable {
            // Eq. 2 over M(t+1).
            let chosen = if allocated {
                Some((self.models.len() - 1, 0.0))
            } else {
                near
            };
            if let Some((w, d2)) = chosen {
                is_event = self.winner != Some(w);
                self.winner = Some(w);
                // Eq. 3: only a close match is a "typical" instance worth moving toward.
                if self.config.adapt && !allocated && d2.sqrt() < eps / 2.0 {
                    let beta = f64::from(self.config.beta);
                    for (m, &x) in self.models.get_mut(w).iter_mut().zip(&self.mean) {
                        // In f64 so m stays between its old value and x̄ (finite); a
                        // non-finite result (it cannot come from finite inputs) is not taken.
                        let mf = f64::from(*m);
                        let moved = (mf + beta * (f64::from(x) - mf)) as f32;
                        if moved.is_finite() {
                            *m = moved;
                        }
                    }
                    if self.narrow {
                        self.columns.set(w, self.models.get_mut(w));
                    }
                }
            }
        }
        Ok(Step {
            winner: self.winner,
            is_event,
            stable,
            allocated,
            d_x,
            d_m,
        })
    }

    fn resync(&mut self) {
        self.since_resync = 0;
        self.sum.iter_mut().for_each(|s| *s = 0.0);
        for x in self.buffer.chunks_exact(self.dim) {
            for (s, &v) in self.sum.iter_mut().zip(x) {
                *s += f64::from(v);
            }
        }
    }

    /// Starts a new episode: empties the buffer and forgets the current winner (so the first
    /// winner of the episode is an event); keeps the model vectors and the rejected count.
    pub fn reset_episode(&mut self) {
        self.head = 0;
        self.filled = 0;
        self.since_resync = 0;
        self.sum.iter_mut().for_each(|s| *s = 0.0);
        self.winner = None;
    }

    /// The model vectors (scaled units), in allocation order.
    pub fn models(&self) -> &ModelSet {
        &self.models
    }

    /// Gives the model vectors back, e.g. to save them at the end of a session.
    pub fn into_models(self) -> ModelSet {
        self.models
    }

    /// Number of model vectors.
    pub fn model_count(&self) -> usize {
        self.models.len()
    }

    /// Frames whose x̄ would have been allocated (novel and stable) but the set was at
    /// `max_models`: they were matched to the nearest model vector instead.
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// Frames rejected so far (wrong length, NaN or infinite).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The current winner (what the last `Step::winner` said).
    pub fn winner(&self) -> Option<usize> {
        self.winner
    }

    /// The config this extractor runs with.
    pub fn config(&self) -> &AravqConfig {
        &self.config
    }

    /// Input dimension (components per raw frame).
    pub fn dim(&self) -> usize {
        self.dim
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(n: usize) -> AravqConfig {
        AravqConfig {
            buffer_len: n,
            ..AravqConfig::default()
        }
    }

    #[test]
    fn sq_dist_matches_plain_sum() {
        let a: Vec<f32> = (0..37).map(|i| i as f32 * 0.1).collect();
        let b: Vec<f32> = (0..37).map(|i| (i as f32 * 0.37).sin()).collect();
        let plain: f64 = a
            .iter()
            .zip(&b)
            .map(|(x, y)| f64::from(x - y).powi(2))
            .sum();
        assert!((f64::from(sq_dist(&a, &b)) - plain).abs() < 1e-4 * plain);
    }

    #[test]
    fn frames_before_the_buffer_fills_produce_nothing() {
        let mut a = Aravq::new(cfg(4), 2).unwrap();
        for _ in 0..3 {
            let s = a.step(&[0.5, 0.5]).unwrap();
            assert_eq!(s, Step::filling());
        }
        let s = a.step(&[0.5, 0.5]).unwrap();
        assert!(s.allocated && s.is_event && s.stable && s.winner == Some(0));
        assert_eq!(s.d_x, 0.0);
        assert_eq!(s.d_m, f32::INFINITY);
        // Same regime again: same winner, no event, no allocation.
        let s = a.step(&[0.5, 0.5]).unwrap();
        assert!(!s.allocated && !s.is_event && s.winner == Some(0));
        assert_eq!(s.d_m, 0.0);

        a.reset_episode();
        for _ in 0..3 {
            assert_eq!(a.step(&[0.5, 0.5]).unwrap().winner, None);
        }
        let s = a.step(&[0.5, 0.5]).unwrap();
        assert!(s.is_event && !s.allocated && s.winner == Some(0), "{s:?}");
        assert_eq!(a.model_count(), 1);
    }

    #[test]
    fn unstable_frames_keep_the_previous_winner() {
        let mut a = Aravq::new(cfg(2), 1).unwrap();
        a.step(&[0.0]).unwrap();
        assert_eq!(a.step(&[0.0]).unwrap().winner, Some(0));
        // A jump of 2: d_x = 1 > ε.
        let s = a.step(&[2.0]).unwrap();
        assert!(!s.stable && !s.allocated && !s.is_event);
        assert_eq!(s.winner, Some(0));
        assert_eq!(s.d_x, 1.0);
    }

    #[test]
    fn bad_frames_are_rejected_counted_and_never_buffered() {
        let mut a = Aravq::new(cfg(2), 2).unwrap();
        let e = a.step(&[1.0]).unwrap_err().to_string();
        assert_eq!(e, "frame has 1 components, expected 2");
        let e = a.step(&[1.0, f32::NAN]).unwrap_err().to_string();
        assert_eq!(e, "frame component 1 is NaN (must be finite)");
        assert!(a.step(&[f32::NEG_INFINITY, 0.0]).is_err());
        assert_eq!(a.rejected(), 3);
        // The buffer is still empty: one good frame does not fill n = 2.
        assert_eq!(a.step(&[0.0, 0.0]).unwrap(), Step::filling());
    }

    #[test]
    fn scaling_overflow_is_rejected() {
        let config = AravqConfig {
            scale: crate::InputScale {
                min: vec![0.0],
                max: vec![1e-30],
            },
            ..cfg(1)
        };
        let mut a = Aravq::new(config, 1).unwrap();
        let e = a.step(&[1e10]).unwrap_err().to_string();
        assert!(e.contains("after scaling"), "{e}");
        assert_eq!(a.rejected(), 1);
    }

    #[test]
    fn max_models_caps_allocation() {
        let config = AravqConfig {
            max_models: 2,
            ..cfg(1)
        };
        let mut a = Aravq::new(config, 1).unwrap();
        for x in [0.0, 1.0, 2.0, 3.0] {
            a.step(&[x]).unwrap();
        }
        assert_eq!(a.model_count(), 2);
        assert_eq!(a.refused(), 2, "3 and 4 were novel: refused, counted");
    }

    #[test]
    fn at_the_default_cap_the_set_stops_growing_and_the_nearest_vector_adapts() {
        // An endless adapting run of ever-new inputs: without a cap, one vector per step.
        let config = AravqConfig {
            beta: 0.5,
            ..cfg(1)
        };
        assert_eq!(config.max_models, crate::config::DEFAULT_MAX_MODELS);
        let mut a = Aravq::new(config, 1).unwrap();
        for i in 0..1000 {
            a.step(&[i as f32]).unwrap();
        }
        assert_eq!(a.model_count(), crate::config::DEFAULT_MAX_MODELS);
        assert_eq!(a.refused(), 1000 - crate::config::DEFAULT_MAX_MODELS as u64);
        // At the cap an input near the last vector wins it and moves it (β = .5).
        let last = a.model_count() - 1;
        let before = a.models().get(last).unwrap()[0];
        let s = a.step(&[before + 0.2]).unwrap();
        assert_eq!((s.winner, s.allocated), (Some(last), false));
        let after = a.models().get(last).unwrap()[0];
        assert!((after - (before + 0.1)).abs() < 1e-5, "{before} -> {after}");
        assert_eq!(a.model_count(), crate::config::DEFAULT_MAX_MODELS);
    }

    #[test]
    fn resync_keeps_the_running_mean_exact() {
        let mut a = Aravq::new(cfg(3), 1).unwrap();
        let mut last = Step::filling();
        for i in 0..(RESYNC_EVERY as usize * 2 + 5) {
            last = a.step(&[((i * 7919) % 1000) as f32 * 1e-3]).unwrap();
        }
        // Compare the mean implied by d_x with a fresh extractor fed only the last 3 frames.
        let mut b = Aravq::new(cfg(3), 1).unwrap();
        let k = RESYNC_EVERY as usize * 2 + 5;
        let mut fresh = Step::filling();
        for i in k - 3..k {
            fresh = b.step(&[((i * 7919) % 1000) as f32 * 1e-3]).unwrap();
        }
        assert!((last.d_x - fresh.d_x).abs() < 1e-6, "{last:?} {fresh:?}");
    }
}
