//! The named choices of the netem-grade faults (delay distribution, reordering, what a robot
//! does without a fresh command) and the loss models with their long-run figures, which
//! `world-server check` prints and the tests measure against.

use serde::{Deserialize, Serialize};

/// The distribution a delay is drawn from around its mean, with `jitter` as netem uses it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum DelayDistribution {
    /// Uniform in `[delay - jitter, delay + jitter]` (netem's default).
    #[default]
    Uniform,
    /// Normal with mean `delay` and standard deviation `jitter`, truncated at 0.
    Normal,
    /// Pareto of shape 3 shifted and scaled to mean `delay` and standard deviation
    /// `jitter` (a heavy right tail), truncated at 0.
    Pareto,
}

/// What a message that arrives after a newer one does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Reorder {
    /// It is discarded: a robot only ever moves on to newer content.
    #[default]
    DropStale,
    /// It is delivered and replaces the newer one (what a socket without sequence numbers does).
    Deliver,
}

/// What a robot does on a tick without a fresh command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum OnCommandLoss {
    /// It stands still (the behaviour before these faults existed).
    #[default]
    Stop,
    /// It keeps its last command until `command_timeout_ms` passes without a fresh one.
    HoldLast,
}

macro_rules! display_as_value_enum {
    ($($t:ty),*) => {$(
        impl std::fmt::Display for $t {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                use clap::ValueEnum;
                let v = self.to_possible_value().expect("no skipped variants");
                f.write_str(v.get_name())
            }
        }
    )*};
}
display_as_value_enum!(DelayDistribution, Reorder, OnCommandLoss);

/// A two-state (Gilbert-Elliott) loss chain, the one shape every loss model here takes:
/// each tick the state moves (good to bad with `p`, bad to good with `r`), then the message
/// is lost with the state's probability. Independent loss with a correlation is the chain
/// whose state is "the last message was lost".
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossChain {
    /// Good to bad per tick (netem's `p`).
    pub p: f64,
    /// Bad to good per tick (netem's `r`).
    pub r: f64,
    /// Loss probability in the bad state (netem's `1-h`).
    pub loss_bad: f64,
    /// Loss probability in the good state (netem's `1-k`).
    pub loss_good: f64,
}

impl LossChain {
    /// Loss with long-run rate `rate` whose consecutive outcomes have correlation `rho`:
    /// `P(lost | lost) = rate + rho (1 - rate)`, `P(lost | kept) = rate (1 - rho)`.
    pub fn correlated(rate: f64, rho: f64) -> Self {
        Self {
            p: rate * (1.0 - rho),
            r: (1.0 - rate) * (1.0 - rho),
            loss_bad: 1.0,
            loss_good: 0.0,
        }
    }

    /// The state decides the outcome alone (one draw a tick, not two).
    pub fn is_simple(&self) -> bool {
        self.loss_bad == 1.0 && self.loss_good == 0.0
    }

    /// Share of time in the bad state.
    fn bad_share(&self) -> f64 {
        if self.p + self.r == 0.0 {
            0.0
        } else {
            self.p / (self.p + self.r)
        }
    }

    /// The long-run share of messages lost.
    pub fn loss_rate(&self) -> f64 {
        let b = self.bad_share();
        (1.0 - b) * self.loss_good + b * self.loss_bad
    }

    /// The mean length, in messages, of a run of consecutive losses: the loss rate over the
    /// rate of "lost, then kept" pairs. `None` when nothing is lost; infinite when a loss is
    /// never followed by a delivery.
    pub fn mean_burst(&self) -> Option<f64> {
        let rate = self.loss_rate();
        if rate == 0.0 {
            return None;
        }
        let b = self.bad_share();
        let kept = |s: f64| 1.0 - s;
        // From good: stay good 1-p, go bad p; from bad: go good r, stay bad 1-r.
        let from_good = (1.0 - self.p) * kept(self.loss_good) + self.p * kept(self.loss_bad);
        let from_bad = self.r * kept(self.loss_good) + (1.0 - self.r) * kept(self.loss_bad);
        let ends = (1.0 - b) * self.loss_good * from_good + b * self.loss_bad * from_bad;
        Some(if ends == 0.0 {
            f64::INFINITY
        } else {
            rate / ends
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_run_figures() {
        let c = LossChain::correlated(0.1, 0.0);
        assert!((c.loss_rate() - 0.1).abs() < 1e-12);
        assert!((c.mean_burst().unwrap() - 1.0 / 0.9).abs() < 1e-12);
        let c = LossChain::correlated(0.2, 0.5);
        assert!((c.loss_rate() - 0.2).abs() < 1e-12);
        assert!((c.mean_burst().unwrap() - 1.0 / (0.8 * 0.5)).abs() < 1e-12);
        // Gilbert: lossless good state, lossy bad state: bursts last 1/r.
        let g = LossChain {
            p: 0.02,
            r: 0.2,
            loss_bad: 1.0,
            loss_good: 0.0,
        };
        assert!((g.mean_burst().unwrap() - 5.0).abs() < 1e-12);
        assert!((g.loss_rate() - 0.02 / 0.22).abs() < 1e-12);
        assert_eq!(Reorder::DropStale.to_string(), "drop-stale");
        assert_eq!(OnCommandLoss::HoldLast.to_string(), "hold-last");
    }
}
