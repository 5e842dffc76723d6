//! The barrier QP solved exactly by enumerating its active sets: in two dimensions the
//! minimiser of `|u - u0|^2` over `{a_k^T u <= b_k} ∩ {|u| <= V}` has at most two active
//! constraints, so it is one of
//!
//! - `u0` itself (nothing active),
//! - the projection of `u0` onto one line `a_k^T u = b_k`, or onto the circle `|u| = V`,
//! - the crossing of two lines, or of one line with the circle.
//!
//! Every feasible candidate is at least as far from `u0` as the minimiser, and the minimiser
//! is a candidate, so the nearest feasible candidate is the minimiser. At most
//! `1 + (m + 1) + m (m - 1) / 2 + 2 m` candidates (55 for nine barriers), each checked
//! against `m + 1` constraints: no iteration, no allocation. `clarabel` answers the same
//! question; `tests::agrees_with_clarabel_on_random_instances` checks that they agree.

use super::{Barrier, Barriers};
use crate::vector::V2;

/// A candidate may miss a constraint by this much (relative to `1 + |b|`) and still count
/// as feasible: the rounding of a line crossing.
const TOLERANCE: f64 = 1e-9;
/// Lines closer to parallel than this (|det| over the product of the normals) do not cross.
const PARALLEL: f64 = 1e-12;

/// The minimiser, or `None` when no velocity satisfies every constraint.
pub fn solve(u0: V2, barriers: &Barriers, max_speed: f64) -> Option<V2> {
    // The barriers in order, on the stack: every slot up to `m` is `Some`.
    let mut list: [Option<Barrier>; super::MAX_BARRIERS] = [None; super::MAX_BARRIERS];
    let mut m = 0;
    for (slot, b) in list.iter_mut().zip(barriers.iter()) {
        *slot = Some(*b);
        m += 1;
    }
    let rows = &list[..m];
    let feasible = |u: V2| {
        u.norm() <= max_speed * (1.0 + TOLERANCE)
            && rows
                .iter()
                .flatten()
                .all(|b| b.a.dot(&u) - b.b <= TOLERANCE * (1.0 + b.b.abs()))
    };
    let mut best: Option<(f64, V2)> = None;
    let mut consider = |u: V2| {
        if u.iter().all(|v| v.is_finite()) && feasible(u) {
            let cost = (u - u0).norm_squared();
            if best.is_none_or(|(c, _)| cost < c) {
                best = Some((cost, u));
            }
        }
    };
    consider(u0);
    if u0.norm() > 0.0 {
        consider(u0 * (max_speed / u0.norm()));
    }
    for (k, bk) in rows.iter().flatten().enumerate() {
        let n2 = bk.a.norm_squared();
        if n2 == 0.0 {
            continue;
        }
        consider(u0 - bk.a * ((bk.a.dot(&u0) - bk.b) / n2));
        for u in line_circle(bk, max_speed) {
            consider(u);
        }
        for bl in rows[k + 1..].iter().flatten() {
            if let Some(u) = crossing(bk, bl) {
                consider(u);
            }
        }
    }
    best.map(|(_, u)| u)
}

/// Where `a_k^T u = b_k` and `a_l^T u = b_l` cross (Cramer's rule).
fn crossing(k: &Barrier, l: &Barrier) -> Option<V2> {
    let det = k.a.x * l.a.y - k.a.y * l.a.x;
    if det.abs() <= PARALLEL * k.a.norm() * l.a.norm() {
        return None;
    }
    Some(V2::new(
        (k.b * l.a.y - k.a.y * l.b) / det,
        (k.a.x * l.b - k.b * l.a.x) / det,
    ))
}

/// Where `a^T u = b` crosses `|u| = V`: the foot of the line `p = a b / |a|^2` plus or minus
/// `sqrt(V^2 - |p|^2)` along the line.
fn line_circle(k: &Barrier, max_speed: f64) -> impl Iterator<Item = V2> {
    let n = k.a.norm();
    let foot = k.a * (k.b / (n * n));
    let along = V2::new(-k.a.y, k.a.x) / n;
    let rest = max_speed * max_speed - foot.norm_squared();
    let points = (rest >= 0.0).then(|| {
        let t = rest.sqrt();
        [foot + along * t, foot - along * t]
    });
    points.into_iter().flatten()
}

#[cfg(test)]
mod tests {
    use super::super::{Filtered, Source, filter, filter_clarabel};
    use super::*;
    use crate::vector::saturate;

    /// SplitMix64, for reproducible instances without a dependency.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }

        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    /// Barriers as `cbf` builds them: neighbours and an obstacle point at random offsets
    /// (some inside `D`, so some instances are infeasible), random gamma.
    fn instance(rng: &mut Rng) -> (V2, Barriers, f64) {
        let mut b = Barriers::default();
        let m = (rng.next() * 10.0) as usize; // 0..=9
        let gamma = rng.range(0.5, 20.0);
        let keep = rng.range(1.0, 2.5);
        for slot in b.list.iter_mut().take(m) {
            let (r, a) = (
                rng.range(0.8 * keep, 4.0),
                rng.range(0.0, std::f64::consts::TAU),
            );
            let delta = V2::new(a.cos(), a.sin()) * r;
            let source = if rng.next() < 0.2 {
                Source::Obstacle
            } else {
                Source::Robot
            };
            let share = if source == Source::Robot { 0.5 } else { 1.0 };
            *slot = Some(Barrier::new(delta, share, gamma, keep, source));
        }
        let a = rng.range(0.0, std::f64::consts::TAU);
        let u0 = V2::new(a.cos(), a.sin()) * rng.range(0.0, 4.0);
        (u0, b, rng.range(0.5, 4.0))
    }

    #[test]
    fn agrees_with_clarabel_on_random_instances() {
        let mut rng = Rng(0x5eed);
        let (mut solved, mut infeasible, mut apart) = (0, 0, 0);
        for i in 0..5000 {
            let (u0, b, vmax) = instance(&mut rng);
            let exact = filter(u0, &b, vmax);
            let reference = filter_clarabel(u0, &b, vmax);
            match (exact, reference) {
                (Filtered::Unchanged(x), Filtered::Unchanged(y)) => assert_eq!(x, y),
                (Filtered::Solved(x), Filtered::Solved(y)) => {
                    solved += 1;
                    // Both answer the same minimiser: equal objective to the interior
                    // point's accuracy, and the exact one never worse; where the problem is
                    // badly conditioned (a line almost tangent to the speed circle) the
                    // interior point's u may sit up to ~1e-4 along the flat direction.
                    let s0 = saturate(u0, vmax);
                    let (cx, cy) = ((x - s0).norm_squared(), (y - s0).norm_squared());
                    assert!(cx <= cy + 1e-7 * (1.0 + cy), "instance {i}: {cx} > {cy}");
                    assert!(cy - cx <= 1e-6 * (1.0 + cy), "instance {i}: {cx} vs {cy}");
                    assert!((x - y).norm() < 1e-3, "instance {i}: {x:?} vs {y:?}");
                    if (x - y).norm() > 1e-6 {
                        apart += 1;
                    }
                }
                (Filtered::Infeasible, Filtered::Infeasible) => infeasible += 1,
                (x, y) => panic!("instance {i}: exact {x:?}, clarabel {y:?}"),
            }
        }
        // The instances exercise both outcomes of the solver, not only the shortcut.
        assert!(
            solved > 1000 && infeasible > 100,
            "{solved} solved, {infeasible} infeasible"
        );
        assert!(
            apart * 100 < solved,
            "{apart} of {solved} more than 1e-6 apart"
        );
    }
}
