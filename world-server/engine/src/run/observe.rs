//! Observers: what reads the state after every step. Each one keeps its own figures and
//! writes them into the summary at the end.
//!
//! To add a metric: write a type implementing [`Observer`] in its own file and push it in
//! [`super::observers`] (one line). It sees every [`TickView`] (the final state last, with
//! `view.last`) and fills its fields of the [`RunSummary`] in `summarise`; one that can end
//! the run early (`--stop-when`) answers `wants_stop`, asked before every step.

use super::RunError;
use super::summary::RunSummary;
use crate::sim::TickView;
use crate::sim::digest::Digest;
use crate::sim::stages::{Stage, StageTimes};
use crate::transport::LinkEventKind;
use crate::workers::Workers;

/// Wall-clock facts of the run so far, which the simulation itself does not know.
#[derive(Debug, Clone, Copy, Default)]
pub struct WallClock {
    /// How long the previous tick took, in microseconds (0 before the first).
    pub last_tick_us: f64,
}

pub trait Observer {
    /// Reads the state after a step, or the final state (`view.last`).
    fn observe(&mut self, view: &TickView<'_>, wall: &WallClock) -> Result<(), RunError>;
    /// Writes what it measured into the summary.
    fn summarise(&self, _summary: &mut RunSummary) {}
    /// The run should end on the state the last step led to (`--stop-when`).
    fn wants_stop(&self) -> bool {
        false
    }
}

/// The run's observers, called in registration order, each with the stage its time is
/// counted in (`stage_us`).
#[derive(Default)]
pub struct Observers<'a>(Vec<(Box<dyn Observer + 'a>, Stage)>);

impl<'a> Observers<'a> {
    pub fn add(&mut self, o: impl Observer + 'a) {
        self.add_in(o, Stage::Observe);
    }

    /// An observer whose time is counted in `stage` (the recording's in `record`).
    pub fn add_in(&mut self, o: impl Observer + 'a, stage: Stage) {
        self.0.push((Box::new(o), stage));
    }

    pub fn observe(&mut self, view: &TickView<'_>, wall: &WallClock) -> Result<(), RunError> {
        self.observe_timed(view, wall, &mut StageTimes::off())
    }

    /// [`observe`](Self::observe), each observer's time a lap of its stage.
    pub fn observe_timed(
        &mut self,
        view: &TickView<'_>,
        wall: &WallClock,
        times: &mut StageTimes,
    ) -> Result<(), RunError> {
        self.0.iter_mut().try_for_each(|(o, stage)| {
            let r = o.observe(view, wall);
            times.lap(*stage);
            r
        })
    }

    pub fn summarise(&self, summary: &mut RunSummary) {
        self.0.iter().for_each(|(o, _)| o.summarise(summary));
    }

    /// Some observer asks to end the run now.
    pub fn wants_stop(&self) -> bool {
        self.0.iter().any(|(o, _)| o.wants_stop())
    }
}

/// Two observers that may run side by side on the run's threads: each sees the same view
/// and keeps its own figures, so the order does not matter (summaries in the order given).
/// The trajectory digest is one long sequential hash: beside the settling pass it takes
/// one thread while the other works through the robots, instead of holding up the tick.
pub struct Beside<A, B> {
    a: A,
    b: B,
    workers: Workers,
}

impl<A: Observer + Send, B: Observer + Send> Beside<A, B> {
    pub fn new(a: A, b: B, workers: Workers) -> Self {
        Self { a, b, workers }
    }
}

impl<A: Observer + Send, B: Observer + Send> Observer for Beside<A, B> {
    fn observe(&mut self, view: &TickView<'_>, wall: &WallClock) -> Result<(), RunError> {
        let (a, b) = (&mut self.a, &mut self.b);
        let (ra, rb) = self.workers.run(view.positions.len(), |par| match par {
            Some(_) => rayon::join(|| a.observe(view, wall), || b.observe(view, wall)),
            None => (a.observe(view, wall), b.observe(view, wall)),
        });
        ra.and(rb)
    }

    fn summarise(&self, s: &mut RunSummary) {
        self.a.summarise(s);
        self.b.summarise(s);
    }

    fn wants_stop(&self) -> bool {
        self.a.wants_stop() || self.b.wants_stop()
    }
}

/// `trajectory_digest` over the positions of every tick, the final state included.
impl Observer for Digest {
    fn observe(&mut self, view: &TickView<'_>, _: &WallClock) -> Result<(), RunError> {
        self.add_positions(view.positions);
        Ok(())
    }

    fn summarise(&self, s: &mut RunSummary) {
        s.trajectory_digest = self.hex();
    }
}

/// How often each robot's agent went down and came back.
pub struct AgentCounts {
    down: Vec<u64>,
    up: Vec<u64>,
}

impl AgentCounts {
    pub fn new(n: usize) -> Self {
        Self {
            down: vec![0; n],
            up: vec![0; n],
        }
    }
}

impl Observer for AgentCounts {
    fn observe(&mut self, view: &TickView<'_>, _: &WallClock) -> Result<(), RunError> {
        for e in view.events {
            let count = match e.kind {
                LinkEventKind::Down => &mut self.down,
                LinkEventKind::Up => &mut self.up,
            };
            count[e.robot as usize] += 1;
        }
        Ok(())
    }

    fn summarise(&self, s: &mut RunSummary) {
        for (r, (d, u)) in s.per_robot.iter_mut().zip(self.down.iter().zip(&self.up)) {
            r.agent_down = *d;
            r.agent_restarts = *u;
        }
    }
}

/// Called every few ticks with the progress so far (for a progress bar).
pub trait ProgressSink {
    fn progress(&mut self, _tick: u64, _ticks: u64, _sim_time: f64, _reached: usize) {}
}

/// No progress output.
pub struct Silent;
impl ProgressSink for Silent {}

/// How often the progress sink hears about the run.
const PROGRESS_EVERY: u64 = 64;

/// Feeds a [`ProgressSink`] every [`PROGRESS_EVERY`] ticks and at the end.
pub struct ProgressObserver<'a>(pub &'a mut dyn ProgressSink);

impl Observer for ProgressObserver<'_> {
    fn observe(&mut self, view: &TickView<'_>, _: &WallClock) -> Result<(), RunError> {
        let done = if view.last { view.tick } else { view.tick + 1 };
        if view.last || done.is_multiple_of(PROGRESS_EVERY) {
            let t = done as f64 * view.scenario.dt;
            let reached = view.metrics.reached_now;
            self.0.progress(done, view.scenario.ticks(), t, reached);
        }
        Ok(())
    }
}
