//! The go-to-goal baseline: no avoidance at all.

use crate::perception::Perception;
use crate::vector::V2;
use shared_types::{ControllerParams, Mode};

/// `v = u_GTG = Lambda_GTG (c - x)` (Eqs. 1 and 19).
pub fn go_to_goal(params: &ControllerParams, p: &Perception) -> (V2, Mode) {
    (p.u_gtg(params), Mode::GoToGoal)
}
