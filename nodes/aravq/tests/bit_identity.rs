//! The extractor gives the same bits as the one-distance-at-a-time code it replaced
//! (`reference::Before`, the extractor of f69a49b): every field of every [`Step`], every model
//! vector after every frame, the counters — for every novelty, scaling, adapting or frozen,
//! either side of the 16-component width where the lane-parallel distances stop, from an empty
//! set and from saved sets of up to 70 vectors (several lane blocks), through resets and bad
//! frames.

use engram_aravq::reference::Before;
use engram_aravq::{Aravq, AravqConfig, ModelSet, Novelty, Step};
use proptest::prelude::*;

mod common;

#[derive(Debug, Clone)]
enum Op {
    Frame(Vec<f32>),
    Bad,
    Reset,
}

fn step_bits(s: &Step) -> (Option<usize>, bool, bool, bool, u32, u32) {
    (
        s.winner,
        s.is_event,
        s.stable,
        s.allocated,
        s.d_x.to_bits(),
        s.d_m.to_bits(),
    )
}

fn model_bits(m: &ModelSet) -> Vec<u32> {
    m.as_flat().iter().map(|x| x.to_bits()).collect()
}

fn run(config: &AravqConfig, initial: ModelSet, ops: &[Op]) {
    let dim = initial.dim();
    let mut new = Aravq::with_models(config.clone(), initial.clone()).unwrap();
    let mut old = Before::with_models(config.clone(), initial).unwrap();
    for (t, op) in ops.iter().enumerate() {
        match op {
            Op::Reset => {
                new.reset_episode();
                old.reset_episode();
            }
            Op::Bad => {
                let mut f = vec![0.5; dim];
                f[t % dim] = f32::NAN;
                assert!(new.step(&f).is_err() && old.step(&f).is_err());
            }
            Op::Frame(f) => {
                let (a, b) = (new.step(f).unwrap(), old.step(f).unwrap());
                assert_eq!(step_bits(&a), step_bits(&b), "frame {t}: {a:?} vs {b:?}");
                assert_eq!(
                    model_bits(new.models()),
                    model_bits(old.models()),
                    "model vectors after frame {t}"
                );
            }
        }
    }
    assert_eq!(new.rejected(), old.rejected());
    assert_eq!(new.winner(), old.winner());
    assert_eq!(new.models(), old.models());
}

fn config_strategy(dim: usize) -> impl Strategy<Value = AravqConfig> {
    (
        prop_oneof![Just(0.3f32), 0.01f32..0.5],
        prop_oneof![Just(0.8f32), 0.05f32..1.5],
        prop_oneof![Just(10usize), 1usize..20],
        prop_oneof![Just(0.001f32), 0.0f32..1.0],
        prop_oneof![Just(Novelty::Mean), Just(Novelty::Set)],
        prop_oneof![3 => Just(true), 1 => Just(false)],
        prop_oneof![2 => Just(0usize), 1 => 1usize..80],
        proptest::option::of(proptest::collection::vec((-5.0f32..5.0, 0.5f32..10.0), dim)),
    )
        .prop_map(common::config_of)
}

/// Regimes of 1–40 frames (levels in scaled units, noise), mapped back to raw units, with
/// resets and bad frames now and then.
fn ops_strategy(dim: usize, config: AravqConfig) -> impl Strategy<Value = Vec<Op>> {
    let segment = (
        proptest::collection::vec(-0.5f32..1.5, dim),
        1usize..40,
        prop_oneof![Just(0.0f32), 0.0f32..0.5],
        0u8..8,
    );
    (proptest::collection::vec(segment, 1..30), any::<u64>()).prop_map(move |(segs, seed)| {
        let mut rng = seed | 1;
        let mut next = move || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 40) as f32 / (1u64 << 24) as f32 - 0.5
        };
        let mut ops = Vec::new();
        for (level, len, noise, extra) in segs {
            match extra {
                0 => ops.push(Op::Reset),
                1 => ops.push(Op::Bad),
                _ => {}
            }
            for _ in 0..len {
                let raw = level
                    .iter()
                    .enumerate()
                    .map(|(j, &l)| {
                        let v = l + noise * next();
                        match (config.scale.min.get(j), config.scale.max.get(j)) {
                            (Some(&lo), Some(&hi)) => lo + v * (hi - lo),
                            _ => v,
                        }
                    })
                    .collect();
                ops.push(Op::Frame(raw));
            }
        }
        ops
    })
}

fn case() -> impl Strategy<Value = (AravqConfig, Vec<Op>, ModelSet)> {
    prop_oneof![
        1usize..=6,
        7usize..=18,
        Just(5usize),
        Just(15usize),
        Just(16usize)
    ]
    .prop_flat_map(|dim| {
        (
            config_strategy(dim),
            proptest::collection::vec(-0.5f32..1.5, 0..=70 * dim),
            Just(dim),
        )
    })
    .prop_flat_map(|(c, flat, dim)| {
        let keep = flat.len() / dim * dim;
        let models = ModelSet::from_flat(dim, flat[..keep].to_vec()).unwrap();
        (Just(c.clone()), ops_strategy(dim, c), Just(models))
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// From an empty set and from a saved one, the same bits as the code it replaced.
    #[test]
    fn every_step_and_model_vector_is_the_same_bits_as_before((config, ops, models) in case()) {
        run(&config, ModelSet::new(models.dim()), &ops);
        run(&config, models, &ops);
    }
}

/// The benchmark's workload (5 dims, 8 and 64 vectors, both novelties), 4 passes.
#[test]
fn the_benchmark_workload_is_the_same_bits_as_before() {
    use engram_aravq::reference::{config, frames, models};
    for dim in [5, 20] {
        let data = frames(dim);
        for count in [8, 64] {
            for novelty in [Novelty::Mean, Novelty::Set] {
                let ops: Vec<Op> = (0..4)
                    .flat_map(|_| data.iter().cloned().map(Op::Frame))
                    .collect();
                run(&config(count, novelty), models(dim, count), &ops);
            }
        }
    }
}
