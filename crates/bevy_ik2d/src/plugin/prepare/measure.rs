//! Finding and measuring chains: a chain's joints found up the hierarchy and linked to it,
//! its links and rest directions read from the `Transform`s; and every change to that shape
//! (a joint moved along its parent, a joint added or removed, a new parent anywhere from the
//! chain's end to its root joint, a new offset or joint count, the component inserted again
//! or removed) found, for [`prepare_chains`](crate::plugin::prepare::prepare_chains) to measure the
//! chain again.

use bevy::ecs::change_detection::Tick;
use bevy::ecs::system::SystemParam;
use bevy::math::Affine3A;

use bevy::platform::collections::HashSet;
use bevy::prelude::*;

use crate::plugin::components::{IkChain, IkInvalid, IkJoint, IkJointOf, IkState, IkStatus};
use crate::plugin::goals::Goals;
use crate::plugin::settings;
use crate::plugin::sleep::Wake;
use crate::plugin::sleep::phase::{Due, Phase};
use crate::plugin::state::{
    Hierarchy, IkChainShown, IkChainSolver, IkJointRest, IkJointShown, IkReshaped, IkShape,
    MeasuredChains, relative_affine, unlink_path,
};
use crate::solver::{self, ChainRun, Point, wrap_angle};

/// The hierarchy as measuring sees it.
#[derive(SystemParam)]
pub(in crate::plugin) struct Skeleton<'w, 's> {
    joints: Query<
        'w,
        's,
        (
            &'static IkJoint,
            &'static Transform,
            Option<&'static IkJointRest>,
            Option<&'static IkJointOf>,
        ),
    >,
    transforms: Query<'w, 's, (&'static Transform, Option<&'static ChildOf>)>,
    parents: Query<'w, 's, &'static ChildOf>,
    /// The ends of chains: a chain's joints stop below another chain's end.
    ends: Query<'w, 's, (), With<IkChain>>,
    hierarchy: Hierarchy<'w, 's>,
}

impl Skeleton<'_, '_> {
    fn parent(&self, entity: Entity) -> Option<Entity> {
        self.parents.get(entity).ok().map(ChildOf::parent)
    }
}

/// Unlinks a chain from its joints and path and drops its solver, so that the next tick
/// finds and measures it afresh (or, if it is gone, its joints are free).
fn unlink(commands: &mut Commands, chain: Entity, solver: &IkChainSolver) {
    unlink_path(commands, &solver.path);
    commands
        .entity(chain)
        .try_remove::<(IkChainSolver, IkChainShown)>();
}

/// An [`IkChain`] inserted again, or removed (its entity despawned included): its joints
/// and path are unlinked, to be measured afresh at the next tick or free for another chain.
pub(in crate::plugin) fn unlink_chain<E: EntityEvent>(
    event: On<E, IkChain>,
    mut commands: Commands,
    solvers: Query<&IkChainSolver>,
) {
    let chain = event.event_target();
    if let Ok(solver) = solvers.get(chain) {
        unlink(&mut commands, chain, solver);
    }
}

/// A rigid path entity (not a joint) whose `Transform` or parent changed.
type Moved = (Without<IkJoint>, Or<(Changed<Transform>, Changed<ChildOf>)>);

/// A joint with a new parent, or a path entity that has become a joint.
type Relinked = (With<IkJoint>, Or<(Changed<ChildOf>, Added<IkJoint>)>);

/// What tells a chain's shape changed, besides what the display finds ([`IkReshaped`]).
#[derive(SystemParam)]
pub(in crate::plugin) struct ShapeChanges<'w, 's> {
    /// Rigid path entities (not joints) whose `Transform` or parent changed.
    moved: Query<
        'w,
        's,
        (
            &'static IkShape,
            &'static Transform,
            Option<&'static ChildOf>,
        ),
        Moved,
    >,
    /// Joints with a new parent, and path entities that have become joints.
    relinked: Query<'w, 's, (&'static IkShape, Option<&'static ChildOf>), Relinked>,
    shapes: Query<'w, 's, &'static IkShape>,
    unparented: RemovedComponents<'w, 's, ChildOf>,
    unjointed: RemovedComponents<'w, 's, IkJoint>,
    new_joints: Query<'w, 's, Entity, (Added<IkJoint>, Without<IkShape>)>,
    parents: Query<'w, 's, &'static ChildOf>,
    queued: Res<'w, IkReshaped>,
}

impl ShapeChanges<'_, '_> {
    /// The chains whose shape changed since the last tick, given what [`Wake`] found and
    /// the chains whose [`IkChain`] was `edited`. The path entities and joints are looked
    /// at only when something moved or a joint was added.
    pub(in crate::plugin) fn reshaped(
        &mut self,
        chains: &MeasuredChains,
        wake: Wake,
        edited: impl Iterator<Item = Entity>,
    ) -> HashSet<Entity> {
        let mut reshaped: HashSet<Entity> = std::mem::take(
            &mut *self
                .queued
                .0
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner),
        )
        .into_iter()
        .collect();
        for entity in self.unparented.read().chain(self.unjointed.read()) {
            if let Ok(shape) = self.shapes.get(entity) {
                reshaped.insert(shape.chain);
            }
        }
        // Only when the wake-up check found an edit: a pass that finds none reads every
        // chain's change tick again.
        if wake.edited {
            for entity in edited {
                if let Ok((_, chain, solver, _)) = chains.get(entity)
                    && (bits(chain.offset) != solver.offset_bits
                        || chain.max_joints != solver.max_joints)
                {
                    reshaped.insert(entity);
                }
            }
        }
        if !wake.hierarchy_changed() {
            return reshaped;
        }
        for (shape, transform, parent) in &self.moved {
            let parent = parent.map(ChildOf::parent);
            if *shape != IkShape::of(shape.chain, transform, parent, false) {
                reshaped.insert(shape.chain);
            }
        }
        // Every joint's change ticks, so only when an observer saw a new parent or joint.
        if wake.relinked {
            for (shape, parent) in &self.relinked {
                if !shape.joint() || shape.parent != parent.map(ChildOf::parent) {
                    reshaped.insert(shape.chain);
                }
            }
        }
        // A new joint above a chain's root is one that chain takes if it may take more.
        let new_joints: HashSet<Entity> = self.new_joints.iter().collect();
        if !new_joints.is_empty() {
            for (entity, chain, solver, _) in chains {
                let room = chain
                    .max_joints
                    .is_none_or(|most| (solver.joints.len() as u32) < most.get());
                if room
                    && let Some(parent) = solver.parent
                    && std::iter::once(parent)
                        .chain(self.parents.iter_ancestors(parent))
                        .any(|e| new_joints.contains(&e))
                {
                    reshaped.insert(entity);
                }
            }
        }
        reshaped
    }
}

/// `v`'s bits, so that a NaN compares equal to itself.
pub(in crate::plugin) fn bits(v: Vec2) -> [u32; 2] {
    v.to_array().map(f32::to_bits)
}

/// What a stage's measures insert, applied by one command ([`insert`](Self::insert)). With a
/// command for each insert, a crowd's new chains would leave the stage's command buffer
/// (which keeps its capacity) holding every solver's bytes for good.
#[derive(Default)]
pub(in crate::plugin) struct Links {
    chains: Vec<Linked>,
    joints: Vec<(Entity, JointLinks)>,
    shapes: Vec<(Entity, IkShape)>,
}

/// A chain's share of [`Links`]: its joints' links and its path's shapes up to these ends
/// of the lists (from the chain before's), and a new chain's solver.
struct Linked {
    joints_end: usize,
    shapes_end: usize,
    solver: Option<(Entity, IkChainSolver)>,
}

/// What links a joint to its chain.
type JointLinks = (IkJointOf, IkJointRest, IkJointShown, IkShape);

impl Links {
    /// A newly measured chain's solver, inserted after its joints' and path's links.
    pub(in crate::plugin) fn solver(&mut self, chain: Entity, solver: IkChainSolver) {
        if let Some(last) = self.chains.last_mut() {
            last.solver = Some((chain, solver));
        }
    }

    /// Queues the inserts, chain by chain, every entity's in one insert but the chain's
    /// solver, which follows its links at once: an entity moves out of its table and into
    /// another by itself, and the tables it passes through hold no more than one.
    pub(in crate::plugin) fn insert(self, commands: &mut Commands) {
        if self.chains.is_empty() {
            return;
        }
        commands.queue(move |world: &mut World| {
            let Self {
                chains,
                joints,
                shapes,
            } = self;
            let (mut joints, mut shapes) = (joints.into_iter(), shapes.into_iter());
            let (mut joints_at, mut shapes_at) = (0, 0);
            for Linked {
                joints_end,
                shapes_end,
                solver,
            } in chains
            {
                for (entity, links) in joints.by_ref().take(joints_end - joints_at) {
                    if let Ok(mut entity) = world.get_entity_mut(entity) {
                        entity.insert(links);
                    }
                }
                for (entity, shape) in shapes.by_ref().take(shapes_end - shapes_at) {
                    if let Ok(mut entity) = world.get_entity_mut(entity) {
                        entity.insert(shape);
                    }
                }
                (joints_at, shapes_at) = (joints_end, shapes_end);
                if let Some((chain, solver)) = solver
                    && let Ok(mut chain) = world.get_entity_mut(chain)
                {
                    chain.insert(solver);
                }
            }
        });
    }
}

/// Measures the chain ending at `entity`: finds its joints up the hierarchy (none that
/// another chain or `claimed` has), reads its links and rest directions from the
/// `Transform`s, and links its joints and path to it (in `links`).
pub(in crate::plugin) fn measure_and_link(
    links: &mut Links,
    entity: Entity,
    chain: &IkChain,
    skeleton: &Skeleton,
    claimed: &mut HashSet<Entity>,
) -> Result<IkChainSolver, IkInvalid> {
    let (members, path, taken) = find_joints(entity, chain, skeleton, claimed);
    if let (true, Some((joint, owner))) = (members.is_empty(), taken) {
        return Err(IkInvalid::JointsTaken { joint, owner });
    }
    let (mut solver, rest_rotations) = measure(entity, chain, &members, skeleton)?;
    let joint_links = members
        .iter()
        .zip(&rest_rotations)
        .zip(&solver.rest)
        .enumerate()
        .map(|(index, ((&joint, &rotation), &offset))| {
            let (transform, parent) = skeleton
                .transforms
                .get(joint)
                .map_err(|_| IkInvalid::HierarchyBroken)?;
            let shape = IkShape::of(entity, transform, parent.map(ChildOf::parent), true);
            let rest = IkJointRest {
                rotation,
                index,
                offset,
            };
            Ok((
                joint,
                (IkJointOf(entity), rest, IkJointShown::default(), shape),
            ))
        })
        .collect::<Result<Vec<_>, _>>()?;
    claimed.extend(members.iter().copied());
    links.joints.extend(joint_links);
    for &e in &path {
        if let Ok((transform, parent)) = skeleton.transforms.get(e)
            && !members.contains(&e)
        {
            let joint = skeleton.joints.contains(e);
            let shape = IkShape::of(entity, transform, parent.map(ChildOf::parent), joint);
            links.shapes.push((e, shape));
        }
    }
    links.chains.push(Linked {
        joints_end: links.joints.len(),
        shapes_end: links.shapes.len(),
        solver: None,
    });
    solver.path = path;
    Ok(solver)
}

/// A chain's status once it is measured: a new start, its run count kept.
pub(in crate::plugin) fn measured_status(solver: &IkChainSolver, status: &IkStatus) -> IkStatus {
    IkStatus {
        joints: solver.joints.len() as u32,
        runs: status.runs,
        ..IkStatus::default()
    }
}

/// A chain that cannot be measured: `Invalid`, with the problem (warned about once).
pub(in crate::plugin) fn unmeasurable(entity: Entity, status: &mut IkStatus, cause: IkInvalid) {
    if status.invalid() != Some(cause) {
        warn!("IK chain {entity}: {cause}");
        *status = IkStatus {
            state: IkState::Invalid(cause),
            // A count of the chain's runs, not of this shape's.
            runs: status.runs,
            ..IkStatus::default()
        };
    }
}

/// A joint the walk up from a chain stopped at because another chain has it, and that
/// chain (`None`: claimed by a chain measured in the same pass).
type Taken = (Entity, Option<Entity>);

/// The chain's joints, root first; its path, every entity from the chain's own up to its
/// root joint; and where another chain's joints stopped the walk, if they did.
fn find_joints(
    entity: Entity,
    chain: &IkChain,
    skeleton: &Skeleton,
    claimed: &HashSet<Entity>,
) -> (Vec<Entity>, Vec<Entity>, Option<Taken>) {
    let mut taken = None;
    let mut members = Vec::new();
    let mut path = Vec::new();
    for e in std::iter::once(entity).chain(skeleton.parents.iter_ancestors(entity)) {
        // Another chain's end (a finger chain's walk reaching the arm's hand) is where this
        // chain's frame begins, whichever of the two is measured first.
        if e != entity && skeleton.ends.contains(e) {
            break;
        }
        if let Ok((_, _, _, of)) = skeleton.joints.get(e) {
            let owner = of.map(|of| of.0).filter(|&owner| owner != entity);
            if owner.is_some() || claimed.contains(&e) {
                taken = Some((e, owner));
                break;
            }
            members.push(e);
            if chain
                .max_joints
                .is_some_and(|most| members.len() >= most.get() as usize)
            {
                path.push(e);
                break;
            }
        }
        path.push(e);
    }
    // Above the root joint is the chain's frame, read every tick, not its shape.
    let root_at = members
        .last()
        .and_then(|root| path.iter().position(|e| e == root));
    path.truncate(root_at.map_or(0, |i| i + 1));
    members.reverse();
    (members, path, taken)
}

/// Links, rest directions and limits of the chain ending at `end` with joints `members`
/// (root first), in the frame of the root joint's parent; and each joint's rest rotation,
/// which the joint keeps (the solver does not need it).
fn measure(
    end: Entity,
    chain: &IkChain,
    members: &[Entity],
    skeleton: &Skeleton,
) -> Result<(IkChainSolver, Vec<Quat>), IkInvalid> {
    let Some(&root) = members.first() else {
        return Err(IkInvalid::NoJoints);
    };
    let parent = skeleton.parent(root);
    let points = rest_points(end, chain, members, parent, skeleton)?;
    let joints = measure_joints(members, &points, skeleton)?;
    let base = points[0].as_dvec2();
    let chain_geometry = solver::Chain {
        base: Point::new(base.x, base.y),
        links: joints.links,
    };
    if chain_geometry.reach() <= 0.0 {
        return Err(IkInvalid::ZeroLength);
    }
    let mut angles = joints.angles;
    if chain.settings.constraints {
        chain_geometry.clamp_to_limits(&mut angles);
    }
    let measured = MeasuredChain {
        members,
        parent,
        rest: joints.rest,
        chain: chain_geometry,
        angles,
        speeds: joints.speeds,
    };
    Ok((new_solver(end, chain, measured), joints.rest_rotations))
}

/// Every joint's origin and the end effector, in the frame of the root joint's parent
/// (`parent`), at rest.
fn rest_points(
    end: Entity,
    chain: &IkChain,
    members: &[Entity],
    parent: Option<Entity>,
    skeleton: &Skeleton,
) -> Result<Vec<Vec2>, IkInvalid> {
    let hierarchy = &skeleton.hierarchy;
    let broken = || IkInvalid::HierarchyBroken;
    let mut points = Vec::with_capacity(members.len() + 1);
    for &joint in members {
        let affine = relative_affine(hierarchy, parent, joint, true).ok_or_else(broken)?;
        points.push(Vec3::from(affine.translation).truncate());
    }
    let end_affine = relative_affine(hierarchy, parent, end, true).ok_or_else(broken)?;
    points.push(
        end_affine
            .transform_point3(chain.offset.extend(0.0))
            .truncate(),
    );
    if !chain.offset.is_finite() {
        return Err(IkInvalid::OffsetNotFinite);
    }
    if points.iter().any(|p| !p.is_finite()) {
        return Err(IkInvalid::JointNotFinite);
    }
    Ok(points)
}

/// What a chain's joints give its solver: each link (its length and its limits in the
/// solver's angles), its rest direction (`rest`), its angle and speed limit, and its rest
/// rotation.
struct JointsMeasured {
    links: Vec<solver::Link>,
    rest: Vec<f64>,
    rest_rotations: Vec<Quat>,
    angles: Vec<f64>,
    speeds: Vec<f64>,
}

/// The joints `members` measured between their rest `points` (see [`JointsMeasured`]).
fn measure_joints(
    members: &[Entity],
    points: &[Vec2],
    skeleton: &Skeleton,
) -> Result<JointsMeasured, IkInvalid> {
    let n = members.len();
    let mut out = JointsMeasured {
        links: Vec::with_capacity(n),
        rest: Vec::with_capacity(n),
        rest_rotations: Vec::with_capacity(n),
        angles: Vec::with_capacity(n),
        speeds: Vec::with_capacity(n),
    };
    let mut heading_before = 0.0;
    for (i, &entity) in members.iter().enumerate() {
        let (joint, transform, rest_rot, _) = skeleton
            .joints
            .get(entity)
            .map_err(|_| IkInvalid::HierarchyBroken)?;
        let d = (points[i + 1] - points[i]).as_dvec2();
        let heading = solver::heading(Point::new(d.x, d.y));
        let offset = wrap_angle(heading - heading_before);
        heading_before = heading;
        let limits = joint.limits();
        out.links.push(solver::Link {
            length: d.length(),
            limits: solver::Limits {
                min: offset + limits.min,
                max: offset + limits.max,
            },
        });
        out.angles.push(offset + f64::from(joint.mended_angle()));
        out.speeds.push(joint.speed_limit());
        out.rest.push(offset);
        out.rest_rotations
            .push(rest_rot.map_or(transform.rotation, |r| r.rotation));
    }
    Ok(out)
}

/// A measured chain, as its new solver takes it.
struct MeasuredChain<'a> {
    members: &'a [Entity],
    parent: Option<Entity>,
    rest: Vec<f64>,
    chain: solver::Chain,
    angles: Vec<f64>,
    speeds: Vec<f64>,
}

/// The solver of the chain `end` (its [`IkChain`] `chain`), newly `measured`: due to be read
/// and shown at once, its settings and budget taken.
fn new_solver(end: Entity, chain: &IkChain, measured: MeasuredChain) -> IkChainSolver {
    let MeasuredChain {
        members,
        parent,
        rest,
        chain: chain_geometry,
        angles,
        speeds,
    } = measured;
    IkChainSolver {
        joints: members.to_vec(),
        path: Vec::new(),
        parent,
        rest,
        chain: chain_geometry,
        before: angles.clone(),
        heading: Vec::with_capacity(angles.len()),
        shown: angles.clone(),
        speeds,
        phase: Phase::Stopped,
        due: Due {
            read: true,
            shown: true,
            edited: false,
        },
        watch: Vec::new(),
        below_joints: false,
        read_tick: Tick::default(),
        started_from: None,
        // The chain's read, due at once, takes its weight.
        weight: 1.0,
        goal: solver::Point::ZERO,
        solved: angles,
        run: ChainRun::default(),
        scale: 1.0,
        frame: Affine3A::IDENTITY,
        seen: chain.settings,
        settings: settings::take(end, &chain.settings, &solver::SolverSettings::default()),
        seen_budget: chain.iterations_per_tick,
        budget: settings::take_budget(
            end,
            chain.iterations_per_tick,
            IkChain::DEFAULT_ITERATIONS_PER_TICK,
        ),
        offset_bits: bits(chain.offset),
        max_joints: chain.max_joints,
        bend: solver::Bend::Free,
        goals: Goals::default(),
        aim: None,
        posture: solver::Posture::default(),
        lane: Default::default(),
    }
}
