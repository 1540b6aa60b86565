//! Learning iterations per second of the default RL-LSTM network, and the cost of each phase.
//!
//! One iteration = one event step with its update: forward pass, CEC partials, traces and
//! weight update (`RlLstm::learn`). The problem is the paper's: 8 event categories (one-hot),
//! 3 actions, episodes of 10 events with the reward at the end.
//!
//! `cargo bench -p engram-rl-lstm --bench iterations`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use engram_plugin::{Learner, LearnerSpec, Transition};
use engram_rl_lstm::{Lstm, RlLstm};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const N_CATEGORIES: usize = 8;
const N_ACTIONS: usize = 3;
const EPISODE: usize = 10;

fn spec() -> LearnerSpec {
    LearnerSpec {
        n_actions: N_ACTIONS,
        n_categories: N_CATEGORIES,
        vector_len: 5,
        seed: 1,
    }
}

/// A replayed stream: (category, action, reward, terminal) per step.
fn stream(steps: usize) -> Vec<(u32, u32, f32, bool)> {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    (0..steps)
        .map(|i| {
            let terminal = i % EPISODE == EPISODE - 1;
            let reward = if terminal {
                if rng.random_bool(0.5) {
                    1.0
                } else {
                    -0.5
                }
            } else {
                0.0
            };
            (
                rng.random_range(0..N_CATEGORIES as u32),
                rng.random_range(0..N_ACTIONS as u32),
                reward,
                terminal,
            )
        })
        .collect()
}

fn iteration(c: &mut Criterion) {
    let mut group = c.benchmark_group("rl-lstm");
    group.throughput(Throughput::Elements(1));
    let steps = stream(EPISODE * 1000);
    for (name, config) in [("learn/default", ""), ("learn/paper", "preset = \"paper\"")] {
        let mut learner = RlLstm::new(&spec(), config).unwrap();
        let mut values = [0.0f32; N_ACTIONS];
        let mut i = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                let (category, action, reward, terminal) = steps[i];
                if i % EPISODE == 0 {
                    learner.begin_episode();
                }
                i = (i + 1) % steps.len();
                let tr = Transition::of_category(category, 0b111, action, reward, terminal);
                black_box(learner.learn(&tr, &mut values).unwrap())
            })
        });
    }
    group.finish();
}

/// The default network with its initial weights, after a few steps.
fn network() -> Lstm {
    let learner = RlLstm::new(&spec(), "").unwrap();
    let mut net = learner.network().clone();
    for k in 0..5 {
        step_input(&mut net, k);
        net.forward();
        net.update_partials();
    }
    net
}

fn step_input(net: &mut Lstm, k: usize) {
    let x = net.input_mut();
    x.fill(0.0);
    x[k % N_CATEGORIES] = 1.0;
}

fn phases(c: &mut Criterion) {
    let mut group = c.benchmark_group("rl-lstm/phase");
    group.throughput(Throughput::Elements(1));
    let mut net = network();
    let mut k = 0;
    group.bench_function("forward", |b| {
        b.iter(|| {
            k += 1;
            step_input(&mut net, k);
            net.forward();
            black_box(net.outputs()[0])
        })
    });
    let mut net = network();
    group.bench_function("partials", |b| b.iter(|| net.update_partials()));
    let mut net = network();
    let mut k = 0;
    group.bench_function("traces", |b| {
        b.iter(|| {
            k = (k + 1) % N_ACTIONS;
            net.prepare_gradient(k);
            net.accumulate_traces(black_box(0.76));
        })
    });
    let mut net = network();
    net.prepare_gradient(0);
    net.accumulate_traces(0.76);
    let mut sign = 1e-6f32;
    group.bench_function("update", |b| {
        b.iter(|| {
            sign = -sign; // keeps the weights where they are
            net.apply_update(black_box(sign));
        })
    });
    group.finish();
}

/// The forward pass's gate mat-vec, (4C + H) × U, with nalgebra against the network's own
/// lane-wise loops (which [`Lstm::forward`] uses).
fn matvec(c: &mut Criterion) {
    let net = network();
    let rows = 4 * net.cells() + net.hidden();
    let cols = net.source_len();
    let w: Vec<f32> = net.weights()[..rows * cols].to_vec();
    let u: Vec<f32> = (0..cols).map(|i| (i as f32 * 0.37).sin()).collect();
    let mut group = c.benchmark_group("rl-lstm/gate-matvec");
    let m = nalgebra::DMatrix::<f32>::from_row_slice(rows, cols, &w);
    let v = nalgebra::DVector::<f32>::from_column_slice(&u);
    let mut out = nalgebra::DVector::<f32>::zeros(rows);
    group.bench_function("nalgebra", |b| {
        b.iter(|| {
            m.mul_to(black_box(&v), &mut out);
            black_box(out[0])
        })
    });
    let stride = cols.div_ceil(8) * 8;
    let mut wp = vec![0.0f32; rows * stride];
    for r in 0..rows {
        wp[r * stride..r * stride + cols].copy_from_slice(&w[r * cols..(r + 1) * cols]);
    }
    let mut up = vec![0.0f32; stride];
    up[..cols].copy_from_slice(&u);
    let mut o = vec![0.0f32; rows];
    group.bench_function("plain-lanes", |b| {
        b.iter(|| {
            let up = black_box(&up);
            for (r, o) in o.iter_mut().enumerate() {
                let mut acc = [0.0f32; 8];
                for (a, x) in wp[r * stride..(r + 1) * stride]
                    .chunks_exact(8)
                    .zip(up.chunks_exact(8))
                {
                    for i in 0..8 {
                        acc[i] += a[i] * x[i];
                    }
                }
                *o = acc.iter().sum();
            }
            black_box(o[0])
        })
    });
    group.finish();
}

criterion_group!(benches, iteration, phases, matvec);
criterion_main!(benches);
