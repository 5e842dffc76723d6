//! `robust-nsb`: this project's variant of the modified NSB, built to get through the failure
//! modes the paper's rule shows (`docs/controllers.md`, and this project's map
//! benchmark). Every rule uses only the robot's own sensing and state.
//!
//! Differences from `modified-nsb` (which stays as the paper wrote it, for reproduction):
//!
//! 1. **One circulation for everyone.** `circulation = "paper"` becomes clockwise, so robots
//!    meeting a face on both sides of their goal line turn the same way (no head-on deadlock).
//! 2. **Every close robot repels**, not only the nearest: `u_rep = sum_j u_OA(p_j)` over the
//!    sensed robots within `d`, so a robot squeezed between two others is not pushed into
//!    the second by avoiding the first.
//! 3. **One-sided robot priority** (mode 4), like the obstacle's: the goal velocity is
//!    projected onto the nearest robot's null space only when it points towards that robot.
//!    A robot with a neighbour *behind* it keeps going, so a line of robots facing the goal
//!    moves instead of stalling on the `d` boundary (a convoy frozen by its last member).
//! 4. **Sidestep in the circulation's sense** (mode 4): when the goal lies straight behind the
//!    nearest robot, so that projection removes most of the goal velocity, a tangential term
//!    `k_fw / 2 * R(circulation) r` lets the robot pass instead of crawling behind it. Off
//!    within `4 d` of the goal, where robots gather.
//! 5. **Yield on the wall** (modes 2-3): a robot slows its follow-wall speed down behind a
//!    robot ahead of it along the wall that moves on, instead of pushing into it along the
//!    tangent (the repulsion is projected onto the tangent there and can be too weak).
//! 6. **Bodies first on the wall**: a robot closer than `0.75 d` is avoided in full, not only
//!    along the tangent; in a cup's inner corner the tangent projection can leave two
//!    followers nothing to separate them with.
//! 7. The one-sided obstacle priority outside follow-wall is kept from the restatement.
//! 8. **Come to rest where robots gather** (mode 4, within `3 d` of the goal, blended up to
//!    `4 d`): the goal velocity is summed with the repulsions instead of projected into the
//!    nearest robot's null space. The projection leaves a tangential goal component that keeps
//!    a crowd circling for ever; the sum is the gradient of one potential shared by the swarm,
//!    so the crowd settles (docs/settling.md). The same behind robots at rest towards the
//!    goal, however far out the crowd reaches (docs/controllers.md, rule 8).
//! 9. **A barrier certificate last** (every mode): the velocity of rules 1-8 goes through
//!    the safety filter of `cbf` (Wang, Ames & Egerstedt 2017), with robot centres kept
//!    `0.6 d` apart and `0.35 d` from the sensed obstacle point, so the filter leaves the law
//!    alone except right before a contact (docs/controllers.md says when it cannot collide).

use crate::cbf::{Barriers, Keep, safety_filter};
use crate::follow_wall::{FollowWall, Turn};
use crate::modified_nsb::{next_follow, with_obstacle_priority};
use crate::perception::Perception;
use crate::tasks::AvoidTask;
use crate::vector::{V2, rot_ccw, rot_cw};
use shared_types::{Circulation, ControllerParams, Mode};

/// Share of the goal velocity below which a robot counts as blocked by its neighbour.
const BLOCKED: f64 = 0.3;
/// Closer than this share of `d`, another robot is avoided in full even along a wall.
const BODIES_FIRST: f64 = 0.75;
/// Within this many `d` of the goal the goal velocity is summed, not projected (gathering).
const GATHER_INNER: f64 = 3.0;
/// Beyond this many `d` of the goal the NSB projection applies in full (but behind robots at
/// rest, [`resting_ahead`]).
const GATHER_OUTER: f64 = 4.0;
/// A sensed robot slower than this share of the top speed is at rest...
const REST_SLOW: f64 = 0.05;
/// ...and one faster than this share is moving (blended in between).
const REST_MOVING: f64 = 0.15;
/// Within this many `d` of the goal one robot at rest ahead marks the crowd's rim...
const CROWD_ONE: f64 = 8.0;
/// ...beyond this many it takes two (blended in between).
const CROWD_TWO: f64 = 10.0;
/// The safety filter keeps robot centres this many `d` apart: past the bodies' contact
/// (`2 radius`, 0.5 d on the shipped maps) and inside the `d` the NSB laws work at.
const KEEP_ROBOT: f64 = 0.6;
/// ... and centres this many `d` from the sensed obstacle point (contact at `radius`, 0.25 d).
const KEEP_OBSTACLE: f64 = 0.35;

/// Rules 1-8 and the safety filter after them (rule 9).
pub fn robust_nsb(
    params: &ControllerParams,
    p: &Perception,
    follow: Option<FollowWall>,
) -> (V2, Mode, Option<FollowWall>) {
    let (v, mode, follow) = nominal(params, p, follow);
    let d = params.safe_distance;
    let keep = Keep {
        robot: KEEP_ROBOT * d,
        obstacle: KEEP_OBSTACLE * d,
    };
    let barriers = Barriers::sensed(params.gamma, keep, p);
    let (v, mode) = safety_filter(v, mode, &barriers, params.max_speed);
    (v, mode, follow)
}

/// Rules 1-8: the law before its safety filter.
fn nominal(
    params: &ControllerParams,
    p: &Perception,
    follow: Option<FollowWall>,
) -> (V2, Mode, Option<FollowWall>) {
    let d = params.safe_distance;
    let rule = match params.circulation {
        Circulation::Paper => Circulation::Clockwise,
        c => c,
    };
    let turn = if rule == Circulation::Clockwise {
        Turn::Clockwise
    } else {
        Turn::CounterClockwise
    };
    let gtg = p.u_gtg(params);
    let dist_to_goal = p.dist_to_goal();
    let close = || p.neighbours.iter().flatten().filter(|t| t.is_active(d));
    let u_rep: V2 = close().map(|t| t.velocity(params.lambda_ob, d)).sum();
    let nearest = close().next().copied();

    let follow = next_follow(rule, follow, p, gtg, dist_to_goal, d);

    if let (Some(f), Some(wall)) = (follow, p.obstacle) {
        let tangent = f.turn.tangent(wall.r);
        let yield_factor = wall_yield(params, p, tangent);
        let u_fw = tangent * (params.k_fw * yield_factor) + wall.velocity(params.lambda_ob, d);
        return match nearest {
            // Bodies first: a robot about to touch is avoided in full, not only along the wall.
            Some(nb) if nb.distance < BODIES_FIRST * d => {
                (u_fw + u_rep, Mode::FollowWallAvoidRobot, follow)
            }
            Some(_) => (
                u_fw + wall.project(u_rep),
                Mode::FollowWallAvoidRobot,
                follow,
            ),
            None => (u_fw, Mode::FollowWall, follow),
        };
    }

    let (v_mode, robot_near) = match nearest {
        Some(nb) => (
            u_rep + gathering_goal(params, p, &nb, gtg, dist_to_goal, turn),
            true,
        ),
        None => (gtg, false),
    };
    let (v, mode) = with_obstacle_priority(params, p, v_mode, robot_near);
    (v, mode, None)
}

/// Rule 5: the share of its follow-wall speed a robot keeps behind a robot ahead of it along
/// the wall (the direction from that robot to this one points backwards): none at `d / 2`,
/// all at `d`. Only a robot ahead that moves along the wall the same way is yielded to
/// (blended in over `REST_SLOW` of the top speed): two followers that face each other on
/// the walls of a cup would otherwise each wait for the other for ever.
fn wall_yield(params: &ControllerParams, p: &Perception, tangent: V2) -> f64 {
    let d = params.safe_distance;
    p.neighbours
        .iter()
        .zip(&p.velocities)
        .filter_map(|(t, v)| {
            t.filter(|t| t.is_active(d) && t.r.dot(&tangent) < -0.5)
                .map(|t| (t, v))
        })
        .map(|(t, v)| {
            let keep = ((t.distance - 0.5 * d) / (0.5 * d)).clamp(0.0, 1.0);
            let leading = (v.dot(&tangent) / (REST_SLOW * params.max_speed)).clamp(0.0, 1.0);
            1.0 - (1.0 - keep) * leading
        })
        .fold(1.0, f64::min)
}

/// Where robots gather (`GATHER_INNER d` to `GATHER_OUTER d` from the goal) the goal velocity
/// stops being projected and is summed with the repulsions instead, blended in between so
/// the law stays continuous. Inside, every robot then moves along `-grad V` of one shared
/// potential `V = sum_i k/2 |x_i - c|^2 + sum_{pairs within d} lambda/2 (d - |x_i - x_j|)^2`
/// (`u_OA` is exactly that pair term's gradient), so `V` falls every tick and the crowd
/// comes to rest; the null-space projection instead keeps the tangential part of the goal
/// velocity alive against the nearest robot forever (see docs/settling.md).
///
/// A crowd that has come to rest grows outwards past any fixed radius (128 robots reach
/// 5 `d` from the goal), so the sum also applies behind robots at rest towards the goal
/// ([`resting_ahead`]): the crowd settles ring by ring from its core outwards.
fn gathering_goal(
    params: &ControllerParams,
    p: &Perception,
    nb: &AvoidTask,
    gtg: V2,
    dist_to_goal: f64,
    turn: Turn,
) -> V2 {
    let d = params.safe_distance;
    let far =
        ((dist_to_goal - GATHER_INNER * d) / ((GATHER_OUTER - GATHER_INNER) * d)).clamp(0.0, 1.0);
    let w = far.min(1.0 - resting_ahead(params, p, gtg));
    if w == 0.0 {
        return gtg;
    }
    gtg + (goal_past(params, nb, gtg, dist_to_goal, turn) - gtg) * w
}

/// How much robots within `d` lie at rest between this robot and the goal: per sensed
/// robot, 1 within 45 degrees of the goal direction falling to 0 at 90 degrees, times 1 below
/// `REST_SLOW` of the top speed falling to 0 at `REST_MOVING`. Within `CROWD_ONE d` of the
/// goal the largest over the close robots counts; beyond `CROWD_TWO d` the second largest
/// (blended in between): far out, one robot at rest in the way (a dead agent, the last of a
/// convoy) is to be passed with rule 4's sidestep, not queued behind, while a robot on the
/// rim of a large crowd at rest sits between two of it. Only sensed positions and
/// velocities (continuous in both, so the law stays continuous).
fn resting_ahead(params: &ControllerParams, p: &Perception, gtg: V2) -> f64 {
    let d = params.safe_distance;
    let Some(dir) = gtg.try_normalize(1e-12) else {
        return 0.0;
    };
    let vmax = params.max_speed;
    let best = p
        .neighbours
        .iter()
        .zip(&p.velocities)
        .filter_map(|(t, v)| t.filter(|t| t.is_active(d)).map(|t| (t, v)))
        .map(|(t, v)| {
            let ahead = (-t.r.dot(&dir) * std::f64::consts::SQRT_2).clamp(0.0, 1.0);
            let rest = ((REST_MOVING * vmax - v.norm()) / ((REST_MOVING - REST_SLOW) * vmax))
                .clamp(0.0, 1.0);
            ahead * rest
        })
        .fold([0.0, 0.0], |[first, second], r: f64| {
            if r > first {
                [r, first]
            } else {
                [first, second.max(r)]
            }
        });
    let [one, two] = best;
    let near = ((CROWD_TWO * d - p.dist_to_goal()) / ((CROWD_TWO - CROWD_ONE) * d)).clamp(0.0, 1.0);
    two + (one - two) * near
}

/// The goal velocity next to robot `nb`: projected only when it points towards `nb`, with a
/// sidestep when that leaves too little of it.
fn goal_past(
    params: &ControllerParams,
    nb: &AvoidTask,
    gtg: V2,
    dist_to_goal: f64,
    turn: Turn,
) -> V2 {
    if nb.r.dot(&gtg) >= 0.0 {
        return gtg;
    }
    let projected = nb.project(gtg);
    let far_from_goal = dist_to_goal > 4.0 * params.safe_distance;
    if far_from_goal && projected.norm() < BLOCKED * gtg.norm() {
        let side = match turn {
            Turn::Clockwise => rot_cw(nb.r),
            Turn::CounterClockwise => rot_ccw(nb.r),
        };
        projected + side * (0.5 * params.k_fw)
    } else {
        projected
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{ControllerState, decide};
    use shared_types::{
        AgentConfig, ControllerKind, MAX_NEIGHBOURS, Point2, SensedObstacle, Sensing,
    };

    fn cfg(goal: Point2) -> AgentConfig {
        AgentConfig {
            robot_id: 0,
            _reserved: 0,
            goal,
            params: ControllerParams {
                kind: ControllerKind::RobustNsb,
                ..ControllerParams::default()
            },
        }
    }

    fn sensing(x: Point2, neighbours: &[Point2]) -> Sensing {
        let mut s = Sensing {
            position: x,
            ..Sensing::default()
        };
        for (slot, n) in s
            .neighbours
            .iter_mut()
            .zip(neighbours.iter().take(MAX_NEIGHBOURS))
        {
            *slot = *n;
        }
        s.neighbour_count = neighbours.len() as u32;
        s
    }

    fn run(kind: ControllerKind, s: &Sensing, goal: Point2) -> (Point2, Mode) {
        let mut c = cfg(goal);
        c.params.kind = kind;
        let (d, _) = decide(&c, &ControllerState::default(), s);
        (d.velocity, d.mode)
    }

    #[test]
    fn a_robot_behind_does_not_hold_the_front_robot() {
        // Goal ahead (+x), a robot 1.9 behind: modified NSB projects the goal velocity out.
        let s = sensing(Point2::new(10.0, 0.0), &[Point2::new(8.1, 0.0)]);
        let goal = Point2::new(50.0, 0.0);
        let (v_paper, _) = run(ControllerKind::ModifiedNsb, &s, goal);
        assert!(v_paper.x < 1.0, "modified NSB crawls: {v_paper:?}");
        let (v, mode) = run(ControllerKind::RobustNsb, &s, goal);
        assert_eq!(mode, Mode::AvoidRobot);
        assert!(v.x > 2.9, "robust keeps going: {v:?}");
    }

    #[test]
    fn a_blocked_robot_sidesteps_with_the_circulation() {
        // The goal straight behind a robot 1.9 ahead: pass it clockwise, as around an
        // obstacle (coming from the west, clockwise around it is north).
        let s = sensing(Point2::new(10.0, 0.0), &[Point2::new(11.9, 0.0)]);
        let (v, _) = run(ControllerKind::RobustNsb, &s, Point2::new(50.0, 0.0));
        assert!(v.y > 0.5, "sidestep: {v:?}");
        let (v_paper, _) = run(ControllerKind::ModifiedNsb, &s, Point2::new(50.0, 0.0));
        assert!(
            v_paper.y.abs() < 1e-9,
            "modified NSB has no sidestep: {v_paper:?}"
        );
    }

    #[test]
    fn every_close_robot_repels() {
        // Two robots on either side, the nearer on the left: the right one still pushes.
        let s = sensing(
            Point2::new(0.0, 0.0),
            &[Point2::new(0.0, 1.2), Point2::new(0.0, -1.3)],
        );
        let (v, _) = run(ControllerKind::RobustNsb, &s, Point2::new(0.0, 0.0));
        let (v_paper, _) = run(ControllerKind::ModifiedNsb, &s, Point2::new(0.0, 0.0));
        assert!(
            v.y.abs() < v_paper.y.abs(),
            "opposing pushes cancel: {v:?} vs {v_paper:?}"
        );
    }

    #[test]
    fn a_follower_yields_to_the_robot_ahead_on_the_wall() {
        // Following a top face clockwise (+x) with a robot 1.1 ahead on the wall, moving on
        // along it.
        let mut s = sensing(Point2::new(40.0, 62.0), &[Point2::new(41.1, 62.0)]);
        s.neighbour_velocities[0] = Point2::new(1.0, 0.0);
        s.has_obstacle = 1;
        s.obstacle = SensedObstacle {
            point: Point2::new(40.0, 60.0),
            normal: Point2::new(0.0, 1.0),
            distance: 2.0,
        };
        let c = cfg(Point2::new(40.0, 20.0));
        let state = ControllerState {
            follow: Some(FollowWall {
                turn: Turn::Clockwise,
                chi: 42.0,
            }),
            ..ControllerState::default()
        };
        let (d, _) = decide(&c, &state, &s);
        assert!(
            d.velocity.x < 0.5,
            "slows down instead of pushing into it: {:?}",
            d.velocity
        );
        let mut paper = c;
        paper.params.kind = ControllerKind::ModifiedNsb;
        let (dp, _) = decide(&paper, &state, &s);
        assert!(dp.velocity.x > d.velocity.x);
    }

    #[test]
    fn near_the_goal_the_goal_velocity_is_summed_not_projected() {
        // Goal 2 units away (+x, inside 3 d), a robot 1.5 ahead and 1 to the side: modified
        // NSB keeps the tangential part of the projected goal velocity (the crowd slides);
        // robust adds the repulsion to the full goal velocity (gradient of one potential).
        let x = Point2::new(10.0, 0.0);
        let nb = Point2::new(11.5, 1.0);
        let goal = Point2::new(12.0, 0.0);
        let s = sensing(x, &[nb]);
        let (v, mode) = run(ControllerKind::RobustNsb, &s, goal);
        assert_eq!(mode, Mode::AvoidRobot);
        let t = AvoidTask::from_robot(crate::vector::to_vec(x), crate::vector::to_vec(nb), 0);
        let expected = V2::new(2.0, 0.0) + t.velocity(5.0, 2.0);
        assert!(
            (crate::vector::to_vec(v) - expected).norm() < 1e-12,
            "{v:?}"
        );
        let (vp, _) = run(ControllerKind::ModifiedNsb, &s, goal);
        assert!((crate::vector::to_vec(vp) - expected).norm() > 0.1);
    }

    #[test]
    fn the_paper_setting_means_one_shared_clockwise_rule() {
        // At a top face left of the goal line the paper rule turns clockwise, right of it
        // counter-clockwise; robust turns clockwise on both sides.
        for x in [38.0, 42.0] {
            let mut s = sensing(Point2::new(x, 61.9), &[]);
            s.has_obstacle = 1;
            s.obstacle = SensedObstacle {
                point: Point2::new(x, 60.0),
                normal: Point2::new(0.0, 1.0),
                distance: 1.9,
            };
            let (_, next) = decide(
                &cfg(Point2::new(40.0, 20.0)),
                &ControllerState::default(),
                &s,
            );
            assert_eq!(next.follow.unwrap().turn, Turn::Clockwise, "x = {x}");
        }
    }

    /// The wall follower of the test above, its state and its goal.
    fn on_the_top_face(neighbour: Point2, velocity: Point2) -> Point2 {
        let mut s = sensing(Point2::new(40.0, 62.0), &[neighbour]);
        s.neighbour_velocities[0] = velocity;
        s.has_obstacle = 1;
        s.obstacle = SensedObstacle {
            point: Point2::new(40.0, 60.0),
            normal: Point2::new(0.0, 1.0),
            distance: 2.0,
        };
        let state = ControllerState {
            follow: Some(FollowWall {
                turn: Turn::Clockwise,
                chi: 42.0,
            }),
            ..ControllerState::default()
        };
        decide(&cfg(Point2::new(40.0, 20.0)), &state, &s).0.velocity
    }

    /// Two followers facing each other on a cup's walls, both at rest: yielding to a robot
    /// ahead that does not move on would hold both for ever (a 128-robot crowd map did), so
    /// only a robot moving along the wall the same way is yielded to. On the top face,
    /// clockwise runs towards +x; the robot 1.6 ahead is at x = 41.6.
    #[test]
    fn a_follower_does_not_wait_for_a_robot_ahead_at_rest_or_coming_back() {
        let ahead = Point2::new(41.6, 62.0);
        let free = on_the_top_face(Point2::new(35.0, 70.0), Point2::new(0.0, 0.0)).x;
        let moving_on = on_the_top_face(ahead, Point2::new(1.0, 0.0)).x;
        let at_rest = on_the_top_face(ahead, Point2::new(0.0, 0.0)).x;
        let coming = on_the_top_face(ahead, Point2::new(-1.0, 0.0)).x;
        assert!(free > 1.5, "a free follower goes along the face: {free}");
        assert!(
            at_rest > moving_on + 0.5,
            "yields to a leader only: {at_rest} vs {moving_on}"
        );
        assert!((coming - at_rest).abs() < 1e-12, "{coming} vs {at_rest}");
    }

    /// The law before its safety filter, for `sensing` and a goal at `goal`.
    fn nominal_velocity(s: &Sensing, goal: Point2) -> V2 {
        let c = cfg(goal);
        nominal(&c.params, &Perception::new(&c, s), None).0
    }

    /// Far from the goal (beyond 4 d), two robots at rest ahead within d mean the crowd that
    /// gathered reaches this far: the goal velocity is summed with the repulsions (the crowd
    /// comes to rest ring by ring, as 128 robots did not before); with one of them moving
    /// on, or with one robot at rest alone in the way, the NSB projection and its sidestep
    /// apply as before.
    #[test]
    fn behind_robots_at_rest_ahead_the_goal_velocity_is_summed_even_far_from_the_goal() {
        let x = Point2::new(10.0, 0.0);
        let pair = [Point2::new(11.5, 0.8), Point2::new(11.5, -0.9)];
        let goal = Point2::new(30.0, 0.0);
        let xv = crate::vector::to_vec(x);
        let rep: V2 = pair
            .iter()
            .map(|p| AvoidTask::from_robot(xv, crate::vector::to_vec(*p), 0).velocity(5.0, 2.0))
            .sum();
        let sum = V2::new(20.0, 0.0) + rep;
        let mut s = sensing(x, &pair);
        assert!((nominal_velocity(&s, goal) - sum).norm() < 1e-12);
        s.neighbour_velocities[1] = Point2::new(3.0, 0.0);
        assert!(
            (nominal_velocity(&s, goal) - sum).norm() > 1.0,
            "one moves on"
        );
        let alone = sensing(x, &pair[..1]);
        let one = AvoidTask::from_robot(xv, crate::vector::to_vec(pair[0]), 0);
        let alone_sum = V2::new(20.0, 0.0) + one.velocity(5.0, 2.0);
        assert!(
            (nominal_velocity(&alone, goal) - alone_sum).norm() > 1.0,
            "one alone"
        );
    }
}
