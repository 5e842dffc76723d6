//! How a run ended, decided from a time window rather than a final snapshot, and contacts
//! counted three ways.
//!
//! A snapshot classifier calls a slow jam a "deadlock" at 200 s that reaches consensus at
//! 311 s, and contact *events* restart at every re-crossing (ten robots circling a cup give
//! thousands). So: contacts are reported as events, as contact ticks (pair-ticks and
//! robot-ticks in touch) and as distinct pairs / robots; the outcome looks at the run's last
//! quarter ([`super::settling::TAIL_SHARE`]).

use super::settling::SettlingReport;
use serde::Serialize;
use std::collections::HashSet;

/// Net progress (units of distance to goal over the tail) below which a robot made none.
/// A quarter of a robot radius of the paper's setting: well above numeric jitter, well
/// below any real approach over tens of seconds.
pub const NO_PROGRESS: f64 = 0.25;

/// How a run went, in order of precedence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// Every robot in and the swarm at rest (settled), no contact.
    Success,
    /// Bodies touched an obstacle or each other.
    Contact,
    /// Robots out, no net progress and near-zero speed over the tail: permanently stuck.
    Deadlock,
    /// Robots out, moving but without net progress over the tail (circling, shuffling).
    Livelock,
    /// Robots out but still approaching: the run was too short to tell.
    Slow,
    /// Every robot in, but the swarm never came to rest.
    NotSettled,
}

impl Outcome {
    pub const ALL: [Outcome; 6] = [
        Outcome::Success,
        Outcome::Contact,
        Outcome::Deadlock,
        Outcome::Livelock,
        Outcome::Slow,
        Outcome::NotSettled,
    ];

    /// Every robot in without contact (the map benchmark's older success), settled or not.
    pub const fn arrived(self) -> bool {
        matches!(self, Outcome::Success | Outcome::NotSettled)
    }

    pub fn name(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::Contact => "contact",
            Outcome::Deadlock => "deadlock",
            Outcome::Livelock => "livelock",
            Outcome::Slow => "slow",
            Outcome::NotSettled => "not-settled",
        }
    }

    /// Classifies a run: contacts first, then arrival and rest, then how the robots that are
    /// out spent the tail. `reached[i]`: robot i inside the reach radius at the end.
    pub fn classify(contacts: &ContactReport, reached: &[bool], s: &SettlingReport) -> Outcome {
        if contacts.events() > 0 {
            return Outcome::Contact;
        }
        let out: Vec<_> = reached
            .iter()
            .zip(&s.per_robot)
            .filter(|(r, _)| !**r)
            .map(|(_, p)| p)
            .collect();
        if out.is_empty() {
            return if s.settled {
                Outcome::Success
            } else {
                Outcome::NotSettled
            };
        }
        if out.iter().any(|r| r.tail_progress > NO_PROGRESS) {
            Outcome::Slow
        } else if out.iter().all(|r| r.tail_mean_speed < s.settle_speed) {
            Outcome::Deadlock
        } else {
            Outcome::Livelock
        }
    }
}

/// Contacts, three ways.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct ContactReport {
    /// Contact events: a pair (or robot and obstacle) coming into touch.
    pub robot_robot_events: u64,
    pub robot_obstacle_events: u64,
    /// Sum over ticks of the pairs (robots) in touch.
    pub robot_robot_ticks: u64,
    pub robot_obstacle_ticks: u64,
    /// Distinct robot pairs that ever touched; distinct robots that ever touched an obstacle.
    pub robot_robot_pairs: u64,
    pub robots_touching_obstacles: u64,
}

impl ContactReport {
    pub fn events(&self) -> u64 {
        self.robot_robot_events + self.robot_obstacle_events
    }
}

/// Counts contact ticks and distinct pairs from each tick's contacts (events come from
/// [`super::metrics`], which counts them as it always has). Sized for its swarm at the start
/// ([`new`](Self::new)), so that a tick allocates nothing unless more than 8 distinct pairs
/// per robot ever touched.
#[derive(Debug, Default)]
pub struct ContactTally {
    pairs: HashSet<(u32, u32)>,
    /// Per robot: it touched an obstacle at some tick.
    touched: Vec<bool>,
    robots_touching: u64,
    robot_robot_ticks: u64,
    robot_obstacle_ticks: u64,
}

/// Distinct pairs reserved per robot: a disc touches at most 6 equal discs at once.
const PAIRS_PER_ROBOT: usize = 8;

impl ContactTally {
    /// A tally for `n` robots.
    pub fn new(n: usize) -> Self {
        let all_pairs = n.saturating_mul(n.saturating_sub(1)) / 2;
        Self {
            pairs: HashSet::with_capacity(all_pairs.min(PAIRS_PER_ROBOT * n)),
            touched: vec![false; n],
            ..Self::default()
        }
    }

    /// One tick: the robot pairs in touch and each robot's distance to the nearest obstacle.
    pub fn observe(&mut self, contacts: &[(u32, u32)], obstacle_distance: &[f64], radius: f64) {
        self.robot_robot_ticks += contacts.len() as u64;
        self.pairs.extend(contacts.iter().copied());
        if self.touched.len() < obstacle_distance.len() {
            self.touched.resize(obstacle_distance.len(), false);
        }
        for (i, &d) in obstacle_distance.iter().enumerate() {
            if d < radius {
                self.robot_obstacle_ticks += 1;
                if !std::mem::replace(&mut self.touched[i], true) {
                    self.robots_touching += 1;
                }
            }
        }
    }

    pub fn report(&self, robot_robot_events: u64, robot_obstacle_events: u64) -> ContactReport {
        ContactReport {
            robot_robot_events,
            robot_obstacle_events,
            robot_robot_ticks: self.robot_robot_ticks,
            robot_obstacle_ticks: self.robot_obstacle_ticks,
            robot_robot_pairs: self.pairs.len() as u64,
            robots_touching_obstacles: self.robots_touching,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::settling::RobotSettling;

    fn robot(progress: f64, speed: f64) -> RobotSettling {
        RobotSettling {
            mean_speed_window: speed,
            control_effort: 0.0,
            chatter: 0.0,
            tail_progress: progress,
            tail_mean_speed: speed,
        }
    }

    fn report(settled: bool, robots: Vec<RobotSettling>) -> SettlingReport {
        SettlingReport {
            settled,
            time_to_settle: settled.then_some(1.0),
            final_spread: 1.0,
            settle_speed: 0.15,
            settle_window: 5.0,
            per_robot: robots,
        }
    }

    fn class(reached: &[bool], s: &SettlingReport) -> Outcome {
        Outcome::classify(&ContactReport::default(), reached, s)
    }

    #[test]
    fn every_class_from_its_window() {
        let all_in = [true, true];
        let one_out = [true, false];
        let rest = report(true, vec![robot(0.0, 0.0), robot(0.0, 0.0)]);
        assert_eq!(class(&all_in, &rest), Outcome::Success);
        let churn = report(false, vec![robot(0.0, 1.0), robot(0.0, 2.0)]);
        assert_eq!(class(&all_in, &churn), Outcome::NotSettled);
        let stuck = report(false, vec![robot(0.0, 0.0), robot(0.01, 0.01)]);
        assert_eq!(class(&one_out, &stuck), Outcome::Deadlock);
        let circling = report(false, vec![robot(0.0, 0.0), robot(0.1, 3.0)]);
        assert_eq!(class(&one_out, &circling), Outcome::Livelock);
        let jam = report(false, vec![robot(0.0, 0.0), robot(4.0, 0.1)]);
        assert_eq!(class(&one_out, &jam), Outcome::Slow);
        let touched = ContactReport {
            robot_obstacle_events: 1,
            ..Default::default()
        };
        assert_eq!(
            Outcome::classify(&touched, &all_in, &rest),
            Outcome::Contact
        );
    }

    #[test]
    fn contacts_count_ticks_and_distinct_pairs() {
        let mut t = ContactTally::default();
        t.observe(&[(0, 1)], &[0.4, 3.0, 3.0], 0.5);
        t.observe(&[(0, 1), (1, 2)], &[0.4, 3.0, 3.0], 0.5);
        t.observe(&[], &[3.0, 0.3, 3.0], 0.5);
        t.observe(&[(0, 1)], &[3.0, 3.0, 3.0], 0.5);
        let r = t.report(3, 2);
        assert_eq!(r.robot_robot_ticks, 4);
        assert_eq!(r.robot_robot_pairs, 2);
        assert_eq!(r.robot_obstacle_ticks, 3);
        assert_eq!(r.robots_touching_obstacles, 2);
        assert_eq!(r.events(), 5);
    }
}
