//! The orientation goal's part of an iteration, for the Jacobian methods: after the rule's
//! step, at the pose it left (its Jacobian evaluated again), the joints turn the last link towards the aim by a change Δθ = k r̃ along
//! r̃ = (I − J⁺J) 1, the all-ones row (the last link's heading is the sum of the angles)
//! projected onto the null space of the position's Jacobian, so that the tip stays where
//! the step put it (to first order) while the heading moves by the angle error's share.
//! Joints the turn would push past a limit are held and the turn solved again without them;
//! where no joint is left free to turn the heading alone (two joints, say), nothing moves.
//!
//! The methods that aim in their own way (CCD, FABRIK, two-bone) share [`wrist_goal`]: the
//! point one last link short of the target along the wanted heading.

use super::super::angle::{direction, wrap_angle};
use super::super::chain::{Normal, Point};
use super::{Scratch, Step, step_scale};

/// Turns the last link towards the aim; returns the largest change.
pub(super) fn null_space_turn(step: &Step, scratch: &mut Scratch, angles: &mut [f64]) -> f64 {
    let Some(aim) = step.aim else {
        return 0.0;
    };
    let n = step.chain.len();
    let heading: f64 = angles[..n].iter().sum();
    let error = wrap_angle(aim.heading - heading) * aim.share() * step.settings.step_fraction;
    if error == 0.0 || !error.is_finite() {
        return 0.0;
    }
    // The Jacobian at the pose the rule's step left, so that the turn is (to first order)
    // free of the position there.
    step.chain
        .jacobian(angles, &mut scratch.aim_pivots, &mut scratch.aim_columns);
    let columns = &scratch.aim_columns[..n];
    let links = &step.chain.links[..n];
    let held = &mut scratch.aim_held[..n];
    let turn = &mut scratch.deltas[..n];
    held.fill(false);
    let constraints = step.settings.constraints;
    for _ in 0..=n {
        // Σ r̃ᵢ = |r̃|² ≥ 0 is how far the heading turns per unit of k.
        let y = heading_solve(Normal::of(columns, Some(held)), columns, Some(held));
        let mut gain = 0.0;
        for i in 0..n {
            turn[i] = if held[i] {
                0.0
            } else {
                1.0 - columns[i].dot(y)
            };
            gain += turn[i];
        }
        if gain.is_nan() || gain <= 1e-9 {
            return 0.0;
        }
        let k = error / gain;
        let largest = turn.iter().fold(0.0f64, |m, t| m.max((k * t).abs()));
        let k = k * step_scale(largest);
        let mut changed = false;
        if constraints {
            for i in 0..n {
                if !held[i] && !links[i].limits.contains(angles[i] + k * turn[i]) {
                    held[i] = true;
                    changed = true;
                }
            }
        }
        if changed {
            continue;
        }
        let mut motion: f64 = 0.0;
        for i in 0..n {
            let mut next = angles[i] + k * turn[i];
            if constraints {
                next = links[i].limits.clamp(next);
            }
            motion = motion.max((next - angles[i]).abs());
            angles[i] = next;
        }
        return motion;
    }
    0.0
}

/// y = (J Jᵀ)⁻¹ Σⱼ Jⱼ over the joints not `held`, with `normal` their J Jᵀ: the heading's
/// direction in the position's null space is then r̃ᵢ = 1 − Jᵢ · y (0 for a held joint).
pub(super) fn heading_solve(normal: Normal, columns: &[Point], held: Option<&[bool]>) -> Point {
    let mut sum = Point::ZERO;
    for (i, j) in columns.iter().enumerate() {
        if !held.is_some_and(|h| h[i]) {
            sum += *j;
        }
    }
    normal.solve(0.0, sum)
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
