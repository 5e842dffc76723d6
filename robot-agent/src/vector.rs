//! Conversions between wire points and nalgebra vectors, and the small vector helpers the
//! control laws share.

use nalgebra::Vector2;
use shared_types::Point2;

pub type V2 = Vector2<f64>;

pub fn to_vec(p: Point2) -> V2 {
    V2::new(p.x, p.y)
}

pub fn to_point(v: V2) -> Point2 {
    Point2::new(v.x, v.y)
}

/// Scales `v` down to at most `max_speed` (the saturation the world applies as well).
/// A non-finite input gives zero: a controller never emits NaN.
pub fn saturate(v: V2, max_speed: f64) -> V2 {
    let n = v.norm();
    if !n.is_finite() {
        V2::zeros()
    } else if n > max_speed {
        v * (max_speed / n)
    } else {
        v
    }
}

/// `R(+pi/2) v`: counter-clockwise quarter turn.
pub fn rot_ccw(v: V2) -> V2 {
    V2::new(-v.y, v.x)
}

/// `R(-pi/2) v`: clockwise quarter turn.
pub fn rot_cw(v: V2) -> V2 {
    V2::new(v.y, -v.x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturation_caps_norm_and_keeps_direction() {
        let v = saturate(V2::new(30.0, 40.0), 3.0);
        assert!((v.norm() - 3.0).abs() < 1e-12);
        assert!((v.x / v.y - 0.75).abs() < 1e-12);
        assert_eq!(saturate(V2::new(1.0, 1.0), 3.0), V2::new(1.0, 1.0));
        assert_eq!(saturate(V2::new(f64::NAN, 1.0), 3.0), V2::zeros());
    }

    #[test]
    fn quarter_turns() {
        assert_eq!(rot_cw(V2::new(0.0, 1.0)), V2::new(1.0, 0.0));
        assert_eq!(rot_ccw(V2::new(0.0, 1.0)), V2::new(-1.0, 0.0));
    }
}
