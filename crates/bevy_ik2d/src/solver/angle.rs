//! Angle helpers every part of the solver shares, in the solver's convention (Bevy's):
//! radians, counter-clockwise positive, headings measured from +y.

use std::f64::consts::{PI, TAU};

use super::chain::Point;

/// The angle of `v` counter-clockwise from +y, radians in (−π, π]: a link's heading.
pub fn heading(v: Point) -> f64 {
    (-v.x).atan2(v.y)
}

/// The unit vector of heading `h` (counter-clockwise from +y), the inverse of [`heading`].
#[inline]
pub fn direction(h: f64) -> Point {
    let (s, c) = h.sin_cos();
    Point::new(-s, c)
}

/// `angle` plus the whole turns that bring it nearest `near`.
pub fn nearest_turn(angle: f64, near: f64) -> f64 {
    angle + ((near - angle) / TAU).round() * TAU
}

/// `a` in (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let wrapped = a - TAU * (a / TAU).round();
    if wrapped <= -PI {
        wrapped + TAU
    } else {
        wrapped
    }
}

/// `v` turned counter-clockwise by `angle`.
pub fn turned(v: Point, angle: f64) -> Point {
    let (s, c) = angle.sin_cos();
    Point::new(v.x * c - v.y * s, v.x * s + v.y * c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrapped_angles_stay_in_the_half_open_circle() {
        for a in [-7.0, -PI, -1.0, 0.0, 1.0, PI, 4.0, 13.0] {
            let w = wrap_angle(a);
            assert!(w > -PI - 1e-12 && w <= PI + 1e-12, "{a} -> {w}");
            let turns = (a - w) / TAU;
            assert!((turns - turns.round()).abs() < 1e-9, "{a} -> {w}");
        }
        assert_eq!(wrap_angle(-PI), PI);
    }

    #[test]
    fn turning_a_vector_adds_to_its_heading() {
        let v = Point::new(0.3, -1.2);
        let h = heading(v);
        let t = turned(v, 0.7);
        assert!((heading(t) - wrap_angle(h + 0.7)).abs() < 1e-12);
        assert_eq!(nearest_turn(0.1, 7.0), 0.1 + TAU);
    }

    #[test]
    fn headings_count_counter_clockwise_from_up() {
        // A quarter turn counter-clockwise from +y is -x, as Rot2 and Quat::from_rotation_z
        // turn +y.
        assert!((heading(Point::new(-1.0, 0.0)) - PI / 2.0).abs() < 1e-12);
        let d = direction(0.3);
        assert!((heading(d) - 0.3).abs() < 1e-12 && (d.length() - 1.0).abs() < 1e-12);
        let up = turned(Point::new(0.0, 1.0), PI / 2.0);
        assert!(up.distance(Point::new(-1.0, 0.0)) < 1e-12, "{up:?}");
    }
}
