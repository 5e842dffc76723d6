//! What a run's frames become: the messages of every topic, at their rates, with the state
//! kept between ticks (trails, the previous frame for events, frames missed). One stream per
//! output, the MCAP file or the live server; both get the same bytes from the same frames.
//!
//! Snapshot topics are written at a fixed simulated rate, events from every frame, all
//! stamped with simulated time on a fixed base, so two lockstep runs give the same messages.

use crate::info::WorldInfo;
use crate::json;
use crate::options::RecordOptions;
use crate::palette;
use crate::recent::{Extent, RecentEvents};
use crate::scene;
use crate::topics::{Outlet, Topic};
use crate::writer::{WriteError, log_time};
use foxglove::Encode;
use foxglove::messages::Log;
use serde_json::json;
use shared_types::frame::{
    FLAG_AGENT_DOWN, FLAG_DROPPED, FLAG_OBSTACLE_CONTACT, FLAG_REACHED, FrameHeader, NO_ROBOT,
    RobotFrame,
};
use shared_types::{Mode, Point2};
use std::collections::VecDeque;

/// Log levels of `/events` (foxglove.Log).
const INFO: i32 = 2;
const WARN: i32 = 3;
const ERROR: i32 = 4;

pub struct TopicStream {
    info: WorldInfo,
    every: u64,
    sensing_every: u64,
    trail_every: u64,
    trail_sample_every: u64,
    trail_len: usize,
    trails: Vec<VecDeque<Point2>>,
    prev: Vec<RobotFrame>,
    reached_once: Vec<bool>,
    last_tick: Option<u64>,
    /// The events so far, re-sent on `/events/recent` so a seek shows them.
    recent: RecentEvents,
    /// Where the robots went, for the layout's framing.
    extent: Extent,
    frames: u64,
    dropped: u64,
    buf: Vec<u8>,
}

fn ticks_per(hz: f64, dt: f64) -> u64 {
    ((1.0 / (hz * dt)).round() as u64).max(1)
}

fn encode_error(e: impl std::fmt::Display) -> WriteError {
    WriteError::Io(std::io::Error::other(e.to_string()))
}

impl TopicStream {
    pub fn new(info: WorldInfo, opts: &RecordOptions) -> Self {
        let n = info.robots;
        let dt = info.dt;
        Self {
            every: ticks_per(opts.rate_hz, dt),
            sensing_every: ticks_per(opts.sensing_hz, dt),
            trail_every: ticks_per(opts.trail_hz, dt),
            trail_sample_every: ticks_per(opts.trail_sample_hz, dt),
            trail_len: ((opts.trail_seconds * opts.trail_sample_hz).round() as usize).max(2),
            trails: vec![VecDeque::new(); n],
            prev: Vec::new(),
            reached_once: vec![false; n],
            last_tick: None,
            recent: RecentEvents::default(),
            extent: Extent::default(),
            frames: 0,
            dropped: 0,
            buf: Vec::with_capacity(64 * 1024),
            info,
        }
    }

    pub fn info(&self) -> &WorldInfo {
        &self.info
    }

    /// The box every robot position seen so far lies in (`None` before the first frame).
    pub fn extent(&self) -> Option<[[f64; 2]; 2]> {
        self.extent.bounds()
    }

    /// Frames taken, and frames missed (gaps in the tick sequence plus [`add_dropped`](Self::add_dropped)).
    pub fn counts(&self) -> (u64, u64) {
        (self.frames, self.dropped)
    }

    /// Counts frames lost before they reached the stream that the tick sequence cannot show.
    pub fn add_dropped(&mut self, n: u64) {
        self.dropped += n;
    }

    /// `/world/static`, stamped at simulated time 0.
    pub fn static_world(&mut self, out: &mut dyn Outlet) -> Result<(), WriteError> {
        let t0 = log_time(0.0);
        let world = scene::static_world(&self.info, scene::timestamp(t0));
        self.write_pb(out, Topic::World, t0, &world)
    }

    fn write_pb<T: Encode>(
        &mut self,
        out: &mut dyn Outlet,
        topic: Topic,
        t: u64,
        msg: &T,
    ) -> Result<(), WriteError> {
        if !out.wants(topic) {
            return Ok(());
        }
        self.buf.clear();
        msg.encode(&mut self.buf).map_err(encode_error)?;
        out.write(topic, t, &self.buf)
    }

    fn write_json(
        out: &mut dyn Outlet,
        topic: Topic,
        t: u64,
        v: &serde_json::Value,
    ) -> Result<(), WriteError> {
        let data = serde_json::to_vec(v).map_err(encode_error)?;
        out.write(topic, t, &data)
    }

    fn event(
        &mut self,
        out: &mut dyn Outlet,
        t: u64,
        level: i32,
        name: &str,
        message: String,
    ) -> Result<(), WriteError> {
        self.recent.push(t, level, name, &message);
        let log = Log {
            timestamp: Some(scene::timestamp(t)),
            level,
            message,
            name: name.into(),
            file: String::new(),
            line: 0,
        };
        self.write_pb(out, Topic::Events, t, &log)
    }

    /// Turns one tick into messages; returns its log time, or `None` for a frame out of
    /// tick order (ignored). A gap in the ticks counts as dropped frames.
    pub fn frame(
        &mut self,
        h: &FrameHeader,
        robots: &[RobotFrame],
        out: &mut dyn Outlet,
    ) -> Result<Option<u64>, WriteError> {
        if let Some(last) = self.last_tick {
            if h.tick <= last {
                return Ok(None);
            }
            self.dropped += h.tick - last - 1;
        }
        self.last_tick = Some(h.tick);
        self.frames += 1;
        let t = log_time(h.sim_time);
        self.events_for(out, t, robots)?;
        for r in robots {
            self.extent.add(r.sensing.position);
        }
        let due = |every: u64| h.tick.is_multiple_of(every) || h.last != 0;
        if self.recent.due(t, due(self.every)) && out.wants(Topic::RecentEvents) {
            let v = self.recent.to_json(t);
            Self::write_json(out, Topic::RecentEvents, t, &v)?;
        }
        if due(self.trail_sample_every) {
            self.sample_trails(robots);
        }
        if due(self.every) {
            self.snapshot(out, h, robots, t)?;
        }
        if due(self.sensing_every) && out.wants(Topic::Sensing) {
            let s = scene::sensing(&self.info, robots, scene::timestamp(t));
            self.write_pb(out, Topic::Sensing, t, &s)?;
        }
        if due(self.trail_every) && out.wants(Topic::Trails) {
            let tr = scene::trails(&self.trails, scene::timestamp(t));
            self.write_pb(out, Topic::Trails, t, &tr)?;
        }
        self.prev.clear();
        self.prev.extend_from_slice(robots);
        Ok(Some(t))
    }

    fn sample_trails(&mut self, robots: &[RobotFrame]) {
        for (trail, r) in self.trails.iter_mut().zip(robots) {
            if trail.len() == self.trail_len {
                trail.pop_front();
            }
            trail.push_back(r.sensing.position);
        }
    }

    /// `/tf`, `/robots/markers`, `/robots/state`, `/metrics`.
    fn snapshot(
        &mut self,
        out: &mut dyn Outlet,
        h: &FrameHeader,
        robots: &[RobotFrame],
        t: u64,
    ) -> Result<(), WriteError> {
        let ts = scene::timestamp(t);
        if out.wants(Topic::Tf) {
            self.write_pb(out, Topic::Tf, t, &scene::transforms(robots, ts))?;
        }
        if out.wants(Topic::Markers) {
            let m = scene::markers(&self.info, robots, ts);
            self.write_pb(out, Topic::Markers, t, &m)?;
        }
        if out.wants(Topic::State) {
            Self::write_json(out, Topic::State, t, &self.state_json(h, robots))?;
        }
        if out.wants(Topic::Metrics) {
            Self::write_json(out, Topic::Metrics, t, &self.metrics_json(h, robots))?;
        }
        Ok(())
    }

    fn metrics_json(&self, h: &FrameHeader, robots: &[RobotFrame]) -> serde_json::Value {
        let down = robots
            .iter()
            .filter(|r| r.flags & FLAG_AGENT_DOWN != 0)
            .count();
        json!({
            "tick": h.tick,
            "time": h.sim_time,
            "reached": h.reached,
            "robots": h.robots,
            "min_robot_distance": json::finite(h.min_robot_distance, -1.0),
            "min_obstacle_distance": json::finite(h.min_obstacle_distance, -1.0),
            "tick_latency_us": json::finite(h.tick_latency_us, 0.0),
            "staleness_ticks": json::finite(h.staleness_ticks, 0.0),
            "staleness_us": json::finite(h.staleness_us, 0.0),
            "agents_down": down,
            "recorder_dropped": self.dropped,
        })
    }

    fn state_json(&self, h: &FrameHeader, robots: &[RobotFrame]) -> serde_json::Value {
        let c = Point2::new(self.info.rendezvous[0], self.info.rendezvous[1]);
        let list: Vec<serde_json::Value> = robots
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let mode = Mode::from_u32(r.mode).unwrap_or(Mode::Missed);
                json!({
                    "id": i,
                    "x": r.sensing.position.x,
                    "y": r.sensing.position.y,
                    "vx": r.velocity.x,
                    "vy": r.velocity.y,
                    "cmd_vx": r.command.x,
                    "cmd_vy": r.command.y,
                    "mode": mode.name(),
                    "mode_id": mode as u32,
                    "mode_label": palette::timeline_label(mode),
                    "distance_to_goal": r.sensing.position.distance(c),
                    "reached": r.flags & FLAG_REACHED != 0,
                    "agent_down": r.flags & FLAG_AGENT_DOWN != 0,
                    "dropped": r.flags & FLAG_DROPPED != 0,
                })
            })
            .collect();
        json!({ "tick": h.tick, "time": h.sim_time, "robots": list })
    }

    /// Mode switches, contacts starting, agents going down or up, robots reaching the goal.
    fn events_for(
        &mut self,
        out: &mut dyn Outlet,
        t: u64,
        robots: &[RobotFrame],
    ) -> Result<(), WriteError> {
        let first = self.prev.is_empty();
        for (i, &r) in robots.iter().enumerate() {
            let p = if first {
                RobotFrame {
                    mode: r.mode,
                    contact_robot: NO_ROBOT,
                    ..RobotFrame::default()
                }
            } else {
                self.prev[i]
            };
            for (level, message) in self.robot_events(i, &r, &p) {
                self.event(out, t, level, &format!("robot/{i}"), message)?;
            }
        }
        Ok(())
    }

    /// The events of robot `i` between its previous frame `p` and this one `r`, in order.
    fn robot_events(&mut self, i: usize, r: &RobotFrame, p: &RobotFrame) -> Vec<(i32, String)> {
        let mut ev = Vec::new();
        if r.mode != p.mode {
            let name = |m| Mode::from_u32(m).unwrap_or(Mode::Missed).name();
            ev.push((
                INFO,
                format!("robot {i}: {} -> {}", name(p.mode), name(r.mode)),
            ));
        }
        if r.flags & FLAG_OBSTACLE_CONTACT != 0 && p.flags & FLAG_OBSTACLE_CONTACT == 0 {
            ev.push((ERROR, format!("robot {i} touches an obstacle")));
        }
        if r.contact_robot != NO_ROBOT
            && r.contact_robot != p.contact_robot
            && (r.contact_robot as usize) > i
        {
            ev.push((ERROR, format!("robots {i} and {} touch", r.contact_robot)));
        }
        let (down, was_down) = (
            r.flags & FLAG_AGENT_DOWN != 0,
            p.flags & FLAG_AGENT_DOWN != 0,
        );
        if down && !was_down {
            ev.push((WARN, format!("agent {i} is down")));
        }
        if !down && was_down {
            ev.push((INFO, format!("agent {i} is up again")));
        }
        if r.flags & FLAG_REACHED != 0 && !self.reached_once[i] {
            self.reached_once[i] = true;
            ev.push((INFO, format!("robot {i} reached the rendezvous")));
        }
        ev
    }
}
