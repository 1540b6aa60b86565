//! Frames per second of `Aravq::step` for 5-dim (the paper's robot) and 1,000-dim
//! (lidar-sized) input with 8 and 64 model vectors, against a naive baseline that recomputes
//! the buffer mean from the n buffered frames every frame (O(n·dim) instead of O(dim)).
//!
//! Run: `cargo bench -p engram-aravq --bench aravq`

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use engram_aravq::{Aravq, AravqConfig, ModelSet, Novelty};

const FRAMES: usize = 4096;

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

/// Piecewise-constant regimes of 20–80 frames in [0, 1]^dim with noise, like a corridor run.
fn frames(dim: usize) -> Vec<Vec<f32>> {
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

fn models(dim: usize, count: usize) -> ModelSet {
    let mut rng = Rng(0xD1B5_4A32_D192_ED03);
    let flat = (0..dim * count).map(|_| rng.next() + 0.5).collect();
    ModelSet::from_flat(dim, flat).unwrap()
}

fn config(count: usize, novelty: Novelty) -> AravqConfig {
    // The paper's parameters, adapting, with the set capped at its starting size so every
    // iteration measures the same model count.
    AravqConfig {
        max_models: count,
        novelty,
        ..AravqConfig::default()
    }
}

/// Same kernel as the crate's (sixteen lanes), so the baseline differs only in the mean.
#[inline]
fn sq_dist(a: &[f32], b: &[f32]) -> f32 {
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

/// The baseline: ARAVQ (mean novelty) recomputing x̄ from the whole buffer every frame.
struct Naive {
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
    fn new(c: &AravqConfig, m: &ModelSet) -> Self {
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

    fn step(&mut self, f: &[f32]) -> (Option<usize>, bool) {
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

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("aravq_step");
    group
        .throughput(Throughput::Elements(FRAMES as u64))
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .sample_size(20);
    for dim in [5usize, 1000] {
        let data = frames(dim);
        for count in [8usize, 64] {
            let m = models(dim, count);
            let id = format!("{dim}d_{count}m");
            let cfg = config(count, Novelty::Mean);

            let mut a = Aravq::with_models(cfg.clone(), m.clone()).unwrap();
            group.bench_function(BenchmarkId::new("running_mean", &id), |b| {
                b.iter(|| {
                    for f in &data {
                        black_box(a.step(black_box(f)).unwrap());
                    }
                })
            });

            let mut naive = Naive::new(&cfg, &m);
            group.bench_function(BenchmarkId::new("naive_mean", &id), |b| {
                b.iter(|| {
                    for f in &data {
                        black_box(naive.step(black_box(f)));
                    }
                })
            });

            if count == 8 {
                let mut s = Aravq::with_models(config(count, Novelty::Set), m.clone()).unwrap();
                group.bench_function(BenchmarkId::new("set_novelty", &id), |b| {
                    b.iter(|| {
                        for f in &data {
                            black_box(s.step(black_box(f)).unwrap());
                        }
                    })
                });
            }
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
