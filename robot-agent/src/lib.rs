//! The robot agent's control laws.
//!
//! Every controller is a pure function of one robot's [`Sensing`](shared_types::Sensing),
//! its [`AgentConfig`](shared_types::AgentConfig) (goal and gains) and its own small
//! [`ControllerState`]; it returns a [`Decision`] (velocity and behaviour mode) and the next
//! state. Nothing here can see the map or another robot's state, so the same code runs
//! in-process and inside a separate agent process.

mod cbf;
mod controller;
mod follow_wall;
mod go_to_goal;
#[cfg(feature = "process")]
pub mod link;
mod modified_nsb;
mod nsb;
mod orca;
mod perception;
mod robust_nsb;
#[cfg(feature = "process")]
pub mod runtime;
mod tasks;
#[cfg(feature = "process")]
pub mod transports;
mod vector;
pub mod zenoh_config;
#[cfg(feature = "zenoh")]
pub mod zenoh_link;

pub use controller::{Agent, ControllerState, Decision, decide};
pub use follow_wall::{FollowWall, Turn};
pub use tasks::AvoidTask;
pub use vector::{saturate, to_point, to_vec};
