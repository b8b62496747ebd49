//! The tick's solve: each chain read if it is due ([`read`](super::read)), then the
//! solver's iterations for this tick: chains in parallel, each in one pass, but for the
//! runs in lanes ([`lanes`](super::lanes)), which run side by side after it. What is shown
//! of them is the frame's ([`frame`](super::frame)).

use std::sync::atomic::{AtomicBool, Ordering};

use bevy::prelude::*;

use super::components::{IkChain, IkStatus};
use super::goals::{ChainGoals, ChainGoalsItem};
use super::lanes::IkLanes;
use super::read::{JointReader, frame_settings, read_due, read_if_due};
use super::resources::IkControl;
use super::sleep::IkWake;
use super::state::{IkChainSolver, IkWritten, for_each_chain};
use crate::solver::{self, Solve};

/// What the solve stage reads and writes of a chain.
pub(super) type SolvedChain = (
    Entity,
    Ref<'static, IkChain>,
    ChainGoals,
    &'static mut IkChainSolver,
    &'static mut IkStatus,
);

/// What the solve stage's last pass, which takes the lanes' results, reads and writes.
type LanedChain = (&'static IkChain, &'static mut IkChainSolver);

/// Reads each chain that is due (its target moved, say), then runs each moving chain's
/// iterations for this tick, up to its [`IkChain::iterations_per_tick`] (or the steps
/// [`IkControl`] allows while paused).
pub(super) fn solve_chains(
    mut control: ResMut<IkControl>,
    mut written: ResMut<IkWritten>,
    found: Res<IkWake>,
    mut lanes: ResMut<IkLanes>,
    reader: JointReader,
    // The chains, and what the pass that takes the lanes' results reads of them.
    mut chains: ParamSet<(Query<SolvedChain>, Query<LanedChain>)>,
) {
    let allowance = if control.paused {
        std::mem::take(&mut control.steps)
    } else {
        u32::MAX
    };
    if found.quiet {
        // Every chain rests and nothing woke one.
        return;
    }
    // Set (once, so that the threads do not fight over it) when a chain is awake.
    let awake = AtomicBool::new(false);
    let wake = found.wake;
    let in_lanes = control.lanes;
    let laned = &*lanes;
    let step = |(entity, chain, goals, mut solver, mut status): (
        Entity,
        Ref<IkChain>,
        ChainGoalsItem,
        Mut<IkChainSolver>,
        Mut<IkStatus>,
    )| {
        let due = read_due(&chain, &goals, &solver, wake, &reader);
        if solver.phase.resting() && !due {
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
            (true, in_lanes),
        );
        if !solver.phase.resting() {
            if !awake.load(Ordering::Relaxed) {
                awake.store(true, Ordering::Relaxed);
            }
            keep_before(&mut solver);
            if !laned.note(entity, &chain, &mut solver, allowance) {
                iterate_chain(&chain, &mut solver, allowance);
            }
        }
        status.set_if_neq(next);
    };
    for_each_chain(&mut chains.p0(), step);
    lanes.run(allowance, &mut chains.p0());
    if lanes.ran() {
        let laned = &*lanes;
        for_each_chain(&mut chains.p1(), |(chain, mut solver)| {
            // Looked at without a change for the chains that are not in lanes.
            if solver.bypass_change_detection().lanes_ran() {
                laned.take(chain, &mut solver, allowance);
            }
        });
    }
    if awake.into_inner() {
        written.awake = true;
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

/// An awake chain's iterations: its run goes on up to its budget (`allowance` while paused),
/// at a tick, and once more in the frame for a full-step run.
pub(super) fn iterate_chain(chain: &IkChain, solver: &mut IkChainSolver, allowance: u32) {
    let stands = solver.phase.run_stands();
    let IkChainSolver {
        chain: geometry,
        solved,
        run,
        settings,
        scale,
        joints,
        ..
    } = solver;
    let budget = chain.iterations_per_tick.max(1).min(allowance);
    if budget > 0 && stands && !run.status().is_finished() {
        let settings = frame_settings(settings, *scale, joints.len());
        run.advance(geometry, solved, &settings, budget);
    }
}
