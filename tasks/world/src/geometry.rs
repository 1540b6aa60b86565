//! Plane geometry of a world: wall segments, boxes, the union of axis-aligned rectangles as
//! walls, ray casts, the even-odd inside test. The arithmetic of the ray cast, the inside test
//! and the point–segment distance is the simulator's from before worlds were data, operation
//! for operation, so a world built from the same numbers gives bit-identical sensor readings.

use std::collections::HashMap;

/// A point or vector, m.
pub type Point = (f64, f64);

/// A wall: a straight segment from `a` to `b`. Walls generated from corridors run with the
/// free floor on their left (counter-clockwise around it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// One end.
    pub a: Point,
    /// The other end.
    pub b: Point,
}

impl Segment {
    /// Its length, m.
    pub fn length(&self) -> f64 {
        (self.b.0 - self.a.0).hypot(self.b.1 - self.a.1)
    }
}

/// An axis-aligned box; a point is in it when strictly between `min` and `max` on both axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: Point,
    /// Upper corner.
    pub max: Point,
}

impl Aabb {
    /// The box with corners `p` and `q`, in any order.
    pub fn spanning(p: Point, q: Point) -> Self {
        Aabb {
            min: (p.0.min(q.0), p.1.min(q.1)),
            max: (p.0.max(q.0), p.1.max(q.1)),
        }
    }

    /// Strictly inside (the simulator's goal test: `p.y > stem_length && |p.x| > edge`).
    pub fn contains(&self, p: Point) -> bool {
        p.0 > self.min.0 && p.0 < self.max.0 && p.1 > self.min.1 && p.1 < self.max.1
    }

    /// Its centre.
    pub fn centre(&self) -> Point {
        (
            (self.min.0 + self.max.0) / 2.0,
            (self.min.1 + self.max.1) / 2.0,
        )
    }
}

/// Distance along the ray from `o` in unit direction `d` to the nearest of `walls`
/// (infinite when it meets none).
pub fn ray_distance(walls: &[Segment], o: Point, d: Point) -> f64 {
    let mut best = f64::INFINITY;
    for w in walls {
        let e = (w.b.0 - w.a.0, w.b.1 - w.a.1);
        let denom = d.0 * e.1 - d.1 * e.0;
        if denom.abs() < 1e-12 {
            continue;
        }
        let q = (w.a.0 - o.0, w.a.1 - o.1);
        let t = (q.0 * e.1 - q.1 * e.0) / denom;
        let u = (q.0 * d.1 - q.1 * d.0) / denom;
        if t >= 0.0 && (0.0..=1.0).contains(&u) && t < best {
            best = t;
        }
    }
    best
}

/// Even-odd rule over closed loops of walls: is (x, y) on the floor?
pub fn inside(walls: &[Segment], x: f64, y: f64) -> bool {
    let mut inside = false;
    for w in walls {
        let ((xj, yj), (xi, yi)) = (w.a, w.b);
        if (yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi {
            inside = !inside;
        }
    }
    inside
}

/// Shortest distance from `p` to the segment `s`.
pub fn point_segment_distance(p: Point, s: &Segment) -> f64 {
    let e = (s.b.0 - s.a.0, s.b.1 - s.a.1);
    let len2 = e.0 * e.0 + e.1 * e.1;
    let t = (((p.0 - s.a.0) * e.0 + (p.1 - s.a.1) * e.1) / len2).clamp(0.0, 1.0);
    let c = (s.a.0 + t * e.0, s.a.1 + t * e.1);
    ((p.0 - c.0).powi(2) + (p.1 - c.1).powi(2)).sqrt()
}

/// True when a disc of `radius` at (x, y) is on the floor and touches no wall.
pub fn fits(walls: &[Segment], radius: f64, x: f64, y: f64) -> bool {
    inside(walls, x, y)
        && walls
            .iter()
            .all(|w| point_segment_distance((x, y), w) >= radius)
}

/// The boundary of the union of axis-aligned `rects`, exactly, as walls with the floor on
/// their left. Coordinate compression: the rectangles' edges cut the plane into a grid of
/// cells, a cell is floor when its centre is in a rectangle, and every grid edge between floor
/// and not-floor is a piece of wall; collinear pieces that continue one another (no other wall
/// meeting where they join) merge into one segment.
pub fn union_walls(rects: &[Aabb]) -> Vec<Segment> {
    let axis = |f: fn(&Aabb) -> [f64; 2]| {
        let mut v: Vec<f64> = rects.iter().flat_map(f).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let xs = axis(|r| [r.min.0, r.max.0]);
    let ys = axis(|r| [r.min.1, r.max.1]);
    if xs.len() < 2 || ys.len() < 2 {
        return Vec::new();
    }
    let (nx, ny) = (xs.len() - 1, ys.len() - 1);
    let mut floor = vec![false; nx * ny];
    for i in 0..nx {
        for j in 0..ny {
            let c = ((xs[i] + xs[i + 1]) / 2.0, (ys[j] + ys[j + 1]) / 2.0);
            floor[i * ny + j] = rects
                .iter()
                .any(|r| c.0 > r.min.0 && c.0 < r.max.0 && c.1 > r.min.1 && c.1 < r.max.1);
        }
    }
    let cell = |i: isize, j: isize| {
        i >= 0
            && j >= 0
            && (i as usize) < nx
            && (j as usize) < ny
            && floor[i as usize * ny + j as usize]
    };
    // Pieces as index pairs into the grid's vertices, oriented with the floor on the left.
    let mut pieces: Vec<((usize, usize), (usize, usize))> = Vec::new();
    for i in 0..=nx {
        for j in 0..ny {
            let (left, right) = (
                cell(i as isize - 1, j as isize),
                cell(i as isize, j as isize),
            );
            if left && !right {
                pieces.push(((i, j), (i, j + 1)));
            } else if right && !left {
                pieces.push(((i, j + 1), (i, j)));
            }
        }
    }
    for j in 0..=ny {
        for i in 0..nx {
            let (below, above) = (
                cell(i as isize, j as isize - 1),
                cell(i as isize, j as isize),
            );
            if above && !below {
                pieces.push(((i, j), (i + 1, j)));
            } else if below && !above {
                pieces.push(((i + 1, j), (i, j)));
            }
        }
    }
    // How many pieces meet at each vertex; a piece continues another only where exactly two do.
    let mut degree: HashMap<(usize, usize), usize> = HashMap::new();
    for (a, b) in &pieces {
        *degree.entry(*a).or_default() += 1;
        *degree.entry(*b).or_default() += 1;
    }
    let mut starting: HashMap<(usize, usize), usize> = HashMap::new();
    for (k, (a, _)) in pieces.iter().enumerate() {
        starting.insert(*a, k);
    }
    let dir = |(a, b): ((usize, usize), (usize, usize))| {
        (b.0 as isize - a.0 as isize, b.1 as isize - a.1 as isize)
    };
    let mut used = vec![false; pieces.len()];
    let mut walls = Vec::new();
    // Merge forward from every piece that does not continue a predecessor.
    let continues = |k: usize| -> Option<usize> {
        let (a, _) = pieces[k];
        if degree[&a] != 2 {
            return None;
        }
        pieces
            .iter()
            .position(|p| p.1 == a && dir(*p) == dir(pieces[k]))
    };
    let mut order: Vec<usize> = (0..pieces.len())
        .filter(|k| continues(*k).is_none())
        .collect();
    // A loop with no corner cannot occur in a bounded union; still, take what is left.
    order.extend(0..pieces.len());
    for k in order {
        if used[k] {
            continue;
        }
        used[k] = true;
        let (a, mut b) = pieces[k];
        let d = dir(pieces[k]);
        while degree[&b] == 2 {
            match starting.get(&b) {
                Some(&n) if !used[n] && dir(pieces[n]) == d => {
                    used[n] = true;
                    b = pieces[n].1;
                }
                _ => break,
            }
        }
        walls.push(Segment {
            a: (xs[a.0], ys[a.1]),
            b: (xs[b.0], ys[b.1]),
        });
    }
    walls
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Aabb {
        Aabb::spanning((x0, y0), (x1, y1))
    }

    #[test]
    fn one_rectangle_is_four_walls_counter_clockwise() {
        let w = union_walls(&[rect(0.0, 0.0, 2.0, 1.0)]);
        assert_eq!(w.len(), 4);
        let area: f64 = w.iter().map(|s| s.a.0 * s.b.1 - s.b.0 * s.a.1).sum::<f64>() / 2.0;
        assert_eq!(area, 2.0, "positive area: counter-clockwise");
    }

    #[test]
    fn a_tee_of_two_corridors_is_the_t_mazes_eight_walls() {
        let w = union_walls(&[rect(-0.25, 0.0, 0.25, 3.0), rect(-1.25, 2.5, 1.25, 3.0)]);
        assert_eq!(w.len(), 8, "{w:?}");
        let total: f64 = w.iter().map(Segment::length).sum();
        assert!((total - (0.5 + 2.5 * 2.0 + 1.0 * 2.0 + 0.5 * 2.0 + 2.5)).abs() < 1e-12);
        assert!(w.contains(&Segment {
            a: (1.25, 3.0),
            b: (-1.25, 3.0)
        }));
    }

    #[test]
    fn overlapping_rectangles_leave_no_wall_inside_their_union() {
        let rects = [rect(0.0, 0.0, 2.0, 1.0), rect(1.0, 0.5, 3.0, 2.0)];
        let w = union_walls(&rects);
        for s in &w {
            let mid = ((s.a.0 + s.b.0) / 2.0, (s.a.1 + s.b.1) / 2.0);
            let strictly_in = rects
                .iter()
                .any(|r| mid.0 > r.min.0 && mid.0 < r.max.0 && mid.1 > r.min.1 && mid.1 < r.max.1);
            assert!(!strictly_in, "{s:?}");
        }
        assert!(inside(&w, 2.5, 1.5) && inside(&w, 0.5, 0.5) && !inside(&w, 2.5, 0.25));
    }

    proptest::proptest! {
        #[test]
        fn the_inside_of_the_walls_is_the_union(
            r in proptest::collection::vec((0u8..8, 0u8..8, 1u8..4, 1u8..4), 1..5),
            px in 0u8..24, py in 0u8..24,
        ) {
            let rects: Vec<Aabb> = r.iter().map(|&(x, y, w, h)| rect(
                x as f64, y as f64, (x + w) as f64, (y + h) as f64)).collect();
            let walls = union_walls(&rects);
            // Sample at cell centres of a finer grid, never on an edge.
            let p = (px as f64 / 2.0 + 0.25, py as f64 / 2.0 + 0.25);
            let want = rects.iter().any(|r| r.contains(p));
            proptest::prop_assert_eq!(inside(&walls, p.0, p.1), want);
            // Every wall end is joined: each vertex an even number of times.
            let mut ends: HashMap<(u64, u64), usize> = HashMap::new();
            for s in &walls {
                for e in [s.a, s.b] {
                    *ends.entry((e.0.to_bits(), e.1.to_bits())).or_default() += 1;
                }
            }
            proptest::prop_assert!(ends.values().all(|n| n % 2 == 0));
        }
    }
}
