//! In the frame, after its step: the shown angles written to the joints, and the events of
//! the runs that ended.

use bevy::ecs::change_detection::Tick;
use bevy::ecs::system::SystemChangeTick;
use bevy::prelude::*;

use crate::plugin::components::{IkJoint, IkJointOf, IkRunEnded, IkStatus};
use crate::plugin::diagnostics::{Stage, StageClock};
use crate::plugin::state::{
    IkChainShown, IkChainSolver, IkJointRest, IkWritten, MIN_JOINT_BATCH, joint_batches,
};

/// Writes a joint's angle from its chain's shown pose (`last` caches the chain looked up
/// last), touching it only if it changed. A joint someone else edited since the plugin's
/// last write (`ticks`: that write and now) is left as they wrote it, for the next tick to
/// take.
fn write_joint<'a>(
    chains: &'a Query<&IkChainShown>,
    last: &mut Option<(Entity, &'a IkChainShown)>,
    ticks: (Tick, Tick),
    of: &IkJointOf,
    rest: &IkJointRest,
    mut joint: Mut<IkJoint>,
) {
    if joint.last_changed().is_newer_than(ticks.0, ticks.1) {
        return;
    }
    let solver = match *last {
        Some((chain, solver)) if chain == of.0 => solver,
        _ => match chains.get(of.0) {
            Ok(solver) => last.insert((of.0, solver)).1,
            Err(_) => return,
        },
    };
    if solver.sleeping && !solver.shown_again {
        return;
    }
    let Some(&angle) = solver.shown.get(rest.index) else {
        return;
    };
    let angle = (angle - rest.offset) as f32;
    if joint.angle != angle {
        joint.angle = angle;
    } else if solver.shown_again {
        // Shown again (the display looks at the joints changed since it last ran).
        joint.set_changed();
    }
}

/// Writes the shown angles to the joints (only those that changed), joints in parallel,
/// each finding its angle in its chain's [`IkChainShown`] by its place in the chain.
pub(in crate::plugin) fn write_joints(
    written: Res<IkWritten>,
    clock: Res<StageClock>,
    now: SystemChangeTick,
    chains: Query<&IkChainShown>,
    mut joints: Query<(&IkJointOf, &IkJointRest, &mut IkJoint)>,
) {
    if !written.shown {
        // Every chain sleeps: nothing moved.
        return;
    }
    // A chain's joints are mostly spawned together and so come one after another: each
    // batch keeps the last chain it looked up.
    let chains = &chains;
    // Edits up to the later of the last write and the last tick's taking of edits are the
    // solver's now.
    let this_run = now.this_run();
    let since = if written.taken.is_newer_than(written.last, this_run) {
        written.taken
    } else {
        written.last
    };
    let ticks = (since, this_run);
    // A few joints are written faster in place than by tasks on other threads.
    if joints.iter().len() <= MIN_JOINT_BATCH {
        let _writing = clock.span(Stage::Write);
        let mut last = None;
        for (of, rest, joint) in &mut joints {
            write_joint(chains, &mut last, ticks, of, rest, joint);
        }
    } else {
        // Each batch's time, for the diagnostics, from its start to its end.
        joints
            .par_iter_mut()
            .batching_strategy(joint_batches())
            .for_each_init(
                || (None, clock.span(Stage::Write)),
                |(last, _), (of, rest, joint)| write_joint(chains, last, ticks, of, rest, joint),
            );
    }
}

/// Notes the tick of the write (so that later edits tell from it) and sends [`IkRunEnded`]
/// for the runs that ended this frame.
pub(in crate::plugin) fn end_frames(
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
