//! Frames per second of `Aravq::step` for 5-dim (the paper's robot) and 1,000-dim
//! (lidar-sized) input with 8 and 64 model vectors, against a naive baseline that recomputes
//! the buffer mean from the n buffered frames every frame (O(n·dim) instead of O(dim)).
//!
//! Two groups: `aravq_step` (wall time, criterion's default) and `aravq_step_cpu` (this
//! thread's CPU time), because the shared 2-core dev machine is often oversubscribed and wall
//! time then counts time spent waiting for a core.
//!
//! Run: `cargo bench -p engram-aravq --bench aravq`

use std::hint::black_box;
use std::time::Duration;

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use engram_aravq::{sq_dist, Aravq, AravqConfig, ModelSet, Novelty};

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

/// The baseline: ARAVQ (mean novelty) recomputing x̄ from the whole buffer every frame, with the
/// crate's distance kernel ([`sq_dist`]), so it differs only in the mean.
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

fn bench<M: Measurement>(c: &mut Criterion<M>, name: &str) {
    let mut group = c.benchmark_group(name);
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

/// This thread's CPU time in ns (Linux `CLOCK_THREAD_CPUTIME_ID`).
fn thread_cpu_ns() -> u64 {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, tp: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut ts = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; libc is linked by std on Linux.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Criterion measurement: CPU time of the benchmarking thread, in ns.
struct CpuTime;
struct CpuFormatter;

impl ValueFormatter for CpuFormatter {
    fn scale_values(&self, typical: f64, values: &mut [f64]) -> &'static str {
        let (div, unit) = match typical {
            t if t < 1e3 => (1.0, "ns cpu"),
            t if t < 1e6 => (1e3, "µs cpu"),
            t if t < 1e9 => (1e6, "ms cpu"),
            _ => (1e9, "s cpu"),
        };
        values.iter_mut().for_each(|v| *v /= div);
        unit
    }
    fn scale_throughputs(&self, typical: f64, t: &Throughput, values: &mut [f64]) -> &'static str {
        let per_iter = match *t {
            Throughput::Bits(n)
            | Throughput::Bytes(n)
            | Throughput::BytesDecimal(n)
            | Throughput::Elements(n)
            | Throughput::ElementsAndBytes { elements: n, .. } => n as f64,
        };
        let per_sec = per_iter * 1e9 / typical;
        let (div, unit) = if per_sec < 1e3 {
            (1.0, "elem/cpu-s")
        } else if per_sec < 1e6 {
            (1e3, "Kelem/cpu-s")
        } else {
            (1e6, "Melem/cpu-s")
        };
        values
            .iter_mut()
            .for_each(|v| *v = per_iter * 1e9 / *v / div);
        unit
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

impl Measurement for CpuTime {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, start: u64) -> u64 {
        thread_cpu_ns() - start
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuFormatter
    }
}

fn wall(c: &mut Criterion) {
    bench(c, "aravq_step");
}

fn cpu(c: &mut Criterion<CpuTime>) {
    bench(c, "aravq_step_cpu");
}

criterion_group!(wall_time, wall);
criterion_group! {
    name = cpu_time;
    config = Criterion::default().with_measurement(CpuTime);
    targets = cpu
}
criterion_main!(wall_time, cpu_time);
