//! Scenarios as values: code that makes scenarios (the lab's maps and families, the bench's
//! swarms, a user's program) builds a [`RawScenario`] and validates it with
//! [`Scenario::from_raw`], with the same checks as a file but no text positions in the
//! errors. TOML is written ([`to_toml`]) only where a file is the output (`maps --out`, a
//! scenario handed to a separate `world-server` process).

use super::raw::{
    ObstacleKind, RawController, RawObstacle, RawRandom, RawRendezvous, RawRobots, RawScenario,
    RawWorld, default_circulation, default_dt, default_k_fw, default_k_gtg, default_lambda_ob,
};
use super::{Overrides, Scenario, ScenarioError, error::Locator, validate};
use crate::geometry::ObstacleSpec;
use shared_types::Point2;
use std::fmt::Write as _;
use std::path::Path;

impl Scenario {
    /// Validates a scenario built in code. `origin` names it in errors (a map's file name, a
    /// program's own label); errors carry the field but no line or column.
    pub fn from_raw(
        raw: RawScenario,
        origin: &Path,
        overrides: &Overrides,
    ) -> Result<Scenario, ScenarioError> {
        let loc = Locator {
            file: origin,
            text: "",
            doc: None,
        };
        validate::validate(raw, &loc, overrides)
    }
}

impl RawScenario {
    /// A scenario with the file format's defaults: `dt` 0.01, seed 0, the default gains, no
    /// robots, obstacles or faults. Set the robots (`robots.positions` or `robots.random`)
    /// before validating.
    pub fn new(name: impl Into<String>, world: RawWorld, robots: RawRobots, point: Point2) -> Self {
        Self {
            name: name.into(),
            description: None,
            world,
            robots,
            rendezvous: RawRendezvous {
                point: [point.x, point.y],
                reach_radius: None,
            },
            controller: RawController::new("modified-nsb"),
            obstacles: Vec::new(),
            faults: None,
        }
    }
}

impl RawWorld {
    /// `bounds` `[min, max]`, the default `dt`, seed 0.
    pub fn new(min: Point2, max: Point2, duration: f64) -> Self {
        Self {
            bounds: [[min.x, min.y], [max.x, max.y]],
            dt: default_dt(),
            duration,
            seed: 0,
        }
    }
}

impl RawRobots {
    /// Robots of `radius` keeping `safe_distance`, at `positions`.
    pub fn at(
        radius: f64,
        safe_distance: f64,
        sensing_range: f64,
        max_speed: f64,
        positions: &[Point2],
    ) -> Self {
        Self {
            radius,
            safe_distance,
            sensing_range,
            max_speed,
            positions: Some(positions.iter().map(|p| [p.x, p.y]).collect()),
            random: None,
        }
    }

    /// The same robots placed at random: `count` of them in `region` `[min, max]`.
    pub fn random(self, count: u64, min: Point2, max: Point2) -> Self {
        Self {
            positions: None,
            random: Some(RawRandom {
                count,
                seed: None,
                region: [[min.x, min.y], [max.x, max.y]],
            }),
            ..self
        }
    }
}

impl RawController {
    /// `kind` with the default gains and circulation.
    pub fn new(kind: &str) -> Self {
        Self {
            kind: kind.to_string(),
            k_gtg: default_k_gtg(),
            lambda_ob: default_lambda_ob(),
            k_fw: default_k_fw(),
            circulation: default_circulation(),
            gamma: None,
            barrier_distance: None,
        }
    }
}

impl From<&ObstacleSpec> for RawObstacle {
    fn from(o: &ObstacleSpec) -> Self {
        let none = RawObstacle {
            kind: ObstacleKind::Circle,
            center: None,
            radius: None,
            min: None,
            max: None,
            angle: None,
            points: None,
        };
        match o {
            ObstacleSpec::Circle { center, radius } => RawObstacle {
                center: Some([center.x, center.y]),
                radius: Some(*radius),
                ..none
            },
            ObstacleSpec::Rectangle { min, max, angle } => RawObstacle {
                kind: ObstacleKind::Rectangle,
                min: Some([min.x, min.y]),
                max: Some([max.x, max.y]),
                angle: Some(*angle),
                ..none
            },
            ObstacleSpec::Polygon { points } => RawObstacle {
                kind: ObstacleKind::Polygon,
                points: Some(points.iter().map(|p| [p.x, p.y]).collect()),
                ..none
            },
        }
    }
}

/// Why a scenario value cannot be written as a file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("scenario {0}: writing `[faults]` to TOML is not supported; pass faults as `run` flags")]
pub struct NotWritable(String);

/// The scenario as a format-v1 file. Floats are written in Rust's shortest exact form (`{:?}`),
/// so the file parses back to the same value to the bit; gains equal to the defaults and
/// unset options are left out. `[faults]` cannot be written yet.
pub fn to_toml(raw: &RawScenario) -> Result<String, NotWritable> {
    if raw.faults.is_some() {
        return Err(NotWritable(raw.name.clone()));
    }
    let mut s = String::new();
    let _ = writeln!(s, "name = {}", quoted(&raw.name));
    if let Some(d) = &raw.description {
        let _ = writeln!(s, "description = {}", quoted(d));
    }
    write_world(&mut s, &raw.world);
    write_robots(&mut s, &raw.robots);
    let p = raw.rendezvous.point;
    let _ = writeln!(s, "\n[rendezvous]\npoint = {}", pair(p));
    if let Some(r) = raw.rendezvous.reach_radius {
        let _ = writeln!(s, "reach_radius = {r:?}");
    }
    write_controller(&mut s, &raw.controller);
    for o in &raw.obstacles {
        write_obstacle(&mut s, o);
    }
    Ok(s)
}

fn write_world(s: &mut String, w: &RawWorld) {
    let [lo, hi] = w.bounds;
    let _ = writeln!(s, "\n[world]\nbounds = [{}, {}]", pair(lo), pair(hi));
    let _ = writeln!(
        s,
        "dt = {:?}\nduration = {:?}\nseed = {}",
        w.dt, w.duration, w.seed
    );
}

fn write_robots(s: &mut String, r: &RawRobots) {
    let _ = writeln!(
        s,
        "\n[robots]\nradius = {:?}\nsafe_distance = {:?}\nsensing_range = {:?}\nmax_speed = {:?}",
        r.radius, r.safe_distance, r.sensing_range, r.max_speed
    );
    if let Some(ps) = &r.positions {
        let pts: Vec<String> = ps.iter().map(|p| pair(*p)).collect();
        let _ = writeln!(s, "positions = [\n    {},\n]", pts.join(",\n    "));
    }
    if let Some(rand) = &r.random {
        let [lo, hi] = rand.region;
        let _ = writeln!(s, "\n[robots.random]\ncount = {}", rand.count);
        if let Some(seed) = rand.seed {
            let _ = writeln!(s, "seed = {seed}");
        }
        let _ = writeln!(s, "region = [{}, {}]", pair(lo), pair(hi));
    }
}

fn write_controller(s: &mut String, c: &RawController) {
    let _ = writeln!(s, "\n[controller]\nkind = {}", quoted(&c.kind));
    for (key, value, default) in [
        ("k_gtg", c.k_gtg, default_k_gtg()),
        ("lambda_ob", c.lambda_ob, default_lambda_ob()),
        ("k_fw", c.k_fw, default_k_fw()),
    ] {
        if value.to_bits() != default.to_bits() {
            let _ = writeln!(s, "{key} = {value:?}");
        }
    }
    let _ = writeln!(s, "circulation = {}", quoted(&c.circulation));
    if let Some(g) = c.gamma {
        let _ = writeln!(s, "gamma = {g:?}");
    }
    if let Some(d) = c.barrier_distance {
        let _ = writeln!(s, "barrier_distance = {d:?}");
    }
}

fn write_obstacle(s: &mut String, o: &RawObstacle) {
    let _ = writeln!(s, "\n[[obstacles]]\nkind = \"{}\"", o.kind.name());
    if let Some(c) = o.center {
        let _ = writeln!(s, "center = {}", pair(c));
    }
    if let Some(r) = o.radius {
        let _ = writeln!(s, "radius = {r:?}");
    }
    if let (Some(lo), Some(hi)) = (o.min, o.max) {
        let _ = writeln!(s, "min = {}\nmax = {}", pair(lo), pair(hi));
    }
    if let Some(a) = o.angle {
        let _ = writeln!(s, "angle = {a:?}");
    }
    if let Some(ps) = &o.points {
        let pts: Vec<String> = ps.iter().map(|p| pair(*p)).collect();
        let _ = writeln!(s, "points = [{}]", pts.join(", "));
    }
}

fn pair(p: [f64; 2]) -> String {
    format!("[{:?}, {:?}]", p[0], p[1])
}

/// A TOML basic string: quotes, backslashes and control characters escaped.
fn quoted(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 2);
    out.push('"');
    for c in text.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_robots() -> RawScenario {
        let world = RawWorld::new(Point2::new(0.0, 0.0), Point2::new(20.0, 20.0), 5.0);
        let robots = RawRobots::at(
            0.5,
            2.0,
            4.0,
            3.0,
            &[Point2::new(2.0, 2.0), Point2::new(2.0, 6.0)],
        );
        let mut raw = RawScenario::new("two", world, robots, Point2::new(15.0, 15.0));
        raw.description = Some("a \"quoted\" \\ line\u{1b}]0;title".into());
        raw.obstacles.push(RawObstacle::from(&ObstacleSpec::Circle {
            center: Point2::new(9.0, 9.0),
            radius: 1.5,
        }));
        raw
    }

    #[test]
    fn a_value_and_its_file_are_the_same_scenario() {
        let raw = two_robots();
        let from_value =
            Scenario::from_raw(raw.clone(), Path::new("two.toml"), &Overrides::default())
                .expect("valid");
        let text = to_toml(&raw).unwrap();
        let from_file = Scenario::parse(&text, Path::new("two.toml"), &Overrides::default())
            .unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(format!("{from_value:?}"), format!("{from_file:?}"));
        assert!(
            text.contains("\\u001B"),
            "control characters are escaped: {text}"
        );
    }

    #[test]
    fn a_bad_value_is_refused_with_its_field_and_no_position() {
        let mut raw = two_robots();
        raw.robots.max_speed = -1.0;
        let e =
            Scenario::from_raw(raw, Path::new("made in code"), &Overrides::default()).unwrap_err();
        assert_eq!(e.field, "robots.max_speed");
        assert_eq!((e.line, e.column), (None, None));
    }

    #[test]
    fn faults_are_refused_rather_than_dropped() {
        let mut raw = two_robots();
        raw.faults = Some(Default::default());
        assert!(to_toml(&raw).is_err());
    }
}
