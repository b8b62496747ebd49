//! In `PostUpdate`, before transform propagation: each joint's `Transform` turned to its
//! angle, blended between the last two ticks.

use bevy::prelude::*;

use super::components::{IkJoint, IkJointOf};
use super::resources::IkDisplay;
use super::solver::{IkChainSolver, IkJointRest, joint_batches};

/// Turns each joint's `Transform` to its angle, blended between the last two ticks by the
/// fixed clock's overstep when [`IkDisplay::smoothing`] is on; joints in parallel.
pub(super) fn display_joints(
    display: Res<IkDisplay>,
    time: Res<Time<Fixed>>,
    chains: Query<&IkChainSolver>,
    mut joints: Query<(&IkJointOf, &IkJointRest, &mut Transform), With<IkJoint>>,
) {
    let blend = if display.smoothing {
        time.overstep_fraction_f64()
    } else {
        1.0
    };
    joints
        .par_iter_mut()
        .batching_strategy(joint_batches())
        .for_each(|(of, rest, mut transform)| {
            let Ok(solver) = chains.get(of.0) else {
                return;
            };
            let i = rest.index;
            let (Some(&before), Some(&now), Some(&offset)) = (
                solver.previous.get(i),
                solver.angles.get(i),
                solver.rest.get(i),
            ) else {
                return;
            };
            let shown = before + (now - before) * blend - offset;
            let rotation = Quat::from_rotation_z(-(shown as f32)) * rest.rotation;
            if transform.rotation != rotation {
                transform.rotation = rotation;
            }
        });
}
