//! What can wake a sleeping chain ([`Phase::Sleeping`](crate::plugin::sleep::phase::Phase)) besides its own
//! components, found from Bevy's change ticks before the chains are read
//! ([`read_due`], here, looks at what each one watches).

pub(in crate::plugin) mod phase;

use std::sync::atomic::{AtomicBool, Ordering};

use bevy::ecs::change_detection::Tick;
use bevy::ecs::system::{SystemChangeTick, SystemParam};
use bevy::prelude::*;

use crate::plugin::components::{IkChain, IkJoint, IkJointOf};
use crate::plugin::goals::{
    GoalChanged, IkAim, IkBend, IkPosture, IkSoftReach, IkSpeedLimit, IkWeight,
};
use crate::plugin::state::{IkChainSolver, changed_since, later};

/// What happened in the hierarchy since the last tick looked, as observers saw it: an
/// entity given a parent (`ChildOf` is immutable, so every new parent is an insert) and a
/// joint added anywhere. Observers see these without a pass over every entity's change
/// ticks.
#[derive(Resource, Debug, Default)]
pub(in crate::plugin) struct IkHierarchyNews {
    reparented: bool,
    joints_added: bool,
    /// A chain lost one of its goals (an [`IkAim`] removed, say).
    goals_removed: bool,
}

/// Set by the display when a joint's `Transform` changed since it last looked (it turned
/// the joint, or someone else moved it), until the next tick looks: a chain whose frame is
/// under another chain's joints (a finger on an arm) wakes when that chain moves them. The
/// display looks at every joint of a chain whose `Transform` changed anyway, so the
/// wake-up check need not: it reads the change ticks of the other entities only (free
/// joints included). A joint moved after the display and before the next tick (in
/// `First`, say) is seen a frame later.
#[derive(Resource, Debug, Default)]
pub(in crate::plugin) struct IkJointsMoved(AtomicBool);

impl IkJointsMoved {
    /// Notes a joint moved (once, so that the display's threads do not fight over it).
    pub(in crate::plugin) fn note(&self) {
        if !self.0.load(Ordering::Relaxed) {
            self.0.store(true, Ordering::Relaxed);
        }
    }
}

/// Notes a new parent for the next tick ([`IkHierarchyNews`]).
pub(in crate::plugin) fn note_new_parent(
    _: On<Insert, ChildOf>,
    mut news: ResMut<IkHierarchyNews>,
) {
    news.reparented = true;
}

/// Notes a new joint for the next tick ([`IkHierarchyNews`]).
pub(in crate::plugin) fn note_new_joint(_: On<Add, IkJoint>, mut news: ResMut<IkHierarchyNews>) {
    news.joints_added = true;
}

/// A goal component `G` removed from a chain: the chain is read at the next tick, as after
/// an edit, and finds the goal gone.
pub(in crate::plugin) fn note_goal_removed<G: Component>(
    removed: On<Remove, G>,
    mut chains: Query<&mut IkChainSolver>,
    mut news: ResMut<IkHierarchyNews>,
) {
    if let Ok(mut solver) = chains.get_mut(removed.entity) {
        solver.due.read = true;
        news.goals_removed = true;
    }
}

/// The measured chains whose [`IkChain`] or one of whose goals was added or edited.
type EditedChains = (With<IkChainSolver>, Or<(Changed<IkChain>, GoalChanged)>);

/// What can wake a sleeping chain besides its own components: anything moved or
/// reparented since the last tick, and any parent or transform removed (an entity
/// despawned, say), which wakes every chain.
#[derive(SystemParam)]
pub(in crate::plugin) struct Wakers<'w, 's> {
    changes: FrameWakers<'w, 's>,
    joints_moved: Res<'w, IkJointsMoved>,
    news: ResMut<'w, IkHierarchyNews>,
    /// What the solve stage is told.
    found: ResMut<'w, IkWake>,
}

/// What Bevy's change ticks say can wake a sleeping chain since the system last looked:
/// anything moved (a target in `Update`, say), a chain or goal edited, a parent or transform
/// removed. The frame's step reads these alone; the tick's [`Wakers`] add what observers saw
/// (reparenting, joints added, goals removed) and the joints the display moved.
#[derive(SystemParam)]
pub(in crate::plugin) struct FrameWakers<'w, 's> {
    /// The entities whose moves wake chains: all but the joints the display turns (it notes
    /// those). Those that are not joints, in their tables...
    transforms: Query<'w, 's, Ref<'static, Transform>, Without<IkJoint>>,
    /// ...and the joints of no chain (a body's, or free): the few entities of the
    /// archetypes with [`IkJoint`] and without [`IkJointOf`].
    free_joints: Query<'w, 's, Ref<'static, Transform>, (With<IkJoint>, Without<IkJointOf>)>,
    ticks: SystemChangeTick,
    /// What says whether a measured chain was edited, read as change ticks alone.
    edits: ChainEdits<'w, 's>,
    edited: Query<'w, 's, Entity, EditedChains>,
    unparented: RemovedComponents<'w, 's, ChildOf>,
    untransformed: RemovedComponents<'w, 's, Transform>,
}

impl FrameWakers<'_, '_> {
    /// The frame's [`Wake`]: an entity counts as moved only if it moved after this system
    /// last ran and after the last tick's wake-up check (`looked`, [`IkWake::looked`]).
    /// What moved before that check, that tick looked at: each chain watching it was read
    /// then.
    pub(in crate::plugin) fn wake_after(&mut self, looked: Tick) -> Wake {
        let this_run = self.ticks.this_run();
        Wake {
            moved: self.moved(later(looked, self.ticks.last_run(), this_run)),
            all: self.removed(),
            edited: self.edited(),
            joints_added: false,
            relinked: false,
        }
    }

    /// Whether an entity other than a joint moved after `since`: reads change ticks alone.
    fn moved(&self, since: Tick) -> bool {
        let now = self.ticks.this_run();
        changed_since(&self.transforms, since, now) || changed_since(&self.free_joints, since, now)
    }

    /// Whether a parent or a transform was removed (an entity despawned, say).
    fn removed(&mut self) -> bool {
        self.unparented.read().count() + self.untransformed.read().count() > 0
    }

    /// Whether a measured chain's [`IkChain`] or one of its goals was edited or added.
    fn edited(&self) -> bool {
        self.edits.any(self.ticks.last_run(), self.ticks.this_run())
    }
}

/// The change ticks of the components whose edits wake a measured chain (its [`IkChain`]
/// and goals: [`EditedChains`]).
#[derive(SystemParam)]
struct ChainEdits<'w, 's> {
    chains: Query<'w, 's, Ref<'static, IkChain>, With<IkChainSolver>>,
    bends: Query<'w, 's, Ref<'static, IkBend>, With<IkChainSolver>>,
    aims: Query<'w, 's, Ref<'static, IkAim>, With<IkChainSolver>>,
    postures: Query<'w, 's, Ref<'static, IkPosture>, With<IkChainSolver>>,
    speeds: Query<'w, 's, Ref<'static, IkSpeedLimit>, With<IkChainSolver>>,
    soft: Query<'w, 's, Ref<'static, IkSoftReach>, With<IkChainSolver>>,
    weights: Query<'w, 's, Ref<'static, IkWeight>, With<IkChainSolver>>,
}

impl ChainEdits<'_, '_> {
    /// Whether one of them changed after `since`.
    fn any(&self, since: Tick, now: Tick) -> bool {
        changed_since(&self.chains, since, now)
            || changed_since(&self.bends, since, now)
            || changed_since(&self.aims, since, now)
            || changed_since(&self.postures, since, now)
            || changed_since(&self.speeds, since, now)
            || changed_since(&self.soft, since, now)
            || changed_since(&self.weights, since, now)
    }
}

/// What the prepare stage found at this tick, for the solve stage, which reads the chains
/// it may have woken ([`read_due`]).
#[derive(Resource, Debug, Default, Clone, Copy)]
pub(in crate::plugin) struct IkWake {
    pub(in crate::plugin) wake: Wake,
    /// When the tick looked: what moved before then, it found.
    pub(in crate::plugin) looked: Tick,
    /// Every chain slept at the last tick and nothing could wake one: no chain is looked
    /// at this tick.
    pub(in crate::plugin) quiet: bool,
}

/// What [`Wakers`] found this tick.
#[derive(Debug, Default, Clone, Copy)]
pub(in crate::plugin) struct Wake {
    /// Something moved or was reparented: sleeping chains look at what they watch.
    pub(in crate::plugin) moved: bool,
    /// Every chain is read.
    pub(in crate::plugin) all: bool,
    /// Some chain's [`IkChain`] or one of its goals was edited, added or removed.
    pub(in crate::plugin) edited: bool,
    /// A joint was added somewhere.
    pub(in crate::plugin) joints_added: bool,
    /// An entity was given a parent or a joint added somewhere: only then may a joint
    /// have a new parent or a path entity have become a joint.
    pub(in crate::plugin) relinked: bool,
}

impl Wake {
    /// Nothing that could wake a chain happened.
    pub(in crate::plugin) fn nothing(self) -> bool {
        !(self.moved || self.all || self.edited)
    }

    /// Whether a chain's shape may have changed in the hierarchy (an entity moved or
    /// reparented, a joint added): only then are the path entities and joints looked at.
    pub(in crate::plugin) fn hierarchy_changed(self) -> bool {
        self.moved || self.joints_added
    }
}

impl Wakers<'_, '_> {
    /// This tick's [`Wake`]: on a tick when nothing moved, this reads only change ticks,
    /// once each, and stops at the first changed entity otherwise.
    pub(in crate::plugin) fn wake(&mut self) -> Wake {
        let news = std::mem::take(&mut *self.news);
        Wake {
            moved: news.reparented
                || self.joints_moved.0.swap(false, Ordering::Relaxed)
                || self.changes.moved(self.changes.ticks.last_run()),
            all: self.changes.removed(),
            edited: news.goals_removed || self.changes.edited(),
            joints_added: news.joints_added,
            relinked: news.reparented || news.joints_added,
        }
    }

    /// The chains whose [`IkChain`] or a goal of which was edited since the last tick.
    pub(in crate::plugin) fn edited(&self) -> impl Iterator<Item = Entity> + '_ {
        self.changes.edited.iter()
    }

    /// Tells the solve stage what `wake` found, and whether any chain may be awake this
    /// tick (`awake`: one was at the last tick, or one was measured or edited at this one).
    pub(in crate::plugin) fn tell(&mut self, wake: Wake, awake: bool) {
        *self.found = IkWake {
            wake,
            looked: self.changes.ticks.this_run(),
            quiet: !awake && wake.nothing(),
        };
    }
}

/// What wakes a sleeping chain: the change-tick scan's resources, and the observers that
/// note new parents, new joints and goals removed.
/// Whether any chain was awake at the last tick or frame: with none, and nothing moved, the
/// frame has nothing to show.
#[derive(Resource, Debug, Default, Clone, Copy)]
pub(in crate::plugin) struct IkAwake(pub(in crate::plugin) bool);

pub(in crate::plugin) fn plugin(app: &mut App) {
    use crate::plugin::goals::{IkAim, IkBend, IkPosture, IkSoftReach, IkSpeedLimit, IkWeight};
    app.init_resource::<IkWake>()
        .init_resource::<IkAwake>()
        .init_resource::<IkHierarchyNews>()
        .init_resource::<IkJointsMoved>()
        .add_observer(note_new_parent)
        .add_observer(note_new_joint)
        .add_observer(note_goal_removed::<IkBend>)
        .add_observer(note_goal_removed::<IkAim>)
        .add_observer(note_goal_removed::<IkPosture>)
        .add_observer(note_goal_removed::<IkSpeedLimit>)
        .add_observer(note_goal_removed::<IkSoftReach>)
        .add_observer(note_goal_removed::<IkWeight>);
}

/// Whether a chain is to be read this tick: something its last read depended on changed.
/// An edit of its [`IkChain`] or of one of its joints, or a change to an entity it watches
/// (`wake`, and `watched_moved`, asked only when something moved), is one; a chain with none
/// (a sleeping chain, or one still moving towards a target that stands still) would find
/// what it found then.
pub(in crate::plugin) fn read_due(
    edited: bool,
    solver: &IkChainSolver,
    wake: Wake,
    watched_moved: impl FnOnce() -> bool,
) -> bool {
    solver.due.edited || solver.due.read || wake.all || edited || (wake.moved && watched_moved())
}
