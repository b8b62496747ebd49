//! CCD (cyclic coordinate descent): one sweep from the tip's joint to the base's, each joint
//! turned by the angle between the tip and the target seen from its pivot (a fraction of it,
//! below full steps) and clamped into its range as it is set, before the next joint aims.
//! The tip is turned with each joint, so the sweep costs O(n) after one forward pass.
//!
//! With an aim, while the point one last link short of the target along the wanted heading
//! is within the other links' reach, the sweep brings the last joint there instead and the
//! last joint then turns its link to the wanted heading.

use super::super::angle::{direction, turned, wrap_angle};
use super::super::chain::Point;
use super::Step;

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

/// Where the aim asks the last joint to be, and the last link's heading there, if the aim
/// is set and that point is within reach of the joints before it.
pub(super) fn wrist_goal(step: &Step, angles: &[f64]) -> Option<(Point, f64)> {
    let aim = step.aim?;
    let chain = step.chain;
    let n = chain.len();
    if n < 2 {
        return None;
    }
    let current: f64 = angles[..n].iter().sum();
    let heading = current + wrap_angle(aim.heading - current) * aim.share();
    let last = chain.links[n - 1].length;
    let wrist = step.target - direction(heading) * last;
    let inner = step.reach - last;
    (chain.base.distance(wrist) <= inner).then_some((wrist, heading))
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
        let turn = (r.x * t.y - r.y * t.x).atan2(r.dot(t)) * settings.step_fraction;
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
