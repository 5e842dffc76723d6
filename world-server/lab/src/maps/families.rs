//! `world-server maps --family`: seeded map families that test what breaks nearest-point
//! methods. `open` is the original generator ([`crate::maps`], called, not copied, so its files
//! stay byte for byte the same); the others, all with safe distance d = 2:
//!
//! - `narrow`: a wall across the way with one gap of width 1.5 d to 3 d;
//! - `slalom`: a row of circles and rectangles across the way, gaps 1.5 d to 2.5 d;
//! - `clutter`: 8 to 12 obstacles of every kind (circles, rotated rectangles, U-shaped cups
//!   opening any way) between the robots and the goal, at least 1.5 d apart;
//! - `crowd`: 30 to 36 robots coming from two to four sides around one or two obstacles.
//!
//! Every map is a plain scenario file whose description names the family and its drawn
//! parameters. The same family, seed and index give the same map.

use crate::maps::{self, Map, extent, round3};
use rendezvous_engine::geometry::{ObstacleMap, ObstacleSpec};
use rendezvous_engine::rng::SplitMix64;
use rendezvous_engine::scenario::{self, RawScenario};
use shared_types::Point2;
use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

/// The safe distance every family's maps use (as `maps.rs`).
pub const D: f64 = 2.0;
/// Robots per map outside `crowd` (as `open`).
const GROUP: usize = 10;
/// Wall thickness of `narrow` and cup walls of `clutter`/`crowd`.
const WALL: f64 = 2.0;

/// A map family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum Family {
    Open,
    Narrow,
    Slalom,
    Clutter,
    Crowd,
    /// `crowd` with 64 robots, in a world scaled to hold them.
    #[value(name = "crowd-64")]
    Crowd64,
    /// `crowd` with 128 robots, in a world scaled to hold them.
    #[value(name = "crowd-128")]
    Crowd128,
}

impl Family {
    pub const ALL: [Family; 7] = [
        Family::Open,
        Family::Narrow,
        Family::Slalom,
        Family::Clutter,
        Family::Crowd,
        Family::Crowd64,
        Family::Crowd128,
    ];

    pub const fn name(self) -> &'static str {
        match self {
            Family::Open => "open",
            Family::Narrow => "narrow",
            Family::Slalom => "slalom",
            Family::Clutter => "clutter",
            Family::Crowd => "crowd",
            Family::Crowd64 => "crowd-64",
            Family::Crowd128 => "crowd-128",
        }
    }

    /// The robots of a fixed-size crowd family (`None`: the family draws its own count).
    pub const fn crowd_robots(self) -> Option<usize> {
        match self {
            Family::Crowd64 => Some(64),
            Family::Crowd128 => Some(128),
            _ => None,
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == s)
    }

    /// Simulated seconds per map: long enough for the slowest successful variant, short
    /// enough that 50 crowd maps run in under a minute on 2 cores.
    pub fn duration(self) -> f64 {
        match self {
            Family::Open => 200.0,
            Family::Narrow | Family::Slalom | Family::Clutter => 150.0,
            Family::Crowd => 100.0,
            Family::Crowd64 | Family::Crowd128 => crowd_duration(self.crowd_robots()),
        }
    }

    /// The SplitMix64 stream tag of the family (open keeps `maps.rs`'s own).
    const fn stream_tag(self) -> u64 {
        match self {
            Family::Open => 0x6d61_7073_0000_0000,
            Family::Narrow => 0x6e61_7272_0000_0000,
            Family::Slalom => 0x736c_616c_0000_0000,
            Family::Clutter => 0x636c_7574_0000_0000,
            // The fixed-size crowds draw as `maps --family crowd --robots N` does.
            Family::Crowd | Family::Crowd64 | Family::Crowd128 => 0x6372_6f77_0000_0000,
        }
    }
}

/// One map of a family: the map, what was drawn for it, and its run length.
#[derive(Debug, Clone, PartialEq)]
pub struct FamilyMap {
    pub family: Family,
    pub map: Map,
    /// One line, no quotes: the family and its drawn parameters.
    pub description: String,
    /// Simulated seconds (the family's, or a crowd's scaled by its size).
    pub duration: f64,
    /// Side of the square world (100 but for crowds larger than the default).
    pub world: f64,
}

/// The start-goal frame every family draws in: the way from `start` to `goal` through the
/// centre of the 100 x 100 world, in a random direction.
#[derive(Debug, Clone, Copy)]
struct Way {
    heading: f64,
    start: Point2,
    goal: Point2,
}

impl Way {
    const HALF_LENGTH: f64 = 33.0;

    fn draw(rng: &mut SplitMix64) -> Self {
        let heading = rng.uniform(0.0, TAU);
        Self {
            heading,
            start: Self::at_heading(heading, 0.0, 0.0),
            goal: round_pt(Self::at_heading(heading, 1.0, 0.0)),
        }
    }

    /// The point at fraction `frac` of the way and `lateral` to its left.
    fn at(&self, frac: f64, lateral: f64) -> Point2 {
        Self::at_heading(self.heading, frac, lateral)
    }

    fn at_heading(heading: f64, frac: f64, lateral: f64) -> Point2 {
        let (s, c) = heading.sin_cos();
        let along = (frac - 0.5) * 2.0 * Self::HALF_LENGTH;
        Point2::new(
            50.0 + along * c - lateral * s,
            50.0 + along * s + lateral * c,
        )
    }
}

fn round_pt(p: Point2) -> Point2 {
    Point2::new(round3(p.x), round3(p.y))
}

/// A rectangle centred at `c` with half sizes `(along, across)` in a frame turned by `angle`.
fn rectangle(c: Point2, half: (f64, f64), angle: f64) -> ObstacleSpec {
    let c = round_pt(c);
    ObstacleSpec::Rectangle {
        min: Point2::new(round3(c.x - half.0), round3(c.y - half.1)),
        max: Point2::new(round3(c.x + half.0), round3(c.y + half.1)),
        angle: round3(angle.rem_euclid(TAU)),
    }
}

/// A U-shaped cup centred at `c` whose opening faces direction `open_to` (`maps::cup`
/// opens towards `-dir`).
fn cup(c: Point2, open_to: f64, half_depth: f64, half_width: f64, wall: f64) -> ObstacleSpec {
    maps::cup(c, open_to + PI, half_depth, half_width, wall)
}

/// Adds `count` robots in a disc of `radius` around `centre`, `spacing` apart and more
/// than `clearance` from every obstacle. `false` if they do not fit.
fn place_group(
    rng: &mut SplitMix64,
    obstacles: &ObstacleMap,
    disc: (Point2, f64),
    count: usize,
    spacing: (f64, f64),
    robots: &mut Vec<Point2>,
) -> bool {
    place_group_in(rng, obstacles, disc, count, spacing, 100.0, robots)
}

/// [`place_group`] in a square world of side `world` (robots kept 2 from its edges).
fn place_group_in(
    rng: &mut SplitMix64,
    obstacles: &ObstacleMap,
    (centre, radius): (Point2, f64),
    count: usize,
    (spacing, clearance): (f64, f64),
    world: f64,
    robots: &mut Vec<Point2>,
) -> bool {
    let target = robots.len() + count;
    let mut tries = 0;
    while robots.len() < target {
        tries += 1;
        if tries > 20_000 {
            return false;
        }
        let (r, a) = (radius * rng.next_f64().sqrt(), rng.uniform(0.0, TAU));
        let p = round_pt(Point2::new(centre.x + r * a.cos(), centre.y + r * a.sin()));
        let edge = 2.0..=world - 2.0;
        let inside = edge.contains(&p.x) && edge.contains(&p.y);
        if inside
            && obstacles.signed_distance(p) > clearance
            && robots.iter().all(|q| q.distance(p) >= spacing)
        {
            robots.push(p);
        }
    }
    true
}

/// The reach radius a scenario without `reach_radius` gets (`scenario.md`).
fn reach(robots: usize) -> f64 {
    D * (1.0 + (robots as f64).sqrt())
}

/// Ten robots in a loose group around the way's start (as `open`).
fn start_group(rng: &mut SplitMix64, way: &Way, specs: &[ObstacleSpec]) -> Option<Vec<Point2>> {
    let mut robots = Vec::new();
    let map = ObstacleMap::new(specs);
    place_group(
        rng,
        &map,
        (way.start, 9.0),
        GROUP,
        (2.5 * D, 3.0 * D),
        &mut robots,
    )
    .then_some(robots)
}

/// `narrow`: a wall of thickness 2 across the way at its middle, 60 long, with one gap.
fn narrow(rng: &mut SplitMix64, name: String) -> Option<(Map, String)> {
    let way = Way::draw(rng);
    let width = round3(rng.uniform(1.5 * D, 3.0 * D));
    let offset = round3(rng.uniform(-6.0, 6.0));
    const HALF_SPAN: f64 = 30.0;
    let pieces = [
        (-HALF_SPAN, offset - width / 2.0),
        (offset + width / 2.0, HALF_SPAN),
    ];
    let specs: Vec<ObstacleSpec> = pieces
        .iter()
        .map(|&(lo, hi)| {
            let c = way.at(0.5, (lo + hi) / 2.0);
            rectangle(c, (WALL / 2.0, (hi - lo) / 2.0), way.heading)
        })
        .collect();
    let robots = start_group(rng, &way, &specs)?;
    let description = format!(
        "family narrow: a wall across the way with one gap; gap width {width} ({:.2} d), \
         gap centre {offset} left of the start-goal line, wall thickness {WALL}, {} robots",
        width / D,
        robots.len()
    );
    Some((map(name, robots, way.goal, specs), description))
}

fn map(name: String, robots: Vec<Point2>, rendezvous: Point2, obstacles: Vec<ObstacleSpec>) -> Map {
    Map {
        name,
        robots,
        rendezvous,
        obstacles,
    }
}

/// `slalom`: circles and rectangles (faces square to the row) in a row across the way's
/// middle, consecutive ones 1.5 d to 2.5 d apart, so each drawn gap is the true distance.
fn slalom(rng: &mut SplitMix64, name: String) -> Option<(Map, String)> {
    let way = Way::draw(rng);
    const HALF_ROW: f64 = 24.0;
    let mut cursor = -HALF_ROW - rng.uniform(0.0, 3.0);
    let mut specs = Vec::new();
    let mut gaps = Vec::new();
    loop {
        let circle = rng.next_u64().is_multiple_of(2);
        let across = if circle {
            rng.uniform(1.5, 3.0)
        } else {
            rng.uniform(1.0, 2.5)
        };
        let centre = round3(cursor + across);
        let c = way.at(0.5, centre);
        specs.push(if circle {
            let r = round3(across);
            ObstacleSpec::Circle {
                center: round_pt(c),
                radius: r,
            }
        } else {
            let along = rng.uniform(1.0, 3.0);
            rectangle(c, (along, across), way.heading)
        });
        cursor = centre + round3(across);
        if cursor > HALF_ROW {
            break;
        }
        let gap = round3(rng.uniform(1.5 * D, 2.5 * D));
        gaps.push(gap);
        cursor += gap;
    }
    let robots = start_group(rng, &way, &specs)?;
    let list: Vec<String> = gaps.iter().map(|g| format!("{g}")).collect();
    let description = format!(
        "family slalom: a row of {} circles and rectangles across the way; gaps {} (from {:.2} d \
         to {:.2} d), {} robots",
        specs.len(),
        list.join(" "),
        gaps.iter().copied().fold(f64::INFINITY, f64::min) / D,
        gaps.iter().copied().fold(0.0, f64::max) / D,
        robots.len()
    );
    Some((map(name, robots, way.goal, specs), description))
}

/// One random obstacle of any kind with its bounding radius kept to about `scale`.
fn any_obstacle(rng: &mut SplitMix64, c: Point2, scale: f64) -> ObstacleSpec {
    match rng.next_u64() % 3 {
        0 => ObstacleSpec::Circle {
            center: round_pt(c),
            radius: round3(rng.uniform(0.5, 1.0) * scale),
        },
        1 => {
            let (a, b) = (rng.uniform(0.3, 0.7) * scale, rng.uniform(0.3, 0.7) * scale);
            rectangle(c, (a, b), rng.uniform(0.0, PI))
        }
        _ => {
            let (depth, width) = (
                rng.uniform(0.45, 0.6) * scale,
                rng.uniform(0.55, 0.75) * scale,
            );
            cup(c, rng.uniform(0.0, TAU), depth, width, WALL / 2.0)
        }
    }
}

/// Places `count` obstacles with centres drawn by `centre`, bounding circles `gap` apart and
/// clear of the start group and the goal's reach disc. `None` if they do not fit.
fn scatter(
    rng: &mut SplitMix64,
    count: usize,
    gap: f64,
    keep_clear: &[(Point2, f64)],
    mut draw: impl FnMut(&mut SplitMix64) -> (Point2, ObstacleSpec),
) -> Option<Vec<ObstacleSpec>> {
    let mut placed: Vec<(ObstacleSpec, Point2)> = Vec::new();
    let mut tries = 0;
    while placed.len() < count {
        tries += 1;
        if tries > 2_000 {
            return None;
        }
        let (c, o) = draw(rng);
        let e = extent(&o, c);
        let apart = placed
            .iter()
            .all(|(p, pc)| pc.distance(c) >= e + extent(p, *pc) + gap);
        let clear = keep_clear.iter().all(|&(q, r)| q.distance(c) >= e + r);
        if apart && clear {
            placed.push((o, c));
        }
    }
    Some(placed.into_iter().map(|(o, _)| o).collect())
}

/// `clutter`: 8 to 12 obstacles of every kind between the robots and the goal, bounding
/// circles at least 1.5 d apart (so the obstacles are too).
fn clutter(rng: &mut SplitMix64, name: String) -> Option<(Map, String)> {
    let way = Way::draw(rng);
    let count = 8 + (rng.next_u64() % 5) as usize;
    let clear = [(way.start, 14.0), (way.goal, reach(GROUP) + 3.0)];
    let specs = scatter(rng, count, 1.5 * D, &clear, |rng| {
        let c = round_pt(way.at(rng.uniform(0.22, 0.8), rng.uniform(-16.0, 16.0)));
        let scale = rng.uniform(2.0, 3.5);
        (c, any_obstacle(rng, c, scale))
    })?;
    let robots = start_group(rng, &way, &specs)?;
    let kinds = |k: &str| specs.iter().filter(|o| o.kind() == k).count();
    let description = format!(
        "family clutter: {count} obstacles between the robots and the goal ({} circles, {} \
         rectangles, {} cups), at least {} ({} d) apart, {} robots",
        kinds("circle"),
        kinds("rectangle"),
        kinds("polygon"),
        1.5 * D,
        1.5,
        robots.len()
    );
    Some((map(name, robots, way.goal, specs), description))
}

/// How much a crowd of `robots` scales the crowd map: `sqrt(robots / 33)` (33 robots, the
/// middle of 30-36, at scale 1), never below 1, to 0.01.
pub fn crowd_scale(robots: Option<usize>) -> f64 {
    robots.map_or(1.0, |n| {
        ((n as f64 / 33.0).sqrt().max(1.0) * 100.0).round() / 100.0
    })
}

/// A crowd's simulated seconds: `crowd`'s 100 s times the scale, because the groups start
/// `37 k` from the goal and must cover `k` times the default way in.
pub fn crowd_duration(robots: Option<usize>) -> f64 {
    (100.0 * crowd_scale(robots)).round()
}

/// `crowd`: 30 to 36 robots in two to four groups on different sides of a goal at the
/// centre, with one or two obstacles on the groups' ways in.
///
/// With `robots = Some(n)` the crowd has `n` robots and the whole map (world, ring of
/// groups, obstacles' ring) is scaled by [`crowd_scale`], so the groups keep the density of
/// the 30-36 robot crowds and travel that much farther.
fn crowd(
    rng: &mut SplitMix64,
    (family, name): (Family, String),
    robots: Option<usize>,
) -> Option<(Map, String)> {
    let k = crowd_scale(robots);
    let half = 50.0 * k;
    let goal = Point2::new(half, half);
    let drawn = 30 + (rng.next_u64() % 7) as usize;
    let robots_n = robots.unwrap_or(drawn);
    let sides = 2 + (rng.next_u64() % 3) as usize;
    let base = rng.uniform(0.0, TAU);
    let dirs: Vec<f64> = (0..sides)
        .map(|j| base + TAU * j as f64 / sides as f64 + rng.uniform(-0.3, 0.3))
        .collect();
    let obstacles_n = 1 + (rng.next_u64() % 2) as usize;
    let clear = [(goal, reach(robots_n) + 1.0)];
    let specs = scatter(rng, obstacles_n, 3.0 * D, &clear, |rng| {
        let dir = dirs[(rng.next_u64() % sides as u64) as usize];
        let r = rng.uniform(20.0, 24.0) * k;
        let lateral = rng.uniform(-4.0, 4.0);
        let c = round_pt(Point2::new(
            goal.x + r * dir.cos() - lateral * dir.sin(),
            goal.y + r * dir.sin() + lateral * dir.cos(),
        ));
        let scale = rng.uniform(5.0, 7.0);
        (c, any_obstacle(rng, c, scale))
    })?;
    let obstacle_map = ObstacleMap::new(&specs);
    let mut robots = Vec::new();
    for (j, &dir) in dirs.iter().enumerate() {
        let n = robots_n / sides + usize::from(j < robots_n % sides);
        let ring = 37.0 * k;
        let c = Point2::new(goal.x + ring * dir.cos(), goal.y + ring * dir.sin());
        let disc = (c, 2.6 * (n as f64).sqrt());
        let world = 2.0 * half;
        if !place_group_in(
            rng,
            &obstacle_map,
            disc,
            n,
            (1.5 * D, 2.0 * D),
            world,
            &mut robots,
        ) {
            return None;
        }
    }
    let mut description = format!(
        "family {}: {robots_n} robots from {sides} sides around {obstacles_n} obstacle(s) \
         ({}), goal at the centre",
        family.name(),
        specs.iter().map(kind_word).collect::<Vec<_>>().join(", ")
    );
    if k != 1.0 {
        description += &format!(
            ", map scaled by {k} (world {} x {})",
            2.0 * half,
            2.0 * half
        );
    }
    Some((map(name, robots, goal, specs), description))
}

/// Draws map `index` of `family` for `seed`.
pub fn generate(family: Family, seed: u64, index: u64) -> FamilyMap {
    generate_with(family, seed, index, None)
}

/// [`generate`], with `robots` replacing a crowd family's robot count (`maps --robots`;
/// ignored by the other families, which the command line refuses).
pub fn generate_with(family: Family, seed: u64, index: u64, robots: Option<usize>) -> FamilyMap {
    if family == Family::Open {
        let map = maps::generate(seed, index);
        let description = format!(
            "Benchmark map {} of `world-server maps --seed {seed}`",
            map.name
        );
        return FamilyMap {
            family,
            map,
            description,
            duration: family.duration(),
            world: 100.0,
        };
    }
    let is_crowd = matches!(family, Family::Crowd | Family::Crowd64 | Family::Crowd128);
    let robots = robots.filter(|_| is_crowd).or(family.crowd_robots());
    let (duration, world) = match robots {
        Some(_) => (crowd_duration(robots), 100.0 * crowd_scale(robots)),
        None => (family.duration(), 100.0),
    };
    let mut rng = SplitMix64::stream(seed, family.stream_tag() ^ index);
    let name = format!("{}-{index:03}", family.name());
    loop {
        let drawn = match family {
            Family::Narrow => narrow(&mut rng, name.clone()),
            Family::Slalom => slalom(&mut rng, name.clone()),
            Family::Clutter => clutter(&mut rng, name.clone()),
            Family::Crowd | Family::Crowd64 | Family::Crowd128 => {
                crowd(&mut rng, (family, name.clone()), robots)
            }
            Family::Open => unreachable!("handled above"),
        };
        if let Some((map, description)) = drawn {
            return FamilyMap {
                family,
                map,
                description,
                duration,
                world,
            };
        }
    }
}

/// The map as a scenario value: [`maps::to_raw`] with the family's description and duration
/// (`open` exactly as `maps::to_raw` makes it).
pub fn to_raw(m: &FamilyMap, seed: u64) -> RawScenario {
    let mut raw = maps::to_raw(&m.map, seed);
    if m.family != Family::Open {
        raw.description = Some(m.description.clone());
        raw.world.duration = m.duration;
        if m.world != 100.0 {
            raw.world.bounds = [[0.0, 0.0], [m.world, m.world]];
        }
    }
    raw
}

/// The map as a scenario file (what `maps --family --out` writes).
pub fn to_toml(m: &FamilyMap, seed: u64) -> String {
    scenario::to_toml(&to_raw(m, seed)).expect("a map has no faults")
}

/// Writes `count` maps of `family` into `dir`; returns their paths. `open` goes through
/// `maps::write_maps`, so its files are the original generator's.
pub fn write_maps(
    family: Family,
    count: u64,
    seed: u64,
    robots: Option<usize>,
    dir: &Path,
) -> std::io::Result<Vec<PathBuf>> {
    if family == Family::Open {
        return maps::write_maps(count, seed, dir);
    }
    std::fs::create_dir_all(dir)?;
    (0..count)
        .map(|i| {
            let m = generate_with(family, seed, i, robots);
            let path = dir.join(format!("{}.toml", m.map.name));
            std::fs::write(&path, to_toml(&m, seed))?;
            Ok(path)
        })
        .collect()
}

/// What an obstacle is called in descriptions (the generated polygons are all cups).
fn kind_word(o: &ObstacleSpec) -> &'static str {
    match o {
        ObstacleSpec::Polygon { .. } => "cup",
        other => other.kind(),
    }
}
