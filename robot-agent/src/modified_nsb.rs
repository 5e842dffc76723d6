//! The paper's modified NSB (Section 5): four modes and the follow-wall behaviour.

use crate::follow_wall::FollowWall;
use crate::perception::Perception;
use crate::tasks::AvoidTask;
use crate::vector::V2;
use shared_types::{Circulation, ControllerParams, Mode};

/// One tick of the modified NSB. Returns the velocity, the mode and the follow-wall memory
/// for the next tick.
///
/// | mode | sensed within `d` | velocity |
/// |---|---|---|
/// | 1 go-to-goal | nothing | `u_GTG` |
/// | 2 follow-wall | obstacle | `u_FW` (Eqs. 37-39) |
/// | 3 follow-wall-avoid-robot | obstacle and robot | `u_FW + N(p_ob) u_OA(p_nb)` |
/// | 4 avoid-robot | robot | `u_OA(p_nb) + N(p_nb) u_GTG` |
///
/// Follow-wall starts when an obstacle is within `d` with the goal behind it and lasts until
/// Eq. 40 holds (or no obstacle is sensed at all); while following, the wall is the nearest
/// obstacle within the sensing range. Outside follow-wall an obstacle within `d` keeps the top
/// priority one-sidedly: `u_OA(p_ob) + N(p_ob) v_mode` only if `v_mode` points closer, else
/// `u_OA(p_ob) + v_mode` (projecting out a velocity that already points away would stall on
/// the `d` boundary). Those ticks are recorded as `avoid-obstacle(-robot)`.
pub fn modified_nsb(
    params: &ControllerParams,
    p: &Perception,
    follow: Option<FollowWall>,
) -> (V2, Mode, Option<FollowWall>) {
    let d = params.safe_distance;
    let gtg = p.u_gtg(params);
    let dist_to_goal = p.dist_to_goal();
    let nb = p.neighbour.filter(|t| t.is_active(d));

    let follow = next_follow(params.circulation, follow, p, gtg, dist_to_goal, d);

    if let (Some(f), Some(wall)) = (follow, p.obstacle) {
        let u_fw = f.velocity(params, &wall);
        return match nb {
            Some(nb) => (
                u_fw + wall.project(nb.velocity(params.lambda_ob, d)),
                Mode::FollowWallAvoidRobot,
                follow,
            ),
            None => (u_fw, Mode::FollowWall, follow),
        };
    }

    let (v_mode, robot_near) = match nb {
        Some(nb) => (nb.velocity(params.lambda_ob, d) + nb.project(gtg), true),
        None => (gtg, false),
    };
    let (v, mode) = with_obstacle_priority(params, p, v_mode, robot_near);
    (v, mode, None)
}

/// Mode switching (Sec. 5, Eq. 40): keep, leave or enter follow-wall, entering with the
/// direction `rule` gives. Shared by `robust-nsb`, which passes its own rule.
pub(crate) fn next_follow(
    rule: Circulation,
    follow: Option<FollowWall>,
    p: &Perception,
    gtg: V2,
    dist_to_goal: f64,
    d: f64,
) -> Option<FollowWall> {
    match (follow, p.obstacle) {
        (Some(_), None) => None,
        (Some(f), Some(wall)) if f.may_leave(&wall, gtg, dist_to_goal) => None,
        (Some(f), Some(_)) => Some(f),
        (None, Some(wall)) if FollowWall::should_enter(&wall, d, gtg) => {
            Some(FollowWall::start(rule, &wall, gtg, dist_to_goal))
        }
        (None, _) => None,
    }
}

/// Outside follow-wall: the mode-1 or mode-4 velocity `v_mode` under the one-sided obstacle
/// priority when an obstacle is within `d`, with the mode to record. Shared by `robust-nsb`.
pub(crate) fn with_obstacle_priority(
    params: &ControllerParams,
    p: &Perception,
    v_mode: V2,
    robot_near: bool,
) -> (V2, Mode) {
    match p.obstacle.filter(|t| t.is_active(params.safe_distance)) {
        Some(ob) => {
            let mode = if robot_near {
                Mode::AvoidObstacleRobot
            } else {
                Mode::AvoidObstacle
            };
            (one_sided_priority(params, &ob, v_mode), mode)
        }
        None => {
            let mode = if robot_near {
                Mode::AvoidRobot
            } else {
                Mode::GoToGoal
            };
            (v_mode, mode)
        }
    }
}

/// Obstacle avoidance on top of a mode-1 or mode-4 velocity, projecting only a velocity
/// that would move closer to the obstacle.
fn one_sided_priority(params: &ControllerParams, ob: &AvoidTask, v_mode: V2) -> V2 {
    let u_oa = ob.velocity(params.lambda_ob, params.safe_distance);
    if ob.r.dot(&v_mode) < 0.0 {
        u_oa + ob.project(v_mode)
    } else {
        u_oa + v_mode
    }
}
