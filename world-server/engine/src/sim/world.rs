//! The ground truth: robot positions as single integrators, stepped by the agents' commands.

use rayon::prelude::*;
use shared_types::{Command, Mode, Point2};

/// What the world made of one robot's command for one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Applied {
    /// A valid command for this tick and robot.
    Ok(Mode),
    /// No command arrived (or it answered another tick): the robot held still.
    Missed,
    /// A command arrived but was refused (non-finite velocity, unknown mode, wrong robot):
    /// the robot held still.
    Refused,
}

/// Checks one robot's command for `tick`. Returns the velocity to apply and what happened.
/// Lockstep needs the command for this very tick; realtime (`accept_stale`) takes the newest
/// command answering any earlier tick.
pub fn validate_command(
    robot: u32,
    tick: u64,
    cmd: Option<&Command>,
    accept_stale: bool,
) -> (Point2, Applied) {
    match cmd {
        None => (Point2::ZERO, Applied::Missed),
        Some(c) if c.tick > tick || (c.tick != tick && !accept_stale) => {
            (Point2::ZERO, Applied::Missed)
        }
        Some(c) if c.robot_id != robot => (Point2::ZERO, Applied::Refused),
        Some(c) => match c.validated_mode() {
            Some(mode) => (c.velocity, Applied::Ok(mode)),
            None => (Point2::ZERO, Applied::Refused),
        },
    }
}

/// `sat(v, max_speed)`: `v` scaled down to at most `max_speed`.
///
/// A command is only checked to be finite, and an agent may send any finite velocity (the
/// wire fuzzer sent `(0.5, 1.8e308)`): there `v.y * max_speed` overflows, or the norm itself
/// does, and the robot would have jumped to infinity. Such a velocity is scaled by a power
/// of two first (exact), which keeps its direction. Ordinary velocities take the first,
/// unchanged expression, so no trajectory changes by a bit.
pub fn saturate(v: Point2, max_speed: f64) -> Point2 {
    if v.norm_within(max_speed) {
        return v;
    }
    let n = v.norm();
    if n <= max_speed {
        return v;
    }
    let s = Point2::new(v.x * max_speed / n, v.y * max_speed / n);
    if s.x.is_finite() && s.y.is_finite() {
        return s;
    }
    let w = Point2::new(v.x * TINY, v.y * TINY);
    let m = w.norm();
    Point2::new(w.x / m * max_speed, w.y / m * max_speed)
}

/// 2^-600: brings any finite coordinate far below the square root of `f64::MAX`.
const TINY: f64 = 2.409919865102884e-181;

/// Robot positions and the velocities last applied.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldState {
    pub tick: u64,
    pub positions: Vec<Point2>,
    pub velocities: Vec<Point2>,
}

impl WorldState {
    pub fn new(positions: Vec<Point2>) -> Self {
        let n = positions.len();
        Self {
            tick: 0,
            positions,
            velocities: vec![Point2::ZERO; n],
        }
    }

    /// One tick: `x += dt * sat(v, max_speed)` for every robot. A function of the state and
    /// the (already validated, finite) velocities only.
    pub fn step(&mut self, velocities: &[Point2], dt: f64, max_speed: f64) {
        self.step_in(None, velocities, dt, max_speed);
    }

    /// [`step`](Self::step) in chunks of `par` robots on the current rayon pool (inside
    /// [`crate::workers::Workers::run`]): each robot's integration is its own, so the result is the same.
    pub fn step_in(&mut self, par: Option<usize>, velocities: &[Point2], dt: f64, max_speed: f64) {
        let step = |(x, applied): (&mut [Point2], &mut [Point2]), v: &[Point2]| {
            for ((x, applied), v) in x.iter_mut().zip(applied.iter_mut()).zip(v) {
                let v = saturate(*v, max_speed);
                x.x += dt * v.x;
                x.y += dt * v.y;
                *applied = v;
            }
        };
        let (x, applied) = (&mut self.positions[..], &mut self.velocities[..]);
        match par {
            None => step((x, applied), velocities),
            Some(chunk) => x
                .par_chunks_mut(chunk)
                .zip(applied.par_chunks_mut(chunk))
                .zip(velocities.par_chunks(chunk))
                .for_each(|(xa, v)| step(xa, v)),
        }
        self.tick += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huge_finite_velocities_saturate_to_finite_ones() {
        // Found by the wire fuzzer (tests/fuzz/wire/): the y component overflowed to inf.
        for v in [
            Point2::new(0.5, f64::MAX),
            Point2::new(f64::MAX, f64::MAX),
            Point2::new(-1e308, 1e300),
        ] {
            let s = saturate(v, 3.0);
            assert!(s.x.is_finite() && s.y.is_finite(), "{v:?} -> {s:?}");
            assert!((s.norm() - 3.0).abs() < 1e-12, "{v:?} -> {s:?}");
            assert!(s.x.signum() == v.x.signum() && s.y.signum() == v.y.signum());
        }
        // Ordinary ones keep the first expression, bit for bit.
        let v = Point2::new(30.0, 40.0);
        assert_eq!(
            saturate(v, 3.0),
            Point2::new(30.0 * 3.0 / 50.0, 40.0 * 3.0 / 50.0)
        );
    }

    #[test]
    fn step_saturates_and_integrates() {
        let mut w = WorldState::new(vec![Point2::new(0.0, 0.0), Point2::new(1.0, 1.0)]);
        w.step(&[Point2::new(30.0, 40.0), Point2::new(1.0, 0.0)], 0.01, 3.0);
        assert!(
            (w.positions[0].x - 0.018).abs() < 1e-15 && (w.positions[0].y - 0.024).abs() < 1e-15
        );
        assert_eq!(w.positions[1], Point2::new(1.01, 1.0));
        assert_eq!(w.tick, 1);
    }

    #[test]
    fn bad_commands_hold_the_robot_still() {
        let ok = Command::new(2, 5, Point2::new(1.0, 0.0), Mode::GoToGoal);
        assert_eq!(
            validate_command(2, 5, Some(&ok), false),
            (Point2::new(1.0, 0.0), Applied::Ok(Mode::GoToGoal))
        );
        let nan = Command {
            velocity: Point2::new(f64::NAN, 0.0),
            ..ok
        };
        assert_eq!(
            validate_command(2, 5, Some(&nan), false),
            (Point2::ZERO, Applied::Refused)
        );
        let inf = Command {
            velocity: Point2::new(0.0, f64::INFINITY),
            ..ok
        };
        assert_eq!(
            validate_command(2, 5, Some(&inf), false).1,
            Applied::Refused
        );
        let bad_mode = Command { mode: 99, ..ok };
        assert_eq!(
            validate_command(2, 5, Some(&bad_mode), false).1,
            Applied::Refused
        );
        assert_eq!(validate_command(3, 5, Some(&ok), false).1, Applied::Refused);
        assert_eq!(validate_command(2, 6, Some(&ok), false).1, Applied::Missed);
        assert_eq!(validate_command(2, 5, None, false).1, Applied::Missed);
        assert_eq!(
            validate_command(2, 7, Some(&ok), true).1,
            Applied::Ok(Mode::GoToGoal),
            "realtime takes stale commands"
        );
        assert_eq!(
            validate_command(2, 4, Some(&ok), true).1,
            Applied::Missed,
            "never a command from the future"
        );
    }
}
