//! What a robot perceives, in the form every control law reads it.

use crate::tasks::AvoidTask;
use crate::vector::{V2, to_vec};
use shared_types::{AgentConfig, ControllerParams, MAX_NEIGHBOURS, Sensing};

/// What a robot perceives, in the form the control laws use: derived from its sensing and
/// its goal only.
#[derive(Debug, Clone, Copy)]
pub struct Perception {
    pub x: V2,
    pub goal: V2,
    /// Nearest obstacle within the sensing range (not necessarily within `d`).
    pub obstacle: Option<AvoidTask>,
    /// Nearest robot within the sensing range.
    pub neighbour: Option<AvoidTask>,
    /// Every sensed robot, nearest first (`neighbour` is the first).
    pub neighbours: [Option<AvoidTask>; MAX_NEIGHBOURS],
    /// The sensed velocity of each robot in `neighbours` (the one the world applied to it in
    /// the last step); zero where there is none.
    pub velocities: [V2; MAX_NEIGHBOURS],
}

impl Perception {
    pub fn new(config: &AgentConfig, sensing: &Sensing) -> Self {
        let x = to_vec(sensing.position);
        let obstacle = sensing.obstacle().map(|o| AvoidTask {
            r: to_vec(o.normal),
            distance: o.distance,
        });
        let mut neighbours = [None; MAX_NEIGHBOURS];
        for (slot, p) in neighbours.iter_mut().zip(sensing.neighbours()) {
            *slot = Some(AvoidTask::from_robot(x, to_vec(*p), config.robot_id));
        }
        let mut velocities = [V2::zeros(); MAX_NEIGHBOURS];
        for (slot, v) in velocities.iter_mut().zip(sensing.neighbour_velocities()) {
            *slot = to_vec(*v);
        }
        Self {
            x,
            goal: to_vec(config.goal),
            obstacle,
            neighbour: neighbours[0],
            neighbours,
            velocities,
        }
    }

    /// `u_GTG = Lambda_GTG (c - x)` (Eq. 19).
    pub fn u_gtg(&self, params: &ControllerParams) -> V2 {
        (self.goal - self.x) * params.k_gtg
    }

    pub fn dist_to_goal(&self) -> f64 {
        (self.goal - self.x).norm()
    }
}
