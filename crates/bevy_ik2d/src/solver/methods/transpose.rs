//! The Jacobian transpose: Δθ = α Jᵀe with Buss's step length α = ⟨e, JJᵀe⟩ / |JJᵀe|² (the
//! α that minimises the linearised error along Jᵀe), then each angle clamped. No inverse
//! and no singularity trouble, but many small steps near the target.

use super::super::chain::Point;
use super::{Step, add_clamped};

/// One step; returns the largest change.
pub(super) fn step(step: &Step, angles: &mut [f64]) -> f64 {
    let e = (step.target - step.tip) * step.settings.step_fraction;
    // JJᵀe = Σ Jᵢ (Jᵢ · e).
    let mut jjte = Point::ZERO;
    for j in step.columns {
        jjte += *j * j.dot(e);
    }
    let norm2 = jjte.dot(jjte);
    if norm2 == 0.0 || !norm2.is_finite() {
        return 0.0;
    }
    let alpha = e.dot(jjte) / norm2;
    let columns = step.columns;
    add_clamped(angles, &step.chain.links, step.settings.constraints, |i| {
        alpha * columns[i].dot(e)
    })
}
