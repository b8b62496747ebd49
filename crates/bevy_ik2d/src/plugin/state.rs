//! The plugin's state for each chain and joint, and what every stage shares: walking the
//! hierarchy and splitting work over threads.

use std::sync::Mutex;

use bevy::ecs::batching::BatchingStrategy;
use bevy::ecs::change_detection::Tick;
use bevy::ecs::query::{ArchetypeFilter, ArchetypeQueryData, IterQueryData};
use bevy::math::Affine3A;
use bevy::prelude::*;

use super::components::{IkChain, IkJoint, IkJointOf, IkStatus};
use super::goals::Goals;
use super::settings::IkSettings;
use super::sleep::phase::{Due, Phase};
use crate::solver::{self, ChainRun, PerJoint, Point, Solve};

/// The solver's state for one chain, on the chain's entity (inserted by the plugin): a
/// read-only view for game code and tools, beside [`IkStatus`].
///
/// The chain is solved in the frame of its root joint's parent (the world if the root joint
/// has none), so that a moving body carries its chains with it: targets are taken into that
/// frame each tick, and again in a frame when they moved since. Angles here are the solver's: the rest offset of each joint (its
/// direction at rest relative to its parent link) plus the [`IkJoint::angle`].
///
/// Reflected as an opaque value: the world inspector shows it, nothing edits it.
#[derive(Component, Debug, Clone, Reflect)]
#[reflect(Component, Debug, Clone, opaque)]
#[require(IkChainShown)]
#[component(storage = "SparseSet")]
pub struct IkChainSolver {
    /// The joints, root first.
    pub(super) joints: Vec<Entity>,
    /// Every entity from the chain's own up to its root joint, whose shape was measured.
    pub(super) path: Vec<Entity>,
    /// The root joint's parent: the frame the chain is solved in.
    pub(super) parent: Option<Entity>,
    /// Each joint's direction at rest relative to its parent link, radians.
    pub(super) rest: Vec<f64>,
    pub(super) chain: solver::Chain,
    /// The solver's pose: where its runs start and what they move.
    pub(super) solved: Vec<f64>,
    /// The pose shown (written to the joints): the solver's, followed under the speed
    /// limits.
    pub(super) shown: Vec<f64>,
    /// The pose the shown one followed at the tick before (the solver's, or its run's
    /// best): a paced run is shown between it and the current one by the fixed clock's
    /// overstep.
    pub(super) before: Vec<f64>,
    /// Where the frame's shown pose heads for, between `before` and the solver's (kept so
    /// that no frame allocates).
    pub(super) heading: Vec<f64>,
    /// Each joint's own speed limit, radians per second (infinite: none).
    pub(super) speeds: Vec<f64>,
    /// Where the chain stands between ticks: its run, and whether it sleeps.
    pub(super) phase: Phase,
    /// What the chain is due for at its next tick.
    pub(super) due: Due,
    /// The entities whose `Transform` or parent the chain's last read depended on: the
    /// root joint's parent and its ancestors, the target entity and the pole entity and
    /// theirs.
    pub(super) watch: Vec<Entity>,
    /// Whether an entity it watches is a joint (of another chain): the frame shows it after
    /// the chains above it.
    pub(super) below_joints: bool,
    /// When the chain was last read (the solve stage's tick).
    pub(super) read_tick: Tick,
    /// While the current run is in its first tick, the state the chain was in when it
    /// started, so that a run that ends then in that same state (a tracking chain keeping
    /// up with its target) sends no event.
    pub(super) started_from: Option<super::components::IkState>,
    /// The share of the IK pose the display shows over the hierarchy's own, 0 to 1.
    pub(super) weight: f32,
    /// The target as the chain was given it, in its frame, before any soft reach.
    pub(super) goal: Point,
    pub(super) run: ChainRun,
    /// World units per unit of the parent's frame.
    pub(super) scale: f64,
    /// The world affine of the parent's frame at the last tick.
    pub(super) frame: Affine3A,
    /// The chain's settings as last written, to tell an edit from a write of the same
    /// values.
    pub(super) seen: IkSettings,
    /// The solver's settings they stand for, each value in its range: what a bad value
    /// written since keeps.
    pub(super) settings: solver::SolverSettings,
    /// The chain's `iterations_per_tick` as last written.
    pub(super) seen_budget: u32,
    /// The iterations it may run a tick, ≥ 1: what a 0 written since keeps.
    pub(super) budget: u32,
    /// The offset (as bits, so that NaN is itself) and joint count the chain was measured
    /// with.
    pub(super) offset_bits: [u32; 2],
    pub(super) max_joints: Option<std::num::NonZeroU32>,
    /// The bend the current run was started with, in the chain's frame.
    pub(super) bend: solver::Bend,
    /// The chain's goals at the last tick, each in its range: what a bad value written
    /// since keeps.
    pub(super) goals: Goals,
    /// The aim the current run was started with, in the chain's frame.
    pub(super) aim: Option<solver::Aim>,
    /// The posture the current run was started with (weight 0: none).
    pub(super) posture: solver::Posture,
    /// Where its run stands in lanes, if it is there.
    pub(super) lane: LaneUse,
}

impl IkChainSolver {
    /// The chain's joint entities, root first.
    pub fn joints(&self) -> &[Entity] {
        &self.joints
    }

    /// The joint angles the latest frame shows ([`IkSystems::Frame`](super::sets::IkSystems::Frame)), radians,
    /// counter-clockwise, root first, each with its rest direction (relative to its parent
    /// link) included: the solver's, followed under the speed limits.
    pub fn angles(&self) -> impl ExactSizeIterator<Item = f32> + '_ {
        self.shown.iter().map(|&a| a as f32)
    }

    /// The solver's own joint angles as its latest iterations left them (the tick's, or
    /// the frame's warm ones), as [`angles`](Self::angles) gives them: where the shown pose
    /// is heading.
    pub fn solved_angles(&self) -> impl ExactSizeIterator<Item = f32> + '_ {
        self.solved.iter().map(|&a| a as f32)
    }

    /// The target as the chain was given it, in the chain's frame ([`target`](Self::target)
    /// is the point the run reaches for, which a soft reach draws in).
    pub fn goal(&self) -> Vec2 {
        Vec2::from(self.goal)
    }

    /// The current run's target, in the chain's frame.
    pub fn target(&self) -> Vec2 {
        Vec2::from(self.run.target())
    }

    /// The direction the current run's last link is to point in, in the chain's frame
    /// (`None`: no aim).
    pub fn aim(&self) -> Option<Rot2> {
        self.aim.map(|aim| Rot2::radians(aim.heading as f32))
    }

    /// World units per unit of the chain's frame.
    pub fn scale(&self) -> f32 {
        self.scale as f32
    }

    /// The current run's distance to its target in the solver's pose, as its latest
    /// iterations (the tick's or the frame's) left it, in the chain's frame
    /// ([`IkStatus::distance`] has the shown pose's, in world units).
    pub fn distance(&self) -> f32 {
        self.run.distance() as f32
    }

    /// The smallest distance the current run has seen, in the chain's frame.
    pub fn best_distance(&self) -> f32 {
        self.run.best_distance() as f32
    }

    /// How many times the current run restarted from another pose.
    pub fn restarts(&self) -> u32 {
        self.run.restarts()
    }

    /// Whether the chain holds still while its run searches at full steps for a better
    /// pose (an animated `limit-aware` run that stalled).
    pub fn searching(&self) -> bool {
        self.run.searching()
    }

    /// Whether the current run is solved in SIMD lanes beside other chains of its shape
    /// ([`IkLanes`](super::resources::IkLanes)) rather than on its own.
    pub fn in_lanes(&self) -> bool {
        self.run.in_lanes()
    }

    /// The damping λ of the run's last damped iteration, in the chain's frame (0 for a run
    /// in lanes, which keep none to report).
    pub fn damping_used(&self) -> f32 {
        self.run.damping_used() as f32
    }

    /// A point of the chain's frame in world coordinates.
    pub fn to_world(&self, p: Vec2) -> Vec2 {
        self.frame.transform_point3(p.extend(0.0)).truncate()
    }

    /// The shown end effector in world coordinates.
    pub fn tip_world(&self) -> Vec2 {
        self.to_world(Vec2::from(self.chain.tip(&self.shown)))
    }

    /// The solver's own numbers, `f64` in the chain's frame, for tools that replay or
    /// draw its runs (the playground's race and Jacobian view, say).
    pub fn exact(&self) -> SolverView<'_> {
        SolverView {
            chain: &self.chain,
            shown: &self.shown,
            solved: &self.solved,
            start: self.run.start_angles(),
            best: self.run.best_angles(),
            target: self.run.target(),
            distance: self.run.distance(),
            best_distance: self.run.best_distance(),
            iterations: self.run.iterations(),
        }
    }
}

/// The solver's own view of a chain's run, in the frame of its root joint's parent and the
/// solver's `f64` ([`IkChainSolver::exact`]). Angles are radians with each joint's rest
/// direction included, root first.
#[derive(Debug, Clone, Copy)]
pub struct SolverView<'a> {
    /// The chain as the solver sees it.
    pub chain: &'a solver::Chain,
    /// The pose the latest frame shows.
    pub shown: &'a [f64],
    /// The solver's pose, as its latest iterations (the tick's or the frame's) left it.
    pub solved: &'a [f64],
    /// The pose the current run started from.
    pub start: &'a [f64],
    /// The best pose the current run has seen.
    pub best: &'a [f64],
    /// The current run's target.
    pub target: Point,
    /// The current run's distance to its target in the solver's pose.
    pub distance: f64,
    /// The smallest distance the current run has seen.
    pub best_distance: f64,
    /// The current run's iterations so far, over all its attempts.
    pub iterations: u32,
}

/// Where a chain's run stands in lanes, on its [`IkChainSolver`].
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct LaneUse {
    /// Its slot, as last found (checked against the shard's owner before each use: a
    /// cloned solver, or one measured again, finds its own).
    pub(super) slot: Option<LaneSlot>,
    /// A run was started in lanes at this tick's read, for its slot to take.
    pub(super) start: bool,
    /// Its links or limits changed since its lane last took them.
    pub(super) reshaped: bool,
    /// Its lane may still be iterating: the chain takes its results after each tick, and
    /// a run the chain solves elsewhere halts it.
    pub(super) moving: bool,
}

/// A chain's place in the plugin's lanes ([`lanes`](super::solve::lanes)).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct LaneSlot {
    pub(super) group: u32,
    pub(super) shard: u32,
    pub(super) slot: u32,
}

impl IkChainSolver {
    /// What a read fills in as it walks the hierarchy ([`watched_affine`]): the entities
    /// watched, and whether one of them is a joint.
    pub(super) fn watching(&mut self) -> (&mut Vec<Entity>, &mut bool) {
        (&mut self.watch, &mut self.below_joints)
    }

    /// Whether the chain's run iterated in lanes at this tick: the third pass takes it.
    pub(super) fn lanes_ran(&self) -> bool {
        self.lane.moving && self.run.in_lanes()
    }
}

/// What the stages that go joint by joint (the writeback, the display) read of a chain, on
/// the chain beside its [`IkChainSolver`]: copied from the solver at the end of the chain's
/// solve, so that each joint finds it in one small component of its chain, the angles
/// inline, rather than behind the solver's buffers.
///
/// The components the plugin inserts when it measures a chain (this, [`IkChainSolver`],
/// [`IkJointRest`], [`IkShape`], and the [`IkJointOf`] relationship) are sparse-set: no
/// entity moves table when a chain forms, so no table is left at the capacity of a crowd
/// that moved out. [`IkJointShown`], which the per-frame scans filter by, is a joint's from
/// its spawn (the plugin makes [`IkJoint`] require it).
#[derive(Component, Debug, Clone, Default)]
#[component(storage = "SparseSet")]
pub(super) struct IkChainShown {
    pub(super) sleeping: bool,
    /// Its joints are to be shown again though no angle changed.
    pub(super) shown_again: bool,
    pub(super) weight: f32,
    /// The solver's shown angles.
    pub(super) shown: PerJoint<f64>,
}

impl IkChainShown {
    /// Copies what the joint-wise stages read from `solver`.
    pub(super) fn copy_from(&mut self, solver: &IkChainSolver) {
        self.sleeping = solver.phase.sleeping();
        self.shown_again = solver.due.shown;
        self.weight = solver.weight;
        self.shown.clear();
        self.shown.extend_from_slice(&solver.shown);
    }
}

/// The rotation a joint had at rest, kept on the joint so that the chain can be measured
/// again after the solver has turned it.
#[derive(Component, Debug, Clone, Copy, Reflect)]
#[reflect(Component, Debug, Clone)]
#[component(storage = "SparseSet")]
pub(super) struct IkJointRest {
    pub(super) rotation: Quat,
    /// The joint's place in its chain, 0 at the root.
    pub(super) index: usize,
    /// The joint's direction at rest relative to its parent link, radians: its chain's
    /// [`IkChainSolver`] rest offset, kept here too so that the stages that go joint by
    /// joint (the writeback, the display) find it without a lookup in the chain's buffers.
    pub(super) offset: f64,
}

/// What the display keeps of a joint (apart from [`IkJointRest`], which every stage reads):
/// the rotation it last wrote — a `Transform` found turned otherwise was turned by someone
/// else (an animation, game code), whose pose the IK is blended over — and that pose.
#[derive(Component, Debug, Clone, Copy)]
pub(super) struct IkJointShown {
    pub(super) written: Quat,
    /// The pose blended over: its angle from the rest pose, radians (0 until someone turns
    /// the joint).
    pub(super) base: f32,
}

impl Default for IkJointShown {
    /// Not yet displayed: the first rotation found is the hierarchy's own.
    fn default() -> Self {
        Self {
            written: Quat::NAN,
            base: 0.0,
        }
    }
}

/// What a chain's measure took from an entity between its end and its root joint: a change
/// to any of it is a new shape, measured again.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
#[component(storage = "SparseSet")]
pub(super) struct IkShape {
    pub(super) chain: Entity,
    pub(super) parent: Option<Entity>,
    pub(super) translation: Vec3,
    pub(super) scale: Vec3,
    /// The rotation of an entity that is not a joint (`None` for a joint, whose rotation
    /// is the solver's to turn).
    pub(super) rotation: Option<Quat>,
}

impl IkShape {
    /// Whether the entity was a joint when its chain was measured.
    pub(super) fn joint(&self) -> bool {
        self.rotation.is_none()
    }

    /// The shape `transform` and `parent` give an entity of `chain`'s path.
    pub(super) fn of(
        chain: Entity,
        transform: &Transform,
        parent: Option<Entity>,
        joint: bool,
    ) -> Self {
        Self {
            chain,
            parent,
            translation: transform.translation,
            scale: transform.scale,
            rotation: (!joint).then_some(transform.rotation),
        }
    }
}

/// When the plugin last wrote the joints (an [`IkJoint`] changed after that
/// was edited by someone else), and whether the frame looked at any chain.
#[derive(Resource, Debug, Default, Clone, Copy)]
pub(super) struct IkWritten {
    /// The end of the last write.
    pub(super) last: Tick,
    /// When the last tick took the joints' edits: a joint changed after it and after the
    /// last write was edited by someone else, for the next tick to take.
    pub(super) taken: Tick,
    /// Whether the frame's step looked at any chain: with none, writing and displaying the
    /// joints have nothing to do but what someone else changed.
    pub(super) shown: bool,
}

/// Local transforms and parents, for walking the hierarchy.
pub(super) type Hierarchy<'w, 's> = Query<
    'w,
    's,
    (
        &'static Transform,
        Option<&'static ChildOf>,
        Option<&'static IkJointRest>,
        Has<IkJoint>,
    ),
>;

/// The affine of `entity` relative to `ancestor` (the world when `None`), composed from the
/// local transforms in between, with joints at their rest rotation when `at_rest` (an
/// entity that is no longer a joint keeps the rotation it has). `None` when `ancestor` is
/// not above `entity`.
pub(super) fn relative_affine(
    hierarchy: &Hierarchy,
    ancestor: Option<Entity>,
    entity: Entity,
    at_rest: bool,
) -> Option<Affine3A> {
    walk_affine(hierarchy, ancestor, entity, at_rest, |_, _| (), |_| None)
}

/// The rotations this frame shows of joints whose chains the frame has already moved,
/// which their `Transform`s have not taken yet: what a chain that hangs below them reads.
pub(super) type ShownRotations = bevy::platform::collections::HashMap<Entity, Quat>;

/// The world affine of `entity`, as [`relative_affine`] gives it (each joint in `shown` at
/// its rotation there), pushing every entity it depends on (`entity` and its ancestors)
/// onto `watch`; `joints` is set if one of them is a joint.
pub(super) fn watched_affine(
    hierarchy: &Hierarchy,
    shown: &ShownRotations,
    entity: Entity,
    (watch, joints): (&mut Vec<Entity>, &mut bool),
) -> Option<Affine3A> {
    walk_affine(
        hierarchy,
        None,
        entity,
        false,
        |e, joint| {
            watch.push(e);
            *joints |= joint;
        },
        |e| shown.get(&e).copied(),
    )
}

#[inline]
fn walk_affine(
    hierarchy: &Hierarchy,
    ancestor: Option<Entity>,
    entity: Entity,
    at_rest: bool,
    mut note: impl FnMut(Entity, bool),
    shown: impl Fn(Entity) -> Option<Quat>,
) -> Option<Affine3A> {
    walk_up(entity, ancestor, |at| {
        // A broken link: `at` is not a transform entity (and is watched still, for one).
        let Ok((transform, parent, rest, joint)) = hierarchy.get(at) else {
            note(at, false);
            return None;
        };
        note(at, joint);
        let mut local = *transform;
        if at_rest
            && joint
            && let Some(rest) = rest
        {
            local.rotation = rest.rotation;
        } else if let Some(rotation) = shown(at) {
            local.rotation = rotation;
        }
        Some((local.compute_affine(), parent.map(ChildOf::parent)))
    })
}

/// The one walk up the hierarchy: the affine of `entity` relative to `ancestor` (the world
/// when `None`), composed from each entity's local affine and parent as `local` gives them
/// (`None`: a broken link). `None` too when `ancestor` is not above `entity`.
#[inline]
pub(super) fn walk_up(
    entity: Entity,
    ancestor: Option<Entity>,
    mut local: impl FnMut(Entity) -> Option<(Affine3A, Option<Entity>)>,
) -> Option<Affine3A> {
    let mut affine = Affine3A::IDENTITY;
    let mut at = entity;
    loop {
        if Some(at) == ancestor {
            return Some(affine);
        }
        let (here, parent) = local(at)?;
        affine = here * affine;
        match parent {
            Some(p) => at = p,
            None => return ancestor.is_none().then_some(affine),
        }
    }
}

/// The fewest chains a parallel task takes. Several batches a thread, so that when a shared
/// machine holds one core back the others take its batches, but none so small that it is
/// not worth its task.
pub(super) const MIN_BATCH: usize = 16;

/// How the parallel systems over chains split their work (see [`MIN_BATCH`]).
pub(super) fn batches() -> BatchingStrategy {
    BatchingStrategy::new()
        .batches_per_thread(8)
        .min_batch_size(MIN_BATCH)
}

/// Runs `f` on every chain `chains` matches: in place for a few (faster than tasks on other
/// threads), in parallel [`batches`] for more.
pub(super) fn for_each_chain<D, F>(
    chains: &mut Query<D, F>,
    f: impl Fn(D::Item<'_, '_>) + Send + Sync + Clone,
) where
    D: IterQueryData,
    D::ReadOnly: ArchetypeQueryData,
    F: ArchetypeFilter,
{
    if chains.iter().len() <= MIN_BATCH {
        chains.iter_mut().for_each(f);
    } else {
        chains
            .par_iter_mut()
            .batching_strategy(batches())
            .for_each(f);
    }
}

/// The fewest joints a parallel task takes: joints cost less each than chains.
const MIN_JOINT_BATCH: usize = 256;

/// How the parallel systems over joints split their work: as [`batches`], but no batch
/// under [`MIN_JOINT_BATCH`] joints.
pub(super) fn joint_batches() -> BatchingStrategy {
    BatchingStrategy::new()
        .batches_per_thread(8)
        .min_batch_size(MIN_JOINT_BATCH)
}

/// Whether the `T` of an entity `query` matches changed after `since` (at `now`): a scan
/// of the change ticks, table by table, that the compiler vectorises, rather than a pass
/// entity by entity through a `Changed` filter.
pub(super) fn changed_since<T: Component, F: ArchetypeFilter>(
    query: &Query<Ref<'static, T>, F>,
    since: Tick,
    now: Tick,
) -> bool {
    match query.contiguous_iter() {
        Ok(mut tables) => tables.any(|table| any_newer(table.changed_ticks_slice(), since, now)),
        // Never for the plugin's queries (they filter by table components alone): one by one.
        Err(_) => query
            .iter()
            .any(|item| item.last_changed().is_newer_than(since, now)),
    }
}

/// Whether a tick of `ticks` is newer than `since`, read in chunks without a branch each.
fn any_newer(ticks: &[Tick], since: Tick, now: Tick) -> bool {
    ticks.chunks(64).any(|chunk| {
        chunk
            .iter()
            .fold(false, |any, tick| any | tick.is_newer_than(since, now))
    })
}

/// The later of two ticks, as seen at `now`.
pub(super) fn later(a: Tick, b: Tick, now: Tick) -> Tick {
    if a.is_newer_than(b, now) { a } else { b }
}

/// Unlinks a chain's joints and path from it (a new measure links them again).
pub(in crate::plugin) fn unlink_path(commands: &mut Commands, path: &[Entity]) {
    for &entity in path {
        if let Ok(mut e) = commands.get_entity(entity) {
            e.try_remove::<(IkShape, IkJointOf)>();
        }
    }
}

/// Chains a joint of which the display found moved along its parent or rescaled (it looks
/// at every joint each frame, before it turns it): measured again at the next tick.
#[derive(Resource, Debug, Default)]
pub(in crate::plugin) struct IkReshaped(pub(in crate::plugin) Mutex<Vec<Entity>>);

/// The measured chains with their statuses, as the prepare stage and the joints' edits
/// read them.
pub(in crate::plugin) type MeasuredChains<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        Ref<'static, IkChain>,
        &'static mut IkChainSolver,
        &'static mut IkStatus,
    ),
>;
