//! The workload of ARAVQ's benchmarks and the naive baseline they compare against, shared by
//! `cargo bench -p engram-aravq --bench aravq` and `engram bench`.
//!
//! ```
//! use engram_aravq::reference::{config, frames, models, Naive};
//! use engram_aravq::{Aravq, Novelty};
//!
//! let (data, m) = (frames(5), models(5, 8));
//! let mut fast = Aravq::with_models(config(8, Novelty::Mean), m.clone()).unwrap();
//! let mut naive = Naive::new(&config(8, Novelty::Mean), &m);
//! for f in &data {
//!     assert_eq!(fast.step(f).unwrap().winner, naive.step(f).0);
//! }
//! ```

use crate::{sq_dist, AravqConfig, ModelSet, Novelty};

mod before;
pub use before::Before;

/// Frames in one [`frames`] workload.
pub const FRAMES: usize = 4096;

/// Deterministic xorshift noise in [-0.5, 0.5).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 40) as f32 / (1u64 << 24) as f32 - 0.5
    }
}

/// [`FRAMES`] frames: piecewise-constant regimes of 20–80 frames in [0, 1]^dim with noise, like a corridor run.
pub fn frames(dim: usize) -> Vec<Vec<f32>> {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut out = Vec::with_capacity(FRAMES);
    while out.len() < FRAMES {
        let level: Vec<f32> = (0..dim).map(|_| rng.next() + 0.5).collect();
        let len = 20 + ((rng.next() + 0.5) * 60.0) as usize;
        for _ in 0..len.min(FRAMES - out.len()) {
            out.push(level.iter().map(|l| l + 0.05 * rng.next()).collect());
        }
    }
    out
}

/// `count` model vectors of `dim` components, uniform in [0, 1).
pub fn models(dim: usize, count: usize) -> ModelSet {
    let mut rng = Rng(0xD1B5_4A32_D192_ED03);
    let flat = (0..dim * count).map(|_| rng.next() + 0.5).collect();
    ModelSet::from_flat(dim, flat).unwrap()
}

/// The paper's parameters, adapting, with the set capped at `count`.
pub fn config(count: usize, novelty: Novelty) -> AravqConfig {
    // The paper's parameters, adapting, with the set capped at its starting size so every
    // iteration measures the same model count.
    AravqConfig {
        max_models: count,
        novelty,
        ..AravqConfig::default()
    }
}

/// The baseline: ARAVQ (mean novelty) recomputing x̄ from the whole buffer every frame, with the
/// crate's distance kernel ([`sq_dist`]), so it differs only in the mean.
pub struct Naive {
    n: usize,
    dim: usize,
    eps: f32,
    delta: f32,
    beta: f32,
    cap: usize,
    buffer: Vec<f32>,
    head: usize,
    filled: usize,
    mean: Vec<f32>,
    models: Vec<f32>,
    winner: Option<usize>,
}

impl Naive {
    /// The baseline with `c`'s parameters, starting from the model vectors `m`.
    pub fn new(c: &AravqConfig, m: &ModelSet) -> Self {
        let (n, dim) = (c.buffer_len, m.dim());
        Self {
            n,
            dim,
            eps: c.epsilon,
            delta: c.delta,
            beta: c.beta,
            cap: c.max_models,
            buffer: vec![0.0; n * dim],
            head: 0,
            filled: 0,
            mean: vec![0.0; dim],
            models: m.as_flat().to_vec(),
            winner: None,
        }
    }

    /// One frame: the winner and whether it is an event, as [`crate::Aravq::step`] decides them.
    pub fn step(&mut self, f: &[f32]) -> (Option<usize>, bool) {
        let (n, dim) = (self.n, self.dim);
        self.buffer[self.head * dim..(self.head + 1) * dim].copy_from_slice(f);
        self.head = (self.head + 1) % n;
        self.filled = (self.filled + 1).min(n);
        if self.filled < n {
            return (None, false);
        }
        // The O(n·dim) mean the crate's running sum avoids.
        self.mean.iter_mut().for_each(|m| *m = 0.0);
        for x in self.buffer.chunks_exact(dim) {
            for (m, &v) in self.mean.iter_mut().zip(x) {
                *m += v;
            }
        }
        self.mean.iter_mut().for_each(|m| *m /= n as f32);
        let d_x = self
            .buffer
            .chunks_exact(dim)
            .map(|x| sq_dist(x, &self.mean).sqrt())
            .sum::<f32>()
            / n as f32;
        let mut best: Option<(usize, f32)> = None;
        for (i, m) in self.models.chunks_exact(dim).enumerate() {
            let d = sq_dist(&self.mean, m);
            if best.is_none_or(|(_, bd)| d < bd) {
                best = Some((i, d));
            }
        }
        let d_m = best.map_or(f32::INFINITY, |b| b.1.sqrt());
        let count = self.models.len() / dim;
        let allocated =
            (self.cap == 0 || count < self.cap) && d_x <= self.eps.min(d_m - self.delta);
        if allocated {
            self.models.extend_from_slice(&self.mean);
            best = Some((count, 0.0));
        }
        let mut event = false;
        if d_x <= self.eps {
            if let Some((w, d2)) = best {
                event = self.winner != Some(w);
                self.winner = Some(w);
                if !allocated && d2.sqrt() < self.eps / 2.0 {
                    let beta = self.beta;
                    for (m, &x) in self.models[w * dim..(w + 1) * dim]
                        .iter_mut()
                        .zip(&self.mean)
                    {
                        *m += beta * (x - *m);
                    }
                }
            }
        }
        (self.winner, event)
    }
}
