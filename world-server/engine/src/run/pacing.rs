//! The wall clock of a run: tick latency, realtime pacing at `1 / dt` and overruns.

use super::observe::WallClock;
use super::summary::{RunSummary, latency};
use std::time::{Duration, Instant};

pub struct Pacer {
    realtime: bool,
    dt: f64,
    started: Instant,
    tick_started: Instant,
    latency_us: Vec<f64>,
    overruns: u64,
}

impl Pacer {
    pub fn new(realtime: bool, dt: f64, ticks: u64) -> Self {
        let now = Instant::now();
        Self {
            realtime,
            dt,
            started: now,
            tick_started: now,
            latency_us: Vec::with_capacity(ticks.min(10_000_000) as usize),
            overruns: 0,
        }
    }

    pub fn begin_tick(&mut self) {
        self.tick_started = Instant::now();
    }

    pub fn wall(&self) -> WallClock {
        WallClock {
            last_tick_us: self.latency_us.last().copied().unwrap_or(0.0),
        }
    }

    /// Ends a tick: its latency is measured, and a realtime run waits for the deadline of
    /// tick `done` (or counts an overrun).
    pub fn end_tick(&mut self, done: u64) {
        let spent = self.tick_started.elapsed();
        self.latency_us.push(spent.as_secs_f64() * 1e6);
        if self.realtime {
            let deadline = self.started + Duration::from_secs_f64(done as f64 * self.dt);
            match deadline.checked_duration_since(Instant::now()) {
                Some(wait) => std::thread::sleep(wait),
                None => self.overruns += 1,
            }
        }
    }

    pub fn summarise(mut self, s: &mut RunSummary) {
        s.wall_time_s = self.started.elapsed().as_secs_f64();
        s.tick_latency_us = latency(&mut self.latency_us);
        s.overrun_ticks = self.overruns;
        s.overrun_share = if s.ticks > 0 {
            self.overruns as f64 / s.ticks as f64
        } else {
            0.0
        };
    }
}
