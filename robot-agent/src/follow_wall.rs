//! The follow-wall behaviour of the modified NSB (Eqs. 37-40).

use crate::tasks::AvoidTask;
use crate::vector::{V2, rot_ccw, rot_cw};
use shared_types::{Circulation, ControllerParams};

/// Which way a robot goes around an obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Turn {
    /// `R(-pi/2) r`: the obstacle on the robot's right.
    Clockwise,
    /// `R(+pi/2) r`.
    CounterClockwise,
}

/// Follow-wall memory: fixed on entry, kept until the exit test (Eq. 40) holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowWall {
    pub turn: Turn,
    /// `chi`: distance to the goal when following began (Eq. 40).
    pub chi: f64,
}

impl Turn {
    /// The direction rule on entering follow-wall. `paper` is the inner-product test of
    /// Eq. 38: clockwise if `(R(-pi/2) r) . u_GTG > 0`, else counter-clockwise (the tests are
    /// exclusive; an exact tie, at the PCC, takes clockwise).
    pub fn choose(rule: Circulation, wall: &AvoidTask, u_gtg: V2) -> Turn {
        match rule {
            Circulation::Clockwise => Turn::Clockwise,
            Circulation::CounterClockwise => Turn::CounterClockwise,
            Circulation::Paper => {
                if rot_cw(wall.r).dot(&u_gtg) >= 0.0 {
                    Turn::Clockwise
                } else {
                    Turn::CounterClockwise
                }
            }
        }
    }

    pub(crate) fn tangent(self, r: V2) -> V2 {
        match self {
            Turn::Clockwise => rot_cw(r),
            Turn::CounterClockwise => rot_ccw(r),
        }
    }
}

impl FollowWall {
    /// Enter follow-wall: an obstacle within `d` with the goal behind it
    /// (`r(p_ob) . u_GTG <= 0`, Sec. 5 mode 2).
    pub fn should_enter(wall: &AvoidTask, d: f64, u_gtg: V2) -> bool {
        wall.is_active(d) && wall.r.dot(&u_gtg) <= 0.0
    }

    pub fn start(rule: Circulation, wall: &AvoidTask, u_gtg: V2, dist_to_goal: f64) -> Self {
        Self {
            turn: Turn::choose(rule, wall, u_gtg),
            chi: dist_to_goal,
        }
    }

    /// Eq. 40: leave when progress was made (`|x - c| < chi`) and the goal lies away from
    /// the obstacle (`u_OA . u_GTG > 0`, i.e. `r . u_GTG > 0`).
    pub fn may_leave(&self, wall: &AvoidTask, u_gtg: V2, dist_to_goal: f64) -> bool {
        dist_to_goal < self.chi && wall.r.dot(&u_gtg) > 0.0
    }

    /// `u_FW = k_a R(+-pi/2) r + Lambda_ob (d - |x - p_ob|) r`: Eq. 37 with the rotated
    /// *direction* at speed `k_a`, plus the radial term that holds the distance at `d`
    /// (Eq. 37 as written rotates `u_OA`, whose length vanishes at `d`, and would crawl).
    pub fn velocity(&self, params: &ControllerParams, wall: &AvoidTask) -> V2 {
        self.turn.tangent(wall.r) * params.k_fw
            + wall.velocity(params.lambda_ob, params.safe_distance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall_above() -> AvoidTask {
        // Robot above a horizontal face: outward normal +y.
        AvoidTask {
            r: V2::new(0.0, 1.0),
            distance: 1.5,
        }
    }

    #[test]
    fn paper_rule_turns_towards_the_goal_side() {
        let w = wall_above();
        // Goal below and to the right: clockwise (moving +x along the top face).
        assert_eq!(
            Turn::choose(Circulation::Paper, &w, V2::new(1.0, -5.0)),
            Turn::Clockwise
        );
        assert_eq!(
            Turn::choose(Circulation::Paper, &w, V2::new(-1.0, -5.0)),
            Turn::CounterClockwise
        );
        // Exact tie at the PCC: clockwise.
        assert_eq!(
            Turn::choose(Circulation::Paper, &w, V2::new(0.0, -5.0)),
            Turn::Clockwise
        );
    }

    #[test]
    fn fixed_rules_ignore_the_goal() {
        let w = wall_above();
        for g in [V2::new(1.0, -5.0), V2::new(-1.0, -5.0)] {
            assert_eq!(Turn::choose(Circulation::Clockwise, &w, g), Turn::Clockwise);
            assert_eq!(
                Turn::choose(Circulation::CounterClockwise, &w, g),
                Turn::CounterClockwise
            );
        }
    }

    #[test]
    fn follow_velocity_is_tangential_at_d() {
        let p = ControllerParams::default();
        let w = AvoidTask {
            r: V2::new(0.0, 1.0),
            distance: p.safe_distance,
        };
        let f = FollowWall {
            turn: Turn::Clockwise,
            chi: 10.0,
        };
        let v = f.velocity(&p, &w);
        assert!((v - V2::new(p.k_fw, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn entry_needs_goal_behind_the_wall() {
        let w = wall_above();
        assert!(FollowWall::should_enter(&w, 2.0, V2::new(0.0, -1.0)));
        assert!(!FollowWall::should_enter(&w, 2.0, V2::new(0.0, 1.0)));
        assert!(!FollowWall::should_enter(
            &AvoidTask { distance: 2.5, ..w },
            2.0,
            V2::new(0.0, -1.0)
        ));
    }
}
