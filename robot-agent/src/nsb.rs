//! Antonelli's hierarchical null-space-based behavioural control, as the paper's baseline.

use crate::perception::Perception;
use crate::vector::V2;
use shared_types::{ControllerParams, Mode};

/// Conventional NSB with priorities obstacle (1) > nearest robot (2) > goal (3):
///
/// `v = u_OA(p_ob) + N(p_ob) (u_OA(p_nb) + N(p_nb) u_GTG)`
///
/// (Eqs. 11, 15, 16, 19; Eq. 20 for a single robot), with inactive tasks (`|x - p| >= d`)
/// dropped. Proposition 1: at a rectangle whose two parallel edges the straight path
/// crosses, this law ends at the point of complete conflict (Eq. 34).
pub fn nsb(params: &ControllerParams, p: &Perception) -> (V2, Mode) {
    let d = params.safe_distance;
    let ob = p.obstacle.filter(|t| t.is_active(d));
    let nb = p.neighbour.filter(|t| t.is_active(d));
    let mut v = p.u_gtg(params);
    if let Some(nb) = nb {
        v = nb.velocity(params.lambda_ob, d) + nb.project(v);
    }
    if let Some(ob) = ob {
        v = ob.velocity(params.lambda_ob, d) + ob.project(v);
    }
    let mode = match (ob.is_some(), nb.is_some()) {
        (false, false) => Mode::GoToGoal,
        (true, false) => Mode::AvoidObstacle,
        (false, true) => Mode::AvoidRobot,
        (true, true) => Mode::AvoidObstacleRobot,
    };
    (v, mode)
}
