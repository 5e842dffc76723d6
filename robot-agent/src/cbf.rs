//! `cbf`: decentralised safety barrier certificates for single integrators (Wang, Ames &
//! Egerstedt, "Safety barrier certificates for collisions-free multirobot systems", IEEE
//! Transactions on Robotics 33(3), 2017), the filter the Robotarium wraps around every
//! user's controller, here around go-to-goal. Local sensing only.
//!
//! Each tick the robot solves (docs/controllers.md, "cbf")
//!
//! ```text
//! min_u |u - u0|^2
//! s.t.  -2 (x - x_j)^T u <= (gamma / 2) h_j,   h_j = |x - x_j|^2 - D^2   (each sensed robot j)
//!       -2 (x - p)^T   u <=  gamma      h_p,   h_p = |x - p|^2   - D^2   (sensed obstacle point p)
//!       |u| <= max_speed                                                  (a second-order cone)
//! ```
//!
//! Robots split each pair's constraint in half (their decentralised form, each robot taking
//! half the responsibility); the obstacle does not move, so the robot takes all of it. The
//! speed bound is the exact disc, not a polygon. The QP is solved exactly by enumerating its
//! active sets ([`exact`]: two dimensions, at most nine half-planes and a disc), which is
//! tested against `clarabel` (interior point, speed bound as a second-order cone) on 5,000
//! random instances; `clarabel` was about 100 times slower, too slow for 10,000 robots. An
//! infeasible QP gives zero velocity and [`Mode::BarrierStop`], which the world counts per
//! robot in the summary's `mode_ticks` and in total in `barrier_stops`.

use crate::perception::Perception;
use crate::tasks::AvoidTask;
use crate::vector::{V2, saturate};
#[cfg(test)]
use clarabel::algebra::CscMatrix;
#[cfg(test)]
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use shared_types::{ControllerParams, MAX_NEIGHBOURS, Mode};

mod exact;

/// At most one constraint per sensed robot and one for the obstacle point.
pub const MAX_BARRIERS: usize = MAX_NEIGHBOURS + 1;

/// How much a solution may miss a constraint (relative to `1 + |b|`) and still count as on
/// it, for the mode: clarabel's interior-point tolerance is about 1e-8.
const ACTIVE: f64 = 1e-6;

/// What a barrier keeps the robot away from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    Robot,
    Obstacle,
}

/// One linear barrier constraint `a^T u <= b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Barrier {
    pub a: V2,
    pub b: f64,
    pub source: Source,
}

/// The distances `D` the barriers keep: between robot centres, and from the robot's centre
/// to the sensed obstacle point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keep {
    pub robot: f64,
    pub obstacle: f64,
}

impl Keep {
    /// `cbf`'s: `D` for both (the scenario's `barrier_distance`).
    pub fn cbf(params: &ControllerParams) -> Self {
        Self {
            robot: params.barrier_distance,
            obstacle: params.barrier_distance,
        }
    }
}

impl Barrier {
    /// `-2 (x - q)^T u <= share * gamma * h`, `h = |x - q|^2 - D^2`, for `x - q = delta`.
    fn new(delta: V2, share: f64, gamma: f64, keep: f64, source: Source) -> Self {
        let h = delta.norm_squared() - keep * keep;
        Self {
            a: delta * -2.0,
            b: share * gamma * h,
            source,
        }
    }

    fn slack(&self, u: V2) -> f64 {
        self.b - self.a.dot(&u)
    }

    fn holds(&self, u: V2) -> bool {
        self.slack(u) >= 0.0
    }

    fn is_active(&self, u: V2) -> bool {
        self.slack(u) <= ACTIVE * (1.0 + self.b.abs())
    }
}

/// The barriers of one tick, from the robot's sensing only.
#[derive(Debug, Clone, Copy, Default)]
pub struct Barriers {
    list: [Option<Barrier>; MAX_BARRIERS],
}

impl Barriers {
    /// Half of every sensed robot's pair constraint (Eq. 13, `alpha = 1/2`) and all of the
    /// sensed obstacle point's. Inside an obstacle (a contact already) the point is taken
    /// on the outward side (`x - p = |distance| n`), so the constraint asks the robot out,
    /// not deeper in.
    pub fn sensed(gamma: f64, keep: Keep, p: &Perception) -> Self {
        let mut list = [None; MAX_BARRIERS];
        let robots = p.neighbours.iter().flatten().map(|t: &AvoidTask| {
            Barrier::new(t.r * t.distance, 0.5, gamma, keep.robot, Source::Robot)
        });
        let obstacle = p.obstacle.map(|o| {
            let delta = o.r * o.distance.abs();
            Barrier::new(delta, 1.0, gamma, keep.obstacle, Source::Obstacle)
        });
        for (slot, b) in list.iter_mut().zip(robots.chain(obstacle)) {
            *slot = Some(b);
        }
        Self { list }
    }

    pub fn iter(&self) -> impl Iterator<Item = &Barrier> + '_ {
        self.list.iter().flatten()
    }

    /// The mode naming what the barrier changed: nothing (go-to-goal), robots, the obstacle
    /// or both.
    fn mode(&self, u: V2) -> Mode {
        let active = |s| self.iter().any(|b| b.source == s && b.is_active(u));
        match (active(Source::Obstacle), active(Source::Robot)) {
            (false, false) => Mode::GoToGoal,
            (true, false) => Mode::AvoidObstacle,
            (false, true) => Mode::AvoidRobot,
            (true, true) => Mode::AvoidObstacleRobot,
        }
    }
}

/// The QP's answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Filtered {
    /// `u0` satisfies every constraint: it is the minimiser itself, no solve needed.
    Unchanged(V2),
    /// The solver's minimiser (within `max_speed`).
    Solved(V2),
    /// No velocity satisfies the constraints, or the solver failed: stop.
    Infeasible,
}

impl Filtered {
    /// The velocity to command: zero when infeasible.
    pub fn velocity(self) -> V2 {
        match self {
            Filtered::Unchanged(u) | Filtered::Solved(u) => u,
            Filtered::Infeasible => V2::zeros(),
        }
    }
}

/// `min |u - u0|^2` s.t. every barrier and `|u| <= max_speed`. `u0` is saturated first, so
/// an unconstrained robot keeps exactly its nominal velocity (and skips the solver).
pub fn filter(u0: V2, barriers: &Barriers, max_speed: f64) -> Filtered {
    let u0 = saturate(u0, max_speed);
    let finite = barriers
        .iter()
        .all(|b| b.a.iter().all(|v| v.is_finite()) && b.b.is_finite());
    if !finite || !max_speed.is_finite() {
        return Filtered::Infeasible;
    }
    if barriers.iter().all(|b| b.holds(u0)) {
        return Filtered::Unchanged(u0);
    }
    match exact::solve(u0, barriers, max_speed) {
        Some(u) => Filtered::Solved(saturate(u, max_speed)),
        None => Filtered::Infeasible,
    }
}

/// The same QP solved by `clarabel`: the reference the exact solver is tested against (it
/// was `filter`'s solver first; the exact one is about 100 times faster per solve).
#[cfg(test)]
pub fn filter_clarabel(u0: V2, barriers: &Barriers, max_speed: f64) -> Filtered {
    let u0 = saturate(u0, max_speed);
    if barriers.iter().all(|b| b.holds(u0)) {
        return Filtered::Unchanged(u0);
    }
    match solve(u0, barriers, max_speed) {
        Some(u) => Filtered::Solved(saturate(u, max_speed)),
        None => Filtered::Infeasible,
    }
}

#[cfg(test)]
/// The QP in clarabel's form: `min 1/2 u^T P u + q^T u` s.t. `A u + s = b`, `s` in
/// `R+^m x SOC(3)`, with `P = I`, `q = -u0` (the same minimiser as `|u - u0|^2`), the
/// barrier rows `a_k^T u + s_k = b_k`, and the cone rows `s = (max_speed, u_x, u_y)`.
fn solve(u0: V2, barriers: &Barriers, max_speed: f64) -> Option<V2> {
    let rows: Vec<&Barrier> = barriers.iter().collect();
    let m = rows.len();
    let p = CscMatrix::new(2, 2, vec![0, 1, 2], vec![0, 1], vec![1.0, 1.0]);
    let q = [-u0.x, -u0.y];
    // Column-major: column 0 holds a_k.x and the cone's -1 for u_x, column 1 a_k.y and -1.
    let mut rowval = Vec::with_capacity(2 * m + 2);
    let mut nzval = Vec::with_capacity(2 * m + 2);
    for axis in 0..2 {
        for (k, b) in rows.iter().enumerate() {
            rowval.push(k);
            nzval.push(b.a[axis]);
        }
        rowval.push(m + 1 + axis);
        nzval.push(-1.0);
    }
    let a = CscMatrix::new(m + 3, 2, vec![0, m + 1, 2 * m + 2], rowval, nzval);
    let mut rhs: Vec<f64> = rows.iter().map(|b| b.b).collect();
    rhs.extend([max_speed, 0.0, 0.0]);
    let cones = [
        SupportedConeT::NonnegativeConeT(m),
        SupportedConeT::SecondOrderConeT(3),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .ok()?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &rhs, &cones, settings).ok()?;
    solver.solve();
    let x = &solver.solution.x;
    let u = V2::new(*x.first()?, *x.get(1)?);
    let solved = matches!(
        solver.solution.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    );
    (solved && u.iter().all(|v| v.is_finite())).then_some(u)
}

/// One `cbf` step: go-to-goal `k_gtg (c - x)` (Eq. 19) filtered by the barrier certificate.
pub fn cbf(params: &ControllerParams, p: &Perception) -> (V2, Mode) {
    let barriers = Barriers::sensed(params.gamma, Keep::cbf(params), p);
    let filtered = filter(p.u_gtg(params), &barriers, params.max_speed);
    let mode = match filtered {
        Filtered::Unchanged(_) => Mode::GoToGoal,
        Filtered::Solved(u) => barriers.mode(u),
        Filtered::Infeasible => Mode::BarrierStop,
    };
    (filtered.velocity(), mode)
}

/// The barrier certificate as the last stage of another controller: its velocity `u0` is
/// kept where it is safe and minimally changed where it is not; the controller's mode is
/// kept, except that an infeasible QP stops the robot in [`Mode::BarrierStop`].
pub fn safety_filter(u0: V2, mode: Mode, barriers: &Barriers, max_speed: f64) -> (V2, Mode) {
    match filter(u0, barriers, max_speed) {
        Filtered::Infeasible => (V2::zeros(), Mode::BarrierStop),
        f => (f.velocity(), mode),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> ControllerParams {
        ControllerParams {
            gamma: 2.0,
            barrier_distance: 2.0,
            max_speed: 3.0,
            ..ControllerParams::default()
        }
    }

    fn barriers(list: &[Barrier]) -> Barriers {
        let mut b = Barriers::default();
        for (slot, x) in b.list.iter_mut().zip(list) {
            *slot = Some(*x);
        }
        b
    }

    fn robot_at(delta: V2) -> Barrier {
        Barrier::new(delta, 0.5, 2.0, 2.0, Source::Robot)
    }

    /// The exact solver's answer, checked against clarabel's on the same hand-solved case.
    fn both(u0: V2, b: &Barriers, vmax: f64) -> Filtered {
        let (x, y) = (filter(u0, b, vmax), filter_clarabel(u0, b, vmax));
        match (x, y) {
            (Filtered::Solved(p), Filtered::Solved(q)) => assert!(close(p, q), "{p:?} {q:?}"),
            _ => assert_eq!(x, y),
        }
        x
    }

    fn close(a: V2, b: V2) -> bool {
        (a - b).norm() < 1e-6
    }

    #[test]
    fn none_active_keeps_the_nominal_velocity_exactly() {
        // A robot 3 to the left (x - x_j = (3, 0)): h = 5, so a^T u = -6 u_x <= 5.
        let b = barriers(&[robot_at(V2::new(3.0, 0.0))]);
        let u0 = V2::new(0.5, 1.0);
        assert_eq!(both(u0, &b, 3.0), Filtered::Unchanged(u0));
    }

    #[test]
    fn one_active_projects_onto_its_line() {
        // Robot j 3 to the right: x - x_j = (-3, 0), h = 5, constraint 6 u_x <= 0.5 * 2 * 5
        // = 5, u_x <= 5/6. Nominal (2, 1) projects onto u_x = 5/6, u_y = 1.
        let b = barriers(&[robot_at(V2::new(-3.0, 0.0))]);
        let u = both(V2::new(2.0, 1.0), &b, 3.0);
        let Filtered::Solved(u) = u else {
            panic!("expected a solve, got {u:?}")
        };
        assert!(close(u, V2::new(5.0 / 6.0, 1.0)), "{u:?}");
    }

    #[test]
    fn two_active_meet_at_the_corner() {
        // Robots to the right (-3, 0) and above (0, -3): u_x <= 5/6 and u_y <= 5/6. Nominal
        // (2, 2) lies beyond both: the minimiser is their corner.
        let b = barriers(&[robot_at(V2::new(-3.0, 0.0)), robot_at(V2::new(0.0, -3.0))]);
        let Filtered::Solved(u) = both(V2::new(2.0, 2.0), &b, 3.0) else {
            panic!("expected a solve")
        };
        assert!(close(u, V2::new(5.0 / 6.0, 5.0 / 6.0)), "{u:?}");
        assert_eq!(b.mode(u), Mode::AvoidRobot);
    }

    #[test]
    fn the_speed_cone_and_one_barrier() {
        // Obstacle point 2.5 to the right, full responsibility: x - p = (-2.5, 0),
        // h = 2.25, 5 u_x <= 2 * 2.25 = 4.5, u_x <= 0.9. Nominal (3, 3) saturates to
        // (3, 3)/sqrt 2 = (2.12, 2.12); the minimiser on u_x = 0.9 is (0.9, 2.12), inside
        // the cone (|u| = 2.30 < 3).
        let o = Barrier::new(V2::new(-2.5, 0.0), 1.0, 2.0, 2.0, Source::Obstacle);
        let b = barriers(&[o]);
        let Filtered::Solved(u) = both(V2::new(3.0, 3.0), &b, 3.0) else {
            panic!("expected a solve")
        };
        let s = 3.0 / 2f64.sqrt();
        assert!(close(u, V2::new(0.9, s)), "{u:?}");
        assert_eq!(b.mode(u), Mode::AvoidObstacle);
    }

    #[test]
    fn the_speed_bound_is_active_against_a_barrier() {
        // Constraint u_x >= 2.5 (a robot 3 to the right with h < 0 pushing away: x - x_j =
        // (3, 0) scaled so that -6 u_x <= -15) and nominal (0, 3): the minimiser of the
        // distance to (0, 3) on the disc |u| <= 3 with u_x >= 2.5 is (2.5, sqrt(9 - 6.25)).
        let b = barriers(&[Barrier {
            a: V2::new(-6.0, 0.0),
            b: -15.0,
            source: Source::Robot,
        }]);
        let Filtered::Solved(u) = both(V2::new(0.0, 3.0), &b, 3.0) else {
            panic!("expected a solve")
        };
        assert!(close(u, V2::new(2.5, (9.0f64 - 6.25).sqrt())), "{u:?}");
    }

    #[test]
    fn infeasible_stops() {
        // u_x >= 1 and u_x <= -1: no velocity at all.
        let b = barriers(&[
            Barrier {
                a: V2::new(-1.0, 0.0),
                b: -1.0,
                source: Source::Robot,
            },
            Barrier {
                a: V2::new(1.0, 0.0),
                b: -1.0,
                source: Source::Robot,
            },
        ]);
        let f = both(V2::new(1.0, 0.0), &b, 3.0);
        assert_eq!(f, Filtered::Infeasible);
        assert_eq!(f.velocity(), V2::zeros());
        // Also infeasible through the speed bound alone: u_x >= 4 with |u| <= 3.
        let b = barriers(&[Barrier {
            a: V2::new(-1.0, 0.0),
            b: -4.0,
            source: Source::Obstacle,
        }]);
        assert_eq!(both(V2::new(1.0, 0.0), &b, 3.0), Filtered::Infeasible);
    }

    #[test]
    fn non_finite_input_stops_without_the_solver() {
        let b = barriers(&[Barrier {
            a: V2::new(f64::NAN, 0.0),
            b: 1.0,
            source: Source::Robot,
        }]);
        assert_eq!(both(V2::new(1.0, 0.0), &b, 3.0), Filtered::Infeasible);
    }

    #[test]
    fn inside_an_obstacle_the_barrier_asks_the_robot_out() {
        // Sensed 0.3 inside (distance -0.3, outward normal +y): the constraint must push
        // along +y, not deeper. h = 0.09 - 4, so with gamma = 0.2 it asks u_y >= 1.30.
        let p = Perception {
            x: V2::zeros(),
            goal: V2::new(0.0, -10.0),
            obstacle: Some(AvoidTask {
                r: V2::new(0.0, 1.0),
                distance: -0.3,
            }),
            neighbour: None,
            neighbours: [None; MAX_NEIGHBOURS],
            velocities: [V2::zeros(); MAX_NEIGHBOURS],
        };
        let params = ControllerParams {
            gamma: 0.2,
            ..params()
        };
        let (u, mode) = cbf(&params, &p);
        assert!(u.y >= 0.2 * 3.91 / 0.6 - 1e-6, "{u:?}");
        assert_eq!(mode, Mode::AvoidObstacle);
    }
}
