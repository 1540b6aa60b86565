//! What the C ABI costs per call: a trivial learner called directly vs. through the vtable
//! (in-process `LearnerPlugin::from_vtable`, the same path as a loaded `.so` minus `dlopen`).
//!
//! `cargo bench -p engram-plugin --bench abi_overhead`

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use engram_plugin::{Learner, LearnerError, LearnerPlugin, LearnerSpec, Observation, Transition};

/// A learner doing almost nothing, so the measurement is the call overhead.
struct Tiny(Vec<f32>);

impl Learner for Tiny {
    fn new(spec: &LearnerSpec, _: &str) -> Result<Self, LearnerError> {
        Ok(Tiny(vec![0.0; spec.n_actions]))
    }
    fn begin_episode(&mut self) {}
    fn action_values(
        &mut self,
        _: &Observation<'_>,
        _: u32,
        v: &mut [f32],
    ) -> Result<(), LearnerError> {
        v.copy_from_slice(&self.0);
        Ok(())
    }
    fn learn(&mut self, t: &Transition<'_>, v: &mut [f32]) -> Result<f32, LearnerError> {
        v.copy_from_slice(&self.0);
        let w = &mut self.0[t.action as usize];
        let td = t.reward - *w;
        *w += 0.01 * td;
        Ok(td)
    }
    fn save(&self) -> Result<Vec<u8>, LearnerError> {
        Ok(Vec::new())
    }
    fn load(&mut self, _: &[u8]) -> Result<(), LearnerError> {
        Ok(())
    }
}

engram_plugin::export_learner!(
    Tiny,
    name = "tiny",
    version = "0",
    description = "bench",
    max_actions = 8
);

fn bench(c: &mut Criterion) {
    let spec = LearnerSpec {
        n_actions: 4,
        n_categories: 8,
        vector_len: 6,
        seed: 0,
    };
    let vector = [0.25f32; 6];
    let step = Transition {
        observation: Observation {
            category: 3,
            vector: &vector,
        },
        feasible: 0b1111,
        action: 2,
        reward: 1.0,
        terminal: false,
    };
    let mut values = [0.0f32; 4];
    let mut group = c.benchmark_group("learn_call");
    let mut direct = Tiny::new(&spec, "").unwrap();
    group.bench_function("direct", |b| {
        b.iter(|| black_box(direct.learn(black_box(&step), &mut values).unwrap()))
    });
    // SAFETY: the vtable is a static of this binary.
    let plugin = unsafe { LearnerPlugin::from_vtable(engram_plugin_entry(), Path::new("bench")) }
        .expect("vtable");
    let mut hosted = plugin.create(&spec, "").unwrap();
    group.bench_function("through_abi", |b| {
        b.iter(|| black_box(hosted.learn(black_box(&step), &mut values).unwrap()))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
