//! The pulls of an iteration once the goals are met, for the Jacobian methods: after the
//! rule's step (and the aim's turn), at the pose they left, each joint is pulled towards its
//! preferred angle (weight × stiffness × the difference, times the step fraction), and the
//! joints before a longer chain's middle joint turn it towards its bend point; the pull
//! projected onto the null space of the position's Jacobian, z − Jᵀ(JJᵀ)⁻¹Jz, and with
//! an aim also off the heading's direction in it, so that neither goal moves (to first
//! order), each change bounded so that the second-order drift stays well within the
//! threshold. Each angle is then held in its limits. The run pulls only once the goals are
//! met, so the pull never slows the reaching.

use super::super::chain::Point;
use super::super::goals::on_side;
use super::super::settings::MAX_JOINT_STEP;
use super::aim::heading_solve;
use super::{Normal, Scratch, Step};

/// Pulls the joints towards the preferred posture; returns the largest change.
pub(super) fn null_space_pull(step: &Step, scratch: &mut Scratch, angles: &mut [f64]) -> f64 {
    let n = step.chain.len();
    step.chain
        .jacobian(angles, &mut scratch.aim_pivots, &mut scratch.aim_columns);
    let columns = &scratch.aim_columns[..n];
    let pull = &mut scratch.deltas[..n];
    let fraction = step.settings.step_fraction;
    let mut any = false;
    for (i, p) in pull.iter_mut().enumerate() {
        *p = step
            .posture
            .map_or(0.0, |posture| posture.pull(i, angles[i]))
            * fraction;
        any |= *p != 0.0;
    }
    if let Some(towards) = step.bend_point {
        // The middle joint's pivot M moves by z × (M − Pᵢ) per radian of joint i < m: each
        // such joint turns by that motion's share along M → bend point, over the reach.
        let m = n / 2;
        let middle = scratch.aim_pivots[m];
        let gap = towards - middle;
        let length = gap.length();
        let wrong = !on_side(step.side, step.chain.base, step.target, middle);
        if wrong && length > 0.0 && length.is_finite() {
            let dir = gap * (1.0 / length);
            for (p, &pivot) in pull[..m].iter_mut().zip(&scratch.aim_pivots[..m]) {
                let r = middle - pivot;
                let along = Point::new(-r.y, r.x).dot(dir) / step.reach;
                *p += along * length.min(step.reach) / step.reach * fraction;
                any = true;
            }
        }
    }
    if !any {
        return 0.0;
    }
    let normal = Normal::of(columns, None);
    let mut jz = Point::ZERO;
    for (j, p) in columns.iter().zip(pull.iter()) {
        jz += *j * *p;
    }
    let y = normal.solve(0.0, jz);
    for (p, j) in pull.iter_mut().zip(columns) {
        *p -= j.dot(y);
    }
    if step.aim.is_some() {
        // r̃ = (I − J⁺J) 1, the heading's direction in the null space: the pull less its
        // share along r̃ leaves the heading (1 · pull) where it is.
        let y = heading_solve(normal, columns, None);
        let (mut gain, mut turn) = (0.0, 0.0);
        for (p, j) in pull.iter().zip(columns) {
            gain += 1.0 - j.dot(y);
            turn += *p;
        }
        if gain > 1e-9 {
            let k = turn / gain;
            for (p, j) in pull.iter_mut().zip(columns) {
                *p -= k * (1.0 - j.dot(y));
            }
        }
    }
    // The projection holds the goals to first order; a pull of δ radians moves the tip by
    // about δ² × reach. Bounded so that drift stays within a quarter of the threshold,
    // which the next iteration's step takes back.
    let cap = (0.5 * (step.settings.threshold / step.reach).sqrt()).min(MAX_JOINT_STEP);
    let largest = pull.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    let scale = if largest > cap { cap / largest } else { 1.0 };
    let mut motion: f64 = 0.0;
    for (i, (a, link)) in angles.iter_mut().zip(&step.chain.links).enumerate() {
        let mut next = *a + pull[i] * scale;
        if step.settings.constraints {
            next = link.limits.clamp(next);
        }
        motion = motion.max((next - *a).abs());
        *a = next;
    }
    motion
}
