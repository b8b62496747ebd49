//! `PseudoInverse` and `Dls`: the damped right inverse with every joint, then each angle clamped
//! into its limits. `PseudoInverse` keeps its damping constant (0 in its preset, the report's
//! undamped pseudo-inverse); `Dls` adapts it to the pose and bounds the task and joint steps.

use super::{Normal, Scratch, Step, add_clamped, step_scale};

/// λ² for this pose, Levenberg–Marquardt boost included: constant for `PseudoInverse`,
/// adaptive otherwise. (Squared throughout: no square root on the per-iteration path.)
fn damping2(step: &Step, adaptive: bool, normal: Normal) -> f64 {
    if !adaptive {
        return step.settings.damping * step.settings.damping + step.boost;
    }
    step.adaptive_damping2(normal)
}

/// Solves with every joint, then clamps. Returns the largest change.
pub(super) fn clamped_step(
    step: &Step,
    scratch: &mut Scratch,
    angles: &mut [f64],
    adaptive: bool,
) -> f64 {
    let e = step.task_step(adaptive);
    let normal = Normal::of(step.columns, None);
    let lambda2 = damping2(step, adaptive, normal);
    scratch.damping2 = lambda2;
    let y = normal.solve(lambda2, e);
    let scale = if adaptive {
        step_scale(
            step.columns
                .iter()
                .fold(0.0, |largest: f64, j| largest.max(j.dot(y).abs())),
        )
    } else {
        1.0
    };
    let columns = step.columns;
    add_clamped(angles, &step.chain.links, step.settings.constraints, |i| {
        columns[i].dot(y) * scale
    })
}
