//! Trains RL-LSTM on the discrete T-maze for several corridor
//! lengths and seeds, and prints how many episodes/iterations each run needed.
//!
//! ```text
//! cargo run --release -p engram-rl-lstm --example tmaze_sweep -- \
//!     [--lengths 10,20,30] [--seeds 5] [--budget 20000] \
//!     [--config 'alpha = 0.002']
//! ```
use std::time::Instant;

use engram_plugin::Learner;
use engram_rl_lstm::{tmaze::TMaze, RlLstm};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() {
    let mut lengths = vec![10usize];
    let mut seeds = 5u64;
    let mut budget = 20_000usize;
    let mut config = String::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().expect("flag needs a value");
        match a.as_str() {
            "--lengths" => {
                lengths = val()
                    .split(',')
                    .map(|s| s.parse().expect("length"))
                    .collect()
            }
            "--seeds" => seeds = val().parse().expect("seeds"),
            "--budget" => budget = val().parse().expect("budget"),
            "--config" => config = val().replace("\\n", "\n"),
            other => panic!("unknown flag {other}"),
        }
    }
    println!("rl-lstm, budget {budget} episodes, config {config:?}");
    println!("| N | solved | median episodes | median iterations | wall s |");
    println!("|---|---|---|---|---|");
    for &n in &lengths {
        let maze = TMaze::new(n);
        let start = Instant::now();
        let mut solved = Vec::new();
        for seed in 0..seeds {
            let spec = TMaze::spec(seed);
            let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
            let mut learner = RlLstm::new(&spec, &config).expect("config");
            let out = maze
                .train(&mut learner, &mut rng, budget, 20, 5)
                .expect("training");
            eprintln!("N={n} seed={seed}: {out:?}");
            if let Some(e) = out.solved_after {
                solved.push((e, out.iterations));
            }
        }
        solved.sort();
        let med = solved.get(solved.len() / 2);
        println!(
            "| {n} | {}/{seeds} | {} | {} | {:.1} |",
            solved.len(),
            med.map_or("-".into(), |m| m.0.to_string()),
            med.map_or("-".into(), |m| m.1.to_string()),
            start.elapsed().as_secs_f64()
        );
    }
}
