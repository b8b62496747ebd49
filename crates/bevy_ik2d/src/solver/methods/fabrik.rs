//! FABRIK (forward and backward reaching, Aristidou & Lasenby 2011): one backward pass (the
//! tip on the target, each joint pulled back along its link towards the next) and one
//! forward pass (the base back in place, each joint pushed out again), then the angles read
//! off the forward pass (a fraction of the way, below full steps).
//!
//! Limits: in the backward pass a link's heading is held within its child joint's range from
//! the child link's heading; in the forward pass each joint's angle from its parent's
//! heading is clamped into its range before the next position is placed, so the pose a pass
//! ends with is within limits exactly.
//!
//! With an aim, the backward pass lays the last link along the wanted heading, so that it
//! reaches for the target less the last link (while that point is within reach).

use std::f64::consts::PI;

use super::super::angle::{direction, heading, nearest_turn};
use super::super::chain::Limits;
use super::aim::wrist_goal;
use super::{Scratch, Step};

/// One backward and one forward pass; returns the largest change.
pub(super) fn step(step: &Step, scratch: &mut Scratch, angles: &mut [f64]) -> f64 {
    let (chain, settings) = (step.chain, step.settings);
    let n = chain.len();
    let constrained = settings.constraints;
    let points = &mut scratch.points[..=n];
    points[..n].copy_from_slice(&step.pivots[..n]);
    // The heading of the link placed last, which holds the next one in the backward pass.
    let mut child_heading = 0.0;
    // With an aim (while the point it asks of the last joint is within reach), the last
    // link is laid along the wanted heading.
    let aimed = wrist_goal(step, angles).map(|(_, heading)| heading);
    // Backward: the tip on the target, each joint pulled back along its link.
    points[n] = step.target;
    for i in (0..n).rev() {
        let mut h = match aimed {
            Some(heading) if i + 1 == n => heading,
            _ => heading(points[i] - points[i + 1]) - PI,
        };
        if constrained && i + 1 < n {
            // Joint i + 1's angle, child heading − this heading, must lie in its range.
            let limits = chain.links[i + 1].limits;
            let relative = joint_angle(child_heading - h, angles[i + 1], limits, true);
            h = child_heading - relative;
        }
        points[i] = points[i + 1] - direction(h) * chain.links[i].length;
        child_heading = h;
    }
    // Forward: the base back in place, each joint's angle from its parent's heading.
    points[0] = chain.base;
    let mut parent_heading = 0.0;
    let next = &mut scratch.deltas[..n];
    for i in 0..n {
        let h = heading(points[i + 1] - points[i]);
        let angle = joint_angle(
            h - parent_heading,
            angles[i],
            chain.links[i].limits,
            constrained,
        );
        next[i] = angle;
        parent_heading += angle;
        points[i + 1] = points[i] + direction(parent_heading) * chain.links[i].length;
    }
    blend(angles, next, settings.step_fraction)
}

/// The joint angle for a link whose heading relative to its parent is `relative`: the
/// representative (modulo a turn) nearest `near`, then held in `limits` if `constrained`.
fn joint_angle(relative: f64, near: f64, limits: Limits, constrained: bool) -> f64 {
    let angle = nearest_turn(relative, near);
    if constrained {
        limits.clamp(angle)
    } else {
        angle
    }
}

/// `a` moved `fraction` of the way to `b`, each angle within its limits still (they are
/// intervals, and both ends are inside): `b` itself at full steps, else a point between the
/// two (held there against rounding).
fn blend(angles: &mut [f64], towards: &[f64], fraction: f64) -> f64 {
    let mut motion: f64 = 0.0;
    for (a, &b) in angles.iter_mut().zip(towards) {
        let next = if fraction >= 1.0 {
            b
        } else {
            let (low, high) = if *a <= b { (*a, b) } else { (b, *a) };
            let v = *a + (b - *a) * fraction;
            if v < low {
                low
            } else if v > high {
                high
            } else {
                v
            }
        };
        motion = motion.max((next - *a).abs());
        *a = next;
    }
    motion
}
