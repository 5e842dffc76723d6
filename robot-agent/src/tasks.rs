//! The obstacle-avoidance task of NSB (Eqs. 12-16), used for obstacles and robots alike.

use crate::vector::V2;

/// One avoidance task: keep distance `d` from a point, along the unit direction `r` that
/// points from the point to the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AvoidTask {
    /// `r(p)`: unit vector from the avoided point towards the robot (outward normal for an
    /// obstacle), Eq. 13. Its transpose is the task Jacobian.
    pub r: V2,
    /// `|x - p|` (signed for obstacles: negative inside).
    pub distance: f64,
}

impl AvoidTask {
    /// The task of keeping away from another robot at `p`, seen from `x`. Coincident robots
    /// get a fixed direction derived from `tie` so the result stays finite and repeatable.
    pub fn from_robot(x: V2, p: V2, tie: u32) -> Self {
        let delta = x - p;
        let distance = delta.norm();
        let r = if distance > 1e-12 {
            delta / distance
        } else {
            let a = tie as f64 * 2.399_963_229_728_653; // golden angle
            V2::new(a.cos(), a.sin())
        };
        Self { r, distance }
    }

    /// Active when closer than `d` (Sec. 3: an inactive task gives `u = 0`, `N = I`).
    pub fn is_active(&self, d: f64) -> bool {
        self.distance < d
    }

    /// `u_OA = Lambda_ob (d - |x - p|) r` (Eq. 15).
    pub fn velocity(&self, lambda_ob: f64, d: f64) -> V2 {
        self.r * (lambda_ob * (d - self.distance))
    }

    /// `N v = (I - r r^T) v` (Eq. 16): `v` with its component along `r` removed.
    pub fn project(&self, v: V2) -> V2 {
        v - self.r * self.r.dot(&v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_is_in_the_null_space_of_the_jacobian() {
        let t = AvoidTask::from_robot(V2::new(1.0, 2.0), V2::new(0.0, 0.5), 0);
        let v = t.project(V2::new(3.0, -7.0));
        // J N v = r^T N v = 0 (the recommended numeric check of the null-space property).
        assert!(t.r.dot(&v).abs() < 1e-12);
    }

    #[test]
    fn avoidance_pushes_away_inside_and_vanishes_at_d() {
        let t = AvoidTask::from_robot(V2::new(1.0, 0.0), V2::zeros(), 0);
        assert!(t.velocity(5.0, 2.0).x > 0.0);
        let at_d = AvoidTask {
            r: t.r,
            distance: 2.0,
        };
        assert_eq!(at_d.velocity(5.0, 2.0), V2::zeros());
    }

    #[test]
    fn coincident_robots_get_a_finite_direction() {
        let t = AvoidTask::from_robot(V2::new(1.0, 1.0), V2::new(1.0, 1.0), 3);
        assert!((t.r.norm() - 1.0).abs() < 1e-12);
    }
}
