//! Which robots carry their id in the 3D view, and where: labels that read at a glance at
//! any crowd size and never run into each other.
//!
//! Up to [`EVERY_ROBOT_UP_TO`] robots every robot is labelled; above it, in a crowd, only
//! robots in a mode other than go-to-goal (the ones worth a look), and of those only one
//! within [`Labels::spacing`] of another labelled robot, at most [`MAX_CROWD_LABELS`]: so ids
//! never fill the view or melt into one blob. Labels are drawn at a fixed pixel size (14 px,
//! 11 px in crowds) to the right of the body, clear of the velocity arrows.

use shared_types::{Mode, Point2};

/// Robots up to which every robot carries its id.
pub const EVERY_ROBOT_UP_TO: usize = 16;
/// Labels at most in one crowd frame (keeps the spacing test O(N x this)).
pub const MAX_CROWD_LABELS: usize = 48;
/// Label heights in pixels: a small group, a crowd.
pub const SMALL_PX: f64 = 14.0;
pub const CROWD_PX: f64 = 11.0;
/// Id labels' colour, 0-255: a dark blue nothing else in the scene has, so the real-app test
/// can find the labels in a screenshot.
pub const LABEL_RGB: [u8; 3] = [20, 20, 80];

/// The label policy of one world.
#[derive(Debug, Clone, Copy)]
pub struct Labels {
    robots: usize,
    radius: f64,
    /// Metres between two labelled robots of a crowd, at least: a fortieth of the world's
    /// larger side, about two label widths in a view framed on most of the world.
    spacing: f64,
    /// Metres from a body's centre to its label's centre.
    offset: f64,
}

/// One label: robot id, where its centre is, and its height in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Label {
    pub robot: usize,
    pub at: Point2,
    pub px: f64,
}

impl Labels {
    pub fn new(robots: usize, radius: f64, world_side: f64) -> Self {
        Self {
            robots,
            radius,
            spacing: world_side / 40.0,
            offset: radius + world_side / 100.0,
        }
    }

    pub fn spacing(&self) -> f64 {
        self.spacing
    }

    /// The labels of one frame, robots given as (position, mode) in id order.
    pub fn place(&self, robots: impl Iterator<Item = (Point2, Mode)>) -> Vec<Label> {
        let crowd = self.robots > EVERY_ROBOT_UP_TO;
        let px = if crowd { CROWD_PX } else { SMALL_PX };
        let mut out: Vec<Label> = Vec::new();
        for (i, (x, mode)) in robots.enumerate() {
            if crowd {
                let clear = out.len() < MAX_CROWD_LABELS
                    && mode != Mode::GoToGoal
                    && out.iter().all(|l| {
                        let body = Point2::new(l.at.x - self.offset, l.at.y);
                        body.distance(x) >= self.spacing
                    });
                if !clear {
                    continue;
                }
            }
            out.push(Label {
                robot: i,
                at: Point2::new(x.x + self.offset.max(self.radius), x.y),
                px,
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` robots 2 m apart in rows of 8; every third one avoids a robot.
    fn grid(n: usize) -> Vec<(Point2, Mode)> {
        (0..n)
            .map(|i| {
                let p = Point2::new(2.0 * (i % 8) as f64, 2.0 * (i / 8) as f64);
                let m = if i % 3 == 0 {
                    Mode::AvoidRobot
                } else {
                    Mode::GoToGoal
                };
                (p, m)
            })
            .collect()
    }

    #[test]
    fn a_small_group_labels_every_robot_to_the_right_of_its_body() {
        let l = Labels::new(4, 0.5, 100.0).place(grid(4).into_iter());
        assert_eq!(l.iter().map(|l| l.robot).collect::<Vec<_>>(), [0, 1, 2, 3]);
        assert_eq!(l[1].at, Point2::new(2.0 + 0.5 + 1.0, 0.0));
        assert!(l.iter().all(|l| l.px == SMALL_PX));
    }

    #[test]
    fn a_crowd_of_64_labels_only_robots_off_go_to_goal_and_never_two_close() {
        let labels = Labels::new(64, 0.5, 139.0);
        let l = labels.place(grid(64).into_iter());
        assert!(!l.is_empty());
        let robots = grid(64);
        for a in &l {
            assert_ne!(robots[a.robot].1, Mode::GoToGoal, "robot {}", a.robot);
            for b in &l {
                if a.robot < b.robot {
                    let d = robots[a.robot].0.distance(robots[b.robot].0);
                    assert!(d >= labels.spacing(), "{} and {}: {d}", a.robot, b.robot);
                }
            }
        }
        // The first candidate is always labelled; a go-to-goal crowd has no label.
        assert_eq!(l[0].robot, 0);
        let gtg = (0..64).map(|i| (Point2::new(i as f64, 0.0), Mode::GoToGoal));
        assert!(labels.place(gtg).is_empty());
        let many = (0..10_000).map(|i| (Point2::new(10.0 * i as f64, 0.0), Mode::AvoidRobot));
        assert_eq!(labels.place(many).len(), MAX_CROWD_LABELS);
    }
}
