//! The faults of one robot as the scenario states them; `sim::faults` applies them.

use super::fault_kinds::{DelayDistribution, LossChain, OnCommandLoss, Reorder};
use serde::Serialize;

/// The faults of one robot. Every field's default is "off": a default spec changes nothing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FaultSpec {
    /// The robot acts on sensing this many ticks old (the mean when jittered).
    pub sensing_delay_ticks: u32,
    /// `sensing_delay_ticks` in simulated ms (derived from it with the scenario's dt: the
    /// summary's and the sweep's column when the delay is given in ms).
    pub sensing_delay_ms: f64,
    /// Jitter of the sensing delay, in ticks (see [`DelayDistribution`]).
    pub sensing_jitter_ticks: f64,
    /// `sensing_jitter_ticks` in simulated ms (derived, as `sensing_delay_ms`).
    pub sensing_jitter_ms: f64,
    /// Correlation of consecutive sensing delays, 0 to 1 (exclusive).
    pub sensing_delay_correlation: f64,
    pub sensing_delay_distribution: DelayDistribution,
    /// A command is applied this many ticks after the tick it answers (the mean when jittered).
    pub command_delay_ticks: u32,
    /// `command_delay_ticks` in simulated ms (derived, as `sensing_delay_ms`).
    pub command_delay_ms: f64,
    pub command_jitter_ticks: f64,
    /// `command_jitter_ticks` in simulated ms (derived, as `sensing_delay_ms`).
    pub command_jitter_ms: f64,
    pub command_delay_correlation: f64,
    pub command_delay_distribution: DelayDistribution,
    /// What a message overtaken by a newer one does (sensing and commands).
    pub reorder: Reorder,
    /// Realtime runs: wall-clock delay before an arrived command may be applied.
    pub extra_delay_ms: f64,
    /// Probability that a command is dropped (counted).
    pub drop: f64,
    /// Correlation of consecutive command drops.
    pub drop_correlation: f64,
    /// Gilbert-Elliott command loss: good to bad, bad to good, loss in bad, loss in good.
    pub command_ge_p: f64,
    pub command_ge_r: f64,
    pub command_ge_loss_bad: f64,
    pub command_ge_loss_good: f64,
    /// Probability that a sensing message is lost (the robot keeps the last one it got).
    pub sensing_loss: f64,
    pub sensing_loss_correlation: f64,
    /// Gilbert-Elliott sensing loss.
    pub sensing_ge_p: f64,
    pub sensing_ge_r: f64,
    pub sensing_ge_loss_bad: f64,
    pub sensing_ge_loss_good: f64,
    /// What the robot does on a tick without a fresh command.
    pub on_command_loss: OnCommandLoss,
    /// `hold-last`: how long a command is held without a fresh one, in simulated ms.
    pub command_timeout_ms: f64,
    /// Standard deviation of Gaussian noise on every sensed position (own, obstacle point,
    /// neighbours), in grid units.
    pub noise: f64,
    /// Probability that each sensed neighbour is missing from a tick's sensing.
    pub neighbour_miss: f64,
    /// Probability that the obstacle point is missing from a tick's sensing.
    pub obstacle_miss: f64,
    /// The robot decides every this many ticks (1: every tick); between decisions the
    /// world re-applies its last one (`sim/faults.rs::ControlHold`).
    pub control_period_ticks: u32,
    /// Sensing range of this robot, if not the scenario's.
    pub sensing_range: Option<f64>,
}

impl Default for FaultSpec {
    fn default() -> Self {
        Self {
            sensing_delay_ticks: 0,
            sensing_delay_ms: 0.0,
            sensing_jitter_ticks: 0.0,
            sensing_jitter_ms: 0.0,
            sensing_delay_correlation: 0.0,
            sensing_delay_distribution: DelayDistribution::Uniform,
            command_delay_ticks: 0,
            command_delay_ms: 0.0,
            command_jitter_ticks: 0.0,
            command_jitter_ms: 0.0,
            command_delay_correlation: 0.0,
            command_delay_distribution: DelayDistribution::Uniform,
            reorder: Reorder::DropStale,
            extra_delay_ms: 0.0,
            drop: 0.0,
            drop_correlation: 0.0,
            command_ge_p: 0.0,
            command_ge_r: 0.0,
            command_ge_loss_bad: 1.0,
            command_ge_loss_good: 0.0,
            sensing_loss: 0.0,
            sensing_loss_correlation: 0.0,
            sensing_ge_p: 0.0,
            sensing_ge_r: 0.0,
            sensing_ge_loss_bad: 1.0,
            sensing_ge_loss_good: 0.0,
            on_command_loss: OnCommandLoss::Stop,
            command_timeout_ms: 200.0,
            noise: 0.0,
            neighbour_miss: 0.0,
            obstacle_miss: 0.0,
            control_period_ticks: 1,
            sensing_range: None,
        }
    }
}

impl FaultSpec {
    pub fn is_none(&self) -> bool {
        *self == FaultSpec::default()
    }

    /// The command loss chain, if commands are lost at all.
    pub fn command_loss(&self) -> Option<LossChain> {
        chain(
            (self.drop, self.drop_correlation),
            [
                self.command_ge_p,
                self.command_ge_r,
                self.command_ge_loss_bad,
                self.command_ge_loss_good,
            ],
        )
    }

    /// The sensing loss chain, if sensing messages are lost at all.
    pub fn sensing_loss(&self) -> Option<LossChain> {
        chain(
            (self.sensing_loss, self.sensing_loss_correlation),
            [
                self.sensing_ge_p,
                self.sensing_ge_r,
                self.sensing_ge_loss_bad,
                self.sensing_ge_loss_good,
            ],
        )
    }

    /// Sensing needs the general channel (jitter or loss) rather than a fixed delay line.
    pub fn sensing_is_jittered_or_lossy(&self) -> bool {
        self.sensing_jitter_ticks > 0.0 || self.sensing_loss().is_some()
    }

    /// Commands need the general channel: jitter, correlated or bursty loss, or holding.
    pub fn command_needs_channel(&self) -> bool {
        self.command_jitter_ticks > 0.0
            || self.drop_correlation > 0.0
            || self.command_ge_p > 0.0
            || self.on_command_loss == OnCommandLoss::HoldLast
    }
}

/// Validation lets at most one of the two models be on (`validate.rs`).
fn chain((rate, rho): (f64, f64), [p, r, loss_bad, loss_good]: [f64; 4]) -> Option<LossChain> {
    if p > 0.0 {
        Some(LossChain {
            p,
            r,
            loss_bad,
            loss_good,
        })
    } else if rate > 0.0 {
        Some(LossChain::correlated(rate, rho))
    } else {
        None
    }
}
