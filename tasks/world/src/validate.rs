//! The checks every world passes before a simulator runs it: no two walls overlap or cross,
//! every wall end is joined to another wall, the start leaves the robot clear of the walls,
//! and every goal can be reached from the start by a robot of the given radius (a flood fill
//! of the floor on a grid of at most [`MAX_CELLS`] cells, 2 cm or coarser).

use std::collections::{HashMap, VecDeque};

use crate::geometry::{self, point_segment_distance, Segment};
use crate::World;

/// Most grid cells of the reachability check; a larger world gets coarser cells.
pub const MAX_CELLS: f64 = 4.0e6;
/// Finest cell of the reachability check, m.
pub const FINEST_CELL: f64 = 0.02;
/// Two points closer than this are one point, m.
pub const EPS: f64 = 1e-9;

/// Where a world's parts were written: the key and line a problem with each is reported at.
#[derive(Debug, Clone, Default)]
pub struct Locations {
    /// Per wall (same order as [`World::walls`]): its key and line.
    pub walls: Vec<(String, Option<usize>)>,
    /// The start's.
    pub start: (String, Option<usize>),
    /// Per goal: its key and line.
    pub goals: Vec<(String, Option<usize>)>,
}

/// A problem found: (key, line, message).
pub type Problem = (String, Option<usize>, String);

fn at(loc: &(String, Option<usize>), message: String) -> Problem {
    (loc.0.clone(), loc.1, message)
}

fn fmt_point(p: (f64, f64)) -> String {
    format!("({:.3}, {:.3})", p.0, p.1)
}

/// Runs every check on `world` for a robot of `radius`; the first problem comes back.
pub fn check(world: &World, radius: f64, loc: &Locations) -> Result<(), Problem> {
    let wall_loc = |i: usize| {
        loc.walls
            .get(i)
            .cloned()
            .unwrap_or_else(|| (format!("wall[{i}]"), None))
    };
    if world.walls.len() < 3 {
        return Err((
            String::new(),
            None,
            format!(
                "a world needs closed walls, got {} wall(s)",
                world.walls.len()
            ),
        ));
    }
    for (i, w) in world.walls.iter().enumerate() {
        let finite = [w.a.0, w.a.1, w.b.0, w.b.1].iter().all(|v| v.is_finite());
        if !finite || w.length() <= EPS {
            return Err(at(
                &wall_loc(i),
                format!(
                    "wall from {} to {} has no length",
                    fmt_point(w.a),
                    fmt_point(w.b)
                ),
            ));
        }
    }
    for i in 0..world.walls.len() {
        for j in i + 1..world.walls.len() {
            if let Some(why) = overlap(&world.walls[i], &world.walls[j]) {
                let (ki, kj) = (wall_loc(i), wall_loc(j));
                return Err(at(&ki, format!("{why} {} (line {})", kj.0, line(kj.1))));
            }
        }
    }
    let key = |p: (f64, f64)| ((p.0 / EPS).round() as i64, (p.1 / EPS).round() as i64);
    let mut ends: HashMap<(i64, i64), usize> = HashMap::new();
    for w in &world.walls {
        *ends.entry(key(w.a)).or_default() += 1;
        *ends.entry(key(w.b)).or_default() += 1;
    }
    for (i, w) in world.walls.iter().enumerate() {
        for p in [w.a, w.b] {
            if ends[&key(p)] % 2 == 1 {
                return Err(at(
                    &wall_loc(i),
                    format!(
                        "open wall: its end {} is joined to no other wall (walls must close \
                         around the floor)",
                        fmt_point(p)
                    ),
                ));
            }
        }
    }
    let s = &world.start;
    let o = s.offset;
    let (x, y) = s.position;
    for (dx, dy) in [(0.0, 0.0), (-o, -o), (-o, o), (o, -o), (o, o)] {
        let p = (x + dx, y + dy);
        if !geometry::inside(&world.walls, p.0, p.1) {
            return Err(at(
                &loc.start,
                format!(
                    "the start {} (with its offset ±{o} m: {}) is outside the walls",
                    fmt_point(s.position),
                    fmt_point(p)
                ),
            ));
        }
        let nearest = world
            .walls
            .iter()
            .map(|w| point_segment_distance(p, w))
            .fold(f64::INFINITY, f64::min);
        if nearest < radius {
            return Err(at(
                &loc.start,
                format!(
                    "the start {} (with its offset ±{o} m: {}) is within the robot's radius \
                     ({radius} m) of a wall: the nearest is {nearest:.3} m away",
                    fmt_point(s.position),
                    fmt_point(p)
                ),
            ));
        }
    }
    for (g, goal) in world.goals.iter().enumerate() {
        let z = goal.zone;
        if !(z.max.0 > z.min.0 && z.max.1 > z.min.1) {
            return Err(at(
                &loc.goals[g],
                format!("goal `{}` has an empty zone", goal.name),
            ));
        }
    }
    let reached = reachable(world, radius);
    for (g, goal) in world.goals.iter().enumerate() {
        if !reached.iter().any(|p| goal.zone.contains(*p)) {
            return Err(at(
                &loc.goals[g],
                format!(
                    "goal `{}` (zone {} to {}) cannot be reached from the start by a robot of \
                     radius {radius} m",
                    goal.name,
                    fmt_point(goal.zone.min),
                    fmt_point(goal.zone.max)
                ),
            ));
        }
    }
    Ok(())
}

fn line(l: Option<usize>) -> String {
    l.map(|l| l.to_string()).unwrap_or_else(|| "?".into())
}

/// Why two walls may not both be: they lie on one another or cross.
fn overlap(p: &Segment, q: &Segment) -> Option<String> {
    let d1 = (p.b.0 - p.a.0, p.b.1 - p.a.1);
    let d2 = (q.b.0 - q.a.0, q.b.1 - q.a.1);
    let cross = |u: (f64, f64), v: (f64, f64)| u.0 * v.1 - u.1 * v.0;
    let (l1, l2) = (p.length(), q.length());
    let denom = cross(d1, d2);
    let w = (q.a.0 - p.a.0, q.a.1 - p.a.1);
    if denom.abs() <= EPS * l1 * l2 {
        // Parallel: overlapping only if on one line and sharing more than a point.
        if cross(d1, w).abs() > EPS * l1 {
            return None;
        }
        let t = |r: (f64, f64)| ((r.0 - p.a.0) * d1.0 + (r.1 - p.a.1) * d1.1) / (l1 * l1);
        let (t0, t1) = (t(q.a).min(t(q.b)), t(q.a).max(t(q.b)));
        let shared = (t1.min(1.0) - t0.max(0.0)) * l1;
        return (shared > EPS).then(|| format!("overlaps (for {shared:.3} m)"));
    }
    let t = cross(w, d2) / denom;
    let u = cross(w, d1) / denom;
    let (te, ue) = (EPS / l1, EPS / l2);
    let on = |v: f64, e: f64| v >= -e && v <= 1.0 + e;
    let interior = |v: f64, e: f64| v > e && v < 1.0 - e;
    if on(t, te) && on(u, ue) && (interior(t, te) || interior(u, ue)) {
        let c = (p.a.0 + t * d1.0, p.a.1 + t * d1.1);
        return Some(format!("crosses or touches mid-wall at {}", fmt_point(c)));
    }
    None
}

/// Cell centres a robot of `radius` reaches from the start, moving between neighbouring cells
/// that both fit.
pub fn reachable(world: &World, radius: f64) -> Vec<(f64, f64)> {
    let b = world.bounds();
    let (w, h) = (b.max.0 - b.min.0, b.max.1 - b.min.1);
    let cell = FINEST_CELL.max((w * h / MAX_CELLS).sqrt());
    let (nx, ny) = ((w / cell).ceil() as i64 + 1, (h / cell).ceil() as i64 + 1);
    let centre = |i: i64, j: i64| {
        (
            b.min.0 + (i as f64 + 0.5) * cell,
            b.min.1 + (j as f64 + 0.5) * cell,
        )
    };
    let fits = |i: i64, j: i64| {
        (0..nx).contains(&i) && (0..ny).contains(&j) && {
            let c = centre(i, j);
            world.fits(radius, c.0, c.1)
        }
    };
    let s = world.start.position;
    let (si, sj) = (
        ((s.0 - b.min.0) / cell).floor() as i64,
        ((s.1 - b.min.1) / cell).floor() as i64,
    );
    let mut seen: HashMap<(i64, i64), bool> = HashMap::new();
    let mut queue = VecDeque::new();
    // The start cell's centre may sit a little closer to a wall than the start itself.
    for (di, dj) in [
        (0, 0),
        (-1, 0),
        (1, 0),
        (0, -1),
        (0, 1),
        (-1, -1),
        (1, 1),
        (-1, 1),
        (1, -1),
    ] {
        let (i, j) = (si + di, sj + dj);
        if fits(i, j) {
            seen.insert((i, j), true);
            queue.push_back((i, j));
            break;
        }
    }
    let mut out = Vec::new();
    while let Some((i, j)) = queue.pop_front() {
        out.push(centre(i, j));
        for (di, dj) in [(-1, 0), (1, 0), (0, -1), (0, 1)] {
            let n = (i + di, j + dj);
            if seen.contains_key(&n) {
                continue;
            }
            let ok = fits(n.0, n.1);
            seen.insert(n, ok);
            if ok {
                queue.push_back(n);
            }
        }
    }
    out
}
