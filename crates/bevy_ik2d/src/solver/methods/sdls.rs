//! SDLS (selectively damped least squares, Buss & Kim 2005): J = Σ σᵢ uᵢ vᵢᵀ (two singular
//! values for a planar tip). Each term's step σᵢ⁻¹ (uᵢ · e) vᵢ is scaled so that no joint
//! moves by more than γᵢ = min(1, 1 / Mᵢ) · γ_max, where Mᵢ = σᵢ⁻¹ Σⱼ |vⱼᵢ| |Jⱼ| is how far
//! the tip would move per unit of task motion along uᵢ; the sum is bounded by γ_max again,
//! then clamped. Stable near singular poses without a damping constant to tune.

use std::f64::consts::FRAC_PI_4;

use super::super::chain::{Point, manipulability};
use super::{Scratch, Step, add_clamped};

/// The largest joint change of any one iteration, radians (Buss & Kim's γ_max).
const MAX_CHANGE: f64 = FRAC_PI_4;

/// One step; returns the largest change.
pub(super) fn step(step: &Step, scratch: &mut Scratch, angles: &mut [f64]) -> f64 {
    let n = step.chain.len();
    let e = (step.target - step.tip) * step.settings.step_fraction;
    let columns = &step.columns[..n];
    // The singular values and the direction u₁ of the larger, as the manipulability
    // ellipse has them; u₂ is perpendicular.
    let (big, small, angle) = manipulability(columns);
    let first = Point::new(angle.cos(), angle.sin());
    let directions = [
        (big * big, first),
        (small * small, Point::new(-first.y, first.x)),
    ];
    let total = &mut scratch.deltas[..n];
    total.fill(0.0);
    let tiny = 1e-12 * (big * big + small * small);
    for (sigma2, u) in directions {
        if sigma2.is_nan() || sigma2 <= tiny {
            continue;
        }
        let sigma = sigma2.sqrt();
        let alpha = u.dot(e);
        // vᵢ = Jᵀ uᵢ / σᵢ; the term's joint change is σᵢ⁻¹ α vᵢ = α Jᵀuᵢ / σᵢ².
        let mut m = 0.0;
        let mut largest: f64 = 0.0;
        for j in columns {
            let v = j.dot(u) / sigma;
            m += v.abs() * j.length();
            largest = largest.max((alpha * v / sigma).abs());
        }
        let m = m / sigma;
        let gamma = if m > 1.0 { 1.0 / m } else { 1.0 } * MAX_CHANGE;
        let scale = if largest > gamma {
            gamma / largest
        } else {
            1.0
        };
        for (t, j) in total.iter_mut().zip(columns) {
            *t += alpha * j.dot(u) / sigma2 * scale;
        }
    }
    let largest = total.iter().fold(0.0f64, |l, t| l.max(t.abs()));
    let scale = if largest > MAX_CHANGE {
        MAX_CHANGE / largest
    } else {
        1.0
    };
    let total = &scratch.deltas[..n];
    add_clamped(angles, &step.chain.links, step.settings.constraints, |i| {
        total[i] * scale
    })
}
