//! The first stage of a tick, in one system: chains whose shape changed measured again in
//! place, new chains measured, then every chain read ([`read`](super::read)).

use bevy::platform::collections::HashSet;
use bevy::prelude::*;

use super::components::{IkChain, IkStatus};
use super::measure::{
    Measured, ShapeChanges, Skeleton, measure_and_link, measured_status, unlink_path, unmeasurable,
};
use super::read::{JointReader, read_chain, read_chains};
use super::solver::IkChainSolver;
use super::wake::Wakers;

/// Measures changed and new chains and reads every chain: see the module's documentation.
pub(super) fn prepare_chains(
    mut commands: Commands,
    mut chains: Measured,
    mut new: Query<(Entity, &IkChain, &mut IkStatus), Without<IkChainSolver>>,
    mut changes: ShapeChanges,
    skeleton: Skeleton,
    reader: JointReader,
    mut wakers: Wakers,
) {
    let mut claimed = HashSet::new();
    let wake = wakers.wake();
    let reshaped = changes.reshaped(&chains, wake, wakers.edited());
    let changed = !(reshaped.is_empty() && new.is_empty());
    for entity in reshaped {
        let Ok((_, chain, mut solver, mut status)) = chains.get_mut(entity) else {
            continue;
        };
        // The old links go first: the commands below link the new shape.
        unlink_path(&mut commands, &solver.path);
        match measure_and_link(&mut commands, entity, &chain, &skeleton, &mut claimed) {
            Ok(fresh) => {
                *status = measured_status(&fresh, &status);
                *solver = fresh;
            }
            Err(problem) => {
                commands.entity(entity).remove::<IkChainSolver>();
                unmeasurable(entity, &mut status, problem);
            }
        }
    }
    for (entity, chain, mut status) in &mut new {
        match measure_and_link(&mut commands, entity, chain, &skeleton, &mut claimed) {
            Ok(mut solver) => {
                *status = measured_status(&solver, &status);
                read_chain(chain, &mut solver, &mut status, &reader);
                commands.entity(entity).insert(solver);
            }
            Err(problem) => unmeasurable(entity, &mut status, problem),
        }
    }
    let awake = read_chains(&mut chains, &reader, wake, changed);
    wakers.set_awake(awake);
}
