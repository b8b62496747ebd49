//! In `PostUpdate`, before transform propagation: each joint's `Transform` turned to its
//! angle, blended between the last two ticks.

use bevy::prelude::*;

use super::components::{IkJoint, IkJointOf};
use super::measure::IkReshaped;
use super::resources::IkDisplay;
use super::solver::{IkChainSolver, IkJointRest, IkShape, joint_batches};

/// Turns each joint's `Transform` to its angle, blended between the last two ticks by the
/// fixed clock's overstep when [`IkDisplay::smoothing`] is on; joints in parallel. A joint
/// found moved along its parent or rescaled since its chain was measured queues the chain
/// to be measured again ([`IkReshaped`]): this pass looks at every joint anyway.
pub(super) fn display_joints(
    display: Res<IkDisplay>,
    time: Res<Time<Fixed>>,
    reshaped: Res<IkReshaped>,
    chains: Query<&IkChainSolver>,
    mut joints: Query<(&IkJointOf, &IkJointRest, &IkShape, &mut Transform), With<IkJoint>>,
) {
    let blend = if display.smoothing {
        time.overstep_fraction_f64()
    } else {
        1.0
    };
    joints
        .par_iter_mut()
        .batching_strategy(joint_batches())
        .for_each(|(of, rest, shape, mut transform)| {
            let Ok(solver) = chains.get(of.0) else {
                return;
            };
            if transform.translation != shape.translation || transform.scale != shape.scale {
                reshaped
                    .0
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .push(of.0);
            }
            let i = rest.index;
            let (Some(&before), Some(&now), Some(&offset)) = (
                solver.previous.get(i),
                solver.angles.get(i),
                solver.rest.get(i),
            ) else {
                return;
            };
            let shown = before + (now - before) * blend - offset;
            let rotation = Quat::from_rotation_z(shown as f32) * rest.rotation;
            if transform.rotation != rotation {
                transform.rotation = rotation;
            }
        });
}
