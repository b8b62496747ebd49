//! The first stage of a tick, in one system: chains whose shape changed measured again in
//! place, new chains measured, the joints' edits taken, and what could wake a sleeping chain
//! found for the solve stage, which reads the chains ([`read`](crate::plugin::solve::read)).

pub(in crate::plugin) mod measure;

use bevy::ecs::intern::Interned;
use bevy::ecs::schedule::ScheduleLabel;
use bevy::platform::collections::HashSet;
use bevy::prelude::*;

use crate::plugin::sets::IkSystems;

use crate::plugin::body::IkChainOf;
use crate::plugin::components::{IkChain, IkStatus};
use crate::plugin::prepare::measure::{
    Links, ShapeChanges, Skeleton, measure_and_link, measured_status, unmeasurable,
};
use crate::plugin::sleep::Wakers;
use crate::plugin::solve::read::JointEdits;
use crate::plugin::state::{IkChainShown, IkChainSolver, IkReshaped, MeasuredChains, unlink_path};

/// A chain not measured yet that is not a body's.
type Unmeasured = (Without<IkChainSolver>, Without<IkChainOf>);

/// Measures changed and new chains and takes the joints' edits: see the module's
/// documentation.
pub(in crate::plugin) fn prepare_chains(
    mut commands: Commands,
    mut chains: MeasuredChains,
    mut new: Query<(Entity, &IkChain, &mut IkStatus), Unmeasured>,
    mut changes: ShapeChanges,
    skeleton: Skeleton,
    mut edits: JointEdits,
    mut wakers: Wakers,
) {
    let mut claimed = HashSet::new();
    let wake = wakers.wake();
    let reshaped = changes.reshaped(&chains, wake, wakers.edited());
    let changed = !(reshaped.is_empty() && new.is_empty());
    let mut links = Links::default();
    for entity in reshaped {
        let Ok((_, chain, mut solver, mut status)) = chains.get_mut(entity) else {
            continue;
        };
        // The old links go first: the links inserted after them are the new shape's.
        unlink_path(&mut commands, &solver.path);
        match measure_and_link(&mut links, entity, &chain, &skeleton, &mut claimed) {
            Ok(fresh) => {
                *status = measured_status(&fresh, &status);
                *solver = fresh;
            }
            Err(problem) => {
                commands
                    .entity(entity)
                    .remove::<(IkChainSolver, IkChainShown)>();
                unmeasurable(entity, &mut status, problem);
            }
        }
    }
    for (entity, chain, mut status) in &mut new {
        match measure_and_link(&mut links, entity, chain, &skeleton, &mut claimed) {
            Ok(solver) => {
                *status = measured_status(&solver, &status);
                links.solver(entity, solver);
            }
            Err(problem) => unmeasurable(entity, &mut status, problem),
        }
    }
    links.insert(&mut commands);
    let edited = edits.take(&mut chains);
    wakers.tell(wake, edited || changed || edits.awake());
}

/// The prepare stage: the chains measured (the bodies assign theirs first), and a chain
/// freed when its joints are taken from it.
pub(in crate::plugin) fn plugin(app: &mut App, schedule: Interned<dyn ScheduleLabel>) {
    app.init_resource::<IkReshaped>()
        .add_observer(measure::unlink_chain::<Insert>)
        .add_observer(measure::unlink_chain::<Remove>)
        .add_systems(
            schedule,
            prepare_chains
                .in_set(IkSystems::Prepare)
                .after(crate::plugin::body::build::assign_chains),
        );
}
