//! Per-tick measurements that the run summary reports.

use crate::sim::sensing::Frame;
use crate::sim::world::Applied;
use shared_types::{Mode, ModeCounts, Point2};

/// Accumulates the run's measurements, tick by tick.
#[derive(Debug)]
pub struct Metrics {
    radius: f64,
    rendezvous: Point2,
    reach_radius: f64,
    pub min_obstacle_distance: f64,
    pub min_robot_distance: f64,
    pub robot_obstacle_contacts: u64,
    pub robot_robot_contacts: u64,
    in_obstacle_contact: Vec<bool>,
    prev_contacts: Vec<(u32, u32)>,
    pub path_length: Vec<f64>,
    pub mode_ticks: Vec<ModeCounts>,
    pub missed: Vec<u64>,
    pub refused: Vec<u64>,
    /// The mode each robot's last command was applied in.
    pub last_mode: Vec<Mode>,
    /// Sim time since which every robot has been within the reach radius.
    consensus_since: Option<f64>,
    pub reached_now: usize,
    /// Which robots are within the reach radius now.
    pub reached_flags: Vec<bool>,
    last: Vec<Point2>,
}

impl Metrics {
    pub fn new(positions: &[Point2], radius: f64, rendezvous: Point2, reach_radius: f64) -> Self {
        let n = positions.len();
        Self {
            radius,
            rendezvous,
            reach_radius,
            min_obstacle_distance: f64::INFINITY,
            min_robot_distance: f64::INFINITY,
            robot_obstacle_contacts: 0,
            robot_robot_contacts: 0,
            in_obstacle_contact: vec![false; n],
            prev_contacts: Vec::new(),
            path_length: vec![0.0; n],
            mode_ticks: vec![ModeCounts::default(); n],
            missed: vec![0; n],
            refused: vec![0; n],
            last_mode: vec![Mode::GoToGoal; n],
            consensus_since: None,
            reached_now: 0,
            reached_flags: vec![false; n],
            last: positions.to_vec(),
        }
    }

    /// Observes the positions at sim time `t`, with the facts the sensing pass gathered.
    pub fn observe(&mut self, positions: &[Point2], frame: &Frame, t: f64) {
        for (i, (&d, &x)) in frame.obstacle_distance.iter().zip(positions).enumerate() {
            self.min_obstacle_distance = self.min_obstacle_distance.min(d);
            let touching = d < self.radius;
            if touching && !self.in_obstacle_contact[i] {
                self.robot_obstacle_contacts += 1;
            }
            self.in_obstacle_contact[i] = touching;
            self.path_length[i] += self.last[i].distance(x);
            self.last[i] = x;
        }
        self.min_robot_distance = self.min_robot_distance.min(frame.min_robot_distance);
        // A contact counts once until it ends: count pairs not in contact last tick.
        let new = frame
            .contacts
            .iter()
            .filter(|p| self.prev_contacts.binary_search(p).is_err())
            .count();
        self.robot_robot_contacts += new as u64;
        self.prev_contacts.clone_from(&frame.contacts);

        for (flag, x) in self.reached_flags.iter_mut().zip(positions) {
            *flag = x.distance(self.rendezvous) <= self.reach_radius;
        }
        self.reached_now = self.reached_flags.iter().filter(|r| **r).count();
        if self.reached_now == positions.len() {
            self.consensus_since.get_or_insert(t);
        } else {
            self.consensus_since = None;
        }
    }

    /// Records what the world made of robot `i`'s command.
    pub fn command(&mut self, i: usize, applied: Applied) {
        self.last_mode[i] = match applied {
            Applied::Ok(mode) => mode,
            _ => Mode::Missed,
        };
        match applied {
            Applied::Ok(mode) => self.mode_ticks[i].add(mode),
            Applied::Missed => {
                self.missed[i] += 1;
                self.mode_ticks[i].add(Mode::Missed);
            }
            Applied::Refused => {
                self.missed[i] += 1;
                self.refused[i] += 1;
                self.mode_ticks[i].add(Mode::Missed);
            }
        }
    }

    pub fn time_to_consensus(&self) -> Option<f64> {
        self.consensus_since
    }

    pub fn reached(&self, x: Point2) -> bool {
        x.distance(self.rendezvous) <= self.reach_radius
    }

    /// Exact smallest pair distance by brute force, for runs whose robots never came within
    /// a grid cell of each other (the per-tick figure only covers nearby pairs).
    pub fn observe_all_pairs(&mut self, positions: &[Point2]) {
        for (i, p) in positions.iter().enumerate() {
            for q in &positions[i + 1..] {
                self.min_robot_distance = self.min_robot_distance.min(p.distance(*q));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(d: &[f64], contacts: &[(u32, u32)], min_rr: f64) -> Frame {
        Frame {
            obstacle_distance: d.to_vec(),
            min_robot_distance: min_rr,
            contacts: contacts.to_vec(),
        }
    }

    #[test]
    fn contacts_count_once_until_they_end() {
        let p = [Point2::new(0.0, 0.0), Point2::new(0.8, 0.0)];
        let mut m = Metrics::new(&p, 0.5, Point2::new(100.0, 100.0), 1.0);
        m.observe(&p, &frame(&[0.4, 3.0], &[(0, 1)], 0.8), 0.0);
        m.observe(&p, &frame(&[0.3, 3.0], &[(0, 1)], 0.8), 0.1);
        m.observe(&p, &frame(&[0.6, 3.0], &[], 0.8), 0.2);
        m.observe(&p, &frame(&[0.4, 3.0], &[(0, 1)], 0.8), 0.3);
        assert_eq!(m.robot_obstacle_contacts, 2);
        assert_eq!(m.robot_robot_contacts, 2);
        assert_eq!(m.min_obstacle_distance, 0.3);
    }

    #[test]
    fn consensus_must_hold_to_the_end() {
        let near = [Point2::new(0.0, 0.0)];
        let far = [Point2::new(5.0, 0.0)];
        let mut m = Metrics::new(&far, 0.5, Point2::new(0.0, 0.0), 1.0);
        let f = frame(&[f64::INFINITY], &[], f64::INFINITY);
        m.observe(&near, &f, 1.0);
        m.observe(&far, &f, 2.0);
        assert_eq!(m.time_to_consensus(), None);
        m.observe(&near, &f, 3.0);
        m.observe(&near, &f, 4.0);
        assert_eq!(m.time_to_consensus(), Some(3.0));
        assert!((m.path_length[0] - 15.0).abs() < 1e-12);
    }
}
