//! Ear clipping: triangles for a simple polygon, because Foxglove's triangle lists do not
//! triangulate concave outlines themselves.

/// Triangles (as index triples into `p`) covering the simple polygon `p` (either winding).
pub fn triangulate(p: &[[f64; 2]]) -> Vec<[usize; 3]> {
    let n = p.len();
    if n < 3 {
        return Vec::new();
    }
    let area2: f64 = (0..n).map(|i| cross(p[i], p[(i + 1) % n])).sum();
    let ccw = area2 > 0.0;
    let mut idx: Vec<usize> = if ccw {
        (0..n).collect()
    } else {
        (0..n).rev().collect()
    };
    let mut out = Vec::with_capacity(n - 2);
    let mut guard = 0;
    while idx.len() > 3 && guard < n * n {
        guard += 1;
        let m = idx.len();
        let ear = (0..m).find(|&k| {
            let (a, b, c) = (p[idx[(k + m - 1) % m]], p[idx[k]], p[idx[(k + 1) % m]]);
            orient(a, b, c) > 0.0
                && idx.iter().all(|&j| {
                    let q = p[j];
                    q == a || q == b || q == c || !inside(q, a, b, c)
                })
        });
        match ear {
            Some(k) => {
                out.push([idx[(k + m - 1) % m], idx[k], idx[(k + 1) % m]]);
                idx.remove(k);
            }
            None => break,
        }
    }
    if idx.len() == 3 {
        out.push([idx[0], idx[1], idx[2]]);
    }
    out
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - b[0] * a[1]
}

fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn inside(q: [f64; 2], a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> bool {
    orient(a, b, q) >= 0.0 && orient(b, c, q) >= 0.0 && orient(c, a, q) >= 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(p: &[[f64; 2]], t: &[[usize; 3]]) -> f64 {
        t.iter()
            .map(|&[a, b, c]| orient(p[a], p[b], p[c]).abs() / 2.0)
            .sum()
    }

    #[test]
    fn u_cup_is_covered_exactly() {
        let cup = shared_types::fixtures::FIG8_CUP;
        let t = triangulate(&cup);
        assert_eq!(t.len(), 6);
        // 18 x 14 outer box minus the 10 x 10 cavity.
        assert!((area(&cup, &t) - (18.0 * 14.0 - 100.0)).abs() < 1e-9);
        let rev: Vec<_> = cup.iter().rev().copied().collect();
        assert!((area(&rev, &triangulate(&rev)) - 152.0).abs() < 1e-9);
    }
}
