//! In-process learning on the discrete T-maze (Bakker 2002): RL-LSTM must carry the cue
//! through the corridor to the junction. Runs in debug in CI, so the default case is small.

use engram_plugin::Learner;
use engram_rl_lstm::{tmaze::TMaze, RlLstm};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Trains seeds `0..seeds` on corridor length `n` with `config`; returns the episodes each
/// seed needed (None = not solved within `budget` episodes).
fn solve(n: usize, seeds: u64, budget: usize, config: &str) -> Vec<Option<usize>> {
    let maze = TMaze::new(n);
    (0..seeds)
        .map(|seed| {
            let mut learner = RlLstm::new(&TMaze::spec(seed), config).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
            let out = maze.train(&mut learner, &mut rng, budget, 20, 5).unwrap();
            if out.solved_after.is_some() {
                // Solved means the greedy policy is right for both cues afterwards too.
                assert_eq!(maze.correct_cues(&mut learner).unwrap(), 2);
            }
            out.solved_after
        })
        .collect()
}

#[test]
fn rl_lstm_learns_the_junction_decision_at_corridor_length_10() {
    // Default config; 10 seeds, each within 3,000 random episodes (33,000 iterations).
    // Measured: all 10 seeds solve N = 10 (median 520 episodes); at least 9 must.
    let results = solve(10, 10, 3000, "");
    let solved = results.iter().filter(|r| r.is_some()).count();
    assert!(solved >= 9, "solved {solved}/10 seeds: {results:?}");
}

#[test]
fn the_vector_encoding_learns_it_too() {
    // The NIPS paper's 3-bit observation vectors instead of one-hot categories.
    // Measured: 10/10 seeds, median 660 episodes.
    let results = solve(10, 5, 3000, "encoding = \"vector\"");
    let solved = results.iter().filter(|r| r.is_some()).count();
    assert!(solved >= 4, "solved {solved}/5 seeds: {results:?}");
}

#[test]
fn with_learning_switched_off_the_junction_is_never_solved() {
    // The same budget with learning switched off: the test above is not vacuous.
    let results = solve(10, 2, 300, "alpha = 0.0");
    assert!(results.iter().all(|r| r.is_none()), "{results:?}");
}

#[test]
#[ignore = "long: corridor lengths up to 70, 10 seeds; run with --release -- --ignored"]
fn rl_lstm_solves_corridor_length_70() {
    let results = solve(70, 10, 20_000, "");
    let solved = results.iter().filter(|r| r.is_some()).count();
    assert!(solved >= 8, "solved {solved}/10 seeds: {results:?}");
}
