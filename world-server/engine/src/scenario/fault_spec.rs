//! The faults of one robot as the scenario states them; `sim::faults` applies them.

use serde::Serialize;

/// The faults of one robot.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct FaultSpec {
    /// The robot acts on sensing this many ticks old.
    pub sensing_delay_ticks: u32,
    /// A command is applied this many ticks after the tick it answers.
    pub command_delay_ticks: u32,
    /// Realtime runs: wall-clock delay before an arrived command may be applied.
    pub extra_delay_ms: f64,
    /// Probability that a command is dropped (the robot holds still; counted).
    pub drop: f64,
    /// Standard deviation of Gaussian noise on every sensed position (own, obstacle point,
    /// neighbours), in grid units.
    pub noise: f64,
    /// Sensing range of this robot, if not the scenario's.
    pub sensing_range: Option<f64>,
}

impl FaultSpec {
    pub fn is_none(&self) -> bool {
        *self == FaultSpec::default()
    }
}
