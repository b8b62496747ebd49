//! Finding and measuring chains: a chain's joints found up the hierarchy and linked to it,
//! its links and rest directions read from the `Transform`s; and every change to that shape
//! (a joint moved along its parent, a joint added or removed, a new parent anywhere from the
//! chain's end to its root joint, a new offset or joint count, the component inserted again
//! or removed) undone by measuring the chain again.

use bevy::ecs::system::SystemParam;
use bevy::math::Affine3A;
use bevy::platform::collections::HashSet;
use bevy::prelude::*;

use super::components::{IkChain, IkJoint, IkJointOf, IkState, IkStatus};
use super::solver::{Hierarchy, IkChainSolver, IkJointRest, IkShape, relative_affine};
use crate::ik::{self, ChainRun, Point, wrap_angle};

/// The hierarchy as measuring sees it.
#[derive(SystemParam)]
pub(super) struct Skeleton<'w, 's> {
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
    hierarchy: Hierarchy<'w, 's>,
}

impl Skeleton<'_, '_> {
    fn parent(&self, entity: Entity) -> Option<Entity> {
        self.parents.get(entity).ok().map(ChildOf::parent)
    }
}

/// Unlinks a chain from its joints and path and drops its solver, so that the next
/// [`measure_chains`] finds and measures it afresh (or, if it is gone, frees its joints).
fn unlink(commands: &mut Commands, chain: Entity, solver: &IkChainSolver) {
    for &entity in &solver.path {
        if let Ok(mut e) = commands.get_entity(entity) {
            e.try_remove::<(IkShape, IkJointOf)>();
        }
    }
    commands.entity(chain).try_remove::<IkChainSolver>();
}

/// An [`IkChain`] inserted (again): measured afresh at the next tick.
pub(super) fn remeasure_on_insert(
    insert: On<Insert, IkChain>,
    mut commands: Commands,
    solvers: Query<&IkChainSolver>,
) {
    if let Ok(solver) = solvers.get(insert.entity) {
        unlink(&mut commands, insert.entity, solver);
    }
}

/// An [`IkChain`] removed (or its entity despawned): its joints are free for another chain.
pub(super) fn unlink_on_remove(
    remove: On<Remove, IkChain>,
    mut commands: Commands,
    solvers: Query<&IkChainSolver>,
) {
    if let Ok(solver) = solvers.get(remove.entity) {
        unlink(&mut commands, remove.entity, solver);
    }
}

/// What tells a chain's shape changed.
#[derive(SystemParam)]
pub(super) struct ShapeChanges<'w, 's> {
    /// Path entities whose `Transform` or parent changed (the display turning a joint is
    /// such a change, told apart by comparing).
    moved: Query<
        'w,
        's,
        (
            &'static IkShape,
            &'static Transform,
            Option<&'static ChildOf>,
            Has<IkJoint>,
        ),
        Or<(Changed<Transform>, Changed<ChildOf>, Added<IkJoint>)>,
    >,
    shapes: Query<'w, 's, &'static IkShape>,
    unparented: RemovedComponents<'w, 's, ChildOf>,
    unjointed: RemovedComponents<'w, 's, IkJoint>,
    new_joints: Query<'w, 's, Entity, (Added<IkJoint>, Without<IkShape>)>,
    edited: Query<'w, 's, (Entity, &'static IkChain, &'static IkChainSolver), Changed<IkChain>>,
    chains: Query<'w, 's, (Entity, &'static IkChain, &'static IkChainSolver)>,
    parents: Query<'w, 's, &'static ChildOf>,
}

/// Finds the chains whose shape changed since the last tick and unlinks them, to be
/// measured again by [`measure_chains`] in the same tick. On a tick when nothing changed
/// this reads only Bevy's change ticks.
pub(super) fn watch_shapes(mut commands: Commands, mut changes: ShapeChanges) {
    let mut reshaped = HashSet::new();
    for (shape, transform, parent, joint) in &changes.moved {
        let parent = parent.map(ChildOf::parent);
        if *shape != IkShape::of(shape.chain, transform, parent, joint) {
            reshaped.insert(shape.chain);
        }
    }
    let ShapeChanges {
        unparented,
        unjointed,
        shapes,
        ..
    } = &mut changes;
    for entity in unparented.read().chain(unjointed.read()) {
        if let Ok(shape) = shapes.get(entity) {
            reshaped.insert(shape.chain);
        }
    }
    for (entity, chain, solver) in &changes.edited {
        if bits(chain.offset) != solver.offset_bits || chain.max_joints != solver.max_joints {
            reshaped.insert(entity);
        }
    }
    // A path entity that becomes a joint is seen above (`Added<IkJoint>`); a new joint
    // above a chain's root is one that chain takes if it may take more.
    let new_joints: HashSet<Entity> = changes.new_joints.iter().collect();
    if !new_joints.is_empty() {
        for (entity, chain, solver) in &changes.chains {
            let room = chain.max_joints == 0 || (solver.joints.len() as u32) < chain.max_joints;
            let mut at = solver.parent;
            while room && let Some(e) = at {
                if new_joints.contains(&e) {
                    reshaped.insert(entity);
                    break;
                }
                at = changes.parents.get(e).ok().map(ChildOf::parent);
            }
        }
    }
    for chain in reshaped {
        if let Ok((_, _, solver)) = changes.chains.get(chain) {
            unlink(&mut commands, chain, solver);
        }
    }
}

/// `v`'s bits, so that a NaN compares equal to itself.
pub(super) fn bits(v: Vec2) -> [u32; 2] {
    v.to_array().map(f32::to_bits)
}

/// Measures each chain that has no solver yet: finds its joints up the hierarchy, links them
/// to it, and reads its links and rest directions from the `Transform`s. The first run
/// starts when [`read_chains`](super::read::read_chains) reads it, later in the tick.
pub(super) fn measure_chains(
    mut commands: Commands,
    mut new: Query<(Entity, &IkChain, &mut IkStatus), Without<IkChainSolver>>,
    skeleton: Skeleton,
) {
    let mut claimed = HashSet::new();
    for (entity, chain, mut status) in &mut new {
        let (members, path) = find_joints(entity, chain, &skeleton, &claimed);
        match measure(entity, chain, &members, &skeleton) {
            Ok((mut solver, rest_rotations)) => {
                claimed.extend(members.iter().copied());
                for (index, (&joint, &rotation)) in members.iter().zip(&rest_rotations).enumerate()
                {
                    commands
                        .entity(joint)
                        .insert((IkJointOf(entity), IkJointRest { rotation, index }));
                }
                for &e in &path {
                    if let Ok((transform, parent)) = skeleton.transforms.get(e) {
                        let joint = skeleton.joints.contains(e);
                        let shape =
                            IkShape::of(entity, transform, parent.map(ChildOf::parent), joint);
                        commands.entity(e).insert(shape);
                    }
                }
                solver.path = path;
                *status = IkStatus {
                    joints: members.len() as u32,
                    runs: status.runs,
                    ..IkStatus::default()
                };
                commands.entity(entity).insert(solver);
            }
            Err(problem) => {
                if status.problem.as_deref() != Some(problem.as_str()) {
                    warn!("IK chain {entity}: {problem}");
                    *status = IkStatus {
                        state: IkState::Invalid,
                        problem: Some(problem),
                        ..IkStatus::default()
                    };
                }
            }
        }
    }
}

/// The chain's joints, root first, and its path: every entity from the chain's own up to
/// its root joint.
fn find_joints(
    entity: Entity,
    chain: &IkChain,
    skeleton: &Skeleton,
    claimed: &HashSet<Entity>,
) -> (Vec<Entity>, Vec<Entity>) {
    let mut members = Vec::new();
    let mut path = Vec::new();
    let mut at = Some(entity);
    while let Some(e) = at {
        if let Ok((_, _, _, of)) = skeleton.joints.get(e) {
            let owned_elsewhere = of.is_some_and(|of| of.0 != entity) || claimed.contains(&e);
            if owned_elsewhere {
                break;
            }
            members.push(e);
            if chain.max_joints > 0 && members.len() >= chain.max_joints as usize {
                path.push(e);
                break;
            }
        }
        path.push(e);
        at = skeleton.parent(e);
    }
    // Above the root joint is the chain's frame, read every tick, not its shape.
    let root_at = members
        .last()
        .and_then(|root| path.iter().position(|e| e == root));
    path.truncate(root_at.map_or(0, |i| i + 1));
    members.reverse();
    (members, path)
}

/// Links, rest directions and limits of the chain ending at `end` with joints `members`
/// (root first), in the frame of the root joint's parent; and each joint's rest rotation,
/// which the joint keeps (the solver does not need it).
fn measure(
    end: Entity,
    chain: &IkChain,
    members: &[Entity],
    skeleton: &Skeleton,
) -> Result<(IkChainSolver, Vec<Quat>), String> {
    let Some(&root) = members.first() else {
        return Err("no IkJoint on this entity or above it: nothing to turn".into());
    };
    let parent = skeleton.parent(root);
    let hierarchy = &skeleton.hierarchy;
    let broken = || "the hierarchy between the chain's joints is broken".to_string();
    // Every joint's origin and the end effector, in the parent's frame, at rest.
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
    if points.iter().any(|p| !p.is_finite()) {
        return Err("a joint's Transform is not finite".into());
    }

    let mut links = Vec::with_capacity(members.len());
    let mut rest = Vec::with_capacity(members.len());
    let mut rest_rotation = Vec::with_capacity(members.len());
    let mut angles = Vec::with_capacity(members.len());
    let mut heading_before = 0.0;
    for (i, &entity) in members.iter().enumerate() {
        let (joint, transform, rest_rot, _) = skeleton.joints.get(entity).map_err(|_| broken())?;
        let d = (points[i + 1] - points[i]).as_dvec2();
        let heading = ik::heading(Point::new(d.x, d.y));
        let offset = wrap_angle(heading - heading_before);
        heading_before = heading;
        let limits = joint.limits();
        links.push(ik::Link {
            length: d.length(),
            limits: ik::Limits {
                min: offset + limits.min,
                max: offset + limits.max,
            },
        });
        let angle = if joint.angle.is_finite() {
            f64::from(joint.angle)
        } else {
            0.0
        };
        angles.push(offset + angle);
        rest.push(offset);
        rest_rotation.push(rest_rot.map_or(transform.rotation, |r| r.rotation));
    }
    let base = points[0].as_dvec2();
    let chain_geometry = ik::Chain {
        base: Point::new(base.x, base.y),
        links,
    };
    if chain_geometry.reach() <= 0.0 {
        return Err("every link has length 0: the end effector sits on the root joint".into());
    }
    if chain.settings.constraints {
        chain_geometry.clamp_to_limits(&mut angles);
    }
    let solver = IkChainSolver {
        joints: members.to_vec(),
        path: Vec::new(),
        parent,
        rest,
        chain: chain_geometry,
        previous: angles.clone(),
        angles,
        run: ChainRun::default(),
        scale: 1.0,
        frame: Affine3A::IDENTITY,
        edited: false,
        ended: false,
        running: false,
        seen: chain.settings,
        offset_bits: bits(chain.offset),
        max_joints: chain.max_joints,
    };
    Ok((solver, rest_rotation))
}
