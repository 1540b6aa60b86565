//! Frames per second of `Aravq::step` for 5-dim (the paper's robot) and 1,000-dim
//! (lidar-sized) input with 8 and 64 model vectors, against two baselines: `before`, the
//! extractor as it was at f69a49b (one distance at a time; `reference::Before`, same results
//! bit for bit), and `naive_mean`, which recomputes the buffer mean from the n buffered frames
//! every frame (O(n·dim) instead of O(dim)).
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
use engram_aravq::reference::{config, frames, models, Before, Naive, FRAMES};
use engram_aravq::{Aravq, Novelty};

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

            let mut before = Before::with_models(cfg.clone(), m.clone()).unwrap();
            group.bench_function(BenchmarkId::new("before", &id), |b| {
                b.iter(|| {
                    for f in &data {
                        black_box(before.step(black_box(f)).unwrap());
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
                let mut s = Before::with_models(config(count, Novelty::Set), m.clone()).unwrap();
                group.bench_function(BenchmarkId::new("set_novelty_before", &id), |b| {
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
