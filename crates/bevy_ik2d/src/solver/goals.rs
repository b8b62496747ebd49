//! What a chain wants besides its tip on the target: the side its middle bends to, the way
//! its last link points, and the posture it keeps with its spare joints.

use super::chain::Point;

/// Which way a chain bends: the side of the line from its root to its target that its
/// middle joint lies on. Points are in the chain's frame, as the target is.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Bend {
    /// Whichever way the method takes the chain.
    #[default]
    Free,
    /// The middle joint's angle positive (counter-clockwise): looking from the root along
    /// the line to the target, the middle joint lies to its right, as an elbow does whose
    /// forearm turns counter-clockwise from the upper arm.
    CounterClockwise,
    /// The middle joint's angle negative (clockwise): the middle joint to the left.
    Clockwise,
    /// The middle joint on the side of the root–target line where this point (a pole, a
    /// knee or elbow target) lies. Where the point sits near the line the side last taken
    /// holds (see [`POLE_HYSTERESIS`]), so a target crossing it does not flip the limb.
    Toward(Point),
}

/// A pole this close to the root–target line (the sine of the angle between the two, seen
/// from the root) keeps the side the chain bent to last: about 6°.
pub const POLE_HYSTERESIS: f64 = 0.1;

impl Bend {
    /// The sign of the middle joint's angle this bend asks for, +1 or −1, for a chain based
    /// at `base` reaching for `target`, given the sign taken last (`previous`, 0 for none);
    /// 0 for [`Bend::Free`] or a pole that gives no side.
    pub fn sign(self, base: Point, target: Point, previous: f64) -> f64 {
        match self {
            Self::Free => 0.0,
            Self::CounterClockwise => 1.0,
            Self::Clockwise => -1.0,
            Self::Toward(pole) => {
                let (t, p) = (target - base, pole - base);
                let scale = t.length() * p.length();
                let cross = t.cross(p);
                if !(scale > 0.0 && cross.is_finite()) {
                    return previous;
                }
                let sine = cross / scale;
                // A pole to the left of root → target wants the middle joint to the left:
                // a clockwise (negative) middle angle.
                let wanted = if sine > 0.0 { -1.0 } else { 1.0 };
                if previous != 0.0 && wanted != previous && sine.abs() < POLE_HYSTERESIS {
                    previous
                } else {
                    wanted
                }
            }
        }
    }
}

/// An orientation goal: the heading the last link (from the last joint to the end effector)
/// is to take, beside the tip's position.
///
/// The position comes first: the Jacobian methods turn the last link in what the position
/// leaves free (its null space), CCD and FABRIK reach for the target less the last link
/// along the wanted heading while that point is within reach, and the run ranks any pose
/// short of the position's threshold below every pose within it. A run is reached when
/// both are within their thresholds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aim {
    /// The wanted heading of the last link in the chain's frame, radians counter-clockwise
    /// from +y (the solver's headings).
    pub heading: f64,
    /// The share of the angle error each iteration asks for, 0 to 1 (1: all of it; 0: the
    /// aim only judges the run).
    pub weight: f64,
    /// A run is reached only when the angle error is at or below this, radians ≥ 0.
    pub threshold: f64,
}

impl Aim {
    /// The weight each iteration applies: NaN or below 0 is 0, above 1 is 1.
    pub(super) fn share(&self) -> f64 {
        if self.weight >= 1.0 {
            1.0
        } else if self.weight > 0.0 {
            self.weight
        } else {
            0.0
        }
    }
}

/// A preferred posture: the pose a chain with spare joints is pulled towards, in what the
/// position (and the aim, if any) leaves free, so that it reaches the same targets as
/// without, in a natural pose rather than wherever the last run left it. The Jacobian
/// methods pull; CCD, FABRIK and two-bone (which has no spare joint) do not.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Posture {
    /// The share of the way to the preferred pose each iteration asks for, 0 to 1 (0: off).
    pub weight: f64,
    /// The preferred angle of each joint, radians (as the run's angles count).
    pub preferred: Vec<f64>,
    /// Each joint's stiffness, ≥ 0: how strongly it is held to its preferred angle (0: not
    /// at all; 1 the usual; a stiff joint strays less and the others move more). Missing
    /// entries count as 1.
    pub stiffness: Vec<f64>,
}

impl Posture {
    /// The pull on joint `i` at `angle`: weight × stiffness × (preferred − angle).
    pub(super) fn pull(&self, i: usize, angle: f64) -> f64 {
        let weight = if self.weight >= 1.0 {
            1.0
        } else if self.weight > 0.0 {
            self.weight
        } else {
            return 0.0;
        };
        let stiffness = self.stiffness.get(i).copied().unwrap_or(1.0);
        let stiffness = if stiffness > 0.0 && stiffness.is_finite() {
            stiffness
        } else {
            0.0
        };
        let Some(&preferred) = self.preferred.get(i) else {
            return 0.0;
        };
        let pull = weight * stiffness * (preferred - angle);
        if pull.is_finite() { pull } else { 0.0 }
    }
}

impl Bend {
    /// Where a chain bending to `side` (+1, −1) from `base` towards `target` pulls its middle
    /// joint: the pole itself when it lies on that side, else a point half the reach off
    /// the root–target line's midpoint on that side. `None` for no side.
    pub(super) fn point(self, side: f64, base: Point, target: Point, reach: f64) -> Option<Point> {
        if side == 0.0 {
            return None;
        }
        let d = target - base;
        if let Self::Toward(pole) = self {
            let p = pole - base;
            if d.cross(p) * side < 0.0 {
                return Some(pole);
            }
        }
        let length = d.length();
        let across = if length > 0.0 {
            // Right of the line for +1 (a counter-clockwise middle angle), left for −1.
            Point::new(d.y, -d.x) * (side / length)
        } else {
            Point::new(side, 0.0)
        };
        Some(base + d * 0.5 + across * (0.5 * reach))
    }
}

/// Whether `middle` lies on `side` of the line from `base` to `target`.
pub(super) fn on_side(side: f64, base: Point, target: Point, middle: Point) -> bool {
    let (d, m) = (target - base, middle - base);
    -d.cross(m) * side > 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pole_gives_its_side_and_holds_it_near_the_line() {
        let base = Point::ZERO;
        let target = Point::new(0.0, 2.0);
        let left = Bend::Toward(Point::new(-1.0, 1.0));
        assert_eq!(left.sign(base, target, 0.0), -1.0);
        assert_eq!(
            Bend::Toward(Point::new(1.0, 1.0)).sign(base, target, 0.0),
            1.0
        );
        // Just across the line: the side taken last holds; well across, it follows.
        let just_right = Bend::Toward(Point::new(0.05, 1.0));
        assert_eq!(just_right.sign(base, target, -1.0), -1.0);
        assert_eq!(just_right.sign(base, target, 0.0), 1.0);
        assert_eq!(
            Bend::Toward(Point::new(0.5, 1.0)).sign(base, target, -1.0),
            1.0
        );
        // A pole on the root or a NaN one gives no new side.
        assert_eq!(Bend::Toward(base).sign(base, target, -1.0), -1.0);
        assert_eq!(
            Bend::Toward(Point::new(f64::NAN, 0.0)).sign(base, target, 1.0),
            1.0
        );
        assert_eq!(Bend::Free.sign(base, target, 1.0), 0.0);
    }
}
