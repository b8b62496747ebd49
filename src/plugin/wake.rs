//! What can wake a chain at a tick besides its own components, found from Bevy's change
//! ticks before the chains are read ([`read`](super::read) looks at what each one watches).

use bevy::ecs::system::SystemParam;
use bevy::prelude::*;

use super::components::IkChain;
use super::solver::{IkChainSolver, IkQuiet};

/// An entity whose `Transform` or parent changed.
type MovedOrReparented = Or<(Changed<Transform>, Changed<ChildOf>)>;

/// What can wake a resting chain besides its own components: anything moved or
/// reparented since the last tick, and any parent or transform removed (an entity
/// despawned, say), which wakes every chain.
#[derive(SystemParam)]
pub(super) struct Wakers<'w, 's> {
    moved: Query<'w, 's, (), MovedOrReparented>,
    edited: Query<'w, 's, (), (With<IkChainSolver>, Changed<IkChain>)>,
    unparented: RemovedComponents<'w, 's, ChildOf>,
    untransformed: RemovedComponents<'w, 's, Transform>,
    /// Set when this tick has nothing to solve.
    quiet: ResMut<'w, IkQuiet>,
}

/// What [`Wakers`] found this tick.
#[derive(Clone, Copy)]
pub(super) struct Wake {
    /// Something moved: resting chains look at what they watch.
    pub(super) moved: bool,
    /// Every chain is read.
    pub(super) all: bool,
    /// Some chain's [`IkChain`] was edited.
    pub(super) edited: bool,
}

impl Wake {
    /// Nothing that could wake a chain happened.
    pub(super) fn nothing(self) -> bool {
        !(self.moved || self.all || self.edited)
    }
}

impl Wakers<'_, '_> {
    /// This tick's [`Wake`]: on a tick when nothing moved, this reads only change ticks,
    /// and stops at the first changed entity otherwise.
    pub(super) fn wake(&mut self) -> Wake {
        let removed = self.unparented.read().count() + self.untransformed.read().count();
        Wake {
            moved: !self.moved.is_empty(),
            all: removed > 0,
            edited: !self.edited.is_empty(),
        }
    }

    /// Says whether any chain may be awake this tick, for the solve stage.
    pub(super) fn set_awake(&mut self, awake: bool) {
        self.quiet.0 = !awake;
    }
}
