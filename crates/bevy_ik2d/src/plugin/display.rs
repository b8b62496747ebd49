//! In `PostUpdate`, after the frame's step and Bevy's animation and before transform
//! propagation: each joint's [`IkJoint`] angle written from its chain's shown pose and its
//! `Transform` turned to it, over the pose the hierarchy already has by its chain's
//! [`IkWeight`](super::IkWeight), in one pass over the joints; then the events of the runs
//! that ended.

use super::sets::IkSystems;
use bevy::ecs::change_detection::Tick;
use bevy::ecs::system::SystemChangeTick;
use bevy::prelude::*;

use super::components::{IkJoint, IkJointOf, IkRunEnded, IkStatus};
use super::diagnostics::{Stage, StageClock};
use super::resources::IkDisplay;
use super::sleep::IkJointsMoved;
use super::state::{
    IkChainShown, IkChainSolver, IkJointRest, IkJointShown, IkReshaped, IkShape, IkWritten,
    changed_since, joint_batches, later,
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
    Mut<'a, IkJoint>,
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
        &'static mut IkJoint,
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

/// What every joint of one display pass shares.
struct Pass<'a, 'w, 's> {
    chains: &'a Query<'w, 's, &'static IkChainShown>,
    reshaped: &'a IkReshaped,
    moved: &'a IkJointsMoved,
    /// The frame's step looked at a chain: its angles are written to the joints.
    writes: bool,
    /// The display's settings changed: every joint is turned again.
    everything: bool,
    /// The later of the plugin's last write and the last tick's taking of edits, and now:
    /// an [`IkJoint`] changed between them was edited by someone else since, and is left
    /// as they wrote it for the next tick to take.
    edits: (Tick, Tick),
}

/// Writes each joint's angle from its chain's shown pose to its [`IkJoint`] and turns its
/// `Transform` to it, over the hierarchy's own pose by its chain's weight: one pass over
/// the joints, in parallel, each finding its chain's [`IkChainShown`] (kept from the joint
/// before it, whose chain is mostly the same: a chain's joints are mostly spawned together)
/// and its angle there by its place in the chain.
///
/// A rotation found other than the one written last was set by someone else (an
/// `AnimationPlayer`, game code): it is the pose blended over until it is set again. An
/// [`IkJoint`] someone else edited since the plugin's last write keeps their angle, for the
/// next tick to take. A joint found moved along its parent or rescaled since its chain was
/// measured queues the chain to be measured again ([`IkReshaped`]).
///
/// Only joints that may show something new are turned: those whose angle the frame
/// changed, whose `Transform` or `IkJoint` someone else changed, or that are new. When the
/// frame's step looked at no chain and no joint is new, only the second kind can be, and
/// Bevy's change detection finds them without a pass over the rest.
#[allow(clippy::type_complexity)]
pub(super) fn display_joints(
    display: Res<IkDisplay>,
    reshaped: Res<IkReshaped>,
    // Whether any chain is awake, whether a joint is new since the last frame, and where to
    // note the joints that moved (for the next tick's wake-up check).
    (written, mut new, moved): (Res<IkWritten>, ResMut<IkNewJoints>, Res<IkJointsMoved>),
    chains: Query<&'static IkChainShown>,
    ticks: SystemChangeTick,
    clock: Res<StageClock>,
    mut joints: ParamSet<(
        DisplayQuery,
        DisplayQuery<Changed<Transform>>,
        Query<Ref<Transform>, With<IkJointShown>>,
    )>,
) {
    let this_run = ticks.this_run();
    // Edits up to the later of the last write and the last tick's taking of edits are the
    // solver's now.
    let since = later(written.taken, written.last, this_run);
    let pass = Pass {
        chains: &chains,
        reshaped: &reshaped,
        moved: &moved,
        writes: written.shown,
        everything: display.is_changed(),
        edits: (since, this_run),
    };
    let new_joints = std::mem::take(&mut new.0);
    if !(written.shown || pass.everything || new_joints) {
        // Read as change ticks alone first: most frames, no joint was moved by anyone.
        let _showing = clock.span(Stage::Write);
        if changed_since(&joints.p2(), ticks.last_run(), this_run) {
            let mut last = None;
            for item in &mut joints.p1() {
                pass.show(&mut last, item);
            }
        }
        return;
    }
    joints
        .p0()
        .par_iter_mut()
        .batching_strategy(joint_batches())
        .for_each_init(
            || (None, clock.span(Stage::Write)),
            |(last, _), item| pass.show(last, item),
        );
}

impl<'a> Pass<'a, '_, '_> {
    /// One joint's part of [`display_joints`] (`last`: the chain looked up last).
    fn show(&self, last: &mut Option<(Entity, &'a IkChainShown)>, item: Shown) {
        let (of, rest, mut kept, shape, mut transform, mut joint) = item;
        // Changed since the display last ran (its own writes are not newer than that):
        // someone else moved it, perhaps along its parent.
        if transform.is_changed() {
            self.moved.note();
            if transform.translation != shape.translation || transform.scale != shape.scale {
                self.reshaped
                    .0
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .push(of.0);
            }
        }
        let mut turn =
            self.everything || transform.is_changed() || of.is_added() || joint.is_changed();
        let chain = match *last {
            Some((chain, shown)) if chain == of.0 => shown,
            _ => match self.chains.get(of.0) {
                Ok(shown) => last.insert((of.0, shown)).1,
                Err(_) => return,
            },
        };
        let i = rest.index;
        let Some(&now) = chain.shown.get(i) else {
            return;
        };
        let ik = now - rest.offset;
        if self.writes
            && (!chain.sleeping || chain.shown_again)
            && !joint
                .last_changed()
                .is_newer_than(self.edits.0, self.edits.1)
        {
            let angle = ik as f32;
            if joint.angle != angle {
                joint.angle = angle;
                turn = true;
            } else if chain.shown_again {
                turn = true;
            }
        }
        if !turn {
            return;
        }
        let base = animated_base(
            transform.rotation,
            Some(kept.written),
            kept.base,
            rest.rotation,
        );
        let shown = blended(base, ik, chain.weight);
        let rotation = Quat::from_rotation_z(shown as f32) * rest.rotation;
        if transform.rotation != rotation {
            transform.rotation = rotation;
            self.moved.note();
        }
        if kept.written != rotation || kept.base != base {
            let kept = &mut *kept;
            kept.written = rotation;
            kept.base = base;
        }
    }
}

/// Notes the tick of the write (so that later edits tell from it) and sends [`IkRunEnded`]
/// for the runs that ended this frame.
pub(super) fn end_frames(
    mut commands: Commands,
    ticks: SystemChangeTick,
    clock: Res<StageClock>,
    mut written: ResMut<IkWritten>,
    mut chains: Query<(Entity, &mut IkChainSolver, &mut IkChainShown, &IkStatus)>,
) {
    written.last = ticks.this_run();
    if !written.shown {
        return;
    }
    let _ending = clock.span(Stage::Write);
    for (entity, mut solver, mut shown, status) in &mut chains {
        if solver.phase.sleeping() && !solver.due.shown {
            continue;
        }
        let solver = solver.bypass_change_detection();
        solver.due.shown = false;
        shown.bypass_change_detection().shown_again = false;
        if solver.phase.take_news() {
            commands.trigger(IkRunEnded::of(entity, status));
        }
    }
}

/// The display stage, in `PostUpdate`: the joints' angles and `Transform`s turned to their
/// shown angles, the runs' ends sent; a new joint noted for its first display. Every joint has its display state from
/// its spawn (required by [`IkJoint`]), so that it moves no table when its chain forms.
pub(super) fn plugin(app: &mut App) {
    app.register_required_components::<IkJoint, IkJointShown>()
        .init_resource::<IkNewJoints>()
        .add_observer(note_joint_to_show)
        .add_systems(
            PostUpdate,
            (display_joints, end_frames)
                .chain()
                .in_set(IkSystems::Display),
        );
}
