//! Checks that turn a [`RawScenario`] into a runnable [`Scenario`].

use super::FaultSpec;
use super::error::Locator;
use super::fault_fields::RawFaultFields;
use super::raw::{
    ObstacleKind, RawController, RawFaults, RawObstacle, RawRobots, RawScenario, RawScheduledFault,
    RawWorld,
};
use super::spacing::Spacing;
use super::{
    FaultSchedule, MAX_ROBOTS, Overrides, RobotSpec, Scenario, ScenarioError, ScheduledDrop,
    placement,
};
use crate::geometry::packing_reach_radius;
use crate::geometry::{ObstacleMap, ObstacleSpec};
use shared_types::{Circulation, ControllerKind, ControllerParams, DEFAULT_GAMMA, Point2};

type R<T> = Result<T, ScenarioError>;

/// The longest sensing or command delay a fault may ask for.
const MAX_DELAY_TICKS: u32 = 100_000;
/// Jitter bound: a jittered delay is clamped at mean + 10 jitter, kept in memory per robot.
const MAX_JITTER_TICKS: f64 = 1_000.0;

/// The largest coordinate (m) of any point: bounds, positions, the rendezvous, obstacles.
/// Ranges keep the physics finite: squared distances and speeds times times stay far from
/// `f64::MAX` (1e308 was accepted once, and robots then never moved).
pub const MAX_COORDINATE: f64 = 1e6;
/// The largest length (m), speed (m/s), gain or noise.
pub const MAX_MAGNITUDE: f64 = 1e6;
/// The longest tick (s).
pub const MAX_DT: f64 = 1e3;
/// The longest run (simulated s).
pub const MAX_DURATION: f64 = 1e9;
/// The longest extra wall-clock delay of a realtime fault (ms).
pub const MAX_EXTRA_DELAY_MS: f64 = 60_000.0;

struct Checker<'a, 'b> {
    loc: &'a Locator<'b>,
    /// Fields replaced from the command line, with the flag that set them.
    overridden: Vec<(&'static str, &'static str)>,
}

impl Checker<'_, '_> {
    fn err(&self, field: &str, message: impl Into<String>) -> ScenarioError {
        if let Some((_, flag)) = self.overridden.iter().find(|(f, _)| *f == field) {
            return ScenarioError {
                file: self.loc.file.to_path_buf(),
                line: None,
                column: None,
                field: (*flag).to_string(),
                message: message.into(),
            };
        }
        self.loc.at_field(field, message)
    }

    fn finite(&self, field: &str, v: f64) -> R<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be a finite number, got {v}")))
        }
    }

    fn positive(&self, field: &str, v: f64) -> R<f64> {
        self.finite(field, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be greater than 0, got {v}")))
        }
    }

    /// A positive value of at most `max`.
    fn positive_at_most(&self, field: &str, v: f64, max: f64) -> R<f64> {
        self.positive(field, v)?;
        if v <= max {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be at most {max:e}, got {v:e}")))
        }
    }

    /// A positive length, speed or gain: at most [`MAX_MAGNITUDE`].
    fn magnitude(&self, field: &str, v: f64) -> R<f64> {
        self.positive_at_most(field, v, MAX_MAGNITUDE)
    }

    fn coordinate(&self, field: &str, v: f64) -> R<f64> {
        self.finite(field, v)?;
        if v.abs() <= MAX_COORDINATE {
            Ok(v)
        } else {
            Err(self.err(
                field,
                format!("must lie within ±{MAX_COORDINATE:e} m, got {v:e}"),
            ))
        }
    }

    fn point(&self, field: &str, p: [f64; 2]) -> R<Point2> {
        self.coordinate(&format!("{field}[0]"), p[0])?;
        self.coordinate(&format!("{field}[1]"), p[1])?;
        Ok(p.into())
    }

    fn corners(&self, field: &str, b: [[f64; 2]; 2]) -> R<[Point2; 2]> {
        let lo = self.point(&format!("{field}[0]"), b[0])?;
        let hi = self.point(&format!("{field}[1]"), b[1])?;
        if lo.x < hi.x && lo.y < hi.y {
            Ok([lo, hi])
        } else {
            Err(self.err(
                field,
                format!(
                    "min corner [{}, {}] must be below max corner [{}, {}] on both axes",
                    lo.x, lo.y, hi.x, hi.y
                ),
            ))
        }
    }
}

fn in_bounds(b: &[Point2; 2], p: Point2) -> bool {
    p.x >= b[0].x && p.x <= b[1].x && p.y >= b[0].y && p.y <= b[1].y
}

pub(super) fn validate(mut raw: RawScenario, loc: &Locator<'_>, ov: &Overrides) -> R<Scenario> {
    let overridden = apply_overrides(&mut raw, ov);
    let c = Checker { loc, overridden };
    check_name(&c, &raw.name)?;
    let (bounds, dt, duration) = world(&c, &raw.world)?;
    let robot = robot_spec(&c, &raw.robots)?;
    // Obstacles (needed before placement).
    let obstacles = raw
        .obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| obstacle(&c, i, o))
        .collect::<R<Vec<_>>>()?;
    let map = ObstacleMap::new(&obstacles);
    let rendezvous = rendezvous(&c, raw.rendezvous.point, &bounds, &map, &obstacles)?;
    let positions = positions(&c, &raw, &robot, &bounds, &map)?;
    check_positions(
        &c,
        &raw.robots,
        &positions,
        &robot,
        (&bounds, &map, &obstacles),
    )?;
    let reach_radius = match raw.rendezvous.reach_radius {
        Some(v) => c.magnitude("rendezvous.reach_radius", v)?,
        None => packing_reach_radius(positions.len(), robot.safe_distance),
    };

    let controller = controller(&c, &raw.controller, &robot, dt)?;
    let (fault_defaults, faults) = faults(
        &c,
        raw.faults.as_ref(),
        ov,
        positions.len(),
        FaultLimits {
            safe_distance: robot.safe_distance,
            sensing_range: robot.sensing_range,
            dt,
        },
    )?;
    let fault_schedule = schedule(&c, raw.faults.as_ref(), dt)?;
    Ok(Scenario {
        faults,
        fault_defaults,
        fault_schedule,
        name: raw.name,
        description: raw.description,
        source: loc.file.to_path_buf(),
        bounds,
        dt,
        duration,
        seed: raw.world.seed,
        robot,
        positions,
        rendezvous,
        reach_radius,
        controller,
        obstacles,
    })
}

/// Puts the command-line values into `raw`; the fields replaced, with their flags.
fn apply_overrides(raw: &mut RawScenario, ov: &Overrides) -> Vec<(&'static str, &'static str)> {
    let mut overridden = Vec::new();
    if let Some(k) = ov.controller {
        raw.controller.kind = k.name().to_string();
        overridden.push(("controller.kind", "--controller"));
    }
    if let Some(c) = ov.circulation {
        raw.controller.circulation = c.name().to_string();
        overridden.push(("controller.circulation", "--circulation"));
    }
    if let Some(g) = ov.gamma {
        raw.controller.gamma = Some(g);
        overridden.push(("controller.gamma", "--gamma"));
    }
    if let Some(b) = ov.barrier_distance {
        raw.controller.barrier_distance = Some(b);
        overridden.push(("controller.barrier_distance", "--barrier-distance"));
    }
    if let Some(d) = ov.duration {
        raw.world.duration = d;
        overridden.push(("world.duration", "--duration"));
    }
    if let Some(s) = ov.seed {
        raw.world.seed = s;
    }
    if let Some(r) = ov.sensing_range {
        raw.robots.sensing_range = r;
        overridden.push(("robots.sensing_range", "--sensing-range"));
    }
    overridden
}

/// The name is used in file names and topic names.
fn check_name(c: &Checker<'_, '_>, name: &str) -> R<()> {
    if name.is_empty()
        || !name
            .chars()
            .all(|ch| ch.is_ascii_alphanumeric() || "-_.".contains(ch))
    {
        Err(c.err(
            "name",
            format!(
                "must be non-empty and use only letters, digits, '-', '_' and '.', got {:?}",
                name
            ),
        ))
    } else {
        Ok(())
    }
}

/// Bounds, dt and duration.
fn world(c: &Checker<'_, '_>, w: &RawWorld) -> R<([Point2; 2], f64, f64)> {
    let bounds = c.corners("world.bounds", w.bounds)?;
    let dt = c.positive_at_most("world.dt", w.dt, MAX_DT)?;
    let duration = c.positive_at_most("world.duration", w.duration, MAX_DURATION)?;
    if duration / dt > 1e9 {
        return Err(c.err(
            "world.duration",
            format!("{duration} s at dt = {dt} is more than 10^9 ticks"),
        ));
    }

    Ok((bounds, dt, duration))
}

fn robot_spec(c: &Checker<'_, '_>, r: &RawRobots) -> R<RobotSpec> {
    let robot = RobotSpec {
        radius: c.magnitude("robots.radius", r.radius)?,
        safe_distance: c.magnitude("robots.safe_distance", r.safe_distance)?,
        sensing_range: c.magnitude("robots.sensing_range", r.sensing_range)?,
        max_speed: c.magnitude("robots.max_speed", r.max_speed)?,
    };
    if robot.sensing_range < robot.safe_distance {
        return Err(c.err(
            "robots.sensing_range",
            format!(
                "must be at least safe_distance ({}), got {}",
                robot.safe_distance, robot.sensing_range
            ),
        ));
    }

    Ok(robot)
}

fn rendezvous(
    c: &Checker<'_, '_>,
    point: [f64; 2],
    bounds: &[Point2; 2],
    map: &ObstacleMap,
    obstacles: &[ObstacleSpec],
) -> R<Point2> {
    let rendezvous = c.point("rendezvous.point", point)?;
    if !in_bounds(bounds, rendezvous) {
        return Err(c.err(
            "rendezvous.point",
            format!(
                "[{}, {}] lies outside the world bounds",
                rendezvous.x, rendezvous.y
            ),
        ));
    }
    if let Some(n) = map.nearest_within(rendezvous, 0.0) {
        return Err(c.err(
            "rendezvous.point",
            format!(
                "[{}, {}] lies inside obstacle {} ({})",
                rendezvous.x,
                rendezvous.y,
                n.obstacle,
                obstacles[n.obstacle].kind()
            ),
        ));
    }

    Ok(rendezvous)
}

/// The robots' start positions: as listed, or placed at random.
fn positions(
    c: &Checker<'_, '_>,
    raw: &RawScenario,
    robot: &RobotSpec,
    bounds: &[Point2; 2],
    map: &ObstacleMap,
) -> R<Vec<Point2>> {
    let r = &raw.robots;
    Ok(match (&r.positions, &r.random) {
        (Some(_), Some(_)) => {
            return Err(c.err(
                "robots.random",
                "give either `positions` or `[robots.random]`, not both",
            ));
        }
        (None, None) => {
            return Err(c.err(
                "robots",
                "missing robots: give `positions` or a `[robots.random]` table",
            ));
        }
        (Some(ps), None) => {
            if ps.is_empty() {
                return Err(c.err("robots.positions", "needs at least one robot"));
            }
            if ps.len() > MAX_ROBOTS {
                return Err(c.err(
                    "robots.positions",
                    format!(
                        "{} robots is more than a run allows ({MAX_ROBOTS})",
                        ps.len()
                    ),
                ));
            }
            ps.iter()
                .enumerate()
                .map(|(i, p)| c.point(&format!("robots.positions[{i}]"), *p))
                .collect::<R<Vec<_>>>()?
        }
        (None, Some(rnd)) => {
            if rnd.count == 0 {
                return Err(c.err("robots.random.count", "needs at least one robot"));
            }
            if rnd.count > MAX_ROBOTS as u64 {
                return Err(c.err(
                    "robots.random.count",
                    format!(
                        "{} robots is more than a run allows ({MAX_ROBOTS})",
                        rnd.count
                    ),
                ));
            }
            let region = c.corners("robots.random.region", rnd.region)?;
            if !in_bounds(bounds, region[0]) || !in_bounds(bounds, region[1]) {
                return Err(c.err("robots.random.region", "must lie inside the world bounds"));
            }
            let seed = rnd.seed.unwrap_or(raw.world.seed);
            let clearance = robot.safe_distance.max(2.0 * robot.radius);
            placement::place_random(rnd.count as usize, seed, region, clearance, map).map_err(|k| {
                c.err(
                    "robots.random",
                    format!(
                        "could not place robot {k} of {} after {} tries: the region is too crowded for safe_distance {}",
                        rnd.count,
                        placement::MAX_TRIES_PER_ROBOT,
                        robot.safe_distance
                    ),
                )
            })?
        }
    })
}

/// Every robot inside the bounds, clear of the obstacles and of each other.
fn check_positions(
    c: &Checker<'_, '_>,
    r: &RawRobots,
    positions: &[Point2],
    robot: &RobotSpec,
    (bounds, map, obstacles): (&[Point2; 2], &ObstacleMap, &[ObstacleSpec]),
) -> R<()> {
    let field_of = |i: usize| {
        if r.positions.is_some() {
            format!("robots.positions[{i}]")
        } else {
            "robots.random".to_string()
        }
    };
    for (i, p) in positions.iter().enumerate() {
        if !in_bounds(bounds, *p) {
            return Err(c.err(
                &field_of(i),
                format!(
                    "robot {i} at [{}, {}] lies outside the world bounds",
                    p.x, p.y
                ),
            ));
        }
        if let Some(n) = map.nearest_within(*p, robot.radius)
            && n.distance < robot.radius
        {
            return Err(c.err(
                &field_of(i),
                format!(
                    "robot {i} at [{}, {}] is inside obstacle {} ({}) or touches it",
                    p.x,
                    p.y,
                    n.obstacle,
                    obstacles[n.obstacle].kind()
                ),
            ));
        }
    }
    if let Some((i, j)) = first_overlap(positions, 2.0 * robot.radius) {
        return Err(c.err(
            &field_of(j),
            format!(
                "robots {i} and {j} overlap at the start (centres {:.3} apart, bodies need {})",
                positions[i].distance(positions[j]),
                2.0 * robot.radius
            ),
        ));
    }

    Ok(())
}

fn controller(
    c: &Checker<'_, '_>,
    raw: &RawController,
    robot: &RobotSpec,
    dt: f64,
) -> R<ControllerParams> {
    let kind = ControllerKind::from_name(&raw.kind).ok_or_else(|| {
        c.err(
            "controller.kind",
            format!(
                "unknown controller {:?}; expected one of {}",
                raw.kind,
                names(ControllerKind::ALL.iter().map(|k| k.name()))
            ),
        )
    })?;
    let circulation = Circulation::from_name(&raw.circulation).ok_or_else(|| {
        c.err(
            "controller.circulation",
            format!(
                "unknown circulation rule {:?}; expected one of {}",
                raw.circulation,
                names(Circulation::ALL.iter().map(|k| k.name()))
            ),
        )
    })?;
    Ok(ControllerParams {
        kind,
        circulation,
        k_gtg: c.magnitude("controller.k_gtg", raw.k_gtg)?,
        lambda_ob: c.magnitude("controller.lambda_ob", raw.lambda_ob)?,
        k_fw: c.magnitude("controller.k_fw", raw.k_fw)?,
        safe_distance: robot.safe_distance,
        max_speed: robot.max_speed,
        gamma: gamma(c, raw.gamma, dt)?,
        barrier_distance: barrier_distance(c, raw.barrier_distance, robot)?,
    })
}

/// `gamma > 0`, and `gamma dt <= 1`: past that the discrete-time step can overshoot the
/// barrier (`h` after a step is at least `(1 - gamma dt) h`, docs/controllers.md).
fn gamma(c: &Checker<'_, '_>, v: Option<f64>, dt: f64) -> R<f64> {
    let g = c.positive("controller.gamma", v.unwrap_or(DEFAULT_GAMMA))?;
    if g * dt > 1.0 {
        return Err(c.err(
            "controller.gamma",
            format!(
                "gamma * dt must be at most 1 for the barrier to hold between ticks; got {g} * {dt} = {}",
                g * dt
            ),
        ));
    }
    Ok(g)
}

/// `0 < D < sensing_range`: a robot must sense what its barrier keeps it away from.
fn barrier_distance(c: &Checker<'_, '_>, v: Option<f64>, robot: &RobotSpec) -> R<f64> {
    let d = c.positive(
        "controller.barrier_distance",
        v.unwrap_or(robot.safe_distance),
    )?;
    if d >= robot.sensing_range {
        return Err(c.err(
            "controller.barrier_distance",
            format!(
                "must be less than robots.sensing_range ({}), got {d}",
                robot.sensing_range
            ),
        ));
    }
    Ok(d)
}

fn fault_fields(
    c: &Checker<'_, '_>,
    at: &str,
    f: &RawFaultFields,
    base: FaultSpec,
    FaultLimits {
        safe_distance: d,
        sensing_range: range,
        dt,
    }: FaultLimits,
) -> R<FaultSpec> {
    let mut s = base;
    let field = |name: &str| format!("{at}.{name}");
    let ticks = |name: &str, v: Option<u32>, to: &mut u32| match v {
        Some(v) if v > MAX_DELAY_TICKS => Err(c.err(
            &field(name),
            format!("must be at most {MAX_DELAY_TICKS}, got {v}"),
        )),
        Some(v) => {
            *to = v;
            Ok(())
        }
        None => Ok(()),
    };
    ticks(
        "sensing_delay_ticks",
        f.sensing_delay_ticks,
        &mut s.sensing_delay_ticks,
    )?;
    ticks(
        "command_delay_ticks",
        f.command_delay_ticks,
        &mut s.command_delay_ticks,
    )?;
    let non_negative = |name: &str, v: Option<f64>, to: &mut f64, max: f64| match v {
        Some(v) if !(v.is_finite() && v >= 0.0) => Err(c.err(
            &field(name),
            format!("must be a finite number >= 0, got {v}"),
        )),
        Some(v) if v > max => {
            Err(c.err(&field(name), format!("must be at most {max:e}, got {v:e}")))
        }
        Some(v) => {
            *to = v;
            Ok(())
        }
        None => Ok(()),
    };
    non_negative(
        "extra_delay_ms",
        f.extra_delay_ms,
        &mut s.extra_delay_ms,
        MAX_EXTRA_DELAY_MS,
    )?;
    non_negative("noise", f.noise, &mut s.noise, MAX_MAGNITUDE)?;
    non_negative(
        "command_timeout_ms",
        f.command_timeout_ms,
        &mut s.command_timeout_ms,
        MAX_EXTRA_DELAY_MS,
    )?;
    let jitter = |name: &str, v: Option<f64>, to: &mut f64| match v {
        Some(v) if !(v.is_finite() && (0.0..=MAX_JITTER_TICKS).contains(&v)) => Err(c.err(
            &field(name),
            format!("must be a number from 0 to {MAX_JITTER_TICKS}, got {v}"),
        )),
        Some(v) => {
            *to = v;
            Ok(())
        }
        None => Ok(()),
    };
    jitter(
        "sensing_jitter_ticks",
        f.sensing_jitter_ticks,
        &mut s.sensing_jitter_ticks,
    )?;
    jitter(
        "command_jitter_ticks",
        f.command_jitter_ticks,
        &mut s.command_jitter_ticks,
    )?;
    let probability = |name: &str, v: Option<f64>, to: &mut f64| match v {
        Some(v) if !(0.0..=1.0).contains(&v) => {
            Err(c.err(&field(name), format!("is a probability: 0 to 1, got {v}")))
        }
        Some(v) => {
            *to = v;
            Ok(())
        }
        None => Ok(()),
    };
    for (name, v, to) in [
        ("drop", f.drop, &mut s.drop),
        ("command_ge_p", f.command_ge_p, &mut s.command_ge_p),
        ("command_ge_r", f.command_ge_r, &mut s.command_ge_r),
        (
            "command_ge_loss_bad",
            f.command_ge_loss_bad,
            &mut s.command_ge_loss_bad,
        ),
        (
            "command_ge_loss_good",
            f.command_ge_loss_good,
            &mut s.command_ge_loss_good,
        ),
        ("sensing_loss", f.sensing_loss, &mut s.sensing_loss),
        ("sensing_ge_p", f.sensing_ge_p, &mut s.sensing_ge_p),
        ("sensing_ge_r", f.sensing_ge_r, &mut s.sensing_ge_r),
        (
            "sensing_ge_loss_bad",
            f.sensing_ge_loss_bad,
            &mut s.sensing_ge_loss_bad,
        ),
        (
            "sensing_ge_loss_good",
            f.sensing_ge_loss_good,
            &mut s.sensing_ge_loss_good,
        ),
        ("neighbour_miss", f.neighbour_miss, &mut s.neighbour_miss),
        ("obstacle_miss", f.obstacle_miss, &mut s.obstacle_miss),
    ] {
        probability(name, v, to)?;
    }
    // A correlation of 1 would freeze the first draw for the whole run.
    for (name, v, to) in [
        (
            "sensing_delay_correlation",
            f.sensing_delay_correlation,
            &mut s.sensing_delay_correlation,
        ),
        (
            "command_delay_correlation",
            f.command_delay_correlation,
            &mut s.command_delay_correlation,
        ),
        (
            "drop_correlation",
            f.drop_correlation,
            &mut s.drop_correlation,
        ),
        (
            "sensing_loss_correlation",
            f.sensing_loss_correlation,
            &mut s.sensing_loss_correlation,
        ),
    ] {
        match v {
            Some(v) if !(0.0..1.0).contains(&v) => {
                return Err(c.err(
                    &field(name),
                    format!("is a correlation: at least 0 and below 1, got {v}"),
                ));
            }
            Some(v) => *to = v,
            None => {}
        }
    }
    if let Some(v) = f.sensing_delay_distribution {
        s.sensing_delay_distribution = v;
    }
    if let Some(v) = f.command_delay_distribution {
        s.command_delay_distribution = v;
    }
    if let Some(v) = f.reorder {
        s.reorder = v;
    }
    if let Some(v) = f.on_command_loss {
        s.on_command_loss = v;
    }
    delays_in_ms(c, &field, f, &mut s, dt)?;
    control_period(c, &field, f, &mut s)?;
    loss_models(c, &field, &s)?;
    if let Some(v) = f.sensing_range {
        // A fault can only narrow what the world senses.
        if !(v.is_finite() && v >= d && v <= range) {
            return Err(c.err(
                &field("sensing_range"),
                format!("must lie between safe_distance ({d}) and robots.sensing_range ({range}), got {v}; raise robots.sensing_range to widen it"),
            ));
        }
        s.sensing_range = Some(v);
    }
    let ms = dt * 1000.0;
    s.sensing_delay_ms = s.sensing_delay_ticks as f64 * ms;
    s.command_delay_ms = s.command_delay_ticks as f64 * ms;
    s.sensing_jitter_ms = s.sensing_jitter_ticks * ms;
    s.command_jitter_ms = s.command_jitter_ticks * ms;
    Ok(s)
}

/// What a fault table is checked against: the robots' safe distance and sensing range, and
/// the tick length that converts the `_ms` fields.
#[derive(Debug, Clone, Copy)]
struct FaultLimits {
    safe_distance: f64,
    sensing_range: f64,
    dt: f64,
}

/// How far from a whole number of ticks a delay in ms may be (floating-point slack only:
/// `20 ms` at dt 0.01 is 2.0000000000000004 ticks).
const WHOLE_TICKS_TOLERANCE: f64 = 1e-9;

/// The `_ms` forms of the delays and jitters: the same faults in simulated milliseconds,
/// converted with `dt`. A delay must be a whole number of ticks (refused otherwise, naming
/// the two nearest that are); a jitter is any number of ticks. One source may give a fault
/// in ticks or in ms, not both; a later source (the flags) replaces an earlier one's value
/// whichever unit either used.
fn delays_in_ms(
    c: &Checker<'_, '_>,
    field: &dyn Fn(&str) -> String,
    f: &RawFaultFields,
    s: &mut FaultSpec,
    dt: f64,
) -> R<()> {
    let per_tick = dt * 1000.0;
    let both = |ticks: &str, ms: &str| {
        c.err(
            &field(ms),
            format!("give the fault once: `{ticks}` is set too; drop one of them"),
        )
    };
    let whole = |name: &str, v: f64| -> R<u32> {
        let x = v / per_tick;
        if !(v.is_finite() && v >= 0.0) {
            return Err(c.err(
                &field(name),
                format!("must be a finite number >= 0, got {v}"),
            ));
        }
        if (x - x.round()).abs() > WHOLE_TICKS_TOLERANCE {
            let (lo, hi) = (x.floor() * per_tick, x.ceil() * per_tick);
            return Err(c.err(
                &field(name),
                format!("{v} ms is {x} ticks of dt {dt} s: must be a whole number of ticks, e.g. {lo} or {hi} ms"),
            ));
        }
        if x.round() > MAX_DELAY_TICKS as f64 {
            return Err(c.err(
                &field(name),
                format!(
                    "must be at most {} ms ({MAX_DELAY_TICKS} ticks), got {v}",
                    MAX_DELAY_TICKS as f64 * per_tick
                ),
            ));
        }
        Ok(x.round() as u32)
    };
    let jitter = |name: &str, v: f64| -> R<f64> {
        let x = v / per_tick;
        if !(v.is_finite() && (0.0..=MAX_JITTER_TICKS).contains(&x)) {
            return Err(c.err(
                &field(name),
                format!(
                    "must be a number from 0 to {} ms ({MAX_JITTER_TICKS} ticks), got {v}",
                    MAX_JITTER_TICKS * per_tick
                ),
            ));
        }
        Ok(x)
    };
    for (ticks, ms, given, value, to) in [
        (
            "sensing_delay_ticks",
            "sensing_delay_ms",
            f.sensing_delay_ticks.is_some(),
            f.sensing_delay_ms,
            &mut s.sensing_delay_ticks,
        ),
        (
            "command_delay_ticks",
            "command_delay_ms",
            f.command_delay_ticks.is_some(),
            f.command_delay_ms,
            &mut s.command_delay_ticks,
        ),
    ] {
        if let Some(v) = value {
            if given {
                return Err(both(ticks, ms));
            }
            *to = whole(ms, v)?;
        }
    }
    for (ticks, ms, given, value, to) in [
        (
            "sensing_jitter_ticks",
            "sensing_jitter_ms",
            f.sensing_jitter_ticks.is_some(),
            f.sensing_jitter_ms,
            &mut s.sensing_jitter_ticks,
        ),
        (
            "command_jitter_ticks",
            "command_jitter_ms",
            f.command_jitter_ticks.is_some(),
            f.command_jitter_ms,
            &mut s.command_jitter_ticks,
        ),
    ] {
        if let Some(v) = value {
            if given {
                return Err(both(ticks, ms));
            }
            *to = jitter(ms, v)?;
        }
    }
    Ok(())
}

/// `control_period_ticks`: 1 (every tick, the default) up to the longest delay.
fn control_period(
    c: &Checker<'_, '_>,
    field: &dyn Fn(&str) -> String,
    f: &RawFaultFields,
    s: &mut FaultSpec,
) -> R<()> {
    match f.control_period_ticks {
        Some(k) if !(1..=MAX_DELAY_TICKS).contains(&k) => Err(c.err(
            &field("control_period_ticks"),
            format!("must be a whole number of ticks from 1 to {MAX_DELAY_TICKS}, got {k}"),
        )),
        Some(k) => {
            s.control_period_ticks = k;
            Ok(())
        }
        None => Ok(()),
    }
}

/// At most one loss model per channel, and a Gilbert-Elliott chain that can leave its bad state.
fn loss_models(c: &Checker<'_, '_>, field: &dyn Fn(&str) -> String, s: &FaultSpec) -> R<()> {
    for (rate, p, r, prefix) in [
        (("drop", s.drop), s.command_ge_p, s.command_ge_r, "command"),
        (
            ("sensing_loss", s.sensing_loss),
            s.sensing_ge_p,
            s.sensing_ge_r,
            "sensing",
        ),
    ] {
        if p > 0.0 && rate.1 > 0.0 {
            return Err(c.err(
                &field(&format!("{prefix}_ge_p")),
                format!(
                    "one loss model at a time: `{}` is {} too; set one of them to 0",
                    rate.0, rate.1
                ),
            ));
        }
        if p > 0.0 && r == 0.0 {
            return Err(c.err(
                &field(&format!("{prefix}_ge_r")),
                format!("must be above 0 when {prefix}_ge_p is set (netem's gemodel r), or the first burst never ends"),
            ));
        }
    }
    Ok(())
}

/// A fault flag's bad value named as the flag the user typed (`--drop`, as `--duration` is),
/// not as the scenario key it overrides, and with no line of the file, which it is not in.
fn flag_error(mut e: ScenarioError) -> ScenarioError {
    let key = e.field.strip_prefix("faults.").unwrap_or(&e.field);
    e.field = format!("--{}", key.replace('_', "-"));
    (e.line, e.column) = (None, None);
    e
}

/// Resolves `[faults]` and the fault flags into one spec per robot.
fn faults(
    c: &Checker<'_, '_>,
    raw: Option<&RawFaults>,
    ov: &Overrides,
    n: usize,
    d: FaultLimits,
) -> R<(FaultSpec, Vec<FaultSpec>)> {
    let empty = RawFaults::default();
    let raw = raw.unwrap_or(&empty);
    let flags = ov.fault_fields();
    let defaults = fault_fields(
        c,
        "faults",
        &raw.fault_fields().with_range(raw.sensing_range),
        FaultSpec::default(),
        d,
    )?;
    let defaults = fault_fields(c, "faults", &flags, defaults, d).map_err(flag_error)?;
    let mut per = vec![defaults; n];
    let mut seen = vec![false; n];
    for (k, r) in raw.robot.iter().enumerate() {
        let at = format!("faults.robot[{k}]");
        let i = r.id as usize;
        if i >= n {
            return Err(c.err(
                &format!("{at}.id"),
                format!("robot {i} does not exist (the scenario has {n})"),
            ));
        }
        if std::mem::replace(&mut seen[i], true) {
            return Err(c.err(
                &format!("{at}.id"),
                format!("robot {i} has a second [[faults.robot]] entry"),
            ));
        }
        // Per-robot values, then the flags, which apply to every robot.
        per[i] = fault_fields(
            c,
            &at,
            &flags,
            fault_fields(
                c,
                &at,
                &r.fault_fields().with_range(r.sensing_range),
                defaults,
                d,
            )?,
            d,
        )?;
    }
    Ok((defaults, per))
}

/// `[[faults.schedule]]` in ticks of `dt`: each window at least one tick long, repeating
/// no more often than it lasts (windows of one entry never overlap), `drop` a probability.
fn schedule(c: &Checker<'_, '_>, raw: Option<&RawFaults>, dt: f64) -> R<FaultSchedule> {
    let entries = raw.map_or(&[][..], |f| &f.schedule[..]);
    let window = |k: usize, w: &RawScheduledFault| -> R<ScheduledDrop> {
        let at = |name: &str| format!("faults.schedule[{k}].{name}");
        let from_s = w.from_s.unwrap_or(0.0);
        if !(from_s.is_finite() && (0.0..=MAX_DURATION).contains(&from_s)) {
            return Err(c.err(
                &at("from_s"),
                format!("must be a number from 0 to {MAX_DURATION:e} s, got {from_s}"),
            ));
        }
        let for_s = c.positive_at_most(&at("for_s"), w.for_s, MAX_DURATION)?;
        let ticks = |s: f64| (s / dt).round() as u64;
        if ticks(for_s) == 0 {
            return Err(c.err(
                &at("for_s"),
                format!("must last at least one tick (dt {dt} s), got {for_s} s"),
            ));
        }
        let every_ticks = match w.every_s {
            Some(e) => {
                let e = c.positive_at_most(&at("every_s"), e, MAX_DURATION)?;
                if ticks(e) < ticks(for_s) {
                    return Err(c.err(
                        &at("every_s"),
                        format!("must be at least for_s ({for_s} s), got {e} s"),
                    ));
                }
                Some(ticks(e))
            }
            None => None,
        };
        if !(0.0..=1.0).contains(&w.drop) {
            return Err(c.err(
                &at("drop"),
                format!("is a probability: 0 to 1, got {}", w.drop),
            ));
        }
        Ok(ScheduledDrop {
            from_tick: ticks(from_s),
            for_ticks: ticks(for_s),
            every_ticks,
            drop: w.drop,
        })
    };
    entries
        .iter()
        .enumerate()
        .map(|(k, w)| window(k, w))
        .collect::<R<Vec<_>>>()
        .map(FaultSchedule)
}

fn names<'a>(it: impl Iterator<Item = &'a str>) -> String {
    it.map(|n| format!("{n:?}")).collect::<Vec<_>>().join(", ")
}

fn obstacle(c: &Checker<'_, '_>, i: usize, o: &RawObstacle) -> R<ObstacleSpec> {
    let f = |name: &str| format!("obstacles[{i}].{name}");
    let allowed = o.kind.fields();
    let present = [
        ("center", o.center.is_some()),
        ("radius", o.radius.is_some()),
        ("min", o.min.is_some()),
        ("max", o.max.is_some()),
        ("angle", o.angle.is_some()),
        ("points", o.points.is_some()),
    ];
    if let Some((name, _)) = present.iter().find(|(n, p)| *p && !allowed.contains(n)) {
        return Err(c.err(
            &f(name),
            format!(
                "a {} obstacle has no field `{name}` (it takes {})",
                o.kind.name(),
                allowed.join(", ")
            ),
        ));
    }
    let need = |name: &str| {
        c.err(
            &format!("obstacles[{i}]"),
            format!("missing field `{name}` for a {} obstacle", o.kind.name()),
        )
    };
    Ok(match o.kind {
        ObstacleKind::Circle => ObstacleSpec::Circle {
            center: c.point(&f("center"), o.center.ok_or_else(|| need("center"))?)?,
            radius: c.magnitude(&f("radius"), o.radius.ok_or_else(|| need("radius"))?)?,
        },
        ObstacleKind::Rectangle => {
            let min = c.point(&f("min"), o.min.ok_or_else(|| need("min"))?)?;
            let max = c.point(&f("max"), o.max.ok_or_else(|| need("max"))?)?;
            if !(min.x < max.x && min.y < max.y) {
                return Err(c.err(
                    &f("max"),
                    format!(
                        "max [{}, {}] must be above min [{}, {}] on both axes",
                        max.x, max.y, min.x, min.y
                    ),
                ));
            }
            let angle = c.finite(&f("angle"), o.angle.unwrap_or(0.0))?;
            ObstacleSpec::Rectangle { min, max, angle }
        }
        ObstacleKind::Polygon => {
            let raw_pts = o.points.as_ref().ok_or_else(|| need("points"))?;
            let points = raw_pts
                .iter()
                .enumerate()
                .map(|(k, p)| c.point(&format!("obstacles[{i}].points[{k}]"), *p))
                .collect::<R<Vec<_>>>()?;
            check_polygon(&points).map_err(|(k, m)| {
                c.err(
                    &format!(
                        "obstacles[{i}].points{}",
                        k.map(|k| format!("[{k}]")).unwrap_or_default()
                    ),
                    m,
                )
            })?;
            ObstacleSpec::Polygon { points }
        }
    })
}

/// A polygon must have at least 3 distinct points, non-zero area and no crossing edges.
/// The error names the offending point where there is one.
pub(crate) fn check_polygon(p: &[Point2]) -> Result<(), (Option<usize>, String)> {
    let n = p.len();
    if n < 3 {
        return Err((None, format!("a polygon needs at least 3 points, got {n}")));
    }
    for i in 0..n {
        for j in i + 1..n {
            if p[i] == p[j] {
                return Err((
                    Some(j),
                    format!("point {j} repeats point {i} [{}, {}]", p[i].x, p[i].y),
                ));
            }
        }
    }
    for i in 0..n {
        let (a, b) = (p[i], p[(i + 1) % n]);
        for j in i + 1..n {
            // Adjacent edges share a vertex; they only fail if they fold back onto each other.
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            let (c, d) = (p[j], p[(j + 1) % n]);
            if adjacent {
                let shared = if j == i + 1 { b } else { a };
                let (u, v) = if j == i + 1 { (a, d) } else { (b, c) };
                if collinear_overlap(shared, u, v) {
                    return Err((
                        Some((j + 1) % n),
                        format!("edges {i} and {j} fold back onto each other"),
                    ));
                }
            } else if segments_intersect(a, b, c, d) {
                return Err((
                    Some(j),
                    format!(
                        "edge {i} (points {i}-{}) crosses edge {j} (points {j}-{}): the polygon is not simple",
                        (i + 1) % n,
                        (j + 1) % n
                    ),
                ));
            }
        }
    }
    let area2: f64 = (0..n)
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum();
    if area2.abs() < 1e-12 {
        return Err((None, "the polygon has zero area".into()));
    }
    Ok(())
}

fn orient(a: Point2, b: Point2, c: Point2) -> f64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

fn on_segment(a: Point2, b: Point2, p: Point2) -> bool {
    p.x >= a.x.min(b.x) && p.x <= a.x.max(b.x) && p.y >= a.y.min(b.y) && p.y <= a.y.max(b.y)
}

fn segments_intersect(a: Point2, b: Point2, c: Point2, d: Point2) -> bool {
    let (o1, o2, o3, o4) = (
        orient(a, b, c),
        orient(a, b, d),
        orient(c, d, a),
        orient(c, d, b),
    );
    if ((o1 > 0.0 && o2 < 0.0) || (o1 < 0.0 && o2 > 0.0))
        && ((o3 > 0.0 && o4 < 0.0) || (o3 < 0.0 && o4 > 0.0))
    {
        return true;
    }
    (o1 == 0.0 && on_segment(a, b, c))
        || (o2 == 0.0 && on_segment(a, b, d))
        || (o3 == 0.0 && on_segment(c, d, a))
        || (o4 == 0.0 && on_segment(c, d, b))
}

/// Two edges `s-u` and `s-v` sharing vertex `s` lie on one line on the same side of `s`.
fn collinear_overlap(s: Point2, u: Point2, v: Point2) -> bool {
    orient(s, u, v) == 0.0 && ((u.x - s.x) * (v.x - s.x) + (u.y - s.y) * (v.y - s.y)) > 0.0
}

/// The first pair of points closer than `min_dist`, as `(earlier, later)` ids: the smallest
/// later id, then the smallest earlier one. Each point is checked against the earlier ones in
/// a grid ([`Spacing`]), O(N) for N robots.
fn first_overlap(p: &[Point2], min_dist: f64) -> Option<(usize, usize)> {
    let mut seen = Spacing::new(min_dist, p.len());
    for (j, &q) in p.iter().enumerate() {
        if let Some(i) = seen.first_closer(q) {
            return Some((i as usize, j));
        }
        seen.add(q);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(v: &[[f64; 2]]) -> Vec<Point2> {
        v.iter().map(|&p| p.into()).collect()
    }

    #[test]
    fn polygon_checks() {
        assert!(check_polygon(&pts(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])).is_ok());
        assert!(check_polygon(&pts(&shared_types::fixtures::FIG8_CUP)).is_ok());
        // Bow tie: edges 0 and 2 cross.
        assert!(check_polygon(&pts(&[[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])).is_err());
        assert!(check_polygon(&pts(&[[0.0, 0.0], [1.0, 0.0]])).is_err());
        assert!(check_polygon(&pts(&[[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])).is_err());
        assert!(check_polygon(&pts(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])).is_err());
    }

    #[test]
    fn overlap_search_finds_the_first_pair() {
        let p = pts(&[[0.0, 0.0], [5.0, 0.0], [5.5, 0.0], [0.2, 0.1]]);
        assert_eq!(first_overlap(&p, 1.0), Some((1, 2)));
        assert_eq!(first_overlap(&pts(&[[0.0, 0.0], [2.0, 0.0]]), 1.0), None);
    }
}
