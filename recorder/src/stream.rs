//! What a run's frames become: the messages of every topic, at their rates, with the state
//! kept between ticks (trails, the previous frame for events, frames missed). One stream per
//! output, the MCAP file or the live server; both get the same bytes from the same frames.
//!
//! Snapshot topics are written at a fixed simulated rate, events from every frame, all
//! stamped with simulated time on a fixed base, so two lockstep runs give the same messages.

use crate::info::WorldInfo;
use crate::json;
use crate::options::RecordOptions;
use crate::recent::{Extent, RecentEvents};
use crate::scene;
use crate::state;
use crate::topics::{Outlet, Topic};
use crate::writer::{WriteError, log_time};
use foxglove::Encode;
use foxglove::messages::{FrameTransforms, Log, SceneUpdate};
use serde_json::json;
use shared_types::frame::{
    FLAG_AGENT_DOWN, FLAG_OBSTACLE_CONTACT, FLAG_REACHED, FrameHeader, NO_ROBOT, RobotFrame,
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
    /// The last `/tf` and `/robots/markers` messages, overwritten by the next snapshot
    /// instead of built anew (see [`scene::markers_into`]).
    tf: FrameTransforms,
    markers: SceneUpdate,
}

fn ticks_per(hz: f64, dt: f64) -> u64 {
    ((1.0 / (hz * dt)).round() as u64).max(1)
}

fn encode_error(e: impl std::fmt::Display) -> WriteError {
    WriteError::Io(std::io::Error::other(e.to_string()))
}

/// Encodes `msg` into `buf` (the stream's one buffer, reused) and writes it on `topic`, if
/// `out` takes that topic.
fn write_pb<T: Encode>(
    buf: &mut Vec<u8>,
    out: &mut dyn Outlet,
    topic: Topic,
    t: u64,
    msg: &T,
) -> Result<(), WriteError> {
    if !out.wants(topic) {
        return Ok(());
    }
    buf.clear();
    msg.encode(buf).map_err(encode_error)?;
    out.write(topic, t, buf)
}

/// `/robots/state`, serialised straight into `buf`: the same bytes as a
/// `serde_json::Value` of it (keys in alphabetical order), without building one
/// (at 1,024 robots the value cost 2.7 ms a frame, the writing alone 0.4 ms).
fn state_json(info: &WorldInfo, h: &FrameHeader, robots: &[RobotFrame], buf: &mut Vec<u8>) {
    let goal = Point2::new(info.rendezvous[0], info.rendezvous[1]);
    let state = state::RobotsState {
        robots: state::StateRows { robots, goal },
        tick: h.tick,
        time: h.sim_time,
    };
    buf.clear();
    // Writing plain numbers, strings and booleans into a Vec cannot fail.
    let _ = serde_json::to_writer(&mut *buf, &state);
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
            tf: FrameTransforms::default(),
            markers: SceneUpdate::default(),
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
        write_pb(&mut self.buf, out, Topic::World, t0, &world)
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
        write_pb(&mut self.buf, out, Topic::Events, t, &log)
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
            write_pb(&mut self.buf, out, Topic::Sensing, t, &s)?;
        }
        if due(self.trail_every) && out.wants(Topic::Trails) {
            let tr = scene::trails(&self.trails, scene::timestamp(t));
            write_pb(&mut self.buf, out, Topic::Trails, t, &tr)?;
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
            scene::transforms_into(&mut self.tf, robots, ts);
            write_pb(&mut self.buf, out, Topic::Tf, t, &self.tf)?;
        }
        if out.wants(Topic::Markers) {
            scene::markers_into(&mut self.markers, &self.info, robots, ts);
            write_pb(&mut self.buf, out, Topic::Markers, t, &self.markers)?;
        }
        if out.wants(Topic::State) {
            state_json(&self.info, h, robots, &mut self.buf);
            out.write(Topic::State, t, &self.buf)?;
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

#[cfg(test)]
mod frame_costs {
    //! What one 1,024-robot frame costs the recorder, part by part (thread CPU time and wall
    //! time per frame, synthetic frames): run by hand with
    //! `cargo test --release -p recorder --lib frame_costs -- --ignored --nocapture`.
    use super::*;
    use std::time::Instant;

    fn info(n: usize) -> WorldInfo {
        WorldInfo {
            scenario: "costs".into(),
            description: None,
            scenario_file: None,
            scenario_text: None,
            bounds: [[0.0, 0.0], [128.0, 128.0]],
            dt: 0.01,
            seed: 1,
            robots: n,
            radius: 0.5,
            safe_distance: 2.0,
            sensing_range: 4.0,
            rendezvous: [64.0, 64.0],
            reach_radius: 5.0,
            controller: "modified-nsb".into(),
            circulation: "paper".into(),
            obstacles: vec![],
            settings: Default::default(),
        }
    }

    /// `n` robots on a 32-wide grid drifting with the tick, a third in each of three modes.
    fn frames(n: usize, tick: u64) -> Vec<RobotFrame> {
        let drift = tick as f64;
        (0..n)
            .map(|i| {
                let mut f = RobotFrame::default();
                let (x, y) = ((i % 32) as f64 * 4.0 + 1.3, (i / 32) as f64 * 4.0 + 0.7);
                f.sensing.position = Point2::new(x + drift * 0.0123, y - drift * 0.007);
                f.sensing.neighbour_count = 3;
                f.velocity = Point2::new(0.8123 + i as f64 * 1e-3, -0.4417);
                f.command = Point2::new(0.9, -0.5);
                f.mode = (i % 3) as u32;
                f.contact_robot = NO_ROBOT;
                f
            })
            .collect()
    }

    /// Counts the bytes it is given.
    struct Null(u64);

    impl Outlet for Null {
        fn write(&mut self, _: Topic, _: u64, d: &[u8]) -> Result<(), WriteError> {
            self.0 += d.len() as u64;
            Ok(())
        }
    }

    fn thread_cpu_us() -> f64 {
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: writes the calling thread's CPU clock into `t`.
        unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
        t.tv_sec as f64 * 1e6 + t.tv_nsec as f64 / 1e3
    }

    /// Prints the mean cost per frame of `f` over `k` frames; `f` returns the bytes made.
    fn cost(name: &str, k: usize, f: &mut dyn FnMut(usize) -> usize) {
        let (wall, cpu) = (Instant::now(), thread_cpu_us());
        let bytes: usize = (0..k).map(&mut *f).sum();
        eprintln!(
            "{name:40} {:7.0} us cpu {:7.0} us wall {:8} bytes per frame",
            (thread_cpu_us() - cpu) / k as f64,
            wall.elapsed().as_secs_f64() * 1e6 / k as f64,
            bytes / k
        );
    }

    fn header(tick: usize) -> FrameHeader {
        FrameHeader {
            tick: tick as u64,
            sim_time: tick as f64 * 0.01,
            robots: 1024,
            ..FrameHeader::default()
        }
    }

    #[test]
    #[ignore = "prints timings; run by hand"]
    fn costs_of_a_1024_robot_frame() {
        let (n, k) = (1024, 200);
        let inf = info(n);
        let fs: Vec<Vec<RobotFrame>> = (0..k as u64).map(|t| frames(n, t)).collect();
        let ts = scene::timestamp(0);
        let mut buf = Vec::new();
        let mut encode = |m: &dyn Fn(&mut Vec<u8>)| {
            buf.clear();
            m(&mut buf);
            buf.len()
        };
        cost("/tf built anew, encoded", k, &mut |i| {
            encode(&|b| scene::transforms(&fs[i], ts).encode(b).unwrap())
        });
        let mut tf = FrameTransforms::default();
        cost("/tf written over the last, encoded", k, &mut |i| {
            scene::transforms_into(&mut tf, &fs[i], ts);
            encode(&|b| tf.encode(b).unwrap())
        });
        cost("/robots/markers built anew, encoded", k, &mut |i| {
            encode(&|b| scene::markers(&inf, &fs[i], ts).encode(b).unwrap())
        });
        let mut m = SceneUpdate::default();
        cost("/robots/markers written over, encoded", k, &mut |i| {
            scene::markers_into(&mut m, &inf, &fs[i], ts);
            encode(&|b| m.encode(b).unwrap())
        });
        let st = TopicStream::new(inf.clone(), &RecordOptions::default());
        let mut out = Vec::new();
        cost("/robots/state as a serde_json::Value", k, &mut |i| {
            serde_json::to_vec(&state::tests::value(&header(i), &fs[i], st.info.rendezvous))
                .unwrap()
                .len()
        });
        cost("/robots/state row by row", k, &mut |i| {
            state_json(&st.info, &header(i), &fs[i], &mut out);
            out.len()
        });
        cost("/robots/sensing (5 Hz by default)", k, &mut |i| {
            encode(&|b| scene::sensing(&inf, &fs[i], ts).encode(b).unwrap())
        });
        let every = RecordOptions {
            rate_hz: 100.0,
            ..RecordOptions::default()
        };
        let mut s = TopicStream::new(inf.clone(), &every);
        let mut null = Null(0);
        cost("every topic at 100 Hz, not written", k, &mut |i| {
            s.frame(&header(i), &fs[i], &mut null).unwrap();
            0
        });
        eprintln!("  {} bytes per frame before compression", null.0 / k as u64);
        let p = std::env::temp_dir().join(format!("rdv-costs-{}.mcap", std::process::id()));
        let mut rec = crate::Recording::create(&p, inf.clone(), every).unwrap();
        cost("every topic at 100 Hz into the MCAP file", k, &mut |i| {
            rec.frame(&header(i), &fs[i]).unwrap();
            0
        });
        let r = rec.finish().unwrap();
        eprintln!("  {} bytes per frame in the file", r.bytes / k as u64);
        let _ = std::fs::remove_file(&p);
        let _ = std::fs::remove_file(crate::layout::path_beside(&p));
        assert_eq!(m, scene::markers(&inf, &fs[k - 1], ts));
    }
}
