//! Offline training speed: iterations/s of RL-LSTM driven through the plugin ABI (the `.so`
//! loaded with libloading, as `engram train` does) against the same learner linked directly
//! (`engram_rl_lstm::RlLstm` called through the `Learner` trait), on the same dataset and loop,
//! alternating, several rounds; and the wall time of a whole `Trainer::train` of 12 episodes to
//! the optimum.
//!
//! The dataset: 12 exploration episodes of the built-in T-maze (seed 1), run in-process on the
//! pipeline's stages, written to an MCAP session and read back by `Dataset::from_sessions`.
//!
//! ```text
//! cargo build --release --workspace   # the plugin .so next to the bench binary's parent
//! cargo bench -p engram-train --bench training
//! ```

use std::path::PathBuf;
use std::time::Instant;

use engram_bus::schema::Message;
use engram_plugin::{Learner, LearnerPlugin, Observation, Transition};
use engram_train::in_process::{run, InProcessConfig};
use engram_train::{Dataset, DatasetOptions, TrainOptions, Trainer};

const LEARNER_CONFIG: &str = "alpha = 0.001\nencoding = \"vector\"";
const ITERATIONS: u64 = 200_000;
const ROUNDS: usize = 9;

/// A file removed when dropped, also on a panic. (This crate has no `tempfile`.)
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn session() -> Scratch {
    let path = std::env::temp_dir().join(format!("engram-bench-{}.mcap", std::process::id()));
    let scratch = Scratch(path.clone());
    let mut w = engram_recorder::SessionWriter::create(&path, Default::default()).unwrap();
    let task = engram_task::builtin("tmaze").expect("the T-maze is built in");
    let mut explorer = engram_policy::Explorer::new(
        Default::default(),
        1,
        task.behaviors().clone(),
        task.explore_plan(),
    );
    let config = InProcessConfig {
        task,
        sim: Default::default(),
        aravq: Default::default(),
        models: None,
        executor: Default::default(),
        seed: 1,
        episodes: 12,
    };
    let mut messages = Vec::new();
    let r = run(&config, &mut explorer, &mut |f| {
        messages.push(Message::Sensors {
            header: *f.sensors,
            values: f.values.to_vec(),
        });
        messages.push(Message::Motor(*f.motor));
    })
    .unwrap();
    for m in &messages {
        w.write_message(m).unwrap();
    }
    // Episode starts and ends, as the source publishes them.
    let mut first = 0u64;
    for e in &r.episodes {
        let last = first + e.frames as u64 - 1;
        for (seq, kind, outcome, reward) in
            [(first, 0, 0, 0.0), (last, 1, e.outcome as u32, e.reward)]
        {
            w.write_message(&Message::Episode(engram_bus::EpisodeEvent {
                seq,
                stamp_ns: seq,
                episode: e.index,
                kind,
                outcome,
                cue: e.cue,
                reward,
                frames: e.frames,
            }))
            .unwrap();
        }
        first = last + 1;
    }
    w.finish(None).unwrap();
    scratch
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Iterations/s of `learn` over the dataset, in the trainer's order.
fn rate(data: &Dataset, learn: &mut dyn FnMut(bool, &Transition<'_>, &mut [f32])) -> f64 {
    let mut values = [0.0f32; 3];
    let started = Instant::now();
    let mut done = 0u64;
    'outer: loop {
        for e in &data.episodes {
            for (i, s) in e.steps.iter().enumerate() {
                let t = Transition {
                    observation: Observation {
                        category: s.category,
                        vector: &s.vector,
                    },
                    feasible: s.feasible,
                    action: s.action,
                    reward: s.reward,
                    terminal: s.terminal,
                };
                learn(i == 0, &t, &mut values);
                done += 1;
                if done >= ITERATIONS {
                    break 'outer;
                }
            }
        }
    }
    done as f64 / started.elapsed().as_secs_f64()
}

fn main() {
    let session = session();
    let data = Dataset::from_sessions(std::slice::from_ref(&session.0), &DatasetOptions::default())
        .expect("the bench session reads back");
    drop(session);
    let plugin: LearnerPlugin = engram_plugin::resolve("rl-lstm", &engram_plugin::search_path(&[]))
        .expect("the rl-lstm plugin: run `cargo build --release --workspace` before this bench");
    let spec = data.spec(3, 1);
    println!(
        "dataset: {} episodes, {} steps, {} model vectors; {ITERATIONS} iterations per measurement, {ROUNDS} rounds",
        data.episodes.len(),
        data.steps(),
        data.models.len()
    );
    let (mut abi, mut direct) = (Vec::new(), Vec::new());
    for _ in 0..ROUNDS {
        let mut loaded = plugin.create(&spec, LEARNER_CONFIG).unwrap();
        abi.push(rate(&data, &mut |first, t, v| {
            if first {
                loaded.begin_episode().unwrap();
            }
            loaded.learn(t, v).unwrap();
        }));
        let mut linked = engram_rl_lstm::RlLstm::new(&spec, LEARNER_CONFIG).unwrap();
        direct.push(rate(&data, &mut |first, t, v| {
            if first {
                linked.begin_episode();
            }
            linked.learn(t, v).unwrap();
        }));
    }
    let (a, d) = (median(abi.clone()), median(direct.clone()));
    println!(
        "through the plugin ABI: median {:.2} M iterations/s  (rounds {:.2?})",
        a / 1e6,
        abi.iter().map(|x| x / 1e6).collect::<Vec<_>>()
    );
    println!(
        "linked directly:        median {:.2} M iterations/s  (rounds {:.2?})",
        d / 1e6,
        direct.iter().map(|x| x / 1e6).collect::<Vec<_>>()
    );
    println!("ratio ABI / direct: {:.3}", a / d);

    // A whole training run (estimates every 2,000 iterations included), until solved or 200k.
    let trainer = Trainer::new(plugin, LEARNER_CONFIG, 3);
    let mut walls = Vec::new();
    let mut solved = Vec::new();
    for seed in 1..=5 {
        let options = TrainOptions {
            iterations: 200_000,
            seed,
            ..TrainOptions::default()
        };
        let r = trainer.train(&data, &options, &mut |_| {}).unwrap();
        walls.push(r.seconds);
        solved.push(r.solved_at);
    }
    println!(
        "Trainer::train, 200,000 iterations with estimates every 2,000, seeds 1-5: median {:.3} s wall (runs {:.3?}); solved at {:?}",
        median(walls.clone()),
        walls,
        solved
    );
}
