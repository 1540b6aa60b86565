//! Learning iterations per second of the default network, counted in the thread's CPU time
//! (Linux `/proc/thread-self/schedstat`) as well as wall time, so figures stay meaningful on a
//! loaded machine. Phases are measured cumulatively (forward; + partials; + traces; + update)
//! on the same replayed stream, episodes of 10 events reset as in training.
//!
//! `cargo run --release -p engram-rl-lstm --example throughput [-- ITERATIONS]`
use std::hint::black_box;
use std::time::Instant;

use engram_plugin::{Learner, LearnerSpec, Transition};
use engram_rl_lstm::{Lstm, RlLstm};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const EPISODE: usize = 10;

fn cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// Runs `f` and returns (wall ns, CPU ns) per iteration.
fn time(iterations: usize, mut f: impl FnMut(usize)) -> (f64, Option<f64>) {
    let c0 = cpu_ns();
    let t0 = Instant::now();
    for i in 0..iterations {
        f(i);
    }
    let wall = t0.elapsed().as_nanos() as f64 / iterations as f64;
    let cpu = match (c0, cpu_ns()) {
        (Some(a), Some(b)) => Some((b - a) as f64 / iterations as f64),
        _ => None,
    };
    (wall, cpu)
}

fn main() {
    let iterations: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("iterations"))
        .unwrap_or(5_000_000);
    let spec = LearnerSpec {
        n_actions: 3,
        n_categories: 8,
        vector_len: 5,
        seed: 1,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let stream: Vec<(u32, u32, f32, bool)> = (0..EPISODE * 1000)
        .map(|i| {
            let terminal = i % EPISODE == EPISODE - 1;
            let r = if terminal { 1.0 } else { 0.0 };
            (rng.random_range(0..8), rng.random_range(0..3), r, terminal)
        })
        .collect();
    let mut learner = RlLstm::new(&spec, "").unwrap();
    let n = learner.network();
    println!(
        "default network: {} inputs, {} cells, {} hidden, {} outputs, {} weights",
        n.n_in(),
        n.cells(),
        n.hidden(),
        n.n_out(),
        n.n_weights()
    );
    let mut values = [0.0f32; 3];
    let learn = time(iterations, |i| {
        let (category, action, reward, terminal) = stream[i % stream.len()];
        if i % EPISODE == 0 {
            learner.begin_episode();
        }
        let tr = Transition::of_category(category, 0b111, action, reward, terminal);
        black_box(learner.learn(&tr, &mut values).unwrap());
    });
    let fmt = |(wall, cpu): (f64, Option<f64>)| match cpu {
        Some(c) => format!("{c:7.1} ns CPU ({:5.2} M/s), {wall:7.1} ns wall", 1e3 / c),
        None => format!("{wall:7.1} ns wall ({:5.2} M/s)", 1e3 / wall),
    };
    println!("learn (full iteration)        {}", fmt(learn));

    // Phases, cumulatively, on a bare network with the learner's initial weights.
    let base: Lstm = RlLstm::new(&spec, "").unwrap().network().clone();
    let mut results = Vec::new();
    for phases in 1..=4 {
        let mut net = base.clone();
        let r = time(iterations, |i| {
            let (category, action, _, _) = stream[i % stream.len()];
            if i % EPISODE == 0 {
                net.reset_state();
            }
            let x = net.input_mut();
            x.fill(0.0);
            x[category as usize] = 1.0;
            net.forward();
            if phases >= 2 {
                net.update_partials();
            }
            if phases >= 3 {
                net.prepare_gradient(action as usize);
                net.accumulate_traces(0.76);
            }
            if phases >= 4 {
                // Tiny alternating steps keep the weights where they are.
                net.apply_update(if i % 2 == 0 { 1e-7 } else { -1e-7 });
            }
            black_box(net.outputs()[0]);
        });
        results.push(r);
    }
    let names = ["forward", "+ partials", "+ traces", "+ update"];
    for (name, r) in names.iter().zip(&results) {
        println!("{name:<30}{}", fmt(*r));
    }
    let cost = |i: usize| {
        let c = |r: &(f64, Option<f64>)| r.1.unwrap_or(r.0);
        if i == 0 {
            c(&results[0])
        } else {
            c(&results[i]) - c(&results[i - 1])
        }
    };
    println!(
        "breakdown (CPU ns): forward {:.1}, partials {:.1}, traces {:.1}, update {:.1}",
        cost(0),
        cost(1),
        cost(2),
        cost(3)
    );
}
