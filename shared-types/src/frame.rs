//! What the world server publishes each tick for the recorder: ground truth, what every robot
//! sensed and what its agent commanded. Agents never subscribe to it.

use crate::{Point2, Sensing};
use iceoryx2::prelude::ZeroCopySend;

/// `RobotFrame::flags`: the robot's agent is down.
pub const FLAG_AGENT_DOWN: u32 = 1;
/// `RobotFrame::flags`: the body touches an obstacle.
pub const FLAG_OBSTACLE_CONTACT: u32 = 2;
/// `RobotFrame::flags`: within the reach radius of the rendezvous point.
pub const FLAG_REACHED: u32 = 4;
/// `RobotFrame::flags`: this tick's command was dropped by fault injection.
pub const FLAG_DROPPED: u32 = 8;
/// `RobotFrame::contact_robot` when the body touches no other robot.
pub const NO_ROBOT: u32 = u32::MAX;

/// One robot in one tick.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("rendezvous::RobotFrame")]
pub struct RobotFrame {
    /// What the robot sensed this tick (its position included).
    pub sensing: Sensing,
    /// The velocity its agent commanded (zero when none was valid).
    pub command: Point2,
    /// The velocity applied after saturation.
    pub velocity: Point2,
    /// `Mode as u32`.
    pub mode: u32,
    pub flags: u32,
    /// Smallest id of a robot whose body this one overlaps, or [`NO_ROBOT`].
    pub contact_robot: u32,
    pub _reserved: u32,
}

/// The tick a slice of [`RobotFrame`]s describes.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("rendezvous::FrameHeader")]
pub struct FrameHeader {
    pub tick: u64,
    pub sim_time: f64,
    pub robots: u32,
    pub reached: u32,
    /// Smallest distances so far in the run (finite; see the summary for their meaning).
    pub min_robot_distance: f64,
    pub min_obstacle_distance: f64,
    /// Wall time of the previous tick.
    pub tick_latency_us: f64,
    /// Realtime: mean age of this tick's applied commands, in ticks and microseconds
    /// (0 in lockstep, where every command answers its own tick).
    pub staleness_ticks: f64,
    pub staleness_us: f64,
    /// 1 on the last frame of a run.
    pub last: u32,
    pub _reserved: u32,
}
