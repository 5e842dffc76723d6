//! Random robot placement (`[robots.random]`), reproducible from the seed alone.

use crate::geometry::ObstacleMap;
use crate::rng::SplitMix64;
use shared_types::Point2;

/// Stream tag for placement, so placement and noise never share random numbers.
const PLACEMENT_STREAM: u64 = 0x706c_6163_6531;

/// How many draws one robot may take before the region is declared too crowded.
pub const MAX_TRIES_PER_ROBOT: u32 = 10_000;

/// Uniform in `region`; a point closer than `clearance` to an obstacle or to an earlier robot
/// is drawn again. `Err(k)` when robot `k` could not be placed.
pub fn place_random(
    count: usize,
    seed: u64,
    region: [Point2; 2],
    clearance: f64,
    obstacles: &ObstacleMap,
) -> Result<Vec<Point2>, usize> {
    let mut rng = SplitMix64::stream(seed, PLACEMENT_STREAM);
    let mut out: Vec<Point2> = Vec::with_capacity(count);
    for k in 0..count {
        let mut placed = false;
        for _ in 0..MAX_TRIES_PER_ROBOT {
            let p = Point2::new(
                rng.uniform(region[0].x, region[1].x),
                rng.uniform(region[0].y, region[1].y),
            );
            let clear_of_obstacles = obstacles.signed_distance(p) >= clearance;
            if clear_of_obstacles && out.iter().all(|q| q.distance(p) >= clearance) {
                out.push(p);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(k);
        }
    }
    Ok(out)
}
