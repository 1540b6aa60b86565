//! The world file: its TOML format, parsed with the position of every table so a problem
//! names its line, and built into a [`World`] with [`Overrides`] applied.

use serde::Deserialize;
use toml::Spanned;

use crate::geometry::{union_walls, Aabb, Point, Segment};
use crate::validate::{self, Locations};
use crate::world::{Corridor, Goal, Lamp, LampRule, Schedule, Start, View, World};
use crate::WorldError;

/// Largest size of a world file, bytes.
pub const MAX_WORLD_BYTES: u64 = 1 << 20;
/// Longest extent of a world, m.
pub const MAX_EXTENT: f64 = 10_000.0;
/// Longest timeout, frames.
pub const MAX_TIMEOUT_FRAMES: u32 = 10_000_000;
/// Largest reward magnitude.
pub const MAX_REWARD: f32 = 1_000_000.0;
/// Most lamps (each one bit of the `u32` cue code).
pub const MAX_LAMPS: usize = 32;

/// Values a pipeline config may set over the world file's (the robustness checks vary them).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Overrides {
    /// Corridor width, m (`world.width`).
    pub width: Option<f64>,
    /// Start distance from the start corridor's end wall, m (`start.distance`).
    pub start_distance: Option<f64>,
    /// Start heading noise, uniform ± rad (`start.heading_offset`).
    pub heading_offset: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Spec {
    world: Spanned<Head>,
    #[serde(default)]
    corridor: Vec<Spanned<CorridorSpec>>,
    #[serde(default)]
    alcove: Vec<Spanned<AlcoveSpec>>,
    #[serde(default)]
    wall: Vec<Spanned<WallSpec>>,
    start: Spanned<StartSpec>,
    #[serde(default)]
    goals: Option<Spanned<GoalsSpec>>,
    #[serde(default)]
    goal: Vec<Spanned<GoalSpec>>,
    #[serde(default)]
    lamp: Vec<Spanned<LampSpec>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Head {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    width: f64,
    timeout_frames: u32,
    #[serde(default = "one")]
    reward_correct: f32,
    #[serde(default = "minus_half")]
    reward_wrong: f32,
}

fn one() -> f32 {
    1.0
}
fn minus_half() -> f32 {
    -0.5
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CorridorSpec {
    name: String,
    from: [f64; 2],
    to: [f64; 2],
}

#[derive(Debug, Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "kebab-case")]
enum Side {
    Left,
    Right,
    /// Alcoves only: a recess in both side walls (a wider stretch of corridor).
    Both,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AlcoveSpec {
    corridor: String,
    at: f64,
    length: f64,
    depth: f64,
    side: Side,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WallSpec {
    from: [f64; 2],
    to: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StartSpec {
    #[serde(default)]
    corridor: Option<String>,
    #[serde(default)]
    distance: Option<f64>,
    #[serde(default)]
    position: Option<[f64; 2]>,
    #[serde(default)]
    heading: Option<f64>,
    #[serde(default)]
    offset: f64,
    #[serde(default)]
    heading_offset: f64,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(rename_all = "kebab-case")]
enum ScheduleKind {
    Alternate,
    Random,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GoalsSpec {
    schedule: ScheduleKind,
    #[serde(default)]
    order: Option<Vec<String>>,
}

#[derive(Debug, Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "kebab-case")]
enum End {
    From,
    To,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GoalSpec {
    name: String,
    #[serde(default)]
    corridor: Option<String>,
    #[serde(default)]
    end: Option<End>,
    #[serde(default)]
    depth: Option<f64>,
    #[serde(default, rename = "box")]
    zone: Option<[[f64; 2]; 2]>,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(rename_all = "kebab-case")]
enum RuleSpec {
    On,
    Off,
    Alternate,
    Random,
    Goal,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LampSpec {
    name: String,
    corridor: String,
    at: f64,
    #[serde(default)]
    seen_from: Option<f64>,
    #[serde(default)]
    seen_until: Option<f64>,
    #[serde(default)]
    offset: Option<f64>,
    #[serde(default = "right")]
    side: Side,
    rule: RuleSpec,
    #[serde(default)]
    on_for: Vec<String>,
}

fn right() -> Side {
    Side::Right
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// A corridor's geometry at width `w`: centre line, unit axis, its `from` end wall's point,
/// its length between its end walls.
#[derive(Clone, Copy)]
struct Axis {
    from: Point,
    to: Point,
    u: Point,
    h: f64,
}

impl Axis {
    /// The point `s` along the axis from the `from` end wall, `lat` to the left of it.
    fn at(&self, s: f64, lat: f64) -> Point {
        let e = (
            self.from.0 - self.h * self.u.0,
            self.from.1 - self.h * self.u.1,
        );
        (
            e.0 + s * self.u.0 - lat * self.u.1,
            e.1 + s * self.u.1 + lat * self.u.0,
        )
    }
    fn end_wall(&self) -> Point {
        self.at(0.0, 0.0)
    }
    fn length(&self) -> f64 {
        let (dx, dy) = (self.to.0 - self.from.0, self.to.1 - self.from.1);
        dx.abs() + dy.abs() + 2.0 * self.h
    }
    fn rect(&self) -> Aabb {
        Aabb::spanning(
            (
                self.from.0 - self.h * self.u.0 + self.h * self.u.1,
                self.from.1 - self.h * self.u.1 - self.h * self.u.0,
            ),
            (
                self.to.0 + self.h * self.u.0 - self.h * self.u.1,
                self.to.1 + self.h * self.u.1 + self.h * self.u.0,
            ),
        )
    }
    fn heading(&self) -> f64 {
        use std::f64::consts::{FRAC_PI_2, PI};
        match self.u {
            (x, _) if x > 0.0 => 0.0,
            (x, _) if x < 0.0 => PI,
            (_, y) if y > 0.0 => FRAC_PI_2,
            _ => -FRAC_PI_2,
        }
    }
}

/// Parses and builds the world in `text`, `file` naming it in errors, for a robot of `radius`.
pub fn parse(
    file: &str,
    text: &str,
    overrides: &Overrides,
    radius: f64,
) -> Result<World, WorldError> {
    let fail = |line: Option<usize>, key: &str, message: String| WorldError {
        file: file.to_string(),
        line,
        key: key.to_string(),
        message,
    };
    let spec: Spec = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| line_of(text, s.start));
        fail(line, "", e.message().trim().to_string())
    })?;
    let ln = |span: std::ops::Range<usize>| Some(line_of(text, span.start));
    let head_line = ln(spec.world.span());
    let head = spec.world.get_ref();
    let width = overrides.width.unwrap_or(head.width);
    let width_key = if overrides.width.is_some() {
        "world.width (overridden)"
    } else {
        "world.width"
    };
    let finite = |v: f64| v.is_finite() && v.abs() <= MAX_EXTENT;
    // Written so a NaN width fails too.
    let wide_enough = finite(width) && width > 2.0 * radius;
    if !spec.corridor.is_empty() && !wide_enough {
        return Err(fail(
            head_line,
            width_key,
            format!(
                "the corridor width must be a number wider than the robot ({} m across), got \
                 {width}",
                2.0 * radius
            ),
        ));
    }
    if !(1..=MAX_TIMEOUT_FRAMES).contains(&head.timeout_frames) {
        return Err(fail(
            head_line,
            "world.timeout_frames",
            format!(
                "must be 1..={MAX_TIMEOUT_FRAMES}, got {}",
                head.timeout_frames
            ),
        ));
    }
    for (k, v) in [
        ("world.reward_correct", head.reward_correct),
        ("world.reward_wrong", head.reward_wrong),
    ] {
        if !(v.is_finite() && v.abs() <= MAX_REWARD) {
            return Err(fail(
                head_line,
                k,
                format!("must be a finite number in [-{MAX_REWARD}, {MAX_REWARD}], got {v}"),
            ));
        }
    }
    let h = width / 2.0;
    // Corridors: axis-aligned centre lines.
    let mut axes: Vec<(String, Axis)> = Vec::new();
    for (i, c) in spec.corridor.iter().enumerate() {
        let (line, c) = (ln(c.span()), c.get_ref());
        let key = format!("corridor[{i}]");
        if axes.iter().any(|(n, _)| *n == c.name) {
            return Err(fail(
                line,
                &format!("{key}.name"),
                format!("a second corridor named `{}`", c.name),
            ));
        }
        let (from, to) = ((c.from[0], c.from[1]), (c.to[0], c.to[1]));
        if ![from.0, from.1, to.0, to.1].into_iter().all(finite) {
            return Err(fail(
                line,
                &key,
                format!("coordinates must be numbers within ±{MAX_EXTENT} m"),
            ));
        }
        let (dx, dy) = (to.0 - from.0, to.1 - from.1);
        let u = match (dx == 0.0, dy == 0.0) {
            (true, false) => (0.0, dy.signum()),
            (false, true) => (dx.signum(), 0.0),
            (true, true) => {
                return Err(fail(
                    line,
                    &format!("{key}.to"),
                    "a corridor needs a length: `to` equals `from`".into(),
                ))
            }
            (false, false) => {
                return Err(fail(
                    line,
                    &format!("{key}.to"),
                    format!(
                        "corridors are axis-aligned: from {from:?} to {to:?} changes both x and y"
                    ),
                ))
            }
        };
        axes.push((c.name.clone(), Axis { from, to, u, h }));
    }
    let corridor = |line: Option<usize>, key: &str, name: &str| {
        axes.iter()
            .find(|(n, _)| n == name)
            .map(|(_, a)| *a)
            .ok_or_else(|| {
                let names: Vec<&str> = axes.iter().map(|(n, _)| n.as_str()).collect();
                fail(
                    line,
                    key,
                    format!(
                        "no corridor named `{name}` (the corridors: {})",
                        names.join(", ")
                    ),
                )
            })
    };
    let mut rects: Vec<Aabb> = axes.iter().map(|(_, a)| a.rect()).collect();
    for (i, a) in spec.alcove.iter().enumerate() {
        let (line, a) = (ln(a.span()), a.get_ref());
        let key = format!("alcove[{i}]");
        let ax = corridor(line, &format!("{key}.corridor"), &a.corridor)?;
        if !(finite(a.at) && a.length > 0.0 && finite(a.length) && a.depth > 0.0 && finite(a.depth))
        {
            return Err(fail(
                line,
                &key,
                "`at` must be a number, `length` and `depth` positive".into(),
            ));
        }
        if a.at < 0.0 || a.at + a.length > ax.length() {
            return Err(fail(
                line,
                &format!("{key}.at"),
                format!(
                    "the alcove ({} to {} m) must lie along its corridor (0 to {} m)",
                    a.at,
                    a.at + a.length,
                    ax.length()
                ),
            ));
        }
        // From the corridor's axis out through its side wall: the union never leaves a sliver.
        let out = h + a.depth;
        let lats: &[f64] = match a.side {
            Side::Left => &[out],
            Side::Right => &[-out],
            Side::Both => &[out, -out],
        };
        for lat in lats {
            rects.push(Aabb::spanning(
                ax.at(a.at, 0.0),
                ax.at(a.at + a.length, *lat),
            ));
        }
    }
    let mut walls = union_walls(&rects);
    let corridor_line = spec
        .corridor
        .first()
        .map(|c| ln(c.span()))
        .unwrap_or(head_line);
    let mut wall_locs: Vec<(String, Option<usize>)> =
        vec![("corridor".into(), corridor_line); walls.len()];
    for (i, w) in spec.wall.iter().enumerate() {
        let (line, w) = (ln(w.span()), w.get_ref());
        walls.push(Segment {
            a: (w.from[0], w.from[1]),
            b: (w.to[0], w.to[1]),
        });
        wall_locs.push((format!("wall[{i}]"), line));
    }
    // The start.
    let start_line = ln(spec.start.span());
    let st = spec.start.get_ref();
    let heading_offset = overrides.heading_offset.unwrap_or(st.heading_offset);
    for (k, v, hi) in [
        ("start.offset", st.offset, 10.0),
        ("start.heading_offset", heading_offset, std::f64::consts::PI),
    ] {
        if !(v.is_finite() && (0.0..=hi).contains(&v)) {
            return Err(fail(
                start_line,
                k,
                format!("must be a number in [0, {hi}], got {v}"),
            ));
        }
    }
    let start = match (&st.corridor, st.position) {
        (Some(name), None) => {
            let ax = corridor(start_line, "start.corridor", name)?;
            let d = overrides.start_distance.or(st.distance).ok_or_else(|| {
                fail(
                    start_line,
                    "start.distance",
                    "a start in a corridor needs its distance from the corridor's end wall".into(),
                )
            })?;
            if !(finite(d) && d >= 0.0 && d <= ax.length()) {
                return Err(fail(
                    start_line,
                    "start.distance",
                    format!(
                        "must lie along the corridor (0 to {} m), got {d}",
                        ax.length()
                    ),
                ));
            }
            Start {
                position: ax.at(d, 0.0),
                heading: st.heading.unwrap_or(ax.heading()),
                offset: st.offset,
                heading_offset,
            }
        }
        (None, Some(p)) => Start {
            position: (p[0], p[1]),
            heading: st.heading.unwrap_or(0.0),
            offset: st.offset,
            heading_offset,
        },
        _ => {
            return Err(fail(
                start_line,
                "start",
                "give either `corridor` and `distance`, or `position`".into(),
            ))
        }
    };
    // Goals.
    let mut goals = Vec::new();
    let mut goal_locs = Vec::new();
    for (i, g) in spec.goal.iter().enumerate() {
        let (line, g) = (ln(g.span()), g.get_ref());
        let key = format!("goal[{i}]");
        if goals.iter().any(|x: &Goal| x.name == g.name) {
            return Err(fail(
                line,
                &format!("{key}.name"),
                format!("a second goal named `{}`", g.name),
            ));
        }
        let zone = match (&g.corridor, g.zone) {
            (Some(name), None) => {
                let ax = corridor(line, &format!("{key}.corridor"), name)?;
                let depth = g.depth.ok_or_else(|| {
                    fail(
                        line,
                        &format!("{key}.depth"),
                        "a goal at a corridor's end needs its depth".into(),
                    )
                })?;
                if !(depth > 0.0 && depth <= ax.length()) {
                    return Err(fail(
                        line,
                        &format!("{key}.depth"),
                        format!("must be in (0, {}], got {depth}", ax.length()),
                    ));
                }
                let (wall, inward) = match g.end.unwrap_or(End::To) {
                    End::To => (ax.at(ax.length(), 0.0), (-ax.u.0, -ax.u.1)),
                    End::From => (ax.end_wall(), ax.u),
                };
                // The end wall's point minus the depth: the simulator's `arm + w/2 − depth`.
                let inner = (wall.0 + depth * inward.0, wall.1 + depth * inward.1);
                let n = (-ax.u.1 * h, ax.u.0 * h);
                Aabb::spanning((wall.0 - n.0, wall.1 - n.1), (inner.0 + n.0, inner.1 + n.1))
            }
            (None, Some(b)) => Aabb::spanning((b[0][0], b[0][1]), (b[1][0], b[1][1])),
            _ => {
                return Err(fail(
                    line,
                    &key,
                    "give either `corridor` (with `end` and `depth`), or `box`".into(),
                ))
            }
        };
        goals.push(Goal {
            name: g.name.clone(),
            zone,
        });
        goal_locs.push((key, line));
    }
    if goals.is_empty() {
        return Err(fail(
            None,
            "goal",
            "a world needs at least one [[goal]]".into(),
        ));
    }
    let goal_index = |line: Option<usize>, key: &str, name: &str| {
        goals.iter().position(|g| g.name == name).ok_or_else(|| {
            let names: Vec<&str> = goals.iter().map(|g| g.name.as_str()).collect();
            fail(
                line,
                key,
                format!("no goal named `{name}` (the goals: {})", names.join(", ")),
            )
        })
    };
    let schedule = match &spec.goals {
        None => Schedule::Cycle((0..goals.len()).collect()),
        Some(s) => {
            let line = ln(s.span());
            let s = s.get_ref();
            let order = match &s.order {
                None => (0..goals.len()).collect(),
                Some(names) if names.is_empty() => {
                    return Err(fail(line, "goals.order", "names at least one goal".into()))
                }
                Some(names) => names
                    .iter()
                    .map(|n| goal_index(line, "goals.order", n))
                    .collect::<Result<Vec<_>, _>>()?,
            };
            match s.schedule {
                ScheduleKind::Alternate => Schedule::Cycle(order),
                ScheduleKind::Random => Schedule::Random(order),
            }
        }
    };
    // Lamps.
    if spec.lamp.len() > MAX_LAMPS {
        return Err(fail(
            None,
            "lamp",
            format!(
                "at most {MAX_LAMPS} lamps (one bit each of the cue code), got {}",
                spec.lamp.len()
            ),
        ));
    }
    let mut lamps = Vec::new();
    for (i, l) in spec.lamp.iter().enumerate() {
        let (line, l) = (ln(l.span()), l.get_ref());
        let key = format!("lamp[{i}]");
        let ax = corridor(line, &format!("{key}.corridor"), &l.corridor)?;
        if !(finite(l.at) && (0.0..=ax.length()).contains(&l.at)) {
            return Err(fail(
                line,
                &format!("{key}.at"),
                format!(
                    "must lie along the corridor (0 to {} m), got {}",
                    ax.length(),
                    l.at
                ),
            ));
        }
        let until = l.seen_until.unwrap_or(ax.length());
        if !(until > 0.0 && finite(until)) {
            return Err(fail(
                line,
                &format!("{key}.seen_until"),
                format!("must be a positive distance, got {until}"),
            ));
        }
        let from = l.seen_from.unwrap_or(0.0);
        if !(finite(from) && from >= 0.0 && from < until) {
            return Err(fail(
                line,
                &format!("{key}.seen_from"),
                format!("must be a distance from 0 up to seen_until ({until} m), got {from}"),
            ));
        }
        let offset = l.offset.unwrap_or(width / 2.0);
        if !(offset >= 0.0 && finite(offset)) {
            return Err(fail(
                line,
                &format!("{key}.offset"),
                format!("must be a distance ≥ 0, got {offset}"),
            ));
        }
        let rule = match l.rule {
            RuleSpec::On => LampRule::On,
            RuleSpec::Off => LampRule::Off,
            RuleSpec::Alternate => LampRule::Alternate,
            RuleSpec::Random => LampRule::Random,
            RuleSpec::Goal => LampRule::Goal(
                l.on_for
                    .iter()
                    .map(|n| goal_index(line, &format!("{key}.on_for"), n))
                    .collect::<Result<Vec<_>, _>>()?,
            ),
        };
        if !matches!(l.rule, RuleSpec::Goal) && !l.on_for.is_empty() {
            return Err(fail(
                line,
                &format!("{key}.on_for"),
                "only a lamp with rule = \"goal\" has `on_for`".into(),
            ));
        }
        lamps.push(Lamp {
            name: l.name.clone(),
            position: ax.at(l.at, 0.0),
            axis: ax.u,
            offset,
            view: View {
                origin: ax.end_wall(),
                axis: ax.u,
                from,
                until,
                half_width: h,
            },
            rule,
            side: match l.side {
                Side::Left => 1.0,
                Side::Right => -1.0,
                Side::Both => {
                    return Err(fail(
                        line,
                        &format!("{key}.side"),
                        "a lamp hangs on one side: \"left\" or \"right\"".into(),
                    ))
                }
            },
        });
    }
    let world = World {
        name: head.name.clone(),
        description: head.description.clone(),
        origin: file.to_string(),
        width,
        corridors: axes
            .iter()
            .map(|(name, a)| Corridor {
                name: name.clone(),
                from: a.from,
                to: a.to,
            })
            .collect(),
        walls,
        start,
        goals,
        schedule,
        lamps,
        reward_correct: head.reward_correct,
        reward_wrong: head.reward_wrong,
        timeout_frames: head.timeout_frames,
    };
    let locations = Locations {
        walls: wall_locs,
        start: ("start".into(), start_line),
        goals: goal_locs,
    };
    validate::check(&world, radius, &locations)
        .map_err(|(key, line, message)| fail(line, &key, message))?;
    Ok(world)
}
