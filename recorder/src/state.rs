//! `/robots/state` written row by row straight into the message buffer. At 1,024 robots,
//! building the message as a `serde_json::Value` (a map per robot) and then writing it took
//! 2.7 ms a frame, most of the recorder's time; serialising the rows directly takes a tenth
//! of that and gives the same bytes (the schema is [`crate::json::state_schema`]).

use crate::palette;
use serde::Serialize;
use serde::ser::{SerializeSeq, Serializer};
use shared_types::frame::{FLAG_AGENT_DOWN, FLAG_DROPPED, FLAG_REACHED, RobotFrame};
use shared_types::{Mode, Point2};

/// One `/robots/state` message, serialised field by field. Fields in alphabetical order,
/// the order of a `serde_json::Value` object, so the bytes are those of the `json!` value
/// the recorder once built (`state_bytes_are_those_of_the_value`).
#[derive(Serialize)]
pub struct RobotsState<'a> {
    pub robots: StateRows<'a>,
    pub tick: u64,
    pub time: f64,
}

/// The robots of one `/robots/state` message, and the rendezvous point their
/// `distance_to_goal` is measured to.
pub struct StateRows<'a> {
    pub robots: &'a [RobotFrame],
    pub goal: Point2,
}

/// One robot's row (the schema's `robots` items); non-finite numbers are written `null`.
#[derive(Serialize)]
struct StateRow {
    agent_down: bool,
    cmd_vx: f64,
    cmd_vy: f64,
    distance_to_goal: f64,
    dropped: bool,
    id: usize,
    mode: &'static str,
    mode_id: u32,
    mode_label: &'static str,
    reached: bool,
    vx: f64,
    vy: f64,
    x: f64,
    y: f64,
}

impl StateRow {
    fn new(id: usize, r: &RobotFrame, goal: Point2) -> Self {
        let mode = Mode::from_u32(r.mode).unwrap_or(Mode::Missed);
        Self {
            agent_down: r.flags & FLAG_AGENT_DOWN != 0,
            cmd_vx: r.command.x,
            cmd_vy: r.command.y,
            distance_to_goal: r.sensing.position.distance(goal),
            dropped: r.flags & FLAG_DROPPED != 0,
            id,
            mode: mode.name(),
            mode_id: mode as u32,
            mode_label: palette::timeline_label(mode),
            reached: r.flags & FLAG_REACHED != 0,
            vx: r.velocity.x,
            vy: r.velocity.y,
            x: r.sensing.position.x,
            y: r.sensing.position.y,
        }
    }
}

impl Serialize for StateRows<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.robots.len()))?;
        for (i, r) in self.robots.iter().enumerate() {
            seq.serialize_element(&StateRow::new(i, r, self.goal))?;
        }
        seq.end()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use serde_json::{Value, json};
    use shared_types::frame::FrameHeader;

    /// [`state_value`] of a frame, as the stream once built it.
    pub(crate) fn value(h: &FrameHeader, robots: &[RobotFrame], goal: [f64; 2]) -> Value {
        state_value(h.tick, h.sim_time, robots, Point2::new(goal[0], goal[1]))
    }

    /// The `/robots/state` message as a `serde_json::Value`, as the recorder built it
    /// before it serialised rows directly: the reference for the bytes.
    fn state_value(tick: u64, time: f64, robots: &[RobotFrame], goal: Point2) -> Value {
        let list: Vec<Value> = robots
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
                    "distance_to_goal": r.sensing.position.distance(goal),
                    "reached": r.flags & FLAG_REACHED != 0,
                    "agent_down": r.flags & FLAG_AGENT_DOWN != 0,
                    "dropped": r.flags & FLAG_DROPPED != 0,
                })
            })
            .collect();
        json!({ "tick": tick, "time": time, "robots": list })
    }

    #[test]
    fn state_bytes_are_those_of_the_value() {
        let goal = Point2::new(50.0, -3.25);
        let mut robots = vec![RobotFrame::default(); 7];
        for (i, r) in robots.iter_mut().enumerate() {
            let k = i as f64;
            r.sensing.position = Point2::new(1.0 / (k + 3.0), -k * 1e-7 + 12.5);
            r.velocity = Point2::new(k * 0.1, -2.0 / 3.0);
            r.command = Point2::new(1e21 * k, -0.0);
            r.mode = (i as u32) % 9;
            r.flags = i as u32;
        }
        // Non-finite numbers and a mode id nobody knows.
        robots[5].sensing.position = Point2::new(f64::NAN, f64::INFINITY);
        robots[6].mode = 999;
        let rows = RobotsState {
            robots: StateRows {
                robots: &robots,
                goal,
            },
            tick: 42,
            time: 0.42,
        };
        let fast = serde_json::to_vec(&rows).unwrap();
        let reference = serde_json::to_vec(&state_value(42, 0.42, &robots, goal)).unwrap();
        assert_eq!(
            String::from_utf8(fast).unwrap(),
            String::from_utf8(reference).unwrap()
        );
    }
}
