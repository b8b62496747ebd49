//! `LimitAware`: `Dls` with the limits handled inside the solve. Joints that the step would
//! push past a limit are held there and dropped from the Jacobian, and the step is solved
//! again with the rest; a held joint stays held into the next iteration until a step would
//! move it back inside. Beyond the straight chain's reach, the first full step takes the
//! straight pose towards the target when the limits allow it. (Its restarts are the run's.)

use super::super::angle::{heading, nearest_turn};
use super::{Normal, Scratch, Step, dls, step_scale};

/// One iteration; returns the largest change.
pub(super) fn step(step: &Step, scratch: &mut Scratch, angles: &mut [f64]) -> f64 {
    // Beyond the straight chain's reach, the straight chain pointing at the target is the
    // nearest any pose gets: taken at once if the limits allow it.
    if step.first
        && step.settings.step_fraction >= 1.0
        && step.out_of_reach > step.settings.threshold
        && let Some(motion) = straight_towards(step, scratch, angles)
    {
        return motion;
    }
    if step.settings.constraints {
        held_step(step, scratch, angles)
    } else {
        dls::clamped_step(step, scratch, angles, true)
    }
}

/// The active-set step: see the module's documentation.
fn held_step(step: &Step, scratch: &mut Scratch, angles: &mut [f64]) -> f64 {
    let e = step.task_step(true);
    let n = step.chain.len();
    // Equal-length views, so that the loops below index without bounds checks.
    let columns = &step.columns[..n];
    let held = &mut scratch.held[..n];
    let deltas = &mut scratch.deltas[..n];
    let angles = &mut angles[..n];
    let links = &step.chain.links[..n];
    let mut scale = 1.0;
    let mut lambda2 = 0.0;
    // The held set carries over from the last iteration (a joint at its limit usually
    // stays there). Each pass holds the free joints the step would push past a limit,
    // or else frees the held ones it would move back inside; 2n + 1 passes bound it.
    for _ in 0..=2 * n {
        let normal = Normal::of(columns, Some(held));
        lambda2 = step.adaptive_damping2(normal);
        let y = normal.solve(lambda2, e);
        // Each joint's change, then the factor that bounds the largest free one.
        let mut largest: f64 = 0.0;
        for i in 0..n {
            let delta = columns[i].dot(y);
            deltas[i] = delta;
            if !held[i] && delta.abs() > largest {
                largest = delta.abs();
            }
        }
        scale = step_scale(largest);
        let mut changed = false;
        for i in 0..n {
            if !held[i] && !links[i].limits.contains(angles[i] + deltas[i] * scale) {
                held[i] = true;
                changed = true;
            }
        }
        if !changed {
            for i in 0..n {
                if held[i] && links[i].limits.contains(angles[i] + deltas[i] * scale) {
                    held[i] = false;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    scratch.damping2 = lambda2;
    let mut motion: f64 = 0.0;
    for i in 0..n {
        // A held joint goes to the limit it was pushing against and stays there.
        let next = links[i].limits.clamp(angles[i] + deltas[i] * scale);
        let change = (next - angles[i]).abs();
        if change > motion {
            motion = change;
        }
        angles[i] = next;
    }
    motion
}

/// Sets `angles` to the straight chain pointing at the target, if that pose is within
/// the limits (or they are off); returns the largest change, or `None` (angles unchanged).
fn straight_towards(step: &Step, scratch: &mut Scratch, angles: &mut [f64]) -> Option<f64> {
    let chain = step.chain;
    let n = chain.len();
    // The heading towards the target, by the turn nearest the first joint's angle now.
    let first = nearest_turn(heading(step.target - chain.base), angles[0]);
    let pose = &mut scratch.deltas[..n];
    pose.fill(0.0);
    pose[0] = first;
    if step.settings.constraints
        && !pose
            .iter()
            .zip(&chain.links)
            .all(|(a, l)| l.limits.contains(*a))
    {
        return None;
    }
    let mut motion: f64 = 0.0;
    for (a, &p) in angles.iter_mut().zip(pose.iter()) {
        motion = motion.max((p - *a).abs());
        *a = p;
    }
    Some(motion)
}
