//! The orientation goal's part of an iteration, for the Jacobian methods: after the rule's
//! step, at the pose it left (its Jacobian evaluated again), the joints turn the last link towards the aim by a change Δθ = k r̃ along
//! r̃ = (I − J⁺J) 1, the all-ones row (the last link's heading is the sum of the angles)
//! projected onto the null space of the position's Jacobian, so that the tip stays where
//! the step put it (to first order) while the heading moves by the angle error's share.
//! Joints the turn would push past a limit are held and the turn solved again without them;
//! where no joint is left free to turn the heading alone (two joints, say), nothing moves.

use super::super::angle::wrap_angle;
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
        // r̃ᵢ = 1 − Jᵢ · (J Jᵀ)⁻¹ Σⱼ Jⱼ over the free joints; Σ r̃ᵢ = |r̃|² ≥ 0 is how far
        // the heading turns per unit of k.
        let normal = Normal::of(columns, Some(held));
        let mut sum = Point::ZERO;
        for (j, &h) in columns.iter().zip(held.iter()) {
            if !h {
                sum += *j;
            }
        }
        let y = normal.solve(0.0, sum);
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
