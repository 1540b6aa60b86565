//! Writes a JSON trace for the PyTorch reference to check itself against: the default
//! network's initial weights, a replayed stream of steps, and the values and TD errors
//! `RlLstm::learn` produced at each step.
//!
//! ```text
//! cargo run --release -p engram-rl-lstm --example reference_trace > /tmp/trace.json
//! /work/targets/venv-torch/bin/python benches/pytorch/rl_lstm_ref.py --check /tmp/trace.json
//! ```
use engram_plugin::{Learner, LearnerSpec, Observation, Transition};
use engram_rl_lstm::RlLstm;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn list(v: &[f32]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:e}")).collect();
    format!("[{}]", items.join(","))
}

fn main() {
    let spec = LearnerSpec {
        n_actions: 3,
        n_categories: 8,
        vector_len: 5,
        seed: 5,
    };
    let mut learner = RlLstm::new(&spec, "").unwrap();
    let c = learner.config().clone();
    let weights = learner.network().weights();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut steps = Vec::new();
    let mut values = [0.0f32; 3];
    for episode in 0..6 {
        learner.begin_episode();
        let len = 4 + episode;
        for t in 0..len {
            let terminal = t == len - 1;
            let category = rng.random_range(0..8u32);
            let feasible = rng.random_range(1..8u32);
            let mut action = rng.random_range(0..3u32);
            while feasible & (1 << action) == 0 {
                action = (action + 1) % 3;
            }
            let reward = if terminal { 1.0 } else { -0.1 * t as f32 };
            let td = learner
                .learn(
                    &Transition {
                        observation: Observation {
                            category,
                            vector: &[],
                        },
                        feasible,
                        action,
                        reward,
                        terminal,
                    },
                    &mut values,
                )
                .unwrap();
            steps.push(format!(
                "{{\"episode\":{episode},\"category\":{category},\"feasible\":{feasible},\
                 \"action\":{action},\"reward\":{reward:e},\"terminal\":{terminal},\
                 \"values\":{},\"td\":{td:e}}}",
                list(&values)
            ));
        }
    }
    println!(
        "{{\"n_in\":8,\"cells\":{},\"hidden\":{},\"n_out\":3,\"alpha\":{:e},\"gamma\":{:e},\
         \"lambda\":{:e},\"kappa\":{:e},\"weights\":{},\"final_weights\":{},\"steps\":[{}]}}",
        c.cells,
        c.hidden,
        c.alpha,
        c.gamma,
        c.lambda,
        c.kappa,
        list(&weights),
        list(&learner.network().weights()),
        steps.join(",")
    );
}
