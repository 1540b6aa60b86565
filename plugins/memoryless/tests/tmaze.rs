//! The control: on the discrete T-maze (Bakker 2002; the same maze as
//! `engram_rl_lstm::tmaze`, repeated here so the two plugin crates are never linked into one
//! binary) the memoryless learner cannot carry the cue to the junction and stays at chance.

use engram_memoryless::Memoryless;
use engram_plugin::{Learner, Observation, Transition};

const FORWARD: u32 = 0;
const LEFT: u32 = 1;
const RIGHT: u32 = 2;
const CORRIDOR: u32 = 2;
const JUNCTION: u32 = 3;

fn observation(n: usize, cue: u32, pos: usize) -> Observation<'static> {
    let category = match pos {
        0 => cue,
        p if p < n => CORRIDOR,
        _ => JUNCTION,
    };
    Observation {
        category,
        vector: &[],
    }
}

fn feasible(n: usize, pos: usize) -> u32 {
    if pos < n {
        1 << FORWARD
    } else {
        (1 << LEFT) | (1 << RIGHT)
    }
}

fn episode(l: &mut Memoryless, n: usize, cue: u32, turn: u32) {
    l.begin_episode();
    let mut values = [0.0; 3];
    for pos in 0..=n {
        let last = pos == n;
        l.learn(
            &Transition {
                observation: observation(n, cue, pos),
                feasible: feasible(n, pos),
                action: if last { turn } else { FORWARD },
                reward: match (last, turn == LEFT + cue) {
                    (false, _) => 0.0,
                    (true, true) => 4.0,
                    (true, false) => -0.1,
                },
                terminal: last,
            },
            &mut values,
        )
        .unwrap();
    }
}

fn greedy_turn(l: &mut Memoryless, n: usize, cue: u32) -> u32 {
    l.begin_episode();
    let mut values = [0.0; 3];
    for pos in 0..=n {
        l.action_values(&observation(n, cue, pos), feasible(n, pos), &mut values)
            .unwrap();
    }
    if values[RIGHT as usize] > values[LEFT as usize] {
        RIGHT
    } else {
        LEFT
    }
}

#[test]
fn memoryless_stays_at_chance_on_the_t_maze() {
    let n = 10;
    let spec = engram_plugin::LearnerSpec {
        n_actions: 3,
        n_categories: 4,
        vector_len: 3,
        seed: 0,
    };
    let mut l = Memoryless::new(&spec, "").unwrap();
    // A fixed, balanced pseudo-random schedule of cues and turns.
    let mut x = 12345u64;
    let mut both_right = 0;
    for i in 0..3000 {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let cue = ((x >> 33) & 1) as u32;
        let turn = LEFT + ((x >> 34) & 1) as u32;
        episode(&mut l, n, cue, turn);
        if i % 20 == 19 {
            let right = (0..2)
                .filter(|&c| greedy_turn(&mut l, n, c) == LEFT + c)
                .count();
            // The junction looks the same after either cue: one turn for both, one cue right.
            assert_eq!(right, 1, "episode {i}");
            both_right += usize::from(right == 2);
        }
    }
    assert_eq!(both_right, 0);
    // It did learn something: the junction's value V = max(A) sits near the chance reward
    // (4 − 0.1) / 2 = 1.95 (Advantage learning pushes the other turn's A below it).
    let junction = &l.table()[3 * 3..4 * 3];
    let v = junction[1].max(junction[2]);
    assert!((1.0..3.0).contains(&v), "{junction:?}");
}
