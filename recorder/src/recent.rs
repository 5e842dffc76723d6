//! State the stream keeps for the viewer besides the frames: the events so far, re-sent as
//! one message (`/events/recent`), and the box the robots moved in (the layout's framing).
//!
//! Why a topic of recent events: after a seek, Foxglove and Lichtblick backfill only the
//! latest message of each topic, so the Log panel on `/events` is empty until playback
//! passes new events. A Table panel on `/events/recent.events` shows the latest message at or
//! before the current time, which lists every event up to then (the last [`KEEP`]).

use serde_json::{Value, json};
use shared_types::Point2;
use std::collections::VecDeque;

/// Events one message lists, newest first.
pub const KEEP: usize = 50;
/// Simulated nanoseconds between two messages when nothing happened (once a second), so a
/// viewer that joins a live run late gets the list too.
const EVERY_NS: u64 = 1_000_000_000;

/// One event as the table shows it.
#[derive(Debug, Clone, PartialEq)]
struct Entry {
    log_time: u64,
    level: i32,
    name: String,
    message: String,
}

/// The last [`KEEP`] events, and when the list was last sent.
#[derive(Debug, Default)]
pub struct RecentEvents {
    entries: VecDeque<Entry>,
    total: u64,
    changed: bool,
    last_sent: Option<u64>,
}

fn level_name(level: i32) -> &'static str {
    match level {
        1 => "debug",
        2 => "info",
        3 => "warning",
        4 => "error",
        _ => "fatal",
    }
}

impl RecentEvents {
    pub fn push(&mut self, log_time: u64, level: i32, name: &str, message: &str) {
        if self.entries.len() == KEEP {
            self.entries.pop_back();
        }
        self.entries.push_front(Entry {
            log_time,
            level,
            name: name.into(),
            message: message.into(),
        });
        self.total += 1;
        self.changed = true;
    }

    /// Whether to send the list at `log_time`: first at once, then at a snapshot tick after
    /// new events (so the list is at most one snapshot late), and once a second regardless.
    pub fn due(&self, log_time: u64, snapshot: bool) -> bool {
        match self.last_sent {
            None => true,
            Some(t) => (self.changed && snapshot) || log_time >= t + EVERY_NS,
        }
    }

    /// The message: the time, how many events so far, and the last ones, newest first.
    /// Marks the list sent.
    pub fn to_json(&mut self, log_time: u64) -> Value {
        self.changed = false;
        self.last_sent = Some(log_time);
        let secs = |t: u64| (t.saturating_sub(crate::writer::log_time(0.0))) as f64 / 1e9;
        let events: Vec<Value> = self
            .entries
            .iter()
            .map(|e| {
                json!({
                    "time": secs(e.log_time),
                    "level": level_name(e.level),
                    "source": e.name,
                    "message": e.message,
                })
            })
            .collect();
        json!({ "time": secs(log_time), "count": self.total, "events": events })
    }
}

/// The smallest box holding every point added.
#[derive(Debug, Default, Clone, Copy)]
pub struct Extent(Option<[[f64; 2]; 2]>);

impl Extent {
    pub fn add(&mut self, p: Point2) {
        if !p.is_finite() {
            return;
        }
        let [[x0, y0], [x1, y1]] = self.0.unwrap_or([[p.x, p.y], [p.x, p.y]]);
        self.0 = Some([[x0.min(p.x), y0.min(p.y)], [x1.max(p.x), y1.max(p.y)]]);
    }

    pub fn bounds(&self) -> Option<[[f64; 2]; 2]> {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::writer::log_time;

    #[test]
    fn the_list_holds_every_event_so_far_newest_first_up_to_keep() {
        let mut r = RecentEvents::default();
        assert!(
            r.due(log_time(0.0), false),
            "the first list goes out at once"
        );
        r.to_json(log_time(0.0));
        assert!(!r.due(log_time(0.5), true), "nothing new, not a second yet");
        r.push(
            log_time(0.6),
            2,
            "robot/1",
            "robot 1: go-to-goal -> avoid-robot",
        );
        assert!(!r.due(log_time(0.6), false), "waits for a snapshot tick");
        assert!(r.due(log_time(0.65), true));
        for k in 0..KEEP {
            r.push(
                log_time(1.0 + k as f64),
                4,
                "robot/2",
                &format!("event {k}"),
            );
        }
        let v = r.to_json(log_time(60.0));
        assert_eq!(v["count"], 1 + KEEP as u64);
        let events = v["events"].as_array().unwrap();
        assert_eq!(events.len(), KEEP);
        assert_eq!(events[0]["message"], format!("event {}", KEEP - 1));
        assert_eq!(events[0]["level"], "error");
        assert_eq!(events[0]["time"], 1.0 + (KEEP - 1) as f64);
        assert!(r.due(log_time(61.0), false), "once a second regardless");
        assert_eq!(
            crate::json::lichtblick_accepts(&crate::json::recent_events_schema()),
            Ok(())
        );
    }

    #[test]
    fn the_extent_holds_every_point() {
        let mut e = Extent::default();
        assert_eq!(e.bounds(), None);
        e.add(Point2::new(3.0, -1.0));
        e.add(Point2::new(-2.0, 5.0));
        e.add(Point2::new(f64::NAN, 100.0));
        assert_eq!(e.bounds(), Some([[-2.0, -1.0], [3.0, 5.0]]));
    }
}
