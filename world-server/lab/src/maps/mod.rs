//! `world-server maps`: seeded random benchmark maps. Each map puts 1 to 3 obstacles (rotated
//! rectangles, U-shaped cups opening towards the robots, circles) between a group of 10
//! robots and the rendezvous point, well apart, and is written as a format-v1 scenario with
//! explicit robot positions, so any build replays it the same. Same seed, same files.

pub mod families;

use rendezvous_engine::geometry::{ObstacleMap, ObstacleSpec};
use rendezvous_engine::rng::SplitMix64;
use rendezvous_engine::scenario::raw::{RawController, RawObstacle, RawRobots, RawWorld};
use rendezvous_engine::scenario::{self, RawScenario};
use shared_types::Point2;
use std::path::{Path, PathBuf};

const ROBOTS: usize = 10;
const D: f64 = 2.0;
/// Obstacles keep this much free space between each other (several safe distances).
const GAP: f64 = 5.0 * D;

/// One generated map.
#[derive(Debug, Clone, PartialEq)]
pub struct Map {
    pub name: String,
    pub robots: Vec<Point2>,
    pub rendezvous: Point2,
    pub obstacles: Vec<ObstacleSpec>,
}

fn rot(p: Point2, a: f64) -> Point2 {
    let (s, c) = a.sin_cos();
    Point2::new(c * p.x - s * p.y, s * p.x + c * p.y)
}

/// A U-shaped cup with its opening towards `-dir` (towards the robots).
pub(super) fn cup(
    center: Point2,
    dir: f64,
    half_depth: f64,
    half_width: f64,
    wall: f64,
) -> ObstacleSpec {
    let (a, b, t) = (half_depth, half_width, wall);
    let local = [
        (a, -b),
        (a, b),
        (-a, b),
        (-a, b - t),
        (a - t, b - t),
        (a - t, -b + t),
        (-a, -b + t),
        (-a, -b),
    ];
    let points = local
        .iter()
        .map(|&(x, y)| {
            let p = rot(Point2::new(x, y), dir);
            Point2::new(round3(center.x + p.x), round3(center.y + p.y))
        })
        .collect();
    ObstacleSpec::Polygon { points }
}

pub(super) fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// Radius of a circle around the obstacle's centre that contains it.
pub(super) fn extent(o: &ObstacleSpec, center: Point2) -> f64 {
    match o {
        ObstacleSpec::Circle { radius, .. } => *radius,
        ObstacleSpec::Rectangle { min, max, .. } => ((max.x - min.x).hypot(max.y - min.y)) / 2.0,
        ObstacleSpec::Polygon { points } => points
            .iter()
            .map(|p| p.distance(center))
            .fold(0.0, f64::max),
    }
}

/// Draws map `index` of the set seeded by `seed`.
pub fn generate(seed: u64, index: u64) -> Map {
    let mut rng = SplitMix64::stream(seed, 0x6d61_7073_0000_0000 ^ index);
    loop {
        if let Some(m) = try_generate(&mut rng, index) {
            return m;
        }
    }
}

fn try_generate(rng: &mut SplitMix64, index: u64) -> Option<Map> {
    let centre = Point2::new(50.0, 50.0);
    let heading = rng.uniform(0.0, std::f64::consts::TAU);
    let along = Point2::new(heading.cos(), heading.sin());
    let start = Point2::new(centre.x - 33.0 * along.x, centre.y - 33.0 * along.y);
    let goal = Point2::new(
        round3(centre.x + 33.0 * along.x),
        round3(centre.y + 33.0 * along.y),
    );
    let reach = D * (1.0 + (ROBOTS as f64).sqrt());

    let count = 1 + (rng.next_u64() % 3) as usize;
    let mut obstacles: Vec<(ObstacleSpec, Point2)> = Vec::new();
    for k in 0..count {
        // Spread along the start-goal line, with a lateral offset.
        let frac = if count == 1 {
            rng.uniform(0.42, 0.58)
        } else {
            0.3 + 0.4 * k as f64 / (count - 1) as f64 + rng.uniform(-0.04, 0.04)
        };
        let lateral = rng.uniform(-7.0, 7.0);
        let c = Point2::new(
            round3(start.x + (goal.x - start.x) * frac - lateral * along.y),
            round3(start.y + (goal.y - start.y) * frac + lateral * along.x),
        );
        let o = random_obstacle(rng, c, heading);
        let e = extent(&o, c);
        if obstacles
            .iter()
            .any(|(p, pc)| pc.distance(c) < e + extent(p, *pc) + GAP)
        {
            return None;
        }
        if c.distance(goal) < e + reach + 4.0 || c.distance(start) < e + 14.0 {
            return None;
        }
        obstacles.push((o, c));
    }
    let specs: Vec<ObstacleSpec> = obstacles.into_iter().map(|(o, _)| o).collect();
    let map = ObstacleMap::new(&specs);

    let robots = place_robots(rng, start, &map)?;
    Some(Map {
        name: format!("map-{index:03}"),
        robots,
        rendezvous: goal,
        obstacles: specs,
    })
}

/// One obstacle centred at `c`: a rotated rectangle, a cup opening along `heading` or a
/// circle.
fn random_obstacle(rng: &mut SplitMix64, c: Point2, heading: f64) -> ObstacleSpec {
    match rng.next_u64() % 3 {
        0 => {
            let (hw, hh) = (rng.uniform(4.0, 8.0), rng.uniform(3.0, 7.0));
            ObstacleSpec::Rectangle {
                min: Point2::new(round3(c.x - hw), round3(c.y - hh)),
                max: Point2::new(round3(c.x + hw), round3(c.y + hh)),
                angle: round3(rng.uniform(0.0, std::f64::consts::PI)),
            }
        }
        1 => cup(
            c,
            heading,
            rng.uniform(5.0, 7.0),
            rng.uniform(7.0, 9.0),
            2.0,
        ),
        _ => ObstacleSpec::Circle {
            center: c,
            radius: round3(rng.uniform(3.0, 6.0)),
        },
    }
}

/// Robots: a loose group around the start, 2.5 safe distances apart (`None` when they do
/// not fit).
fn place_robots(rng: &mut SplitMix64, start: Point2, map: &ObstacleMap) -> Option<Vec<Point2>> {
    let mut robots: Vec<Point2> = Vec::new();
    let mut tries = 0;
    while robots.len() < ROBOTS {
        tries += 1;
        if tries > 10_000 {
            return None;
        }
        let (r, a) = (
            9.0 * rng.next_f64().sqrt(),
            rng.uniform(0.0, std::f64::consts::TAU),
        );
        let p = Point2::new(round3(start.x + r * a.cos()), round3(start.y + r * a.sin()));
        let inside = (2.0..=98.0).contains(&p.x) && (2.0..=98.0).contains(&p.y);
        if inside
            && map.signed_distance(p) > 3.0 * D
            && robots.iter().all(|q| q.distance(p) >= 2.5 * D)
        {
            robots.push(p);
        }
    }
    Some(robots)
}

/// The map as a scenario value: ten robots at the drawn positions, modified NSB with the
/// paper's circulation, 200 s at dt 0.01 in a 100 x 100 world.
pub fn to_raw(m: &Map, seed: u64) -> RawScenario {
    let mut world = RawWorld::new(Point2::new(0.0, 0.0), Point2::new(100.0, 100.0), 200.0);
    world.seed = seed;
    let robots = RawRobots::at(0.5, D, 4.0, 3.0, &m.robots);
    let mut raw = RawScenario::new(m.name.clone(), world, robots, m.rendezvous);
    raw.description = Some(format!(
        "Benchmark map {} of `world-server maps --seed {seed}`",
        m.name
    ));
    raw.controller = RawController::new("modified-nsb");
    raw.obstacles = m.obstacles.iter().map(RawObstacle::from).collect();
    raw
}

/// The map as a scenario file (what `maps --out` writes).
pub fn to_toml(m: &Map, seed: u64) -> String {
    scenario::to_toml(&to_raw(m, seed)).expect("a map has no faults")
}

/// Writes `count` maps into `dir`; returns their paths.
pub fn write_maps(count: u64, seed: u64, dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    (0..count)
        .map(|i| {
            let m = generate(seed, i);
            let path = dir.join(format!("{}.toml", m.name));
            std::fs::write(&path, to_toml(&m, seed))?;
            Ok(path)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rendezvous_engine::scenario::{Overrides, Scenario};

    #[test]
    fn maps_are_valid_scenarios_and_repeat() {
        for i in 0..30 {
            let m = generate(1, i);
            assert_eq!(m, generate(1, i));
            let text = to_toml(&m, 1);
            let s = Scenario::parse(&text, Path::new("map.toml"), &Overrides::default())
                .unwrap_or_else(|e| panic!("{e}\n{text}"));
            assert_eq!(s.positions.len(), ROBOTS);
            assert!((1..=3).contains(&s.obstacles.len()));
        }
        assert_ne!(generate(1, 0), generate(2, 0));
    }
}
