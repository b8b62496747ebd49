//! The frame's step, in `PostUpdate` before the display: each awake chain is brought from
//! its tick's solution to its goals as they stand in this frame (read again if anything it
//! depends on moved or was edited since it was last read, and a full-step run iterated
//! once more, warm: what the tick read is not solved again), and its shown
//! pose follows under the speed limits in the frame's own time. Its status then describes
//! the pose the frame draws.
//!
//! Ticks solve; frames show. A paced run (a step fraction below 1, the report's animation)
//! iterates only at ticks; with [`IkDisplay::interpolate`] its shown pose heads for the pose
//! between the last two ticks' by the fixed clock's overstep, so that it does not step at
//! a low tick rate.

use std::sync::atomic::{AtomicBool, Ordering};

use crate::plugin::sets::IkSystems;
use bevy::prelude::*;

use crate::plugin::components::{IkChain, IkJointOf, IkStatus};
use crate::plugin::diagnostics::Stage;
use crate::plugin::display::blended;
use crate::plugin::goals::{ChainGoals, ChainGoalsItem, Goals};
use crate::plugin::resources::{IkControl, IkDisplay};
use crate::plugin::sleep::phase::Phase;
use crate::plugin::sleep::{FrameWakers, IkAwake, IkWake, Wake, read_due};
use crate::plugin::solve::read::{JointReader, ReadAt, iterate_chain, read_if_due, write_status};
use crate::plugin::state::{
    IkChainShown, IkChainSolver, IkJointRest, IkJointShown, IkWritten, ShownRotations,
    for_each_chain,
};
use crate::solver::{self, Solve};

/// What the frame step reads and writes of a chain.
type ShownChain = (
    Entity,
    Ref<'static, IkChain>,
    ChainGoals,
    &'static mut IkChainSolver,
    &'static mut IkStatus,
    &'static mut IkChainShown,
);

/// One chain's item of [`ShownChain`].
type ShownItem<'w, 's> = (
    Entity,
    Ref<'w, IkChain>,
    ChainGoalsItem<'w, 's>,
    Mut<'w, IkChainSolver>,
    Mut<'w, IkStatus>,
    Mut<'w, IkChainShown>,
);

/// What the frame's step found, from every chain in parallel.
#[derive(Default)]
struct Found {
    /// A chain is awake after the step.
    awake: AtomicBool,
    /// The step looked at a chain (read or showed it).
    looked: AtomicBool,
    /// A chain hangs below another chain's joints: it waits for a later pass.
    hanging: AtomicBool,
}

impl Found {
    fn note(flag: &AtomicBool) {
        if !flag.load(Ordering::Relaxed) {
            flag.store(true, Ordering::Relaxed);
        }
    }
}

/// The frame's step for one chain, the same for every chain of a frame.
struct FrameStep {
    /// What could wake a sleeping chain since the tick looked.
    wake: Wake,
    /// The frame's time, seconds.
    dt: f64,
    /// Where between the last two ticks a paced run is shown (1: at the last).
    blend: f64,
    /// Iterations a chain may run in the frame (none while paused).
    allowance: u32,
}

impl FrameStep {
    /// Brings `item`'s chain to its goals as they stand and moves its shown pose, if it is at
    /// `level` (0: hangs below no other chain's joints; see [`levels`]) and not asleep with
    /// nothing to wake it.
    fn show<'w, 's>(
        &self,
        reader: &JointReader,
        (levels, level): (&Levels, u32),
        found: &Found,
        (entity, chain, goals, mut solver, mut status, mut chain_shown): ShownItem<'w, 's>,
    ) {
        reader.clock.begin();
        let own = if solver.below_joints {
            levels.get(&entity).copied().unwrap_or(1)
        } else {
            0
        };
        if own != level {
            if own > 0 {
                Found::note(&found.hanging);
            }
            reader.clock.end(Stage::Gather);
            return;
        }
        // Edited since the chain was last read (at the tick, or by an earlier frame): an
        // edit the tick took is not solved again.
        let edited = reader.edited_since_read(&chain, &goals, &solver);
        let due = read_due(edited, &solver, self.wake, || reader.watched_moved(&solver))
            || (level > 0 && reader.shown.keys().any(|e| solver.watch.contains(e)));
        if solver.phase.sleeping() && !due {
            reader.clock.end(Stage::Gather);
            return;
        }
        Found::note(&found.looked);
        let mut next = read_if_due(
            entity,
            &chain,
            &goals,
            &mut solver,
            &status,
            reader,
            due,
            ReadAt::Frame,
        );
        reader.clock.lap(Stage::Gather);
        // A warm final solve towards the goals as they stand: a full-step run goes on from
        // where the tick left it (a paced run keeps the ticks' pace).
        if due && !solver.phase.sleeping() && solver.settings.step_fraction >= 1.0 {
            iterate_chain(&mut solver, self.allowance);
        }
        reader.clock.lap(Stage::Iterate);
        if !solver.phase.sleeping() {
            let goals = solver.goals;
            show_chain(&goals, &mut solver, &mut next, self.dt, self.blend);
            if !solver.phase.sleeping() {
                Found::note(&found.awake);
            }
        }
        status.set_if_neq(next);
        reader.clock.lap(Stage::Follow);
        chain_shown.copy_from(&solver);
        reader.clock.end(Stage::Write);
    }
}

/// Brings every awake chain to this frame's goals and moves its shown pose: see the
/// module's documentation. The first pass takes every chain but those that hang below
/// another chain's joints; each later one the chains a level further down, reading the
/// joints above them as the passes before left them.
#[allow(clippy::too_many_arguments)]
pub(in crate::plugin) fn show_chains(
    time: Res<Time>,
    fixed: Option<Res<Time<Fixed>>>,
    display: Res<IkDisplay>,
    control: Res<IkControl>,
    looked: Res<IkWake>,
    (mut written, mut awake): (ResMut<IkWritten>, ResMut<IkAwake>),
    mut wakers: FrameWakers,
    mut reader: JointReader,
    mut chains: Query<ShownChain>,
    joints: Query<(&IkJointOf, &IkJointRest, &IkJointShown, &Transform)>,
) {
    let wake = wakers.wake_after(looked.looked);
    if !awake.0 && wake.nothing() {
        // Every chain sleeps and nothing moved since the last frame.
        written.shown = false;
        return;
    }
    let step = FrameStep {
        wake,
        dt: time.delta_secs_f64(),
        blend: match fixed {
            Some(fixed) if display.interpolate => fixed.overstep_fraction_f64(),
            _ => 1.0,
        },
        allowance: if control.paused { 0 } else { u32::MAX },
    };
    let found = Found::default();
    let none = Levels::default();
    let first = &reader;
    for_each_chain(&mut chains, |item| {
        step.show(first, (&none, 0), &found, item)
    });
    if found.hanging.load(Ordering::Relaxed) {
        let levels = levels(&chains, &joints);
        let deepest = levels.values().copied().max().unwrap_or(1);
        for level in 1..=deepest {
            *reader.shown = shown_rotations(&chains, &joints);
            let later = &reader;
            for_each_chain(&mut chains, |item| {
                step.show(later, (&levels, level), &found, item)
            });
        }
        reader.shown.clear();
    }
    awake.0 = found.awake.into_inner();
    written.shown = found.looked.into_inner();
}

/// How far down each chain that hangs below other chains' joints is: 1 below chains that
/// hang below none, 2 below those, and so on (at most [`MAX_LEVELS`]).
type Levels = bevy::platform::collections::HashMap<Entity, u32>;

/// The deepest a chain is shown below other chains in one frame; deeper ones are shown at
/// this level, reading the joints above them as the frame before left them.
const MAX_LEVELS: u32 = 8;

/// Each hanging chain's level: one more than the deepest chain whose joints it watches.
fn levels(
    chains: &Query<ShownChain>,
    joints: &Query<(&IkJointOf, &IkJointRest, &IkJointShown, &Transform)>,
) -> Levels {
    let hanging: Vec<(Entity, Vec<Entity>)> = chains
        .iter()
        .filter(|(_, _, _, solver, _, _)| solver.below_joints)
        .map(|(entity, _, _, solver, _, _)| {
            let owners = solver
                .watch
                .iter()
                .filter_map(|&e| joints.get(e).ok().map(|(of, ..)| of.0))
                .filter(|&owner| owner != entity)
                .collect();
            (entity, owners)
        })
        .collect();
    let mut levels: Levels = hanging.iter().map(|(e, _)| (*e, 1)).collect();
    // Each round settles one more level; a cycle stops at the cap.
    for _ in 1..MAX_LEVELS {
        let mut changed = false;
        for (entity, owners) in &hanging {
            let level = owners
                .iter()
                .map(|o| levels.get(o).map_or(1, |l| l + 1))
                .max()
                .unwrap_or(1)
                .min(MAX_LEVELS);
            if levels.insert(*entity, level) != Some(level) {
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    levels
}

/// The rotations the joints that chains hanging below them watch take in this frame, from
/// their own chains' shown poses (as the display will turn them): those that differ from
/// the rotation their `Transform` has.
fn shown_rotations(
    chains: &Query<ShownChain>,
    joints: &Query<(&IkJointOf, &IkJointRest, &IkJointShown, &Transform)>,
) -> ShownRotations {
    let mut shown = ShownRotations::default();
    for (_, _, _, solver, _, _) in chains.iter() {
        if !solver.below_joints {
            continue;
        }
        for &e in &solver.watch {
            let Ok((of, rest, kept, transform)) = joints.get(e) else {
                continue;
            };
            let Ok((_, _, _, _, _, owner)) = chains.get(of.0) else {
                continue;
            };
            if let Some(&angle) = owner.shown.get(rest.index) {
                let angle = blended(kept.base, angle - rest.offset, owner.weight);
                let rotation = Quat::from_rotation_z(angle as f32) * rest.rotation;
                if rotation != transform.rotation {
                    shown.insert(e, rotation);
                }
            }
        }
    }
    shown
}

/// One awake chain's part of [`show_chains`]: its shown pose follows the solver's (a paced
/// run's between the last two ticks' by `blend`) over `dt` seconds, and `status` is written
/// from the pose shown. A chain whose run has ended and whose shown pose has arrived sleeps
/// from the next frame on.
fn show_chain(
    goals: &Goals,
    solver: &mut IkChainSolver,
    status: &mut IkStatus,
    dt: f64,
    blend: f64,
) {
    if !solver.phase.runs_on() {
        // Shown as it stands from now on: asleep until something wakes it.
        return;
    }
    let paced = solver.settings.step_fraction < 1.0;
    let max_speed = f64::from(goals.max_speed);
    let IkChainSolver {
        chain: geometry,
        solved,
        shown,
        before,
        heading,
        speeds,
        run,
        settings,
        ..
    } = solver;
    let now = solver::pose_to_follow(run, solved);
    let between = paced && blend < 1.0 && before.len() == now.len() && before[..] != now[..];
    let towards: &[f64] = if between {
        heading.clear();
        heading.extend(before.iter().zip(now).map(|(b, n)| b + (n - b) * blend));
        heading
    } else {
        now
    };
    let share = solver::follow(geometry, settings.constraints, shown, towards, |i| {
        speeds[i].min(max_speed) * dt
    });
    let speed_limited = share < 1.0;
    let caught_up = !speed_limited && !between;
    let run_status = run.status();
    write_status(status, solver, run_status, caught_up, speed_limited);
    // A run that ended within its first frame in the state the chain was already in (a
    // tracking chain keeping up with its target) is no news.
    let first_from = solver.started_from.take();
    let news = first_from != Some(status.state);
    solver.phase = Phase::of_run(run_status.is_finished(), caught_up, news);
}

/// The frame stage, in `PostUpdate`: the lone chains' frame step (the bodies' goes first).
/// The display writes their joints and sends their runs' ends.
pub(in crate::plugin) fn plugin(app: &mut App) {
    app.add_systems(PostUpdate, show_chains.in_set(IkSystems::Frame));
}
