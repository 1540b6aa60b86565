//! [`Before`]: the extractor as it was at commit f69a49b, before the lane-parallel distances
//! ([`crate::Aravq`] computes d_x and the winner search with `Columns` below 16 components).
//! Kept as the baseline of the crate's benchmark and as the oracle of the bit-identity test
//! (`tests/bit_identity.rs`): every [`Step`] and every model vector must be the same bits.

use crate::{sq_dist, AravqConfig, AravqError, ModelSet, Novelty, Step};

/// Frames between exact recomputations of the running sum (the same as the crate's).
const RESYNC_EVERY: u32 = 4096;

/// The extractor of f69a49b: the same API as [`crate::Aravq`] for what the baseline and the
/// oracle need, one distance at a time with [`sq_dist`].
#[derive(Debug, Clone)]
pub struct Before {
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
    /// Scratch: the scaled incoming frame, then reused for nothing else.
    frame: Vec<f32>,
    /// Scratch: x̄(t).
    mean: Vec<f32>,
    winner: Option<usize>,
    rejected: u64,
    /// Frames whose x̄ was novel and stable enough to allocate, refused at the cap.
    refused: u64,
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

impl Before {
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
        }
    }

    /// Scales `raw` into the frame scratch; on a bad frame counts it and returns the error.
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
        if self.offset.is_empty() {
            self.frame.copy_from_slice(raw);
        } else {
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
        let (n, dim) = (self.config.buffer_len, self.dim);

        // Buffer the frame and update the running sum in O(dim).
        let slot = &mut self.buffer[self.head * dim..(self.head + 1) * dim];
        if self.filled == n {
            for ((s, &new), &old) in self.sum.iter_mut().zip(&self.frame).zip(slot.iter()) {
                *s += f64::from(new) - f64::from(old);
            }
        } else {
            for (s, &new) in self.sum.iter_mut().zip(&self.frame) {
                *s += f64::from(new);
            }
            self.filled += 1;
        }
        slot.copy_from_slice(&self.frame);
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
        let mut dx_sum = 0.0f32;
        for x in self.buffer.chunks_exact(dim) {
            dx_sum += sq_dist(x, &self.mean).sqrt();
        }
        let d_x = dx_sum / n as f32;

        // d_M(t) against M(t).
        let near = nearest(&self.models, &self.mean);
        let d_m = match (near, self.config.novelty) {
            (None, _) => f32::INFINITY,
            (Some((_, d2)), Novelty::Mean) => d2.sqrt(),
            (Some(_), Novelty::Set) => {
                let mut total = 0.0f32;
                for x in self.buffer.chunks_exact(dim) {
                    total += nearest(&self.models, x).map_or(0.0, |(_, d2)| d2).sqrt();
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
    /// Frames rejected so far (wrong length, NaN or infinite).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The current winner (what the last `Step::winner` said).
    pub fn winner(&self) -> Option<usize> {
        self.winner
    }
}
