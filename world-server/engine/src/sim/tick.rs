//! What one tick of the pipeline leaves behind for the observers to read.

use super::metrics::Metrics;
use super::sensing::Frame;
use super::world::Applied;
use crate::scenario::Scenario;
use crate::transport::LinkEvent;
use shared_types::{Mode, Point2, Sensing};

/// What the world made of one robot's command in one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotStep {
    /// The velocity the agent asked for (zero when its command was missed or refused).
    pub commanded: Point2,
    /// What validation made of the command.
    pub applied: Applied,
    /// The velocity the world integrated: after drops, delays and saturation.
    pub velocity: Point2,
    /// Fault injection dropped this tick's command.
    pub dropped: bool,
    /// Realtime runs: the applied command's age in ticks and microseconds.
    pub staleness: Option<(u64, f64)>,
}

impl RobotStep {
    pub const IDLE: RobotStep = RobotStep {
        commanded: Point2::ZERO,
        applied: Applied::Missed,
        velocity: Point2::ZERO,
        dropped: false,
        staleness: None,
    };

    /// The mode the robot moved in (`Missed` without a valid command).
    pub fn mode(&self) -> Mode {
        match self.applied {
            Applied::Ok(m) => m,
            _ => Mode::Missed,
        }
    }
}

/// The state after one step, as observers see it: the positions the tick sensed, the facts
/// sensing gathered, the running metrics and what happened to every robot's command.
pub struct TickView<'a> {
    pub scenario: &'a Scenario,
    /// The tick that was sensed (and, unless `last`, stepped).
    pub tick: u64,
    pub sim_time: f64,
    /// Positions at sensing time, before this tick's integration.
    pub positions: &'a [Point2],
    /// Positions after this tick's integration (the next tick's state); the same as
    /// `positions` for the last view. Observers that judge the state a step led to (settling,
    /// `--stop-when`) read these, so the run can end on that state without another step.
    pub moved_to: &'a [Point2],
    /// The velocities that moved the robots to `moved_to` (after drops, delays and
    /// saturation: each robot's `robots[i].velocity`); for the last view, the last step's.
    pub velocities: &'a [Point2],
    /// The true sensing of every robot (before fault injection).
    pub sensing: &'a [Sensing],
    pub frame: &'a Frame,
    /// The run's metrics including this tick.
    pub metrics: &'a Metrics,
    /// One entry per robot; empty for the last view, which only senses the final state.
    pub robots: &'a [RobotStep],
    /// Agents that went down or came back during the exchange.
    pub events: &'a [LinkEvent],
    /// The final state: the run ends after this view.
    pub last: bool,
}
