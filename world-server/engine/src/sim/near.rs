//! Exact distance comparisons for the neighbour search without a `hypot` per candidate.
//!
//! Sensing orders a robot's neighbours by (distance, id), keeps the pairs closer than a
//! cell and counts contacts: every one of those decisions goes into the trajectory, so they
//! must come out to the bit as they would with `Point2::distance`. A squared distance
//! decides all of them except where two squares (or a square and a radius squared) lie
//! within a relative 1e-12 of each other; only there is the distance itself computed, once
//! per candidate. See `shared_types::decided_by_square` for the bound.

use shared_types::{Point2, SQUARE_BAND as BAND, decided_by_square};

/// Another robot seen from the robot being sensed.
#[derive(Debug, Clone, Copy)]
pub struct Candidate {
    pub id: u32,
    dx: f64,
    dy: f64,
    square: f64,
    /// `hypot(dx, dy)` once asked for, NaN before.
    distance: f64,
}

impl Candidate {
    /// Robot `id` at `q`, seen from `x` (the differences as `x.distance(q)` takes them).
    pub fn new(x: Point2, q: Point2, id: u32) -> Self {
        let (dx, dy) = (x.x - q.x, x.y - q.y);
        Self {
            id,
            dx,
            dy,
            square: dx * dx + dy * dy,
            distance: f64::NAN,
        }
    }

    /// The filler of an empty slot: after every candidate.
    pub const NONE: Candidate = Candidate {
        id: u32::MAX,
        dx: f64::INFINITY,
        dy: 0.0,
        square: f64::INFINITY,
        distance: f64::INFINITY,
    };

    /// `x.distance(q)`, computed at most once.
    pub fn distance(&mut self) -> f64 {
        if self.distance.is_nan() {
            self.distance = self.dx.hypot(self.dy);
        }
        self.distance
    }

    /// `distance <= r`.
    pub fn within(&mut self, r: f64) -> bool {
        match decided_by_square(self.dx, self.dy, r) {
            Some(near) => near,
            None => self.distance() <= r,
        }
    }

    /// `distance < r`.
    pub fn closer_than(&mut self, r: f64) -> bool {
        match decided_by_square(self.dx, self.dy, r) {
            Some(near) => near,
            None => self.distance() < r,
        }
    }

    /// `(distance, id) < (other.distance, other.id)`.
    pub fn before(&mut self, other: &mut Candidate) -> bool {
        if other.square.is_normal() && self.square < other.square * (1.0 - BAND) {
            return true;
        }
        if self.square.is_normal() && other.square < self.square * (1.0 - BAND) {
            return false;
        }
        (self.distance(), self.id) < (other.distance(), other.id)
    }
}

/// The smallest distance among the candidates offered, with `hypot` only for those whose
/// square is not clearly above the smallest square seen so far.
#[derive(Debug, Clone, Copy)]
pub struct Closest {
    pub distance: f64,
    square: f64,
}

impl Default for Closest {
    fn default() -> Self {
        Self {
            distance: f64::INFINITY,
            square: f64::INFINITY,
        }
    }
}

impl Closest {
    pub fn offer(&mut self, c: &mut Candidate) {
        if self.square.is_normal() && c.square > self.square * (1.0 + BAND) {
            return;
        }
        self.distance = self.distance.min(c.distance());
        self.square = self.square.min(c.square);
    }
}

/// The largest distance among the candidates offered, with `hypot` only for those whose
/// square is not clearly below the largest square seen so far.
#[derive(Debug, Clone, Copy, Default)]
pub struct Farthest {
    pub distance: f64,
    square: f64,
}

impl Farthest {
    pub fn offer(&mut self, c: &mut Candidate) {
        if self.square.is_normal() && c.square < self.square * (1.0 - BAND) {
            return;
        }
        self.distance = self.distance.max(c.distance());
        self.square = self.square.max(c.square);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn order_and_closest_agree_with_the_distances_to_the_bit() {
        let mut rng = SplitMix64::new(5);
        for round in 0..3_000 {
            let x = Point2::new(rng.uniform(0.0, 100.0), rng.uniform(0.0, 100.0));
            // Near-ties on purpose: points on one circle, on a lattice, and anywhere.
            let r = rng.uniform(0.5, 4.0);
            let pts: Vec<Point2> = (0..24)
                .map(|k| match k % 3 {
                    0 => {
                        let a = rng.uniform(0.0, std::f64::consts::TAU);
                        Point2::new(x.x + r * a.cos(), x.y + r * a.sin())
                    }
                    1 => Point2::new(x.x + (k % 5) as f64 - 2.0, x.y + (k % 7) as f64 - 3.0),
                    _ => Point2::new(x.x + rng.uniform(-4.0, 4.0), x.y + rng.uniform(-4.0, 4.0)),
                })
                .collect();
            let mut cands: Vec<Candidate> = pts
                .iter()
                .enumerate()
                .map(|(j, &q)| Candidate::new(x, q, j as u32))
                .collect();
            for a in 0..cands.len() {
                for b in 0..cands.len() {
                    let (mut ca, mut cb) = (cands[a], cands[b]);
                    let exact = (x.distance(pts[a]), a as u32) < (x.distance(pts[b]), b as u32);
                    assert_eq!(ca.before(&mut cb), exact, "round {round}: {a} vs {b}");
                }
                assert_eq!(cands[a].within(r), x.distance(pts[a]) <= r);
                assert_eq!(cands[a].closer_than(r), x.distance(pts[a]) < r);
            }
            let mut closest = Closest::default();
            cands.iter_mut().for_each(|c| closest.offer(c));
            let exact = pts
                .iter()
                .map(|&q| x.distance(q))
                .fold(f64::INFINITY, f64::min);
            assert_eq!(closest.distance.to_bits(), exact.to_bits(), "round {round}");
            let mut farthest = Farthest::default();
            cands.iter_mut().for_each(|c| farthest.offer(c));
            let exact = pts.iter().map(|&q| x.distance(q)).fold(0.0, f64::max);
            assert_eq!(
                farthest.distance.to_bits(),
                exact.to_bits(),
                "round {round}"
            );
        }
    }
}
