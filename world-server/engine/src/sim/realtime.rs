//! The wall-clock side of realtime runs: when each tick's sensing went out (for command
//! staleness) and the `extra_delay_ms` fault. Lockstep runs never touch it.

use super::faults::FaultSpec;
use shared_types::Command;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Ticks of sensing send times kept for staleness.
const SENT_RING: usize = 4096;

pub struct RealtimeClock {
    /// When each tick's sensing went out, `sent[tick % SENT_RING]`.
    sent: Vec<Instant>,
    /// When the current tick's commands were taken.
    applied_at: Instant,
    dt: f64,
    /// Commands waiting out `extra_delay_ms`, per robot.
    arrived: Vec<VecDeque<(Instant, Command)>>,
}

impl RealtimeClock {
    pub fn new(n: usize, dt: f64) -> Self {
        let now = Instant::now();
        Self {
            sent: vec![now; SENT_RING],
            applied_at: now,
            dt,
            arrived: vec![VecDeque::new(); n],
        }
    }

    pub fn sent(&mut self, tick: u64) {
        self.sent[(tick % SENT_RING as u64) as usize] = Instant::now();
    }

    /// Marks the commands as taken now and holds back those still within their extra delay.
    pub fn take(&mut self, commands: &mut [Option<Command>], specs: &[FaultSpec]) {
        self.applied_at = Instant::now();
        let now = self.applied_at;
        for ((c, q), spec) in commands.iter_mut().zip(self.arrived.iter_mut()).zip(specs) {
            if spec.extra_delay_ms <= 0.0 {
                continue;
            }
            if let Some(new) = *c
                && q.back().is_none_or(|(_, b)| b.tick != new.tick)
            {
                q.push_back((now, new));
            }
            let wait = Duration::from_secs_f64(spec.extra_delay_ms / 1000.0);
            // Drop all but the newest command that has waited long enough.
            while q.len() > 1 && now.duration_since(q[1].0) >= wait {
                q.pop_front();
            }
            *c = q
                .front()
                .filter(|(t, _)| now.duration_since(*t) >= wait)
                .map(|(_, cmd)| *cmd);
        }
    }

    /// Age of a command answering `answered`, applied at `tick`: ticks and microseconds
    /// from its sensing going out to its application.
    pub fn age(&self, tick: u64, answered: u64) -> (u64, f64) {
        let age = tick - answered;
        let us = if (age as usize) < SENT_RING {
            let sent = self.sent[(answered % SENT_RING as u64) as usize];
            self.applied_at.duration_since(sent).as_secs_f64() * 1e6
        } else {
            age as f64 * self.dt * 1e6
        };
        (age, us)
    }
}
