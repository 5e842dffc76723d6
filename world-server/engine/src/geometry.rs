//! Obstacles as parry2d shapes: closest boundary point, signed distance, inside test.

use parry2d_f64::math::{Isometry, Point, Vector};
use parry2d_f64::query::PointQuery;
use parry2d_f64::shape::{Ball, Cuboid, Polyline};
use shared_types::Point2;

/// An obstacle as the scenario describes it.
#[derive(Debug, Clone, PartialEq)]
pub enum ObstacleSpec {
    Circle {
        center: Point2,
        radius: f64,
    },
    /// Axis-aligned `[min, max]`, then rotated by `angle` about its centre.
    Rectangle {
        min: Point2,
        max: Point2,
        angle: f64,
    },
    /// A simple polygon, either winding, possibly concave.
    Polygon {
        points: Vec<Point2>,
    },
}

impl ObstacleSpec {
    pub fn kind(&self) -> &'static str {
        match self {
            ObstacleSpec::Circle { .. } => "circle",
            ObstacleSpec::Rectangle { .. } => "rectangle",
            ObstacleSpec::Polygon { .. } => "polygon",
        }
    }
}

/// The nearest obstacle boundary point seen from a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    pub point: Point2,
    /// Unit outward normal (from the obstacle towards free space).
    pub normal: Point2,
    /// Signed distance: negative inside.
    pub distance: f64,
    pub obstacle: usize,
}

enum Shape {
    Ball(Ball),
    Cuboid(Cuboid),
    /// Closed boundary; the vertices are kept for the even-odd inside test.
    Polygon(Polyline, Vec<Point2>),
}

/// One obstacle, placed in the world.
pub struct Obstacle {
    pub spec: ObstacleSpec,
    shape: Shape,
    iso: Isometry<f64>,
    /// Axis-aligned bounds, for pruning distance queries.
    lo: Point2,
    hi: Point2,
    centroid: Point2,
}

impl Obstacle {
    /// Builds the parry shape. The spec must be valid (see scenario validation).
    pub fn new(spec: ObstacleSpec) -> Self {
        let (shape, iso, centroid) = match &spec {
            ObstacleSpec::Circle { center, radius } => (
                Shape::Ball(Ball::new(*radius)),
                Isometry::translation(center.x, center.y),
                *center,
            ),
            ObstacleSpec::Rectangle { min, max, angle } => {
                let c = Point2::new((min.x + max.x) / 2.0, (min.y + max.y) / 2.0);
                let half = Vector::new((max.x - min.x) / 2.0, (max.y - min.y) / 2.0);
                (
                    Shape::Cuboid(Cuboid::new(half)),
                    Isometry::new(Vector::new(c.x, c.y), *angle),
                    c,
                )
            }
            ObstacleSpec::Polygon { points } => {
                let verts: Vec<Point<f64>> = points.iter().map(|p| Point::new(p.x, p.y)).collect();
                let n = verts.len() as u32;
                let idx = (0..n).map(|i| [i, (i + 1) % n]).collect();
                let c = Point2::new(
                    points.iter().map(|p| p.x).sum::<f64>() / points.len() as f64,
                    points.iter().map(|p| p.y).sum::<f64>() / points.len() as f64,
                );
                (
                    Shape::Polygon(Polyline::new(verts, Some(idx)), points.clone()),
                    Isometry::identity(),
                    c,
                )
            }
        };
        let aabb = match &shape {
            Shape::Ball(b) => b.aabb(&iso),
            Shape::Cuboid(c) => c.aabb(&iso),
            Shape::Polygon(p, _) => p.aabb(&iso),
        };
        Self {
            spec,
            shape,
            iso,
            lo: Point2::new(aabb.mins.x, aabb.mins.y),
            hi: Point2::new(aabb.maxs.x, aabb.maxs.y),
            centroid,
        }
    }

    /// Whether `p` is farther than `bound` from this obstacle's bounding box (distance 0
    /// inside it), so farther from the obstacle too: `hypot(dx, dy) > bound`, to the bit,
    /// without the `hypot` where the squares decide it, and none at all for an unbounded
    /// search (sensing asks for the nearest obstacle at any distance).
    fn box_beyond(&self, p: Point2, bound: f64) -> bool {
        let dx = (self.lo.x - p.x).max(0.0).max(p.x - self.hi.x);
        let dy = (self.lo.y - p.y).max(0.0).max(p.y - self.hi.y);
        bound != f64::INFINITY && !Point2::new(dx, dy).norm_within(bound)
    }

    /// Closest boundary point, outward normal and signed distance.
    pub fn nearest(&self, p: Point2) -> (Point2, Point2, f64) {
        let q = Point::new(p.x, p.y);
        let (proj, inside) = match &self.shape {
            Shape::Ball(b) => {
                let r = b.project_point(&self.iso, &q, false);
                (r.point, r.is_inside)
            }
            Shape::Cuboid(c) => {
                let r = c.project_point(&self.iso, &q, false);
                (r.point, r.is_inside)
            }
            Shape::Polygon(line, verts) => {
                let r = line.project_point(&self.iso, &q, false);
                (r.point, contains(verts, p))
            }
        };
        let bp = Point2::new(proj.x, proj.y);
        let (dx, dy) = (p.x - bp.x, p.y - bp.y);
        let dist = dx.hypot(dy);
        let normal = if dist > 1e-12 {
            let s = if inside { -1.0 } else { 1.0 };
            Point2::new(s * dx / dist, s * dy / dist)
        } else {
            // Exactly on the boundary: point away from the centroid.
            let (cx, cy) = (p.x - self.centroid.x, p.y - self.centroid.y);
            let n = cx.hypot(cy);
            if n > 1e-12 {
                Point2::new(cx / n, cy / n)
            } else {
                Point2::new(1.0, 0.0)
            }
        };
        (bp, normal, if inside { -dist } else { dist })
    }
}

/// Even-odd point-in-polygon test.
fn contains(verts: &[Point2], p: Point2) -> bool {
    let mut inside = false;
    let mut j = verts.len() - 1;
    for i in 0..verts.len() {
        let (a, b) = (verts[i], verts[j]);
        if (a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// All obstacles of a world, queried for the nearest boundary point.
pub struct ObstacleMap {
    obstacles: Vec<Obstacle>,
}

impl ObstacleMap {
    pub fn new(specs: &[ObstacleSpec]) -> Self {
        Self {
            obstacles: specs.iter().cloned().map(Obstacle::new).collect(),
        }
    }

    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    pub fn is_empty(&self) -> bool {
        self.obstacles.is_empty()
    }

    /// The nearest boundary point over all obstacles (smallest signed distance), or `None`
    /// when no obstacle is within `max_distance`.
    pub fn nearest_within(&self, p: Point2, max_distance: f64) -> Option<Nearest> {
        let mut best: Option<Nearest> = None;
        for (i, o) in self.obstacles.iter().enumerate() {
            let bound = best.map_or(max_distance, |b| b.distance.min(max_distance));
            if o.box_beyond(p, bound) {
                continue;
            }
            let (point, normal, distance) = o.nearest(p);
            if distance <= max_distance && best.is_none_or(|b| distance < b.distance) {
                best = Some(Nearest {
                    point,
                    normal,
                    distance,
                    obstacle: i,
                });
            }
        }
        best
    }

    /// Smallest signed distance to any obstacle (`f64::INFINITY` without obstacles).
    pub fn signed_distance(&self, p: Point2) -> f64 {
        self.nearest_within(p, f64::INFINITY)
            .map_or(f64::INFINITY, |n| n.distance)
    }
}

/// Density of the hexagonal packing of equal discs, the densest in the plane (Thue, Fejes
/// Toth): `pi / (2 sqrt 3)`.
pub const HEX_DENSITY: f64 = 0.906_899_682_117_108_9;

/// The default reach radius for `n` robots that keep `d` apart: the radius of a disc that
/// holds `n` discs of diameter `d` at hexagonal density, `(d / 2) sqrt(n / eta)`, which bounds
/// the centres of the densest packing of `n` such discs from above for every `n` (1 + that
/// ratio bounds the tabulated optimal container radii), plus a margin of one robot radius,
/// `d / 2`, for a swarm that is not perfectly packed. See docs/reach-radius.md.
pub fn packing_reach_radius(n: usize, d: f64) -> f64 {
    0.5 * d * ((n as f64 / HEX_DENSITY).sqrt() + 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> ObstacleSpec {
        ObstacleSpec::Rectangle {
            min: Point2::new(30.0, 40.0),
            max: Point2::new(50.0, 60.0),
            angle: 0.0,
        }
    }

    #[test]
    fn rectangle_distance_point_and_normal() {
        let o = Obstacle::new(square());
        let (p, n, d) = o.nearest(Point2::new(40.0, 62.0));
        assert!((d - 2.0).abs() < 1e-12);
        assert!((p.y - 60.0).abs() < 1e-12 && (p.x - 40.0).abs() < 1e-12);
        assert!((n.y - 1.0).abs() < 1e-12);
        let (_, n, d) = o.nearest(Point2::new(40.0, 59.0));
        assert!((d + 1.0).abs() < 1e-12, "negative inside: {d}");
        assert!((n.y - 1.0).abs() < 1e-12, "normal still points out");
    }

    #[test]
    fn rotated_rectangle() {
        let o = Obstacle::new(ObstacleSpec::Rectangle {
            min: Point2::new(-1.0, -1.0),
            max: Point2::new(1.0, 1.0),
            angle: std::f64::consts::FRAC_PI_4,
        });
        // A corner now points along +x at distance sqrt(2).
        let (_, _, d) = o.nearest(Point2::new(3.0, 0.0));
        assert!((d - (3.0 - 2f64.sqrt())).abs() < 1e-9);
    }

    #[test]
    fn concave_polygon_inside_the_cup_is_outside_the_obstacle() {
        // U opening downwards: cavity x 62..72, y 24..34.
        let pts = shared_types::fixtures::FIG8_CUP;
        let o = Obstacle::new(ObstacleSpec::Polygon {
            points: pts.iter().map(|&p| p.into()).collect(),
        });
        let (_, n, d) = o.nearest(Point2::new(67.0, 30.0));
        assert!((d - 4.0).abs() < 1e-12, "{d}");
        assert!((n.y + 1.0).abs() < 1e-12, "cavity roof normal points down");
        let (_, _, d) = o.nearest(Point2::new(60.0, 30.0));
        assert!((d + 2.0).abs() < 1e-12, "inside a leg: {d}");
    }

    #[test]
    fn circle_and_map_pruning() {
        let map = ObstacleMap::new(&[
            ObstacleSpec::Circle {
                center: Point2::new(0.0, 0.0),
                radius: 1.0,
            },
            square(),
        ]);
        let n = map.nearest_within(Point2::new(3.0, 0.0), 4.0).unwrap();
        assert_eq!(n.obstacle, 0);
        assert!((n.distance - 2.0).abs() < 1e-12);
        assert!(map.nearest_within(Point2::new(3.0, 0.0), 1.5).is_none());
        assert!((map.signed_distance(Point2::new(0.0, 0.5)) + 0.5).abs() < 1e-12);
    }
}
