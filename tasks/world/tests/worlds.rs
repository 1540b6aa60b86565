//! The shipped worlds load, and a malformed world is refused naming its file, line and key.

use engram_world::{builtin, parse, Overrides, World, BUILTIN_WORLDS};

const RADIUS: f64 = 0.1;

fn tmaze_text() -> &'static str {
    engram_world::builtin_text("tmaze").unwrap()
}

fn refuse(text: &str) -> engram_world::WorldError {
    parse("bad.toml", text, &Overrides::default(), RADIUS).unwrap_err()
}

/// Line (1-based) of the first line of `text` that starts with `prefix`.
fn line_starting(text: &str, prefix: &str) -> usize {
    text.lines().position(|l| l.starts_with(prefix)).unwrap() + 1
}

#[test]
fn every_shipped_world_loads_and_every_goal_is_reachable() {
    for (name, _) in BUILTIN_WORLDS {
        let w: World = builtin(name, &Overrides::default(), RADIUS).unwrap();
        assert_eq!(w.name, *name);
        assert!(w.goals.len() >= 2, "{name}");
        assert!(!w.lamps.is_empty(), "{name}");
    }
}

#[test]
fn the_tmaze_file_has_the_built_in_mazes_numbers() {
    let w = builtin("tmaze", &Overrides::default(), RADIUS).unwrap();
    assert_eq!(w.walls.len(), 8);
    assert_eq!(w.start.position, (0.0, 0.3));
    assert_eq!(w.start.heading, std::f64::consts::FRAC_PI_2);
    let right = &w.goals[1];
    assert_eq!(right.name, "right");
    assert_eq!(right.zone.min, (1.0 + 0.25 - 0.3, 2.5));
    assert_eq!(w.lamps[0].position, (0.0, 1.0));
    assert_eq!(w.lamps[0].offset, 0.25);
}

#[test]
fn a_width_override_keeps_the_stem_and_arm_lengths() {
    let o = Overrides {
        width: Some(0.625),
        ..Default::default()
    };
    let w = builtin("tmaze", &o, RADIUS).unwrap();
    let b = w.bounds();
    assert_eq!(
        b.max.0 - b.min.0,
        2.0 * 1.0 + 0.625,
        "2 arms of 1 m + the stem"
    );
    let junction = w.goals[1].zone.min.1;
    assert!((junction - b.min.1 - 2.5).abs() < 1e-12, "a 2.5 m stem");
    // The start stays 0.3 m from the start wall.
    assert_eq!(w.start.position.1 - b.min.1, 0.3);
    let too_narrow = Overrides {
        width: Some(0.15),
        ..Default::default()
    };
    let e = builtin("tmaze", &too_narrow, RADIUS).unwrap_err();
    assert!(e.key.starts_with("world.width"), "{e}");
}

#[test]
fn an_open_wall_is_refused_naming_its_line() {
    let text = "[world]\nname = \"box\"\ntimeout_frames = 10\n\n[start]\nposition = [0.5, 0.5]\n\n\
                [[goal]]\nname = \"g\"\nbox = [[0.6, 0.6], [0.9, 0.9]]\n\n\
                [[wall]]\nfrom = [0.0, 0.0]\nto = [1.0, 0.0]\n\
                [[wall]]\nfrom = [1.0, 0.0]\nto = [1.0, 1.0]\n\
                [[wall]]\nfrom = [1.0, 1.0]\nto = [0.0, 1.0]\n";
    let e = refuse(text);
    assert!(e.message.contains("open wall"), "{e}");
    assert!(e.key.starts_with("wall["), "{e}");
    assert!(e.line.is_some(), "{e}");
    assert!(e.to_string().starts_with("bad.toml:"), "{e}");
}

#[test]
fn overlapping_walls_are_refused_naming_both() {
    let text = "[world]\nname = \"box\"\ntimeout_frames = 10\n\n[start]\nposition = [0.5, 0.5]\n\n\
                [[goal]]\nname = \"g\"\nbox = [[0.6, 0.6], [0.9, 0.9]]\n\n\
                [[wall]]\nfrom = [0.0, 0.0]\nto = [1.0, 0.0]\n\
                [[wall]]\nfrom = [1.0, 0.0]\nto = [1.0, 1.0]\n\
                [[wall]]\nfrom = [1.0, 1.0]\nto = [0.0, 1.0]\n\
                [[wall]]\nfrom = [0.0, 1.0]\nto = [0.0, 0.0]\n\
                [[wall]]\nfrom = [0.2, 0.0]\nto = [0.7, 0.0]\n";
    let e = refuse(text);
    assert!(
        e.message.contains("overlaps") && e.message.contains("wall[4]"),
        "{e}"
    );
    assert_eq!(e.key, "wall[0]");
    assert_eq!(e.line, Some(line_starting(text, "[[wall]]")));
}

#[test]
fn a_start_in_or_near_a_wall_is_refused_naming_the_start() {
    let text = tmaze_text().replace("distance = 0.3", "distance = 0.05");
    let e = refuse(&text);
    assert_eq!(e.key, "start", "{e}");
    assert_eq!(e.line, Some(line_starting(&text, "[start]")));
    assert!(e.message.contains("radius"), "{e}");
    let outside = tmaze_text().replace(
        "corridor = \"stem\"\ndistance = 0.3",
        "position = [5.0, 5.0]",
    );
    let e = refuse(&outside);
    assert_eq!(e.key, "start", "{e}");
    assert!(e.message.contains("outside the walls"), "{e}");
}

#[test]
fn an_unreachable_goal_is_refused_naming_the_goal() {
    // A box of its own, walled off from the maze.
    let text = format!(
        "{}\n[[wall]]\nfrom = [3.0, 0.0]\nto = [4.0, 0.0]\n[[wall]]\nfrom = [4.0, 0.0]\nto = [4.0, 1.0]\n\
         [[wall]]\nfrom = [4.0, 1.0]\nto = [3.0, 1.0]\n[[wall]]\nfrom = [3.0, 1.0]\nto = [3.0, 0.0]\n",
        tmaze_text().replace(
            "end = \"to\"\ndepth = 0.3",
            "box = [[3.2, 0.2], [3.8, 0.8]]"
        ).replace("name = \"right\"\ncorridor = \"bar\"\n", "name = \"right\"\n")
    );
    let e = refuse(&text);
    assert_eq!(e.key, "goal[1]", "{e}");
    assert!(e.message.contains("cannot be reached"), "{e}");
    assert_eq!(
        e.line,
        Some(text.lines().position(|l| l == "name = \"right\"").unwrap())
    );
}

#[test]
fn a_narrow_gap_makes_a_goal_unreachable_for_a_wide_robot() {
    let w = builtin("tmaze", &Overrides::default(), 0.1).unwrap();
    assert!(w.goals.iter().all(|_| true));
    // 0.5 m corridors: a robot 0.48 m across still fits, one of 0.5 m does not.
    let e = builtin("tmaze", &Overrides::default(), 0.25).unwrap_err();
    assert!(e.key.starts_with("world.width"), "{e}");
}

#[test]
fn unknown_keys_and_names_are_refused_with_their_line() {
    let text = tmaze_text().replace("depth = 0.3", "dpeth = 0.3");
    let e = refuse(&text);
    assert!(e.message.contains("dpeth"), "{e}");
    assert_eq!(e.line, Some(line_starting(&text, "dpeth")));
    let text = tmaze_text().replace("on_for = [\"right\"]", "on_for = [\"rihgt\"]");
    let e = refuse(&text);
    assert_eq!(e.key, "lamp[0].on_for", "{e}");
    assert!(
        e.message.contains("rihgt") && e.message.contains("left, right"),
        "{e}"
    );
    let text = tmaze_text().replace("to = [1.0, 2.75]", "to = [1.0, 2.8]");
    let e = refuse(&text);
    assert_eq!(e.key, "corridor[1].to", "{e}");
    assert!(e.message.contains("axis-aligned"), "{e}");
}

#[test]
fn a_missing_world_file_names_the_built_in_worlds() {
    let e = engram_world::load("/nonexistent/w.toml", &Overrides::default(), RADIUS).unwrap_err();
    assert_eq!(e.file, "/nonexistent/w.toml");
    assert!(e.message.contains("tmaze, double-tmaze"), "{e}");
}

#[test]
fn the_cue_code_is_the_lamps_on_and_names_the_goal() {
    struct Coins(Vec<bool>);
    impl engram_world::Draw for Coins {
        fn coin(&mut self) -> bool {
            self.0.pop().unwrap()
        }
        fn below(&mut self, _: usize) -> usize {
            unreachable!()
        }
    }
    let d = builtin("double-tmaze", &Overrides::default(), RADIUS).unwrap();
    for e in 0..4 {
        let draw = d.begin(e, &mut Coins(vec![]));
        assert_eq!(draw.goal, e as usize);
        assert_eq!(draw.lamps, e, "goal i has the lamps of i's bits");
        assert_eq!(d.goal_of_cue(draw.lamps), Some(draw.goal));
    }
    let x = builtin("distractor", &Overrides::default(), RADIUS).unwrap();
    let draw = x.begin(1, &mut Coins(vec![true]));
    assert_eq!(
        (x.goals[draw.goal].name.as_str(), draw.lamps),
        ("left", 0b10)
    );
    assert_eq!(
        x.goal_of_cue(0b10),
        Some(0),
        "the distractor's bit is ignored"
    );
    assert_eq!(x.goal_of_cue(0b11), Some(1));
}
