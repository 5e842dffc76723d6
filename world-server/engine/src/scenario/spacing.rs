//! A grid of points added one at a time, for the set-up checks over robot pairs (random
//! placement, start overlaps): each new point is compared with the points in the 3 x 3 cells
//! around it only, so placing or checking N robots is O(N) instead of O(N²).

use shared_types::Point2;
use std::collections::HashMap;

/// Points by cell. Cells are `2 * min_dist` wide, so any pair closer than `min_dist` lies in
/// the same or adjacent cells with a wide margin against rounding in `x / cell`; a hash map
/// keeps memory proportional to the points, however large the region.
pub struct Spacing {
    min_dist: f64,
    cell: f64,
    points: Vec<Point2>,
    cells: HashMap<(i64, i64), Vec<u32>>,
}

impl Spacing {
    /// `min_dist` must be positive and finite.
    pub fn new(min_dist: f64, capacity: usize) -> Self {
        Self {
            min_dist,
            cell: 2.0 * min_dist,
            points: Vec::with_capacity(capacity),
            cells: HashMap::with_capacity(capacity),
        }
    }

    /// The cell of `p`; `as` saturates, which keeps the mapping monotone on each axis, so
    /// near points still fall in adjacent cells.
    fn key(&self, p: Point2) -> (i64, i64) {
        (
            (p.x / self.cell).floor() as i64,
            (p.y / self.cell).floor() as i64,
        )
    }

    /// The smallest id of an added point closer than `min_dist` to `p`.
    pub fn first_closer(&self, p: Point2) -> Option<u32> {
        let (cx, cy) = self.key(p);
        let mut first: Option<u32> = None;
        for x in cx.saturating_sub(1)..=cx.saturating_add(1) {
            for y in cy.saturating_sub(1)..=cy.saturating_add(1) {
                for &id in self.cells.get(&(x, y)).map_or(&[][..], Vec::as_slice) {
                    if self.points[id as usize].distance(p) < self.min_dist
                        && first.is_none_or(|f| id < f)
                    {
                        first = Some(id);
                    }
                }
            }
        }
        first
    }

    /// Adds `p` with the next id (0, 1, ...).
    pub fn add(&mut self, p: Point2) {
        let id = self.points.len() as u32;
        self.points.push(p);
        self.cells.entry(self.key(p)).or_default().push(id);
    }

    #[cfg(test)]
    pub fn points(&self) -> &[Point2] {
        &self.points
    }

    pub fn into_points(self) -> Vec<Point2> {
        self.points
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn finds_the_first_closer_point_as_a_full_search_does() {
        let mut rng = SplitMix64::new(11);
        let mut s = Spacing::new(1.5, 0);
        // Some far outside any sensible region, and negative coordinates too.
        for k in 0..600 {
            let scale = if k % 50 == 0 { 1e12 } else { 30.0 };
            let p = Point2::new(rng.uniform(-scale, scale), rng.uniform(-30.0, 30.0));
            let full = s
                .points()
                .iter()
                .position(|q| q.distance(p) < 1.5)
                .map(|i| i as u32);
            assert_eq!(s.first_closer(p), full, "point {k}");
            s.add(p);
        }
        assert_eq!(s.into_points().len(), 600);
    }
}
