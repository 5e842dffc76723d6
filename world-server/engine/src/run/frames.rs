//! The recording observer: every tick's frame (header and one [`RobotFrame`] per robot) for
//! a [`FrameSink`], the recorder library in-process or the frame service in process runs.

use super::RunError;
use super::observe::{Observer, WallClock};
use crate::record::FrameSink;
use crate::sim::TickView;
use crate::transport::LinkEventKind;
use shared_types::frame::{
    FLAG_AGENT_DOWN, FLAG_DROPPED, FLAG_OBSTACLE_CONTACT, FLAG_REACHED, FrameHeader, NO_ROBOT,
    RobotFrame,
};
use shared_types::{Mode, Point2};

/// Builds and sends the frames; keeps what persists between ticks (modes, agents down).
pub struct FrameRecorder<'a> {
    sink: &'a mut dyn FrameSink,
    /// Each robot's mode of its last step: the final frame repeats it.
    modes: Vec<Mode>,
    down: Vec<bool>,
    frames: Vec<RobotFrame>,
}

impl<'a> FrameRecorder<'a> {
    pub fn new(sink: &'a mut dyn FrameSink, n: usize) -> Self {
        Self {
            sink,
            modes: vec![Mode::GoToGoal; n],
            down: vec![false; n],
            frames: vec![RobotFrame::default(); n],
        }
    }

    fn note_events(&mut self, view: &TickView<'_>) {
        for e in view.events {
            if let Some(d) = self.down.get_mut(e.robot as usize) {
                *d = e.kind == LinkEventKind::Down;
            }
        }
    }

    /// One robot's frame; the final frame (no step) has no command and no velocity.
    fn robot(&mut self, view: &TickView<'_>, i: usize) -> RobotFrame {
        let (command, velocity, dropped) = match view.robots.get(i) {
            Some(step) => {
                self.modes[i] = step.mode();
                (step.commanded, step.velocity, step.dropped)
            }
            None => (Point2::ZERO, Point2::ZERO, false),
        };
        let mut flags = 0;
        if self.down[i] {
            flags |= FLAG_AGENT_DOWN;
        }
        if view.frame.obstacle_distance[i] < view.scenario.robot.radius {
            flags |= FLAG_OBSTACLE_CONTACT;
        }
        if dropped {
            flags |= FLAG_DROPPED;
        }
        if view.metrics.reached_flags[i] {
            flags |= FLAG_REACHED;
        }
        RobotFrame {
            sensing: view.sensing[i],
            command,
            velocity,
            mode: self.modes[i] as u32,
            flags,
            contact_robot: NO_ROBOT,
            _reserved: 0,
        }
    }

    fn header(view: &TickView<'_>, wall: &WallClock) -> FrameHeader {
        let aged = || view.robots.iter().filter_map(|s| s.staleness);
        let count = aged().count().max(1) as f64;
        let m = view.metrics;
        FrameHeader {
            tick: view.tick,
            sim_time: view.sim_time,
            robots: view.sensing.len() as u32,
            reached: m.reached_now as u32,
            min_robot_distance: m.min_robot_distance,
            min_obstacle_distance: m.min_obstacle_distance,
            tick_latency_us: wall.last_tick_us,
            staleness_ticks: aged().map(|a| a.0 as f64).sum::<f64>() / count,
            staleness_us: aged().map(|a| a.1).sum::<f64>() / count,
            last: view.last as u32,
            _reserved: 0,
        }
    }
}

impl Observer for FrameRecorder<'_> {
    fn observe(&mut self, view: &TickView<'_>, wall: &WallClock) -> Result<(), RunError> {
        self.note_events(view);
        for i in 0..self.frames.len() {
            self.frames[i] = self.robot(view, i);
        }
        for &(a, b) in &view.frame.contacts {
            let (a, b) = (a as usize, b as usize);
            self.frames[a].contact_robot = self.frames[a].contact_robot.min(b as u32);
            self.frames[b].contact_robot = self.frames[b].contact_robot.min(a as u32);
        }
        let header = Self::header(view, wall);
        self.sink
            .frame(&header, &self.frames)
            .map_err(RunError::Record)
    }
}
