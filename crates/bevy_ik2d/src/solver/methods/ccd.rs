//! CCD (cyclic coordinate descent): one sweep from the tip's joint to the base's, each joint
//! turned by the angle between the tip and the target seen from its pivot (a fraction of it,
//! below full steps) and clamped into its range as it is set, before the next joint aims.
//! The tip is turned with each joint, so the sweep costs O(n) after one forward pass.
//!
//! With an aim, while the point one last link short of the target along the wanted heading
//! is within the other links' reach, the sweep brings the last joint there instead and the
//! last joint then turns its link to the wanted heading.

use super::super::angle::turned;
use super::super::chain::Point;
use super::Step;
use super::aim::wrist_goal;

/// One sweep; returns the largest change.
pub(super) fn step(step: &Step, angles: &mut [f64]) -> f64 {
    let n = step.chain.len();
    if let Some((wrist, heading)) = wrist_goal(step, angles) {
        let mut motion = sweep(step, angles, n - 1, step.pivots[n - 1], wrist);
        // The last joint: its link to the wanted heading, from its parent's new heading.
        let parent: f64 = angles[..n - 1].iter().sum();
        let last = n - 1;
        let mut next =
            angles[last] + (heading - parent - angles[last]) * step.settings.step_fraction;
        if step.settings.constraints {
            next = step.chain.links[last].limits.clamp(next);
        }
        motion = motion.max((next - angles[last]).abs());
        angles[last] = next;
        return motion;
    }
    sweep(step, angles, n, step.tip, step.target)
}

/// One sweep of joints `count − 1` down to 0 bringing `end` (the point they carry) onto
/// `goal`; returns the largest change.
fn sweep(step: &Step, angles: &mut [f64], count: usize, end: Point, goal: Point) -> f64 {
    let (chain, settings) = (step.chain, step.settings);
    let mut end = end;
    let mut motion: f64 = 0.0;
    for i in (0..count).rev() {
        let pivot = step.pivots[i];
        let (r, t) = (end - pivot, goal - pivot);
        if r.length() == 0.0 || t.length() == 0.0 {
            continue;
        }
        // Counter-clockwise from r to t.
        let turn = r.cross(t).atan2(r.dot(t)) * settings.step_fraction;
        let mut next = angles[i] + turn;
        if settings.constraints {
            next = chain.links[i].limits.clamp(next);
        }
        let change = next - angles[i];
        angles[i] = next;
        motion = motion.max(change.abs());
        end = pivot + turned(r, change);
    }
    motion
}
