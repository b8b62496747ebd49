//! Which chains belong to which body, and a body measured from the hierarchy: its joints in
//! an order that does not depend on the order entities were spawned in, their rest frames,
//! and each chain's goal.

use bevy::ecs::system::SystemParam;
use bevy::math::Affine3A;
use bevy::prelude::*;

use super::{IkBody, IkBodyRest, IkBodySolver, IkChainOf, IkPriority, IkSlider};
use crate::plugin::components::{IkChain, IkInvalid, IkJoint, IkTarget, mended_limits};
use crate::plugin::goals::{IkAim, IkBend, IkSoftReach, IkWeight};
use crate::plugin::state::{IkChainShown, IkChainSolver, IkJointRest, unlink_path, walk_up};
use crate::solver::{self, BodyGoal, BodyJoint, GoalTarget, JointKind, Point};

/// Set when a body, a chain or a parent was added or removed: which chains belong to which
/// body is looked at again.
#[derive(Resource, Debug)]
pub(in crate::plugin) struct IkBodyNews(bool);

impl Default for IkBodyNews {
    fn default() -> Self {
        Self(true)
    }
}

/// Notes news for [`assign_chains`].
pub(super) fn note<E: EntityEvent, C: Component>(_: On<E, C>, mut news: ResMut<IkBodyNews>) {
    news.0 = true;
}

/// A body removed (or despawned): its joints given back their rest rotation and translation,
/// so that a chain that takes them next starts from their rest.
pub(super) fn give_back(
    event: On<Remove, IkBody>,
    solvers: Query<&IkBodySolver>,
    mut joints: Query<(&IkBodyRest, &mut Transform)>,
    mut commands: Commands,
) {
    let Ok(solver) = solvers.get(event.event_target()) else {
        return;
    };
    for &joint in solver.joints() {
        if let Ok((rest, mut transform)) = joints.get_mut(joint) {
            transform.rotation = rest.rotation;
            transform.translation = rest.translation;
            commands.entity(joint).try_remove::<IkBodyRest>();
        }
    }
    commands
        .entity(event.event_target())
        .try_remove::<IkBodySolver>();
}

/// A chain's body, and its own solver when it had one.
type Membership = (
    Entity,
    Option<&'static IkChainOf>,
    Option<&'static IkChainSolver>,
);

/// A joint or slider as a body reads it.
type JointItem = (
    Option<&'static IkJoint>,
    Option<&'static IkSlider>,
    Option<&'static IkBodyRest>,
    Option<&'static IkJointRest>,
);

/// A body's joint: one that turns or one that slides.
type AnyJoint = Or<(With<IkJoint>, With<IkSlider>)>;

/// A chain's goals as a body reads them.
type ChainItem = (
    &'static IkChain,
    Option<&'static IkPriority>,
    Option<&'static IkAim>,
    Option<&'static crate::plugin::goals::IkSpeedLimit>,
    Option<&'static IkBend>,
    Option<&'static IkSoftReach>,
    Option<Ref<'static, IkWeight>>,
);

/// Each chain linked to the nearest [`IkBody`] above it ([`IkChainOf`]), or unlinked when
/// it has none; a chain that joins a body leaves its own solver. Only after news.
pub(in crate::plugin) fn assign_chains(
    mut news: ResMut<IkBodyNews>,
    mut commands: Commands,
    chains: Query<Membership, With<IkChain>>,
    bodies: Query<(), With<IkBody>>,
    parents: Query<&ChildOf>,
) {
    if !std::mem::take(&mut news.0) {
        return;
    }
    for (entity, member, solver) in &chains {
        let body = parents.iter_ancestors(entity).find(|&e| bodies.contains(e));
        match (body, member) {
            (Some(b), Some(m)) if m.0 == b => {}
            (Some(b), _) => {
                if let Some(solver) = solver {
                    unlink_path(&mut commands, &solver.path);
                }
                commands
                    .entity(entity)
                    .remove::<(IkChainSolver, IkChainShown)>()
                    .insert(IkChainOf(b));
            }
            (None, Some(_)) => {
                commands.entity(entity).remove::<IkChainOf>();
            }
            (None, None) => {}
        }
    }
}

/// The hierarchy as a body's measure reads it.
#[derive(SystemParam)]
pub(super) struct BodyReader<'w, 's> {
    transforms: Query<'w, 's, (&'static Transform, Option<&'static ChildOf>)>,
    parents: Query<'w, 's, &'static ChildOf>,
    joints: Query<'w, 's, JointItem, AnyJoint>,
    pub(super) chains: Query<'w, 's, ChainItem>,
}

/// One joint's rest, as the body takes it: the stored rest, or the `Transform` now less the
/// value its component says (a joint a chain had: that chain's rest rotation).
///
/// Once stored, a turning joint's rest rotation stays: a rotation someone else sets (an
/// `AnimationPlayer`, game code) is the pose the IK is blended over by weight, as for a lone
/// chain. A new translation (a slider's: a new rotation too) is a new rest.
pub(super) fn rest_of(
    transform: &Transform,
    joint: Option<&IkJoint>,
    slider: Option<&IkSlider>,
    body_rest: Option<&IkBodyRest>,
    chain_rest: Option<&IkJointRest>,
) -> (Quat, Vec3) {
    if let Some(rest) = body_rest {
        let Some((rotation, translation)) = rest.written else {
            return (rest.rotation, rest.translation);
        };
        let moved = translation != transform.translation;
        let turned = slider.is_some() && rotation != transform.rotation;
        if !moved && !turned {
            return (rest.rotation, rest.translation);
        }
        return match slider {
            Some(slider) => (
                transform.rotation,
                transform.translation - (slider.axis * slider.mended_position()).extend(0.0),
            ),
            None => (rest.rotation, transform.translation),
        };
    }
    let mut rotation = chain_rest.map_or(transform.rotation, |r| r.rotation);
    let mut translation = transform.translation;
    if let Some(slider) = slider {
        translation -= (slider.axis * slider.mended_position()).extend(0.0);
    } else if let Some(joint) = joint
        && chain_rest.is_none()
    {
        rotation *= Quat::from_rotation_z(-joint.mended_angle());
    }
    (rotation, translation)
}

impl BodyReader<'_, '_> {
    /// The local affine of `e` at rest (a joint) or as it stands, and its parent.
    fn local(&self, e: Entity) -> Option<(Affine3A, Option<Entity>)> {
        let (transform, parent) = self.transforms.get(e).ok()?;
        let mut local = *transform;
        if let Ok((joint, slider, body_rest, chain_rest)) = self.joints.get(e) {
            let (rotation, translation) = rest_of(transform, joint, slider, body_rest, chain_rest);
            local.rotation = rotation;
            local.translation = translation;
        }
        Some((local.compute_affine(), parent.map(ChildOf::parent)))
    }

    /// The affine of `e` relative to `above` (which must be above it), joints at rest.
    pub(super) fn relative(&self, above: Entity, e: Entity) -> Option<Affine3A> {
        walk_up(e, Some(above), |at| self.local(at))
    }

    /// The world affine of `e` as the `Transform`s stand.
    pub(super) fn world(&self, e: Entity) -> Option<Affine3A> {
        walk_up(e, None, |at| {
            let (transform, parent) = self.transforms.get(at).ok()?;
            Some((transform.compute_affine(), parent.map(ChildOf::parent)))
        })
    }

    /// `e` and every entity above it, nearest first.
    fn up_from(&self, e: Entity) -> impl Iterator<Item = Entity> + '_ {
        std::iter::once(e).chain(self.parents.iter_ancestors(e))
    }

    /// Where a chain's target stands in the world, if it has one that can be read.
    fn target(&self, ik: &IkChain) -> Option<Vec3> {
        match ik.target {
            IkTarget::Point(p) => Some(p.extend(0.0)),
            IkTarget::Entity(e) => self.world(e).map(|w| Vec3::from(w.translation)),
            IkTarget::None => None,
        }
    }

    fn is_joint(&self, e: Entity) -> bool {
        self.joints.contains(e)
    }
}

/// The heading of an affine's y axis in its parent's frame (radians from +y,
/// counter-clockwise), and its origin.
fn pose(affine: &Affine3A) -> (Point, f64) {
    let y = affine.matrix3.y_axis;
    let origin = affine.translation;
    (
        Point::new(f64::from(origin.x), f64::from(origin.y)),
        solver::heading(Point::new(f64::from(y.x), f64::from(y.y))),
    )
}

/// A body as measured: what [`IkBodySolver`] keeps of its structure.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct BodyShape {
    pub(super) joints: Vec<Entity>,
    pub(super) chains: Vec<Entity>,
    pub(super) body: solver::Body,
    /// Each chain's goal less its target (the target is read each tick), or why it has none.
    pub(super) goals: Vec<Result<BodyGoal, IkInvalid>>,
    /// Each joint's value as its component says, and its rest.
    pub(super) values: Vec<f64>,
    pub(super) rests: Vec<(Quat, Vec3)>,
    /// Each joint's frame at rest in the body's frame: origin and heading.
    pub(super) frames: Vec<(Point, f64)>,
    /// Each chain's soft reach, when it has one: its root joint, its straight reach (body
    /// units) and the softness (world units, taken with the frame's scale).
    pub(super) soft: Vec<Option<(usize, f64, f64)>>,
    pub(super) speeds: Vec<f64>,
    pub(super) constraints: bool,
    /// Each joint's share of the IK over the animated pose: the largest [`IkWeight`] of the
    /// chains that have it (1 without one). Not part of the shape: a new weight keeps the run.
    pub(super) weights: Vec<f32>,
    /// The side each chain's pole chose (+1, −1; 0 for none), which it keeps while the pole
    /// is near the line from the limb's root to its target.
    pub(super) bend_signs: Vec<f64>,
    /// What the measure read, to tell whether it could read otherwise now
    /// ([`watch`](super::watch)).
    pub(super) read: super::watch::Read,
}

/// Measures the body at `root` with the chains `members`; `previous` is the body as measured
/// last (the sides its poles chose).
pub(super) fn measure(
    root: Entity,
    members: &[Entity],
    (reader, watch): (&BodyReader, &super::watch::Watch),
    previous: &BodyShape,
) -> BodyShape {
    // The body's frame, from the world: where twins' targets and poles are compared.
    let inverse = reader
        .world(root)
        .filter(|f| f.is_finite() && f.matrix3.determinant() != 0.0)
        .map_or(Affine3A::IDENTITY, |f| f.inverse());
    let mut paths = chain_paths(root, members, reader);
    let undecided = order_chains(&mut paths, reader, &inverse);
    let joints = joints_of(&paths);
    let mut tree = measure_joints(root, &joints, reader);
    let bend_signs = bend_sides(&paths, &joints, &mut tree, reader, &inverse, previous);
    let weights = joint_weights(&paths, &joints, reader);
    let body = solver::Body {
        joints: tree.body_joints,
    };
    let mut constraints = true;
    let mut chains = Vec::with_capacity(paths.len());
    let mut goals = Vec::with_capacity(paths.len());
    let mut soft = Vec::with_capacity(paths.len());
    for path in &paths {
        chains.push(path.chain);
        let Ok((ik, priority, aim, speed, _, soft_reach, _)) = reader.chains.get(path.chain) else {
            goals.push(Err(IkInvalid::HierarchyBroken));
            soft.push(None);
            continue;
        };
        constraints &= ik.settings.constraints;
        let goal = chain_goal(
            root,
            path,
            &joints,
            &tree.frames,
            reader,
            (ik, priority, aim),
        );
        // A chain's own speed limit (radians a second) holds its turning joints too.
        if let Some(speed) = speed
            && speed.0 >= 0.0
        {
            for i in path.joints.iter().filter_map(|&j| index(&joints, j)) {
                if body.joints[i].kind == JointKind::Turn {
                    tree.speeds[i] = tree.speeds[i].min(f64::from(speed.0));
                }
            }
        }
        soft.push(soft_reach.and_then(|s| {
            let goal = goal.as_ref().ok()?;
            soft_reach_of(path, &joints, &body, goal, s.0)
        }));
        goals.push(goal);
    }
    BodyShape {
        joints,
        chains,
        body,
        goals,
        values: tree.values,
        rests: tree.rests,
        frames: tree.frames,
        soft,
        speeds: tree.speeds,
        constraints,
        weights,
        bend_signs,
        read: super::watch::Read::of(
            members,
            paths.iter().flat_map(|p| p.walked.iter().copied()),
            watch,
            undecided,
        ),
    }
}

/// A chain of a body and its path of joints, end first, up to the body (or its
/// `max_joints`); `reached` is whether the walk got to the body's root.
struct ChainPath {
    chain: Entity,
    joints: Vec<Entity>,
    reached: bool,
    /// Every entity of the walk, the chain's own first, joints or not.
    walked: Vec<Entity>,
}

/// Where `e` is among `joints`.
fn index(joints: &[Entity], e: Entity) -> Option<usize> {
    joints.iter().position(|&j| j == e)
}

/// Each chain's path of joints, end first, up to the body (or its `max_joints`).
fn chain_paths(root: Entity, members: &[Entity], reader: &BodyReader) -> Vec<ChainPath> {
    let mut paths = Vec::with_capacity(members.len());
    for &chain in members {
        let Ok((ik, ..)) = reader.chains.get(chain) else {
            continue;
        };
        let most = ik.max_joints.map_or(usize::MAX, |m| m.get() as usize);
        let mut joints = Vec::new();
        let mut walked = Vec::new();
        let mut broken = true;
        for e in reader.up_from(chain) {
            if e == root {
                broken = false;
                break;
            }
            walked.push(e);
            if reader.is_joint(e) && joints.len() < most {
                joints.push(e);
            }
        }
        paths.push(ChainPath {
            chain,
            joints,
            reached: !broken,
            walked,
        });
    }
    paths
}

/// Chains in an order of what they are, not of when they were spawned: their level, offset
/// and rest geometry; between twins (two arms alike), their targets in the body's frame
/// (`inverse` takes the world into it), so that a mirrored body orders its chains as the
/// plain one does.
///
/// Returns whether twins stand in the order their spawning gave, undecided, because one of
/// them has no target yet: the body is then measured again each time, so that their order
/// is decided when their targets come, whatever order they were spawned in.
fn order_chains(paths: &mut Vec<ChainPath>, reader: &BodyReader, inverse: &Affine3A) -> bool {
    // Each chain's key, and whether it has a target.
    let key = |path: &ChainPath| {
        let mut k: Vec<u64> = Vec::new();
        let mut tie = None;
        if let Ok((ik, priority, ..)) = reader.chains.get(path.chain) {
            k.push(u64::from(priority.map_or(0, |p| p.level)));
            k.extend([
                u64::from(ik.offset.x.to_bits()),
                u64::from(ik.offset.y.to_bits()),
            ]);
            k.push(ik.max_joints.map_or(0, |m| u64::from(m.get())));
            tie = reader.target(ik).map(|t| inverse.transform_point3(t));
        }
        for &j in path.joints.iter().rev() {
            if let Some((a, _)) = reader.local(j) {
                for v in a
                    .translation
                    .to_array()
                    .into_iter()
                    .chain(a.matrix3.x_axis.to_array())
                {
                    k.push(u64::from(v.to_bits()));
                }
            }
        }
        let t = tie.unwrap_or(Vec3::ZERO);
        k.extend([u64::from(t.x.to_bits()), u64::from(t.y.to_bits())]);
        (k, tie.is_some())
    };
    let mut keyed: Vec<_> = paths.drain(..).map(|path| (key(&path), path)).collect();
    // Stable: chains alike in every key keep the members' order.
    keyed.sort_by(|a, b| a.0.0.cmp(&b.0.0));
    // Twins: the same key but for the target's two entries.
    let undecided = keyed.windows(2).any(|w| {
        let ((k0, t0), (k1, t1)) = (&w[0].0, &w[1].0);
        let n = k0.len().min(k1.len()).saturating_sub(2);
        k0[..n] == k1[..n] && !(*t0 && *t1)
    });
    paths.extend(keyed.into_iter().map(|(_, path)| path));
    undecided
}

/// The body's joints, each once, root first along each chain in the chains' order.
fn joints_of(paths: &[ChainPath]) -> Vec<Entity> {
    let mut joints: Vec<Entity> = Vec::new();
    for path in paths {
        for &j in path.joints.iter().rev() {
            if !joints.contains(&j) {
                joints.push(j);
            }
        }
    }
    joints
}

/// The body's joints as measured, one entry each, in the order of `joints`.
struct JointTree {
    body_joints: Vec<BodyJoint>,
    /// Each joint's frame at rest in the body's frame: origin and heading.
    frames: Vec<(Point, f64)>,
    values: Vec<f64>,
    rests: Vec<(Quat, Vec3)>,
    speeds: Vec<f64>,
}

/// Each joint's place in the tree (its parent joint, offset and rest direction), how it
/// moves (a turn, or a slide along its axis), its limits, stiffness, value and speed.
fn measure_joints(root: Entity, joints: &[Entity], reader: &BodyReader) -> JointTree {
    let mut tree = JointTree {
        body_joints: Vec::with_capacity(joints.len()),
        frames: Vec::with_capacity(joints.len()),
        values: Vec::with_capacity(joints.len()),
        rests: Vec::with_capacity(joints.len()),
        speeds: Vec::with_capacity(joints.len()),
    };
    for &j in joints {
        let parent_joint = reader
            .up_from(j)
            .skip(1)
            .take_while(|&e| e != root)
            .find_map(|e| index(joints, e));
        let affine = reader.relative(root, j).unwrap_or(Affine3A::IDENTITY);
        let (origin, heading) = pose(&affine);
        let (p_origin, p_heading) = parent_joint.map_or((Point::ZERO, 0.0), |p| tree.frames[p]);
        tree.frames.push((origin, heading));
        let offset = solver::turned(origin - p_origin, -p_heading);
        let (joint, slider, body_rest, chain_rest) = reader.joints.get(j).unwrap_or_default();
        let transform = reader
            .transforms
            .get(j)
            .map(|(t, _)| *t)
            .unwrap_or_default();
        tree.rests
            .push(rest_of(&transform, joint, slider, body_rest, chain_rest));
        let mut body_joint = BodyJoint::turn(parent_joint, offset);
        body_joint.rest = solver::wrap_angle(heading - p_heading);
        if let Some(slider) = slider {
            // The axis from the slider's parent's space into the parent joint's frame.
            let parent_affine = reader
                .parents
                .get(j)
                .ok()
                .map(ChildOf::parent)
                .and_then(|p| {
                    if p == root {
                        Some(Affine3A::IDENTITY)
                    } else {
                        reader.relative(root, p)
                    }
                })
                .unwrap_or(Affine3A::IDENTITY);
            let axis = parent_affine.transform_vector3(slider.axis.extend(0.0));
            let axis = solver::turned(Point::new(f64::from(axis.x), f64::from(axis.y)), -p_heading);
            body_joint.kind = JointKind::Slide { axis };
            body_joint.limits = mended_limits(slider.min, slider.max);
            body_joint.stiffness = f64::from(slider.stiffness.max(0.0));
            tree.values.push(f64::from(slider.mended_position()));
            tree.speeds.push(f64::INFINITY);
        } else if let Some(joint) = joint {
            body_joint.limits = joint.limits();
            body_joint.stiffness = joint.mended_stiffness();
            body_joint.preferred = joint.mended_preferred();
            tree.values.push(f64::from(joint.mended_angle()));
            tree.speeds.push(joint.speed_limit());
        } else {
            tree.values.push(0.0);
            tree.speeds.push(f64::INFINITY);
        }
        tree.body_joints.push(body_joint);
    }
    tree
}

/// A limb's bend side holds the middle one of the joints its chain has alone (the elbow of
/// shoulder, elbow, wrist; the knee of hip, knee) to that sign, in the body's frame; a pole
/// gives the side of the line from the first of those joints to the target it lies on, as
/// it stands now, keeping the last side while it is near that line. Returns each chain's
/// side (+1, −1; 0 for none).
fn bend_sides(
    paths: &[ChainPath],
    joints: &[Entity],
    tree: &mut JointTree,
    reader: &BodyReader,
    inverse: &Affine3A,
    previous: &BodyShape,
) -> Vec<f64> {
    let mut bend_signs = Vec::with_capacity(paths.len());
    for path in paths {
        let Ok((ik, _, _, _, Some(bend), ..)) = reader.chains.get(path.chain) else {
            bend_signs.push(0.0);
            continue;
        };
        let own: Vec<usize> = path
            .joints
            .iter()
            .rev()
            .filter_map(|&j| index(joints, j))
            .filter(|&i| {
                paths
                    .iter()
                    .filter(|p| p.joints.iter().any(|&e| index(joints, e) == Some(i)))
                    .count()
                    == 1
            })
            .collect();
        if own.len() < 2 {
            bend_signs.push(0.0);
            continue;
        }
        let in_body = |p: Vec3| {
            let p = inverse.transform_point3(p);
            Point::new(f64::from(p.x), f64::from(p.y))
        };
        let was = previous
            .chains
            .iter()
            .position(|&c| c == path.chain)
            .and_then(|c| previous.bend_signs.get(c).copied())
            .unwrap_or(0.0);
        let pole = match *bend {
            IkBend::CounterClockwise | IkBend::Clockwise => None,
            IkBend::TowardPoint(p) => Some(p.extend(0.0)),
            IkBend::TowardEntity(e) => reader.world(e).map(|w| Vec3::from(w.translation)),
        };
        let sign = match (*bend, pole) {
            (IkBend::CounterClockwise, _) => 1.0,
            (IkBend::Clockwise, _) => -1.0,
            (_, Some(pole)) => {
                let base = reader
                    .world(joints[own[0]])
                    .map(|w| in_body(w.translation.into()));
                match (base, reader.target(ik)) {
                    (Some(base), Some(target)) => {
                        solver::Bend::Toward(in_body(pole)).sign(base, in_body(target), was)
                    }
                    _ => was,
                }
            }
            // A pole entity that is gone leaves the limb free.
            (_, None) => 0.0,
        };
        bend_signs.push(sign);
        let limits = &mut tree.body_joints[own[own.len() / 2]].limits;
        if sign > 0.0 {
            limits.min = limits.min.max(0.0).min(limits.max);
        } else if sign < 0.0 {
            limits.max = limits.max.min(0.0).max(limits.min);
        }
    }
    bend_signs
}

/// Each joint's weight: the largest of the chains' that have it (1 without one).
fn joint_weights(paths: &[ChainPath], joints: &[Entity], reader: &BodyReader) -> Vec<f32> {
    let mut weights = vec![1.0f32; joints.len()];
    let mut weighed = vec![false; joints.len()];
    for path in paths {
        let Ok((.., Some(weight))) = reader.chains.get(path.chain) else {
            continue;
        };
        let w = weight.0;
        let w = if (0.0..=1.0).contains(&w) {
            w
        } else {
            if weight.is_changed() {
                warn!(
                    "IK chain {} of a body: IkWeight = {w} is out of range 0 to 1; taking {}",
                    path.chain,
                    if w.is_nan() { 1.0 } else { w.clamp(0.0, 1.0) }
                );
            }
            if w.is_nan() { 1.0 } else { w.clamp(0.0, 1.0) }
        };
        for i in path.joints.iter().filter_map(|&j| index(joints, j)) {
            weights[i] = if weighed[i] { weights[i].max(w) } else { w };
            weighed[i] = true;
        }
    }
    weights
}

/// A chain's goal less its target (read each tick): its effector in its end joint's frame,
/// its level and weight, threshold and aim; or why it has none.
fn chain_goal(
    root: Entity,
    path: &ChainPath,
    joints: &[Entity],
    frames: &[(Point, f64)],
    reader: &BodyReader,
    (ik, priority, aim): (&IkChain, Option<&IkPriority>, Option<&IkAim>),
) -> Result<BodyGoal, IkInvalid> {
    if !path.reached {
        return Err(IkInvalid::HierarchyBroken);
    }
    let &end = path.joints.first().ok_or(IkInvalid::NoJoints)?;
    if !ik.offset.is_finite() {
        return Err(IkInvalid::OffsetNotFinite);
    }
    let k = index(joints, end).ok_or(IkInvalid::HierarchyBroken)?;
    let affine = reader
        .relative(root, path.chain)
        .ok_or(IkInvalid::HierarchyBroken)?;
    let tip = affine.transform_point3(ik.offset.extend(0.0));
    let (origin, heading) = frames[k];
    let point = solver::turned(
        Point::new(f64::from(tip.x), f64::from(tip.y)) - origin,
        -heading,
    );
    if !point.is_finite() {
        return Err(IkInvalid::JointNotFinite);
    }
    let priority = priority.copied().unwrap_or_default();
    let weight = if priority.weight.is_finite() && priority.weight > 0.0 {
        f64::from(priority.weight)
    } else {
        1.0
    };
    let mut goal = BodyGoal::new(
        k,
        point,
        GoalTarget::Fixed(Point::ZERO),
        f64::from(ik.settings.threshold).max(1e-9),
    );
    goal.level = priority.level;
    goal.weight = weight;
    goal.joints = path.joints.len() as u32;
    if let Some(aim) = aim {
        goal.aim_threshold = f64::from(aim.threshold).max(1e-6);
        // The aim's heading is read with the target; the last link's heading in its joint's
        // frame is the point's.
        goal.aim = Some(solver::heading(point));
    }
    Ok(goal)
}

/// The soft reach eases the end in by the chain's own straight length: its links from its
/// root joint to its end, and the effector's arm. Its root joint, that length and the
/// softness (world units).
fn soft_reach_of(
    path: &ChainPath,
    joints: &[Entity],
    body: &solver::Body,
    goal: &BodyGoal,
    softness: f32,
) -> Option<(usize, f64, f64)> {
    let root = path.joints.last().and_then(|&r| index(joints, r))?;
    // Off at 0, and at NaN.
    if softness.is_nan() || softness <= 0.0 {
        return None;
    }
    let links: f64 = path.joints[..path.joints.len() - 1]
        .iter()
        .filter_map(|&j| index(joints, j))
        .map(|i| body.joints[i].offset.length())
        .sum();
    Some((root, links + goal.point.length(), f64::from(softness)))
}

/// The nearest of `joints` at or above `e`, below `root`: the body joint that carries `e`
/// (`None` when `e` is not in the body).
pub(super) fn holder(
    reader: &BodyReader,
    root: Entity,
    joints: &[Entity],
    e: Entity,
) -> Option<usize> {
    reader
        .up_from(e)
        .take_while(|&at| at != root)
        .find_map(|at| joints.iter().position(|&j| j == at))
}

/// The z rotation of `joint` at rest times `value` (a turn), or its translation moved along
/// the slide: the `Transform` the body writes.
pub(super) fn written(rest: (Quat, Vec3), slider: Option<&IkSlider>, value: f64) -> (Quat, Vec3) {
    match slider {
        Some(s) => (rest.0, rest.1 + (s.axis * value as f32).extend(0.0)),
        None => (rest.0 * Quat::from_rotation_z(value as f32), rest.1),
    }
}

/// A body joint's rest, to store on it, with what the body wrote last and the animated
/// angle it blended over.
pub(super) fn rest_component(
    rest: (Quat, Vec3),
    written: Option<(Quat, Vec3)>,
    base: f32,
) -> IkBodyRest {
    IkBodyRest {
        rotation: rest.0,
        translation: rest.1,
        written,
        base,
    }
}
