//! The world server: owns the obstacle map and the ground truth, computes each robot's local
//! sensing, applies the agents' commands and measures the run.

pub mod geometry;
pub mod rng;
pub mod scenario;
