//! The solver's iterations for this tick, chains in parallel.

use bevy::prelude::*;

use super::components::{IkChain, IkStatus};
use super::read::{frame_settings, write_status};
use super::resources::IkControl;
use super::solver::{IkChainSolver, for_each_chain};
use crate::ik::Solve;

/// Runs each moving chain's iterations for this tick, up to its
/// [`IkChain::iterations_per_tick`] (or the steps [`IkControl`] allows while paused).
pub(super) fn solve_chains(
    mut control: ResMut<IkControl>,
    mut chains: Query<(&IkChain, &mut IkChainSolver, &mut IkStatus)>,
) {
    let allowance = if control.paused {
        std::mem::take(&mut control.steps)
    } else {
        u32::MAX
    };
    let step = |(chain, mut solver, mut status): (&IkChain, Mut<IkChainSolver>, Mut<IkStatus>)| {
        let solver = &mut *solver;
        solver.previous.clone_from(&solver.angles);
        if !solver.running || solver.run.status().is_finished() {
            return;
        }
        let settings = frame_settings(&chain.settings, solver.scale, solver.joints.len());
        let budget = chain.iterations_per_tick.max(1).min(allowance);
        if budget == 0 {
            return;
        }
        let IkChainSolver {
            chain: geometry,
            angles,
            run,
            ..
        } = solver;
        run.advance(geometry, angles, &settings, budget);
        let run_status = run.status();
        solver.ended = run_status.is_finished();
        write_status(
            &mut status,
            solver,
            run_status,
            chain.settings.mended().threshold,
        );
    };
    for_each_chain(&mut chains, step);
}
