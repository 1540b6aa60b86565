//! What the sensor guard costs per frame, against the copy every source does anyway.
//!
//! `cargo bench -p engram-bus --bench guard`
//!
//! Per frame, [`SourcePorts::send_sensors`](engram_bus::source::SourcePorts::send_sensors)
//! copies the values into its scratch and applies the guard; the baseline is the copy alone
//! (what a source did before the guard, short of the shared-memory write both share). Frames
//! of 5 values (the T-maze) and 64 (the most a robot announces), clean (the common case) and
//! with one bad value in 10 frames. Each variant runs in alternating blocks, `REPEATS` times;
//! the median ns per frame is printed with the ratio to the baseline.

use std::hint::black_box;
use std::time::Instant;

use engram_bus::guard::{SensorGuard, SensorRange};

const FRAMES: usize = 200_000;
const REPEATS: usize = 9;

fn frames(dim: usize, bad_every: usize) -> Vec<Vec<f32>> {
    (0..1024)
        .map(|i| {
            (0..dim)
                .map(|k| {
                    if bad_every > 0 && i % bad_every == 0 && k == i % dim {
                        f32::NAN
                    } else {
                        ((i * 31 + k * 7) % 1000) as f32 / 1000.0
                    }
                })
                .collect()
        })
        .collect()
}

/// ns per frame of `FRAMES` frames: copy into the scratch, then (if `guard`) the guard.
fn run(input: &[Vec<f32>], guard: Option<&mut SensorGuard>) -> f64 {
    let mut scratch: Vec<f32> = Vec::with_capacity(64);
    let t = Instant::now();
    match guard {
        Some(g) => {
            for i in 0..FRAMES {
                scratch.clear();
                scratch.extend_from_slice(&input[i & 1023]);
                black_box(g.apply(black_box(&mut scratch)));
            }
        }
        None => {
            for i in 0..FRAMES {
                scratch.clear();
                scratch.extend_from_slice(&input[i & 1023]);
                black_box(black_box(&mut scratch));
            }
        }
    }
    t.elapsed().as_nanos() as f64 / FRAMES as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    println!("| frame | copy only (baseline) | copy + guard | ratio | guard alone |");
    println!("|---|---|---|---|---|");
    for (dim, bad_every, what) in [
        (5, 0, "5 values, clean"),
        (5, 10, "5 values, 1 bad in 10 frames"),
        (64, 0, "64 values, clean"),
        (64, 10, "64 values, 1 bad in 10 frames"),
    ] {
        let input = frames(dim, bad_every);
        let mut guard = SensorGuard::new(vec![SensorRange::new(0.0, 1.0); dim]);
        let (mut base, mut guarded) = (Vec::new(), Vec::new());
        for r in 0..REPEATS {
            // Alternate which goes first, so both share the machine's noise.
            if r % 2 == 0 {
                base.push(run(&input, None));
                guarded.push(run(&input, Some(&mut guard)));
            } else {
                guarded.push(run(&input, Some(&mut guard)));
                base.push(run(&input, None));
            }
        }
        let (b, g) = (median(base), median(guarded));
        println!(
            "| {what} | {b:.1} ns | {g:.1} ns | {:.2}× | {:.1} ns |",
            g / b,
            g - b
        );
    }
}
