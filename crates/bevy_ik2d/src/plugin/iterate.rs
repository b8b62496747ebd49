//! Each chain read if it is due ([`read`](super::read)), the solver's iterations for this
//! tick, and the shown pose following the solver's under the speed limits: chains in
//! parallel, each in one pass.

use std::sync::atomic::{AtomicBool, Ordering};

use bevy::prelude::*;

use super::components::{IkChain, IkStatus};
use super::goals::{ChainGoals, ChainGoalsItem, Goals};
use super::phase::Phase;
use super::read::{JointReader, frame_settings, read_chain, read_due, write_status};
use super::resources::IkControl;
use super::sleep::IkWake;
use super::state::{IkChainShown, IkChainSolver, IkWritten, for_each_chain};
use crate::solver::{self, Solve};

/// What the solve stage reads and writes of a chain.
type SolvedChain = (
    Entity,
    Ref<'static, IkChain>,
    ChainGoals,
    &'static mut IkChainSolver,
    &'static mut IkStatus,
    &'static mut IkChainShown,
);

/// Reads each chain that is due (its target moved, say), then runs each moving chain's
/// iterations for this tick, up to its
/// [`IkChain::iterations_per_tick`] (or the steps [`IkControl`] allows while paused), then
/// moves its shown pose towards the solver's by no more than the speed limits allow in this
/// tick's time (the schedule's own `Time`). A run ends (its [`IkRunEnded`](super::IkRunEnded)
/// due) when the solver's run has ended and the shown pose has caught up with it.
pub(super) fn solve_chains(
    time: Res<Time>,
    mut control: ResMut<IkControl>,
    mut written: ResMut<IkWritten>,
    found: Res<IkWake>,
    reader: JointReader,
    mut chains: Query<SolvedChain>,
) {
    let allowance = if control.paused {
        std::mem::take(&mut control.steps)
    } else {
        u32::MAX
    };
    if found.quiet {
        // Every chain rests and nothing woke one.
        written.awake = false;
        return;
    }
    let dt = time.delta_secs_f64();
    // Set (once, so that the threads do not fight over it) when a chain is awake.
    let awake = AtomicBool::new(false);
    let wake = found.wake;
    let step = |(entity, chain, goals, mut solver, mut status, mut chain_shown): (
        Entity,
        Ref<IkChain>,
        ChainGoalsItem,
        Mut<IkChainSolver>,
        Mut<IkStatus>,
        Mut<IkChainShown>,
    )| {
        let due = read_due(&chain, &goals, &solver, wake, &reader);
        if solver.phase.resting() && !due {
            return;
        }
        // The status is written only where this changed it, so that a chain woken for
        // nothing (a watched entity written with the same values) is no news.
        let mut next = status.clone();
        let goals = goals.read(entity, &solver.goals);
        solver.goals = goals;
        if due {
            read_chain(entity, &chain, &goals, &mut solver, &mut next, &reader);
        }
        if !solver.phase.resting() {
            if !awake.load(Ordering::Relaxed) {
                awake.store(true, Ordering::Relaxed);
            }
            advance_chain(&chain, &goals, &mut solver, &mut next, allowance, dt);
        }
        status.set_if_neq(next);
        chain_shown.copy_from(&solver);
    };
    for_each_chain(&mut chains, step);
    written.awake = awake.into_inner();
}

/// One awake chain's part of [`solve_chains`]: the shown pose moves on from the last tick's,
/// the run iterates up to its budget (`allowance` while paused) and the shown pose follows
/// it over `dt` seconds; `status` is written from where they stand.
fn advance_chain(
    chain: &IkChain,
    goals: &Goals,
    solver: &mut IkChainSolver,
    status: &mut IkStatus,
    allowance: u32,
    dt: f64,
) {
    solver.previous.clone_from(&solver.shown);
    if !solver.phase.runs_on() {
        // Shown as it stands from now on: asleep until something wakes it.
        return;
    }
    let settings = frame_settings(&solver.settings, solver.scale, solver.joints.len());
    let budget = chain.iterations_per_tick.max(1).min(allowance);
    let IkChainSolver {
        chain: geometry,
        solved,
        shown,
        speeds,
        run,
        ..
    } = solver;
    if budget > 0 && !run.status().is_finished() {
        run.advance(geometry, solved, &settings, budget);
    }
    let max_speed = f64::from(goals.max_speed);
    let heading_for = solver::pose_to_follow(run, solved);
    let share = solver::follow(geometry, settings.constraints, shown, heading_for, |i| {
        speeds[i].min(max_speed) * dt
    });
    let caught_up = share >= 1.0;
    let run_status = run.status();
    write_status(status, solver, run_status, caught_up);
    // A run that ended within its first tick in the state the chain was already in (a
    // tracking chain keeping up with its target) is no news.
    let first_tick_from = solver.started_from.take();
    let news = first_tick_from != Some(status.state);
    solver.phase = Phase::of_run(run_status.is_finished(), caught_up, news);
}
