//! CCD (cyclic coordinate descent): one sweep from the tip's joint to the base's, each joint
//! turned by the angle between the tip and the target seen from its pivot (a fraction of it,
//! below full steps) and clamped into its range as it is set, before the next joint aims.
//! The tip is turned with each joint, so the sweep costs O(n) after one forward pass.

use super::super::angle::turned;
use super::Step;

/// One sweep; returns the largest change.
pub(super) fn step(step: &Step, angles: &mut [f64]) -> f64 {
    let (chain, settings) = (step.chain, step.settings);
    let mut tip = step.tip;
    let mut motion: f64 = 0.0;
    for i in (0..chain.len()).rev() {
        let pivot = step.pivots[i];
        let (r, t) = (tip - pivot, step.target - pivot);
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
        tip = pivot + turned(r, change);
    }
    motion
}
