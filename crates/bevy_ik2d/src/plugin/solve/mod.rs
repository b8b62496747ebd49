//! The tick's solve: each chain read if it is due ([`read`]), then the
//! solver's iterations for this tick: chains in parallel, each in one pass, but for the
//! runs in lanes ([`lanes`]), which run side by side after it. What is shown
//! of them is the frame's ([`frame`](crate::plugin::frame)).

pub(in crate::plugin) mod lanes;
pub(in crate::plugin) mod read;
pub(in crate::plugin) mod space;

use std::sync::atomic::{AtomicBool, Ordering};

use bevy::ecs::intern::Interned;
use bevy::ecs::schedule::ScheduleLabel;
use bevy::prelude::*;

use crate::plugin::sets::IkSystems;

use crate::plugin::components::{IkChain, IkStatus};
use crate::plugin::diagnostics::Stage;
use crate::plugin::goals::{ChainGoals, ChainGoalsItem};
use crate::plugin::resources::{IkControl, IkLanes};
use crate::plugin::sleep::read_due;
use crate::plugin::sleep::{IkAwake, IkWake};
use crate::plugin::solve::lanes::{LaneShards, LanedChain};
use crate::plugin::solve::read::{JointReader, ReadAt, iterate_chain, read_if_due};
use crate::plugin::state::{IkChainSolver, for_each_chain};
use crate::solver;

/// What the solve stage reads and writes of a chain.
type SolvedChain = (
    Entity,
    Ref<'static, IkChain>,
    ChainGoals,
    &'static mut IkChainSolver,
    &'static mut IkStatus,
);

/// Reads each chain that is due (its target moved, say), then runs each moving chain's
/// iterations for this tick, up to its [`IkChain::iterations_per_tick`] (or the steps
/// [`IkControl`] allows while paused).
pub(in crate::plugin) fn solve_chains(
    mut control: ResMut<IkControl>,
    switch: Res<IkLanes>,
    mut any_awake: ResMut<IkAwake>,
    found: Res<IkWake>,
    mut lanes: ResMut<LaneShards>,
    reader: JointReader,
    // The chains, and what the lanes' passes read of them.
    mut chains: ParamSet<(Query<SolvedChain>, Query<LanedChain>)>,
) {
    let allowance = if control.paused {
        std::mem::take(&mut control.steps)
    } else {
        u32::MAX
    };
    if found.quiet {
        // Every chain sleeps and nothing woke one.
        return;
    }
    // Set (once, so that the threads do not fight over it) when a chain is awake.
    let awake = AtomicBool::new(false);
    let wake = found.wake;
    let laned = &*lanes;
    let gate = laned.gate(&switch);
    let step = |(entity, chain, goals, mut solver, mut status): (
        Entity,
        Ref<IkChain>,
        ChainGoalsItem,
        Mut<IkChainSolver>,
        Mut<IkStatus>,
    )| {
        reader.clock.begin();
        let edited = chain.is_changed() || goals.is_changed();
        let due = read_due(edited, &solver, wake, || reader.watched_moved(&solver));
        if solver.phase.sleeping() && !due {
            reader.clock.end(Stage::Gather);
            return;
        }
        let next = read_if_due(
            entity,
            &chain,
            &goals,
            &mut solver,
            &status,
            &reader,
            due,
            ReadAt::Tick { lanes: gate },
        );
        reader.clock.lap(Stage::Gather);
        if !solver.phase.sleeping() {
            if !awake.load(Ordering::Relaxed) {
                awake.store(true, Ordering::Relaxed);
            }
            keep_before(&mut solver);
            if !laned.note(entity, &mut solver, allowance) {
                iterate_chain(&mut solver, allowance);
            }
        }
        status.set_if_neq(next);
        reader.clock.end(Stage::Iterate);
    };
    for_each_chain(&mut chains.p0(), step);
    let clock = &*reader.clock;
    lanes.run(allowance, &mut chains.p1(), clock);
    if lanes.ran() {
        let laned = &*lanes;
        for_each_chain(&mut chains.p1(), |(_, mut solver)| {
            // Looked at without a change for the chains that are not in lanes.
            if solver.bypass_change_detection().lanes_ran() {
                let _taking = clock.span(Stage::Iterate);
                laned.take(&mut solver, allowance);
            }
        });
    }
    if awake.into_inner() {
        any_awake.0 = true;
    }
}

/// Keeps the pose the frame follows as it stands before this tick's iterations: the frame
/// shows a paced run between it and the next.
fn keep_before(solver: &mut IkChainSolver) {
    let IkChainSolver {
        solved,
        before,
        run,
        ..
    } = solver;
    before.clear();
    before.extend_from_slice(solver::pose_to_follow(run, solved));
}

/// The solve stage: every lone chain read if due and iterated (the bodies add theirs).
pub(in crate::plugin) fn plugin(app: &mut App, schedule: Interned<dyn ScheduleLabel>) {
    app.add_systems(schedule, solve_chains.in_set(IkSystems::Solve));
}
