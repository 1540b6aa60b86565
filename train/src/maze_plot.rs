//! The maze from above with the paths of evaluated episodes, coloured by outcome: correct
//! (green), wrong (red), timeout (orange). `engram eval --plot F.png` draws it.
//!
//! The walls, goal zones, lamps and start are the simulator's world ([`SimConfig::world`]:
//! any world file, or the built-in T-maze) — the geometry the simulator itself uses. A path is
//! either the robot's true pose
//! ([`PathSource::TruePose`], in-process evaluation) or its wheel odometry placed at the nominal
//! start pose ([`PathSource::Odometry`], live evaluation: the bus carries the odometry estimate,
//! reset at each episode start, not the true pose; the random start offset and the encoder drift
//! are then in the picture as a spread). Text uses the font `engram_aravq::plot` finds.

use std::path::Path;

use engram_aravq::plot::{draw_legend, legend_entry};
use engram_bus::Outcome;
use engram_sim::engram_world::World;
use engram_sim::{Pose, SimConfig};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::TrainError;

/// Correct, wrong, timeout.
const CORRECT: RGBColor = RGBColor(44, 160, 44);
const WRONG: RGBColor = RGBColor(214, 39, 40);
const TIMEOUT: RGBColor = RGBColor(255, 127, 14);
const GOAL_FILL: RGBColor = RGBColor(225, 235, 250);
const LAMP: RGBColor = RGBColor(240, 200, 0);
/// Pixels per metre of a small world.
const SCALE: f64 = 260.0;
/// Longest side of the drawn world, pixels: a larger world is drawn at a smaller scale.
const MAX_SIDE: f64 = 1600.0;
/// Floor shown around the maze, m.
const BORDER: f64 = 0.1;

/// Where the points of an [`EpisodePath`] come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathSource {
    /// The simulator's true pose (in-process evaluation).
    TruePose,
    /// The odometry estimate placed at the nominal start pose (live evaluation).
    Odometry,
}

impl PathSource {
    fn caption(self) -> &'static str {
        match self {
            PathSource::TruePose => "true pose",
            PathSource::Odometry => "odometry from the nominal start",
        }
    }
}

/// One episode's path in the maze frame (m; x = 0 the stem's centre line, y = 0 the start
/// wall), and how it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodePath {
    /// Episode number.
    pub episode: u32,
    /// How it ended.
    pub outcome: Outcome,
    /// Positions, one per frame.
    pub points: Vec<(f64, f64)>,
}

impl EpisodePath {
    /// The path of odometry estimates `(x, y)` (x forward and y left of the start pose, as on
    /// the `odometry` topic) of a robot that started at `start`, in the maze frame.
    pub fn from_odometry(
        episode: u32,
        outcome: Outcome,
        start: Pose,
        odometry: impl IntoIterator<Item = (f64, f64)>,
    ) -> Self {
        let (s, c) = start.theta.sin_cos();
        let points = odometry
            .into_iter()
            .map(|(x, y)| (start.x + c * x - s * y, start.y + s * x + c * y))
            .collect();
        Self {
            episode,
            outcome,
            points,
        }
    }
}

/// The nominal start pose of `sim`'s world: where and facing which way the simulator puts the
/// robot before its random start offset (the T-maze: the stem's centre line,
/// `robot.start_position` up the stem, facing up it). The T-maze's when the world does not load
/// (an unvalidated config).
pub fn nominal_start(sim: &SimConfig) -> Pose {
    match sim.world() {
        Ok(w) => Pose {
            x: w.start.position.0,
            y: w.start.position.1,
            theta: w.start.heading,
        },
        Err(_) => Pose {
            x: 0.0,
            y: sim.robot.start_position,
            theta: std::f64::consts::FRAC_PI_2,
        },
    }
}

fn color_of(outcome: Outcome) -> RGBColor {
    match outcome {
        Outcome::Correct => CORRECT,
        Outcome::Wrong => WRONG,
        _ => TIMEOUT,
    }
}

/// The floor drawn: the walls' bounds with a border, m.
fn frame_of(world: &World) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let b = world.bounds();
    (
        b.min.0 - BORDER..b.max.0 + BORDER,
        b.min.1 - BORDER..b.max.1 + BORDER,
    )
}

/// Pixels per metre for `world`.
fn scale_of(world: &World) -> f64 {
    let (xr, yr) = frame_of(world);
    SCALE.min(MAX_SIDE / (xr.end - xr.start).max(yr.end - yr.start))
}

/// The picture's size in pixels for `world`.
fn size_of(world: &World, text: bool) -> (u32, u32) {
    let (xr, yr) = frame_of(world);
    let scale = scale_of(world);
    let extra = if text { 48 } else { 0 };
    (
        ((xr.end - xr.start) * scale).round() as u32 + 32,
        ((yr.end - yr.start) * scale).round() as u32 + 32 + extra,
    )
}

/// Writes the world of `sim` from above with `paths` to `file` as a PNG.
pub fn plot_paths(
    file: &Path,
    sim: &SimConfig,
    paths: &[EpisodePath],
    source: PathSource,
) -> Result<(), TrainError> {
    let fail = |reason: String| TrainError::Plot {
        path: file.to_owned(),
        reason,
    };
    let world = sim.world().map_err(|e| fail(e.to_string()))?;
    let text = engram_aravq::plot::plot_font().is_some();
    let root = BitMapBackend::new(file, size_of(&world, text)).into_drawing_area();
    draw(&root, &world, paths, source, text).map_err(fail)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    world: &World,
    paths: &[EpisodePath],
    source: PathSource,
    text: bool,
) -> Result<(), String> {
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let (xr, yr) = frame_of(world);
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let count = |o: Outcome| {
        paths
            .iter()
            .filter(|p| color_of(p.outcome) == color_of(o))
            .count()
    };
    let (correct, wrong, timeout) = (
        count(Outcome::Correct),
        count(Outcome::Wrong),
        count(Outcome::Timeout),
    );
    let mut b = ChartBuilder::on(root);
    b.margin(16);
    if text {
        b.caption(
            format!("{} episodes ({})", paths.len(), source.caption()),
            ("sans-serif", 20),
        );
    }
    let mut chart = b
        .build_cartesian_2d(xr.clone(), yr.clone())
        .map_err(|x| e(&x))?;
    // Goal zones under everything.
    for g in &world.goals {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [g.zone.min, g.zone.max],
                GOAL_FILL.filled(),
            )))
            .map_err(|x| e(&x))?;
    }
    // Paths: the many correct ones faint, the few failures on top and strong. A path that
    // leaves the picture (odometry drifts) is cut there, not pinned to the edge.
    let inside = |&(x, y): &(f64, f64)| xr.contains(&x) && yr.contains(&y);
    for (outcome, n) in [
        (Outcome::Correct, correct),
        (Outcome::Timeout, timeout),
        (Outcome::Wrong, wrong),
    ] {
        let alpha = (12.0 / n.max(1) as f64).clamp(0.08, 0.9);
        let style = color_of(outcome).mix(alpha).stroke_width(2);
        for p in paths
            .iter()
            .filter(|p| color_of(p.outcome) == color_of(outcome))
        {
            let pieces = p
                .points
                .split(|q: &(f64, f64)| !inside(q))
                .filter(|run| run.len() > 1)
                .map(|run| PathElement::new(run.to_vec(), style));
            chart.draw_series(pieces).map_err(|x| e(&x))?;
        }
        if text && n > 0 {
            let name = match outcome {
                Outcome::Correct => "correct",
                Outcome::Wrong => "wrong",
                _ => "timeout",
            };
            let c = color_of(outcome);
            let series = chart
                .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                .map_err(|x| e(&x))?;
            legend_entry(series, format!("{name} {n}"), c);
        }
    }
    // The walls, the lamps where they hang (beside the corridor's axis), the start.
    chart
        .draw_series(
            world
                .walls
                .iter()
                .map(|w| PathElement::new(vec![w.a, w.b], BLACK.stroke_width(3))),
        )
        .map_err(|x| e(&x))?;
    let lamps: Vec<((f64, f64), &str)> = world
        .lamps
        .iter()
        .map(|l| {
            let out = l.side * l.offset;
            let at = (l.position.0 - out * l.axis.1, l.position.1 + out * l.axis.0);
            (at, l.name.as_str())
        })
        .collect();
    for (at, _) in &lamps {
        chart
            .draw_series([
                Circle::new(*at, 7, LAMP.filled()),
                Circle::new(*at, 7, BLACK.stroke_width(1)),
            ])
            .map_err(|x| e(&x))?;
    }
    let start = world.start.position;
    chart
        .draw_series(std::iter::once(Cross::new(start, 6, BLACK.stroke_width(2))))
        .map_err(|x| e(&x))?;
    if text {
        let label = |s: &str, at: (f64, f64)| Text::new(s.to_string(), at, ("sans-serif", 14));
        let mut labels = vec![label("start", (start.0 + 0.04, start.1))];
        for (at, name) in &lamps {
            labels.push(label(&format!("lamp {name}"), (at.0 + 0.04, at.1)));
        }
        for g in &world.goals {
            labels.push(label(
                &format!("goal {}", g.name),
                (g.zone.min.0 + 0.02, g.zone.max.1 - 0.03),
            ));
        }
        chart.draw_series(labels).map_err(|x| e(&x))?;
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight).map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A path up the stem's centre line, then along the bar to the arm `side` (+1 right).
    fn to_goal(sim: &SimConfig, side: f64) -> Vec<(f64, f64)> {
        let m = &sim.maze;
        let mid = m.stem_length + m.corridor_width / 2.0;
        let mut p: Vec<(f64, f64)> = (0..40).map(|i| (0.0, mid * i as f64 / 40.0)).collect();
        p.extend((0..40).map(|i| (side * m.arm_length * i as f64 / 40.0, mid)));
        p
    }

    /// Renders into memory: (RGB pixels, width, height).
    fn render(sim: &SimConfig, paths: &[EpisodePath]) -> (Vec<u8>, u32, u32) {
        let world = sim.world().unwrap();
        let (w, h) = size_of(&world, false);
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            draw(&root, &world, paths, PathSource::TruePose, false).unwrap();
        }
        (buf, w, h)
    }

    /// Pixels whose colour is closest to `c` among the outcome colours, and strongly so.
    fn pixels_like(buf: &[u8], c: RGBColor) -> usize {
        buf.chunks(3)
            .filter(|p| {
                let d = |q: RGBColor| {
                    (p[0] as i32 - q.0 as i32).abs()
                        + (p[1] as i32 - q.1 as i32).abs()
                        + (p[2] as i32 - q.2 as i32).abs()
                };
                d(c) < 60
                    && [CORRECT, WRONG, TIMEOUT]
                        .iter()
                        .all(|&o| o == c || d(o) > d(c))
            })
            .count()
    }

    #[test]
    fn each_outcome_is_drawn_in_its_colour_and_only_what_happened_is_drawn() {
        let sim = SimConfig::default();
        let right = EpisodePath {
            episode: 0,
            outcome: Outcome::Correct,
            points: to_goal(&sim, 1.0),
        };
        let (buf, w, h) = render(&sim, std::slice::from_ref(&right));
        assert_eq!(buf.len(), (w * h * 3) as usize);
        assert!(pixels_like(&buf, CORRECT) > 100);
        assert_eq!(pixels_like(&buf, WRONG), 0);
        assert_eq!(pixels_like(&buf, TIMEOUT), 0);
        let wrong = EpisodePath {
            episode: 1,
            outcome: Outcome::Wrong,
            points: to_goal(&sim, -1.0),
        };
        let stuck = EpisodePath {
            episode: 2,
            outcome: Outcome::Timeout,
            points: vec![(0.0, 0.3), (0.05, 0.6), (0.0, 0.9)],
        };
        let (buf, _, _) = render(&sim, &[right, wrong, stuck]);
        assert!(pixels_like(&buf, WRONG) > 100);
        assert!(pixels_like(&buf, TIMEOUT) > 20);
        // The walls: black pixels, at least the outline's length.
        let perimeter: f64 = {
            let w = sim.world().unwrap();
            w.walls.iter().map(|s| s.length()).sum::<f64>()
        };
        let black = buf.chunks(3).filter(|p| p.iter().all(|&v| v < 40)).count();
        assert!(
            black as f64 > perimeter * SCALE * 0.9,
            "{black} black pixels"
        );
    }

    #[test]
    fn a_path_that_leaves_the_picture_is_cut_not_drawn_along_its_edge() {
        let sim = SimConfig::default();
        // Up the stem, far out to the right (off the picture), back into the bar.
        let away = EpisodePath {
            episode: 0,
            outcome: Outcome::Timeout,
            points: vec![
                (0.0, 0.3),
                (0.0, 1.0),
                (9.0, 1.0),
                (9.0, 2.7),
                (0.5, 2.7),
                (0.0, 2.7),
            ],
        };
        let (buf, w, h) = render(&sim, &[away]);
        // Nothing orange right of the maze's right wall (26 px inside the chart's edge, which is
        // 16 px inside the picture's): a path pinned to the edge would be drawn there.
        let orange_at = |x: u32, y: u32| {
            let i = ((y * w + x) * 3) as usize;
            pixels_like(&buf[i..i + 3], TIMEOUT) == 1
        };
        assert!((0..h).all(|y| (w - 36..w).all(|x| !orange_at(x, y))));
        // The two pieces inside are drawn.
        assert!(pixels_like(&buf, TIMEOUT) > 50);
    }

    #[test]
    fn odometry_is_placed_at_the_start_pose_facing_up_the_stem() {
        let sim = SimConfig::default();
        let start = nominal_start(&sim);
        // 1 m forward, then 0.5 m to the robot's right (−y in the odometry frame).
        let p = EpisodePath::from_odometry(3, Outcome::Correct, start, [(0.0, 0.0), (1.0, -0.5)]);
        let near =
            |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9;
        assert!(near(p.points[0], (0.0, start.y)));
        assert!(near(p.points[1], (0.5, start.y + 1.0)), "{:?}", p.points[1]);
    }

    #[test]
    fn the_plot_file_is_a_png_of_the_mazes_proportions() {
        let sim = SimConfig::default();
        let dir = tempfile::TempDir::new().unwrap();
        let file = dir.path().join("maze.png");
        plot_paths(&file, &sim, &[], PathSource::Odometry).unwrap();
        let bytes = std::fs::read(&file).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        let world = sim.world().unwrap();
        assert_eq!(
            (w, h),
            size_of(&world, engram_aravq::plot::plot_font().is_some())
        );
        // A taller maze makes a taller picture.
        let mut tall = sim.clone();
        tall.maze.stem_length = 5.0;
        let tall = tall.world().unwrap();
        assert!(size_of(&tall, false).1 > size_of(&world, false).1 + 500);
    }

    #[test]
    fn any_world_is_drawn_within_the_largest_side() {
        for (name, _) in engram_sim::engram_world::BUILTIN_WORLDS {
            let sim = SimConfig {
                world: Some(name.to_string()),
                ..Default::default()
            };
            let world = sim.world().unwrap();
            let (w, h) = size_of(&world, false);
            assert!(w.max(h) as f64 <= MAX_SIDE + 32.0, "{name}: {w}×{h}");
            let dir = tempfile::TempDir::new().unwrap();
            let file = dir.path().join("w.png");
            plot_paths(&file, &sim, &[], PathSource::TruePose).unwrap();
            assert!(std::fs::metadata(&file).unwrap().len() > 100, "{name}");
        }
    }

    #[test]
    fn an_unwritable_file_is_an_error_naming_it() {
        let sim = SimConfig::default();
        let file = Path::new("/nonexistent-dir/maze.png");
        let e = plot_paths(file, &sim, &[], PathSource::TruePose).unwrap_err();
        assert!(e.to_string().contains("/nonexistent-dir/maze.png"), "{e}");
    }
}
