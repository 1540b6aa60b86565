//! Property tests of each ARAVQ rule (eq. 1–3) against a reference computed independently in
//! f64 from the test's own copy of the input buffer. Cases within `TOL` of a threshold are not
//! judged (f32 vs f64 rounding may fall either side there).

use std::collections::VecDeque;

use engram_aravq::{Aravq, AravqConfig, AravqError, InputScale, ModelSet, Novelty, Step};
use proptest::prelude::*;

mod common;

const TOL: f64 = 1e-4;

#[derive(Debug, Clone)]
enum Op {
    Frame(Vec<f32>),
    Reset,
}

fn dist(a: &[f64], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, &y)| (x - f64::from(y)).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn dist64(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn scale_ref(config: &AravqConfig, raw: &[f32]) -> Vec<f64> {
    if config.scale.min.is_empty() {
        return raw.iter().map(|&x| f64::from(x)).collect();
    }
    raw.iter()
        .zip(&config.scale.min)
        .zip(&config.scale.max)
        .map(|((&x, &lo), &hi)| (f64::from(x) - f64::from(lo)) / (f64::from(hi) - f64::from(lo)))
        .collect()
}

/// Nearest model vector of `x` and the gap to the second nearest (∞ with one model).
fn nearest_ref(models: &ModelSet, x: &[f64]) -> Option<(usize, f64, f64)> {
    let mut d: Vec<(f64, usize)> = models
        .iter()
        .enumerate()
        .map(|(i, m)| (dist(x, m), i))
        .collect();
    d.sort_by(|a, b| a.0.total_cmp(&b.0));
    let gap = d.get(1).map_or(f64::INFINITY, |s| s.0 - d[0].0);
    d.first().map(|&(dd, i)| (i, dd, gap))
}

/// Runs `ops` through a fresh extractor, checking every rule at every frame; returns the steps.
fn check_run(config: &AravqConfig, initial: ModelSet, ops: &[Op]) -> Vec<Step> {
    let mut a = Aravq::with_models(config.clone(), initial).unwrap();
    let n = config.buffer_len;
    let (eps, delta, beta) = (
        f64::from(config.epsilon),
        f64::from(config.delta),
        f64::from(config.beta),
    );
    let mut buf: VecDeque<Vec<f64>> = VecDeque::new();
    let mut steps = Vec::new();
    for op in ops {
        let raw = match op {
            Op::Reset => {
                a.reset_episode();
                buf.clear();
                assert_eq!(a.winner(), None);
                continue;
            }
            Op::Frame(raw) => raw,
        };
        let before = a.models().clone();
        let prev = a.winner();
        let s = a.step(raw).unwrap();
        steps.push(s);
        buf.push_back(scale_ref(config, raw));
        if buf.len() > n {
            buf.pop_front();
        }
        if buf.len() < n {
            // Warm-up: nothing at all.
            assert_eq!(s.winner, None);
            assert!(!s.allocated && !s.is_event && !s.stable, "{s:?}");
            assert_eq!(a.models(), &before);
            continue;
        }
        let dim = before.dim();
        let mut xbar = vec![0.0; dim];
        for f in &buf {
            for (m, v) in xbar.iter_mut().zip(f) {
                *m += v / n as f64;
            }
        }
        let dx = buf.iter().map(|f| dist64(f, &xbar)).sum::<f64>() / n as f64;
        let near = nearest_ref(&before, &xbar);
        let dm = match (near, config.novelty) {
            (None, _) => f64::INFINITY,
            (Some((_, d, _)), Novelty::Mean) => d,
            (Some(_), Novelty::Set) => {
                buf.iter()
                    .map(|f| nearest_ref(&before, f).unwrap().1)
                    .sum::<f64>()
                    / n as f64
            }
        };
        assert!(
            (f64::from(s.d_x) - dx).abs() < TOL,
            "d_x {} vs ref {dx}",
            s.d_x
        );
        if dm.is_infinite() {
            assert_eq!(s.d_m, f32::INFINITY);
        } else {
            assert!(
                (f64::from(s.d_m) - dm).abs() < TOL,
                "d_m {} vs ref {dm}",
                s.d_m
            );
        }

        // Stability, and no allocation while unstable.
        if (dx - eps).abs() > TOL {
            assert_eq!(s.stable, dx <= eps, "stable at d_x {dx}, ε {eps}");
        }
        if !s.stable {
            assert!(!s.allocated, "allocated while unstable: {s:?}");
        }

        // Eq. 1 exactly.
        let room = config.max_models == 0 || before.len() < config.max_models;
        let threshold = eps.min(dm - delta);
        if (dx - threshold).abs() > TOL {
            let want = config.adapt && room && dx <= threshold;
            assert_eq!(
                s.allocated, want,
                "d_x {dx} ≤ min(ε, d_M − δ) = {threshold}?"
            );
        }
        if s.allocated {
            assert_eq!(a.model_count(), before.len() + 1);
            let new = a.models().get(before.len()).unwrap();
            assert!(dist(&xbar, new) < TOL, "allocated {new:?}, x̄ {xbar:?}");
            assert_eq!(s.winner, Some(before.len()));
        } else {
            assert_eq!(a.model_count(), before.len());
        }

        // Eq. 2 and events.
        if s.stable && !s.allocated {
            match near {
                Some((best, _, gap)) if gap > TOL => assert_eq!(s.winner, Some(best)),
                Some(_) => assert!(s.winner.is_some()),
                None => assert_eq!(s.winner, prev),
            }
        }
        if !s.stable {
            assert_eq!(s.winner, prev, "winner changed while unstable");
        }
        assert_eq!(
            s.is_event,
            s.winner.is_some() && s.winner != prev,
            "event iff the winner changed: {prev:?} → {s:?}"
        );

        // Eq. 3: only the winner moves, only inside the ε/2 gate, by β(x̄ − m).
        for (i, old) in before.iter().enumerate() {
            let new = a.models().get(i).unwrap();
            let candidate = config.adapt && s.stable && !s.allocated && s.winner == Some(i);
            let d = dist(&xbar, old);
            if candidate && d < eps / 2.0 - TOL {
                for ((&o, &nv), &x) in old.iter().zip(new).zip(&xbar) {
                    let want = f64::from(o) + beta * (x - f64::from(o));
                    assert!(
                        (f64::from(nv) - want).abs() < TOL,
                        "adapted {nv}, want {want}"
                    );
                }
            } else if !candidate || d > eps / 2.0 + TOL {
                assert_eq!(old, new, "model vector {i} moved outside the gate (d {d})");
            }
        }
    }
    steps
}

fn config_strategy(dim: usize) -> impl Strategy<Value = AravqConfig> {
    (
        0.05f32..0.5,
        0.1f32..1.2,
        1usize..12,
        prop_oneof![Just(0.0f32), Just(0.001), 0.0f32..1.0],
        prop_oneof![Just(Novelty::Mean), Just(Novelty::Set)],
        prop_oneof![3 => Just(true), 1 => Just(false)],
        prop_oneof![3 => Just(0usize), 1 => 1usize..5],
        proptest::option::of(proptest::collection::vec((-5.0f32..5.0, 0.5f32..10.0), dim)),
    )
        .prop_map(common::config_of)
}

/// Piecewise-constant regimes in scaled units with noise, mapped back to raw units, plus
/// occasional episode resets.
fn ops_strategy(dim: usize, config: AravqConfig) -> impl Strategy<Value = Vec<Op>> {
    let segment = (
        proptest::collection::vec(0.0f32..1.0, dim),
        1usize..40,
        0.0f32..0.3,
        any::<bool>(),
    );
    (proptest::collection::vec(segment, 1..12), any::<u64>()).prop_map(move |(segs, seed)| {
        let mut rng = seed | 1;
        let mut next = move || {
            // xorshift64: deterministic noise without another dependency.
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 40) as f32 / (1u64 << 24) as f32 - 0.5
        };
        let mut ops = Vec::new();
        for (level, len, noise, reset) in segs {
            if reset && ops.len() > 3 {
                ops.push(Op::Reset);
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

fn case() -> impl Strategy<Value = (AravqConfig, Vec<Op>, usize)> {
    (1usize..6)
        .prop_flat_map(|dim| config_strategy(dim).prop_map(move |c| (c, dim)))
        .prop_flat_map(|(c, dim)| (Just(c.clone()), ops_strategy(dim, c), Just(dim)))
}

fn bits(steps: &[Step]) -> Vec<(Option<usize>, bool, bool, bool, u32, u32)> {
    steps
        .iter()
        .map(|s| {
            (
                s.winner,
                s.is_event,
                s.stable,
                s.allocated,
                s.d_x.to_bits(),
                s.d_m.to_bits(),
            )
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Every rule holds at every frame, from an empty set of model vectors.
    #[test]
    fn every_rule_holds_from_scratch((config, ops, dim) in case()) {
        check_run(&config, ModelSet::new(dim), &ops);
    }

    /// Every rule holds when starting from a saved set (adapting or frozen).
    #[test]
    fn every_rule_holds_from_saved_models(
        (config, ops, dim) in case(),
        flat in proptest::collection::vec(0.0f32..1.0, 0..30),
    ) {
        let k = flat.len() / dim;
        let models = ModelSet::from_flat(dim, flat[..k * dim].to_vec()).unwrap();
        check_run(&config, models, &ops);
    }

    /// Identical input gives bit-identical steps and model vectors.
    #[test]
    fn identical_input_gives_identical_output((config, ops, dim) in case()) {
        let run = || {
            let mut a = Aravq::new(config.clone(), dim).unwrap();
            let mut steps = Vec::new();
            for op in &ops {
                match op {
                    Op::Frame(f) => steps.push(a.step(f).unwrap()),
                    Op::Reset => a.reset_episode(),
                }
            }
            (bits(&steps), a.into_models())
        };
        let (s1, m1) = run();
        let (s2, m2) = run();
        prop_assert_eq!(s1, s2);
        let (f1, f2): (Vec<u32>, Vec<u32>) = (
            m1.as_flat().iter().map(|x| x.to_bits()).collect(),
            m2.as_flat().iter().map(|x| x.to_bits()).collect(),
        );
        prop_assert_eq!(f1, f2);
    }

    /// NaN, ±inf and wrong-length frames are rejected, counted, never buffered and never
    /// allocated: the good frames give exactly what they give without the bad ones.
    #[test]
    fn bad_frames_change_nothing(
        (config, ops, dim) in case(),
        bad in proptest::collection::vec((any::<proptest::sample::Index>(), 0u8..4, any::<proptest::sample::Index>()), 1..20),
    ) {
        let mut clean = Aravq::new(config.clone(), dim).unwrap();
        let mut dirty = Aravq::new(config.clone(), dim).unwrap();
        let mut inserts: Vec<(usize, u8, usize)> = bad.iter().map(|(p, k, c)| (p.index(ops.len() + 1), *k, c.index(dim))).collect();
        inserts.sort();
        let mut next_bad = 0;
        for (t, op) in ops.iter().enumerate() {
            while next_bad < inserts.len() && inserts[next_bad].0 == t {
                let (_, kind, comp) = inserts[next_bad];
                let mut f = vec![0.5f32; dim];
                match kind {
                    0 => f[comp] = f32::NAN,
                    1 => f[comp] = f32::INFINITY,
                    2 => f[comp] = f32::NEG_INFINITY,
                    _ => f.push(0.5),
                }
                let before = dirty.models().clone();
                let e = dirty.step(&f).unwrap_err();
                prop_assert!(matches!(e, AravqError::NonFinite { .. } | AravqError::FrameLength { .. }), "{}", e);
                prop_assert_eq!(dirty.models(), &before);
                next_bad += 1;
            }
            match op {
                Op::Frame(f) => {
                    let (a, b) = (clean.step(f).unwrap(), dirty.step(f).unwrap());
                    prop_assert_eq!(bits(&[a]), bits(&[b]));
                }
                Op::Reset => {
                    clean.reset_episode();
                    dirty.reset_episode();
                }
            }
        }
        prop_assert_eq!(dirty.rejected(), next_bad as u64);
        prop_assert_eq!(clean.rejected(), 0);
        prop_assert_eq!(clean.models(), dirty.models());
        prop_assert!(dirty.models().as_flat().iter().all(|x| x.is_finite()));
    }

    /// Frozen mode (adapt = false) never allocates and never moves a model vector.
    #[test]
    fn frozen_mode_never_allocates_or_moves(
        (config, ops, dim) in case(),
        flat in proptest::collection::vec(0.0f32..1.0, 0..30),
    ) {
        let config = AravqConfig { adapt: false, ..config };
        let k = flat.len() / dim;
        let models = ModelSet::from_flat(dim, flat[..k * dim].to_vec()).unwrap();
        let mut a = Aravq::with_models(config, models.clone()).unwrap();
        for op in &ops {
            match op {
                Op::Frame(f) => prop_assert!(!a.step(f).unwrap().allocated),
                Op::Reset => a.reset_episode(),
            }
        }
        prop_assert_eq!(a.models(), &models);
    }

    /// Declared scaling is the same as feeding pre-scaled frames (power-of-two ranges, so the
    /// scaling itself is exact).
    #[test]
    fn declared_scaling_equals_prescaled_input(
        (config, ops, dim) in case(),
        shifts in proptest::collection::vec((-4i32..4, -3i32..4), 5),
    ) {
        let config = AravqConfig { scale: InputScale::default(), ..config };
        let scale = InputScale {
            min: shifts[..dim].iter().map(|s| s.0 as f32).collect(),
            max: shifts[..dim].iter().map(|s| s.0 as f32 + 2f32.powi(s.1)).collect(),
        };
        let mut plain = Aravq::new(config.clone(), dim).unwrap();
        let mut scaled = Aravq::new(AravqConfig { scale: scale.clone(), ..config }, dim).unwrap();
        for op in &ops {
            let Op::Frame(f) = op else { continue };
            let raw: Vec<f32> = f.iter().zip(&scale.min).zip(&scale.max).map(|((&x, &lo), &hi)| lo + x * (hi - lo)).collect();
            let mut back = vec![0.0; dim];
            scale.apply(&raw, &mut back);
            let (a, b) = (plain.step(&back).unwrap(), scaled.step(&raw).unwrap());
            prop_assert_eq!(bits(&[a]), bits(&[b]));
        }
    }
}

#[test]
fn set_novelty_is_the_mean_distance_of_each_frame_to_its_nearest_model() {
    // Frames at 0 and 1 around a model vector at 0.5: x̄ sits on the model (mean novelty 0),
    // but each frame is 0.5 away from it (set novelty 0.5).
    let models = ModelSet::from_vectors(1, &[vec![0.5], vec![3.0]]).unwrap();
    for (novelty, want) in [(Novelty::Mean, 0.0), (Novelty::Set, 0.5)] {
        let config = AravqConfig {
            buffer_len: 2,
            novelty,
            ..AravqConfig::default()
        };
        let mut a = Aravq::with_models(config, models.clone()).unwrap();
        a.step(&[0.0]).unwrap();
        let s = a.step(&[1.0]).unwrap();
        assert_eq!(s.d_m, want, "{novelty:?}");
        assert!(!s.allocated);
    }
    // Set novelty can allocate where mean novelty cannot: frames (0,0) and (1,0) straddle a
    // model vector at (0.5, 0.2). d_x = 0.5; mean d_M = 0.2 (not novel); set d_M = √0.29 ≈
    // 0.539 ≥ d_x + δ with δ = 0.03 (novel).
    for (novelty, alloc) in [(Novelty::Mean, false), (Novelty::Set, true)] {
        let config = AravqConfig {
            buffer_len: 2,
            novelty,
            delta: 0.03,
            ..AravqConfig::default()
        };
        let m = ModelSet::from_vectors(2, &[vec![0.5, 0.2]]).unwrap();
        let mut a = Aravq::with_models(config, m).unwrap();
        a.step(&[0.0, 0.0]).unwrap();
        let s = a.step(&[1.0, 0.0]).unwrap();
        let want = if alloc { 0.29f32.sqrt() } else { 0.2 };
        assert!((s.d_m - want).abs() < 1e-6, "{novelty:?}: {s:?}");
        assert_eq!(s.allocated, alloc, "{novelty:?}: {s:?}");
        assert_eq!(s.winner, Some(if alloc { 1 } else { 0 }));
    }
}

#[test]
fn model_vectors_survive_a_save_load_cycle_into_a_frozen_pipeline() {
    let mut a = Aravq::new(AravqConfig::default(), 2).unwrap();
    let mut online = Vec::new();
    let frames: Vec<[f32; 2]> = (0..200)
        .map(|t| {
            if (t / 50) % 2 == 0 {
                [0.0, 1.0]
            } else {
                [1.0, 0.0]
            }
        })
        .collect();
    for f in &frames {
        online.push(a.step(f).unwrap().winner);
    }
    let dir = tempfile::TempDir::new().unwrap();
    let path = dir.path().join("models.json");
    a.models().save(&path).unwrap();
    let loaded = ModelSet::load(&path).unwrap();
    assert_eq!(&loaded, a.models());
    let frozen = AravqConfig {
        adapt: false,
        ..AravqConfig::default()
    };
    let mut b = Aravq::with_models(frozen, loaded).unwrap();
    let replay: Vec<_> = frames.iter().map(|f| b.step(f).unwrap().winner).collect();
    // After the first regime the frozen pipeline names every frame as the online one did.
    assert_eq!(replay[60..], online[60..]);
    assert_eq!(b.model_count(), a.model_count());
}
