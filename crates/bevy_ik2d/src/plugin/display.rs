//! In `PostUpdate`, after the frame's step and Bevy's animation and before transform
//! propagation: each joint's `Transform` turned to its shown angle, over the pose the
//! hierarchy already has by its chain's [`IkWeight`](super::IkWeight).

use super::sets::IkSystems;
use bevy::ecs::system::SystemChangeTick;
use bevy::prelude::*;

use super::components::{IkJoint, IkJointOf};
use super::diagnostics::{Stage, StageClock};
use super::resources::IkDisplay;
use super::sleep::IkJointsMoved;
use super::state::{
    IkChainShown, IkJointRest, IkJointShown, IkReshaped, IkShape, IkWritten, changed_since,
    joint_batches,
};
use crate::solver::wrap_angle;

/// The angle of `rotation` about z, radians counter-clockwise.
pub(super) fn z_angle(rotation: Quat) -> f32 {
    2.0 * rotation.z.atan2(rotation.w)
}

/// The angle a joint shows: `ik` (radians from rest) over `base`, the pose the hierarchy
/// has, by `weight`, the shorter way round.
pub(super) fn blended(base: f32, ik: f64, weight: f32) -> f64 {
    if weight >= 1.0 {
        ik
    } else {
        let base = f64::from(base);
        base + f64::from(weight) * wrap_angle(ik - base)
    }
}

/// The angle from rest of the pose someone else (an `AnimationPlayer`, game code) gave a
/// joint, which the IK is blended over: `kept` (the base blended over last) while the
/// joint's `rotation` is still the one the plugin `written` last, else what `rotation`
/// turns from `rest`. One rule for a chain's joints and a body's.
pub(super) fn animated_base(rotation: Quat, written: Option<Quat>, kept: f32, rest: Quat) -> f32 {
    if written == Some(rotation) {
        kept
    } else {
        z_angle(rotation * rest.inverse())
    }
}

/// What a joint's display reads and writes.
type Shown<'a> = (
    Ref<'a, IkJointOf>,
    &'a IkJointRest,
    Mut<'a, IkJointShown>,
    &'a IkShape,
    Mut<'a, Transform>,
    Ref<'a, IkJoint>,
);

/// The joints as the display sees them.
type DisplayQuery<'w, 's, F = ()> = Query<
    'w,
    's,
    (
        Ref<'static, IkJointOf>,
        &'static IkJointRest,
        &'static mut IkJointShown,
        &'static IkShape,
        &'static mut Transform,
        Ref<'static, IkJoint>,
    ),
    F,
>;

/// Set when a joint is linked to a chain (its chain was measured), until the display
/// looks: an observer sees it without a pass over every joint's change ticks.
#[derive(Resource, Debug, Default)]
pub(super) struct IkNewJoints(bool);

/// Notes a joint new to the display ([`IkNewJoints`]).
pub(super) fn note_joint_to_show(_: On<Add, IkJointOf>, mut new: ResMut<IkNewJoints>) {
    new.0 = true;
}

/// Turns each joint's `Transform` to its shown angle, over the hierarchy's own pose by its
/// chain's weight; joints in parallel. A rotation found other than the one
/// written last was set by someone else (an `AnimationPlayer`, game code): it is the pose
/// blended over until it is set again. A joint found moved along its parent or rescaled
/// since its chain was measured queues the chain to be measured again ([`IkReshaped`]).
///
/// Only joints that may show something new are turned: those whose angle the frame changed,
/// whose `Transform` someone else changed, or that are new. When the frame's step looked at
/// no chain and no joint is new, only the second kind can be, and Bevy's change detection
/// finds them without a pass over the rest.
#[allow(clippy::type_complexity)]
pub(super) fn display_joints(
    display: Res<IkDisplay>,
    reshaped: Res<IkReshaped>,
    // Whether any chain is awake, whether a joint is new since the last frame, and where to
    // note the joints that moved (for the next tick's wake-up check).
    (written, mut new, moved): (Res<IkWritten>, ResMut<IkNewJoints>, Res<IkJointsMoved>),
    chains: Query<&IkChainShown>,
    ticks: SystemChangeTick,
    clock: Res<StageClock>,
    mut joints: ParamSet<(
        DisplayQuery,
        DisplayQuery<Changed<Transform>>,
        Query<Ref<Transform>, With<IkJointShown>>,
    )>,
) {
    let show = |item: Shown| show_joint(item, &chains, &reshaped, &moved);
    let new_joints = std::mem::take(&mut new.0);
    if !(written.shown || display.is_changed() || new_joints) {
        // Read as change ticks alone first: most frames, no joint was moved by anyone.
        let _showing = clock.span(Stage::Write);
        if changed_since(&joints.p2(), ticks.last_run(), ticks.this_run()) {
            joints.p1().iter_mut().for_each(show);
        }
        return;
    }
    joints
        .p0()
        .par_iter_mut()
        .batching_strategy(joint_batches())
        .for_each_init(
            || clock.span(Stage::Write),
            |_, item| {
                let (of, _, _, _, transform, joint) = &item;
                if display.is_changed()
                    || transform.is_changed()
                    || of.is_added()
                    || joint.is_changed()
                {
                    show(item);
                }
            },
        );
}

/// One joint's part of [`display_joints`].
fn show_joint(
    (of, rest, mut kept, shape, mut transform, _): Shown,
    chains: &Query<&IkChainShown>,
    reshaped: &IkReshaped,
    moved: &IkJointsMoved,
) {
    // Changed since the display last ran (its own writes are not newer than that): someone
    // else moved it, perhaps along its parent.
    if transform.is_changed() {
        moved.note();
        if transform.translation != shape.translation || transform.scale != shape.scale {
            reshaped
                .0
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .push(of.0);
        }
    }
    let Ok(solver) = chains.get(of.0) else {
        return;
    };
    let i = rest.index;
    let Some(&now) = solver.shown.get(i) else {
        return;
    };
    let base = animated_base(
        transform.rotation,
        Some(kept.written),
        kept.base,
        rest.rotation,
    );
    let ik = now - rest.offset;
    let shown = blended(base, ik, solver.weight);
    let rotation = Quat::from_rotation_z(shown as f32) * rest.rotation;
    if transform.rotation != rotation {
        transform.rotation = rotation;
        moved.note();
    }
    if kept.written != rotation || kept.base != base {
        let kept = &mut *kept;
        kept.written = rotation;
        kept.base = base;
    }
}

/// The display stage, in `PostUpdate`: the joints' `Transform`s turned to their shown
/// angles; a new joint noted for its first display. Every joint has its display state from
/// its spawn (required by [`IkJoint`]), so that it moves no table when its chain forms.
pub(super) fn plugin(app: &mut App) {
    app.register_required_components::<IkJoint, IkJointShown>()
        .init_resource::<IkNewJoints>()
        .add_observer(note_joint_to_show)
        .add_systems(PostUpdate, display_joints.in_set(IkSystems::Display));
}
