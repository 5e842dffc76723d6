//! Random robot placement (`[robots.random]`), reproducible from the seed alone.

use super::spacing::Spacing;
use crate::geometry::ObstacleMap;
use crate::rng::SplitMix64;
use shared_types::Point2;

/// Stream tag for placement, so placement and noise never share random numbers.
const PLACEMENT_STREAM: u64 = 0x706c_6163_6531;

/// How many draws one robot may take before the region is declared too crowded.
pub const MAX_TRIES_PER_ROBOT: u32 = 10_000;

/// Uniform in `region`; a point closer than `clearance` to an obstacle or to an earlier robot
/// is drawn again. `Err(k)` when robot `k` could not be placed. Earlier robots are looked up
/// in a grid ([`Spacing`]), which accepts and refuses exactly the draws a search over every
/// earlier robot would, so the same seed places the same robots.
pub fn place_random(
    count: usize,
    seed: u64,
    region: [Point2; 2],
    clearance: f64,
    obstacles: &ObstacleMap,
) -> Result<Vec<Point2>, usize> {
    let mut rng = SplitMix64::stream(seed, PLACEMENT_STREAM);
    let mut placed = Spacing::new(clearance, count);
    for k in 0..count {
        let found = (0..MAX_TRIES_PER_ROBOT).find_map(|_| {
            let p = Point2::new(
                rng.uniform(region[0].x, region[1].x),
                rng.uniform(region[0].y, region[1].y),
            );
            let clear_of_obstacles = obstacles.signed_distance(p) >= clearance;
            (clear_of_obstacles && placed.first_closer(p).is_none()).then_some(p)
        });
        match found {
            Some(p) => placed.add(p),
            None => return Err(k),
        }
    }
    Ok(placed.into_points())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::ObstacleSpec;
    use crate::scenario::{Overrides, Scenario};

    /// FNV-1a over the coordinates' bits, in robot order.
    fn hash(ps: &[Point2]) -> u64 {
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        for p in ps {
            for b in
                p.x.to_bits()
                    .to_le_bytes()
                    .into_iter()
                    .chain(p.y.to_bits().to_le_bytes())
            {
                h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        }
        h
    }

    /// The hashes were taken with the all-pairs placement that came before the grid: the grid
    /// must place every robot exactly where it did.
    #[test]
    fn placements_are_those_of_the_all_pairs_search() {
        let mut wrong = Vec::new();
        let mut check = |what: String, ps: &[Point2], expected: u64| {
            if hash(ps) != expected {
                wrong.push(format!("{what}: {:#x}, expected {expected:#x}", hash(ps)));
            }
        };
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        for (file, expected) in [
            ("fig5-nsb-swarm.toml", 0xc8e7_4912_5404_964c),
            ("fig7-modified-swarm.toml", 0xc8e7_4912_5404_964c),
        ] {
            let sc = Scenario::load(&root.join(file), &Overrides::default()).unwrap();
            check(file.to_string(), &sc.positions, expected);
        }
        // A large, dense swarm around an obstacle (the bench's density, 4 m² per robot).
        let side = (5_000.0f64 * 16.0).sqrt().ceil();
        let map = ObstacleMap::new(&[ObstacleSpec::Circle {
            center: Point2::new(side / 4.0, side / 4.0),
            radius: 3.0,
        }]);
        let region = [Point2::new(1.0, 1.0), Point2::new(side - 1.0, side - 1.0)];
        for (seed, expected) in [
            (1u64, 0xbd21_67ff_b5bf_c1ca_u64),
            (3, 0x156a_767b_d283_b849),
        ] {
            let ps = place_random(5_000, seed, region, 2.0, &map).unwrap();
            check(format!("5,000 robots, seed {seed}"), &ps, expected);
        }
        // Crowded enough that robots are drawn again many times.
        let tight = [Point2::new(0.0, 0.0), Point2::new(30.0, 30.0)];
        let ps = place_random(120, 5, tight, 2.0, &ObstacleMap::new(&[])).unwrap();
        check("crowded".into(), &ps, 0x41db_3694_7d1f_c78b);
        assert!(wrong.is_empty(), "placement changed:\n{}", wrong.join("\n"));
    }
}
