use super::*;

fn spec() -> LearnerSpec {
    LearnerSpec {
        n_actions: 2,
        n_categories: 3,
        vector_len: 0,
        seed: 0,
    }
}

/// A learner with `config` and the table [1, 2, 3, −1, 0, 0], after one episode's step 0
/// (category 0, both actions feasible, action 0, reward 0.5) and `second`; with its TD error.
fn two_steps(config: &str, second: Transition<'_>) -> (Memoryless, f32) {
    let mut l = Memoryless::new(&spec(), config).unwrap();
    l.table = vec![1.0, 2.0, 3.0, -1.0, 0.0, 0.0];
    let mut v = [0.0; 2];
    l.begin_episode();
    let first = Transition::of_category(0, 0b11, 0, 0.5, false);
    l.learn(&first, &mut v).unwrap();
    let td = l.learn(&second, &mut v).unwrap();
    (l, td)
}

#[test]
fn updates_follow_eq_9_to_11_on_a_hand_computed_episode() {
    let (alpha, gamma, lambda, kappa) = (0.5f32, 0.9f32, 0.5f32, 0.25f32);
    let cfg = format!("alpha = {alpha}\ngamma = {gamma}\nlambda = {lambda}\nkappa = {kappa}");
    // Step 1 completes step 0's update and (terminal) its own.
    let (l, td) = two_steps(&cfg, Transition::of_category(1, 0b10, 1, 1.0, true));
    // Step 0: E0 = V0 + (r1 + γ V1 − V0)/κ − A0 with V0 = 2, A0 = 1, V1 = −1 (only action 1).
    let v1 = -1.0;
    let e0 = 2.0 + (0.5 + gamma * v1 - 2.0) / kappa - 1.0;
    assert!((e0 - -8.6).abs() < 1e-5);
    // Trace before it: e[0,0] = 1. After: table[0,0] = 1 + α e0.
    let t00 = 1.0 + alpha * e0;
    // Step 1 traces: e[0,0] = γλ, e[1,1] = 1. Terminal error: E1 = V1 + (r − V1)/κ − A1,
    // with V1 = A1 = −1 (values from the forward before any update at this step).
    let e1 = -1.0 + (1.0 + 1.0) / kappa + 1.0;
    assert!((td - e1).abs() < 1e-5, "terminal td {td}, expected {e1}");
    let want_00 = t00 + alpha * e1 * gamma * lambda;
    let want_11 = -1.0 + alpha * e1;
    assert!((l.table()[0] - want_00).abs() < 1e-4, "{:?}", l.table());
    assert!((l.table()[3] - want_11).abs() < 1e-4, "{:?}", l.table());
    // Untouched entries stay.
    assert_eq!((l.table()[1], l.table()[2]), (2.0, 3.0));
}

#[test]
fn kappa_one_gives_q_learnings_error() {
    let config = "kappa = 1.0\ngamma = 0.9\nalpha = 0.0";
    let (_, td) = two_steps(config, Transition::of_category(1, 0b11, 1, 0.0, false));
    // Q-learning: r + γ max_a Q(s', a) − Q(s, a) = 0.5 + 0.9·3 − 1.
    assert!((td - (0.5 + 0.9 * 3.0 - 1.0)).abs() < 1e-6);
}

#[test]
fn steps_after_terminal_and_bad_inputs_are_named_errors() {
    let mut l = Memoryless::new(&spec(), "").unwrap();
    let mut v = [0.0; 2];
    l.begin_episode();
    let e = l
        .learn(&Transition::of_category(5, 0b11, 0, 0.0, false), &mut v)
        .unwrap_err()
        .to_string();
    assert!(e.contains("category 5"), "{e}");
    let e = l
        .learn(&Transition::of_category(0, 0b11, 2, 0.0, false), &mut v)
        .unwrap_err()
        .to_string();
    assert!(e.contains("action 2"), "{e}");
    let e = l
        .learn(&Transition::of_category(0, 0b100, 0, 0.0, false), &mut v)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no feasible"), "{e}");
    let e = l
        .learn(
            &Transition::of_category(0, 0b11, 0, 0.0, false),
            &mut [0.0; 3],
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected n_actions 2"), "{e}");
    l.learn(&Transition::of_category(0, 0b11, 0, 0.0, true), &mut v)
        .unwrap();
    let e = l
        .learn(&Transition::of_category(0, 0b11, 0, 0.0, false), &mut v)
        .unwrap_err()
        .to_string();
    assert!(e.contains("begin_episode"), "{e}");
    l.begin_episode();
    l.learn(&Transition::of_category(0, 0b11, 0, 0.0, false), &mut v)
        .unwrap();
}

#[test]
fn checkpoints_round_trip_and_reject_bad_bytes() {
    let mut l = Memoryless::new(&spec(), "alpha = 0.3").unwrap();
    let mut v = [0.0; 2];
    l.begin_episode();
    l.learn(&Transition::of_category(0, 0b11, 0, 1.0, false), &mut v)
        .unwrap();
    l.learn(&Transition::of_category(2, 0b11, 1, 1.0, true), &mut v)
        .unwrap();
    let bytes = l.save().unwrap();
    let mut m = Memoryless::new(&spec(), "").unwrap();
    m.load(&bytes).unwrap();
    assert_eq!(m.table(), l.table());
    assert_eq!(m.config().alpha, 0.3);

    let e = m.load(b"garbage!garbage").unwrap_err().to_string();
    assert!(e.contains("bad magic"), "{e}");
    let mut wrong_version = bytes.clone();
    wrong_version[8] = 9;
    assert!(m
        .load(&wrong_version)
        .unwrap_err()
        .to_string()
        .contains("version 9"));
    let e = m.load(&bytes[..bytes.len() - 3]).unwrap_err().to_string();
    assert!(e.contains("does not decode"), "{e}");
    let other = LearnerSpec {
        n_categories: 4,
        ..spec()
    };
    let mut m = Memoryless::new(&other, "").unwrap();
    let e = m.load(&bytes).unwrap_err().to_string();
    assert!(e.contains("n_categories"), "{e}");
}

#[test]
fn config_rejects_unknown_keys_and_bad_values() {
    assert!(Memoryless::new(&spec(), "alpah = 1")
        .unwrap_err()
        .to_string()
        .contains("alpah"));
    assert!(Memoryless::new(&spec(), "lambda = 2")
        .unwrap_err()
        .to_string()
        .contains("lambda"));
    let paper = MemorylessConfig::from_toml("preset = \"paper\"").unwrap();
    assert_eq!(paper.alpha, 1e-4);
}
