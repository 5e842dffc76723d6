//! `orca`: Optimal Reciprocal Collision Avoidance (van den Berg et al., "Reciprocal n-body
//! collision avoidance", 2011), the field's decentralised baseline, through `dodgy_2d`.
//!
//! Local sensing only, like every other controller here:
//! - preferred velocity: go-to-goal, `k_gtg (c - x)` saturated at `max_speed`;
//! - neighbours: the sensed robots with their sensed velocities, each of radius `d / 2`, so
//!   ORCA keeps centres `d` apart, the same safe distance the NSB laws use;
//! - obstacle: the sensed nearest boundary point, as a half-plane. The robot sees one point
//!   and its outward normal, not the shape, so the obstacle becomes the tangent line through
//!   that point (a long open segment whose left side is solid). For a convex obstacle the
//!   whole obstacle lies behind that line, so avoiding the line avoids the obstacle; a small
//!   polygon around the point would claim to know a shape the robot never saw.
//!
//! Reciprocity needs the robot's own current velocity: the one it commanded last tick (kept
//! in [`ControllerState`](crate::ControllerState)). Everything is computed relative to the
//! robot (it sits at the origin) so `dodgy_2d`'s `f32` loses nothing at map coordinates.

use crate::vector::{V2, saturate, to_vec};
use dodgy_2d::{Agent, AvoidanceOptions, Obstacle, Vec2};
use shared_types::{ControllerParams, Mode, Point2, SensedObstacle, Sensing};
use std::borrow::Cow;

/// How far ahead (s) ORCA looks for robot-robot collisions. Long enough to start turning
/// before a neighbour at the sensing range (4) closing at twice `max_speed` (3) arrives.
const TIME_HORIZON: f32 = 1.0;
/// How far ahead (s) ORCA looks for obstacle collisions: short, because the half-plane is
/// re-derived every tick from the newest nearest point.
const OBSTACLE_TIME_HORIZON: f32 = 0.5;
/// How quickly (s) two overlapping robots are asked to separate. `dodgy_2d` calls this the
/// time step; the world's `dt` (0.01) would ask for speeds far past `max_speed`.
const SEPARATION_TIME: f32 = 0.1;
/// Half-length of the tangent segment standing in for the sensed obstacle, in safe
/// distances: far past the sensing range, so it acts as a half-plane.
const TANGENT_HALF_LENGTH_D: f64 = 20.0;
/// Distances below this count as touching the obstacle.
const INSIDE: f64 = 1e-3;
/// A velocity this close to the preferred one counts as unconstrained (mode go-to-goal).
const UNCONSTRAINED: f64 = 1e-6;

/// One ORCA step: the avoiding velocity and the mode that names what constrained it.
pub fn orca(params: &ControllerParams, sensing: &Sensing, goal: Point2, own: Point2) -> (V2, Mode) {
    let x = to_vec(sensing.position);
    if let Some(o) = sensing.obstacle().filter(|o| o.distance < 0.0) {
        // Inside an obstacle (a collision already): ORCA only forbids moving further in, so
        // leave along the outward normal.
        return (to_vec(o.normal) * params.max_speed, Mode::AvoidObstacle);
    }
    let preferred = saturate((to_vec(goal) - x) * params.k_gtg, params.max_speed);
    let radius = (params.safe_distance / 2.0) as f32;
    let me = Agent {
        position: Vec2::ZERO,
        velocity: vec2(to_vec(own)),
        radius,
        avoidance_responsibility: 1.0,
    };
    let neighbours = neighbours(sensing, x, radius, &me);
    let obstacles: Vec<Cow<'_, Obstacle>> = sensing
        .obstacle()
        .map(|o| Cow::Owned(tangent_wall(o, x, params.safe_distance)))
        .into_iter()
        .collect();
    let options = AvoidanceOptions {
        // dodgy_2d keeps obstacles `obstacle_margin` from the centre (it ignores `radius`).
        obstacle_margin: radius,
        time_horizon: TIME_HORIZON,
        obstacle_time_horizon: OBSTACLE_TIME_HORIZON,
    };
    if !solvable(&me, &neighbours, &obstacles, vec2(preferred), params) {
        // A sensing or configuration that f32 cannot hold (NaN, past f32::MAX, a negative
        // speed): dodgy_2d panics on it (`clamp` with NaN bounds, found by the wire fuzzer).
        // The world never sends one; an agent fed one holds still rather than die.
        return (V2::zeros(), Mode::GoToGoal);
    }
    let v = me.compute_avoiding_velocity(
        &neighbours,
        &obstacles,
        vec2(preferred),
        params.max_speed as f32,
        SEPARATION_TIME,
        &options,
    );
    let v = V2::new(f64::from(v.x), f64::from(v.y));
    (v, mode(params, sensing, &v, &preferred))
}

/// The largest magnitude handed to dodgy_2d, far past any real distance or speed: its
/// `f32` squares (1e24) and their sums stay well below `f32::MAX` (3.4e38).
const F32_LIMIT: f32 = 1e12;

/// Every number dodgy_2d gets is finite and at most [`F32_LIMIT`], the speed and radius
/// positive.
fn solvable(
    me: &Agent,
    neighbours: &[Cow<'_, Agent>],
    obstacles: &[Cow<'_, Obstacle>],
    preferred: Vec2,
    params: &ControllerParams,
) -> bool {
    let ok = |x: f32| x.abs() <= F32_LIMIT;
    let fin = |v: Vec2| ok(v.x) && ok(v.y);
    let speed = params.max_speed as f32;
    let agents_ok = std::iter::once(me)
        .chain(neighbours.iter().map(|n| n.as_ref()))
        .all(|a| fin(a.position) && fin(a.velocity) && ok(a.radius) && a.radius > 0.0);
    // A wall of zero length has no direction: dodgy_2d's normalisation gives NaN.
    let walls_ok = obstacles.iter().all(|o| match o.as_ref() {
        Obstacle::Open { vertices } | Obstacle::Closed { vertices } => {
            vertices.iter().all(|v| fin(*v))
                && vertices.windows(2).all(|w| (w[1] - w[0]).length() > 1e-6)
        }
    });
    agents_ok && walls_ok && fin(preferred) && ok(speed) && speed > 0.0
}

fn vec2(v: V2) -> Vec2 {
    Vec2::new(v.x as f32, v.y as f32)
}

/// The sensed robots as ORCA agents, relative to the robot. A neighbour for which
/// `dodgy_2d` would draw a random direction (overlapping, with a relative velocity exactly at
/// the separation circle's centre) is left out: randomness would break determinism, and the
/// case has measure zero outside exact coincidence.
fn neighbours<'a>(sensing: &Sensing, x: V2, radius: f32, me: &Agent) -> Vec<Cow<'a, Agent>> {
    sensing
        .neighbours()
        .iter()
        .zip(sensing.neighbour_velocities())
        .map(|(p, v)| Agent {
            position: vec2(to_vec(*p) - x),
            velocity: vec2(to_vec(*v)),
            radius,
            avoidance_responsibility: 1.0,
        })
        .filter(|n| !needs_random_direction(me, n))
        .map(Cow::Owned)
        .collect()
}

/// Mirrors `dodgy_2d`'s test for its random fallback (same `f32` expressions).
fn needs_random_direction(me: &Agent, n: &Agent) -> bool {
    let rel = n.position - me.position;
    let sum = me.radius + n.radius;
    if rel.length_squared() > sum * sum {
        return false;
    }
    let w = (me.velocity - n.velocity) - rel / SEPARATION_TIME;
    let recip = w.length_recip();
    !(recip.is_finite() && recip > 0.0)
}

/// The tangent line of the distance field at the robot: through the sensed boundary point,
/// perpendicular to the direction from it to the robot, as an open segment with the obstacle
/// on its left (`dodgy_2d`'s convention), relative to the robot at `x`. The direction, not
/// the sensed normal, fixes the line: at a corner the normal is one face's, and a face line
/// through a corner can leave the robot on its solid side, where `dodgy_2d` adds no
/// constraint. A robot touching the obstacle gets the line just behind it along the outward
/// normal, so `dodgy_2d` forbids any motion inwards.
fn tangent_wall(o: &SensedObstacle, x: V2, d: f64) -> Obstacle {
    let towards = x - to_vec(o.point);
    let (n, p) = if o.distance > INSIDE && towards.norm() > INSIDE {
        (towards / towards.norm(), -towards)
    } else {
        let n = to_vec(o.normal);
        (n, -n * INSIDE)
    };
    // Left of the direction t is perp(t) = (-t.y, t.x); it must be -n (into the obstacle).
    let t = V2::new(-n.y, n.x) * (TANGENT_HALF_LENGTH_D * d);
    Obstacle::Open {
        vertices: vec![vec2(p - t), vec2(p + t)],
    }
}

/// Go-to-goal when ORCA left the preferred velocity alone; otherwise which of obstacle and
/// robots within `d` made it change (the NSB laws' mode names, for one table).
fn mode(params: &ControllerParams, sensing: &Sensing, v: &V2, preferred: &V2) -> Mode {
    if (v - preferred).norm() <= UNCONSTRAINED {
        return Mode::GoToGoal;
    }
    let d = params.safe_distance;
    let obstacle = sensing.obstacle().is_some_and(|o| o.distance <= d);
    let robot = sensing
        .nearest_neighbour()
        .is_some_and(|p| p.distance(sensing.position) <= d);
    match (obstacle, robot) {
        (true, true) => Mode::AvoidObstacleRobot,
        (true, false) => Mode::AvoidObstacle,
        _ => Mode::AvoidRobot,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::ControllerKind;

    fn params() -> ControllerParams {
        ControllerParams {
            kind: ControllerKind::Orca,
            ..ControllerParams::default()
        }
    }

    fn sensing(x: Point2, neighbours: &[(Point2, Point2)]) -> Sensing {
        let mut s = Sensing {
            position: x,
            ..Sensing::default()
        };
        for (k, (p, v)) in neighbours.iter().enumerate() {
            s.neighbours[k] = *p;
            s.neighbour_velocities[k] = *v;
        }
        s.neighbour_count = neighbours.len() as u32;
        s
    }

    #[test]
    fn a_sensing_f32_cannot_hold_holds_still_instead_of_panicking() {
        // Found by the wire fuzzer (tests/fuzz/wire/): dodgy_2d's clamp got NaN bounds.
        let near = Point2::new(1.0, 0.0);
        for (neighbour, velocity) in [
            (Point2::new(f64::NAN, 0.0), Point2::ZERO),
            (Point2::new(1e300, 0.0), Point2::ZERO),
            (near, Point2::new(0.0, f64::INFINITY)),
        ] {
            let s = sensing(Point2::new(0.0, 0.0), &[(neighbour, velocity)]);
            let (v, _) = orca(&params(), &s, Point2::new(30.0, 0.0), Point2::ZERO);
            assert!(
                v.x.is_finite() && v.y.is_finite(),
                "{neighbour:?} {velocity:?}"
            );
            // A NaN or infinite neighbour is already left out by the random-direction filter
            // (its comparisons are false); one past f32::MAX reaches the check.
            if neighbour.x == 1e300 {
                assert_eq!(v, V2::zeros(), "{neighbour:?} {velocity:?}");
            }
        }
        let bad = ControllerParams {
            max_speed: -3.0,
            ..params()
        };
        let s = sensing(Point2::new(0.0, 0.0), &[(near, Point2::ZERO)]);
        assert_eq!(
            orca(&bad, &s, Point2::new(30.0, 0.0), Point2::ZERO).0,
            V2::zeros()
        );
    }

    #[test]
    fn the_wire_fuzzer_s_sensings_are_answered_without_a_panic() {
        // tests/fuzz/wire/ holds every input that ever failed the wire fuzz target.
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fuzz/wire");
        let mut n = 0;
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let Ok(s) = shared_types::wire::decode_sensing(&std::fs::read(e.path()).unwrap())
            else {
                continue;
            };
            let (v, _) = orca(&params(), &s, Point2::new(90.0, 65.0), Point2::ZERO);
            assert!(v.x.is_finite() && v.y.is_finite(), "{}", e.path().display());
            n += 1;
        }
        assert!(n > 0, "no sensing among the regression inputs");
    }

    #[test]
    fn free_space_goes_to_goal_at_full_speed() {
        let s = sensing(Point2::new(0.0, 0.0), &[]);
        let (v, m) = orca(&params(), &s, Point2::new(30.0, 0.0), Point2::ZERO);
        assert_eq!(m, Mode::GoToGoal);
        assert!((v.x - 3.0).abs() < 1e-5 && v.y.abs() < 1e-5);
    }

    #[test]
    fn head_on_robots_turn_aside() {
        // A robot 3 ahead coming straight at us: ORCA must leave the straight line.
        let s = sensing(
            Point2::new(0.0, 0.0),
            &[(Point2::new(3.0, 0.0), Point2::new(-3.0, 0.0))],
        );
        let (v, m) = orca(&params(), &s, Point2::new(30.0, 0.0), Point2::new(3.0, 0.0));
        assert_eq!(m, Mode::AvoidRobot);
        assert!(
            v.y.abs() > 0.1 || v.x < 2.0,
            "still heading straight: {v:?}"
        );
    }

    #[test]
    fn the_sensed_wall_stops_the_approach() {
        // Wall 1.1 ahead (normal towards us), goal behind it: never step into the wall.
        let mut s = sensing(Point2::new(0.0, 0.0), &[]);
        s.has_obstacle = 1;
        s.obstacle = SensedObstacle {
            point: Point2::new(1.1, 0.0),
            normal: Point2::new(-1.0, 0.0),
            distance: 1.1,
        };
        let (v, m) = orca(&params(), &s, Point2::new(30.0, 0.0), Point2::new(3.0, 0.0));
        assert_eq!(m, Mode::AvoidObstacle, "v = {v:?}");
        // Moving at v for the obstacle horizon must keep the body radius (d/2 = 1) clear.
        assert!(
            v.x * f64::from(OBSTACLE_TIME_HORIZON) <= 0.1 + 1e-4,
            "v = {v:?}"
        );
    }

    #[test]
    fn a_robot_inside_an_obstacle_is_pushed_out() {
        // Inside, 0.2 past the boundary at x = 0 (free space at x < 0): move towards -x.
        let mut s = sensing(Point2::new(0.2, 0.0), &[]);
        s.has_obstacle = 1;
        s.obstacle = SensedObstacle {
            point: Point2::new(0.0, 0.0),
            normal: Point2::new(-1.0, 0.0),
            distance: -0.2,
        };
        let (v, _) = orca(&params(), &s, Point2::new(30.0, 0.0), Point2::ZERO);
        assert!(v.x < 0.0, "v = {v:?}");
    }

    #[test]
    fn a_corner_normal_does_not_hide_the_corner() {
        // Nearest point is a corner at (0, 0); the world reports the face normal -x, but the
        // robot sits below-right of the corner, heading up into the obstacle's bottom face.
        let mut s = sensing(Point2::new(0.5, -1.1), &[]);
        s.has_obstacle = 1;
        s.obstacle = SensedObstacle {
            point: Point2::new(0.0, 0.0),
            normal: Point2::new(-1.0, 0.0),
            distance: 0.5f64.hypot(1.1),
        };
        let (v, _) = orca(&params(), &s, Point2::new(0.5, 30.0), Point2::ZERO);
        assert!(v.y < 1.0, "drives into the corner: v = {v:?}");
    }

    #[test]
    fn coincident_neighbours_are_deterministic() {
        let s = sensing(
            Point2::new(5.0, 5.0),
            &[(Point2::new(5.0, 5.0), Point2::ZERO)],
        );
        let a = orca(&params(), &s, Point2::new(30.0, 0.0), Point2::ZERO);
        let b = orca(&params(), &s, Point2::new(30.0, 0.0), Point2::ZERO);
        assert_eq!(a, b);
        assert!(a.0.x.is_finite() && a.0.y.is_finite());
    }
}
