//! The plugin's systems: chains found and measured from the hierarchy, targets and edits
//! read, iterations run (chains in parallel), angles written to the joints, and the joints'
//! `Transform`s turned for display.

use bevy::ecs::batching::BatchingStrategy;
use bevy::ecs::change_detection::Tick;
use bevy::ecs::system::{ParallelCommands, SystemChangeTick};
use bevy::math::Affine3A;
use bevy::platform::collections::HashSet;
use bevy::prelude::*;

use super::animated::ChainRun;
use super::components::{
    IkChain, IkEndReason, IkJoint, IkJointOf, IkRunEnded, IkState, IkStatus, IkTarget,
};
use crate::ik::{self, Point, RunStatus};

/// The solver's state for one chain, on the chain's entity (inserted by the plugin).
///
/// The chain is solved in the frame of its root joint's parent (the world if the root joint
/// has none), so that a moving body carries its chains with it: targets are taken into that
/// frame each tick. Angles here are the solver's: the rest offset of each joint (its
/// direction at rest relative to its parent link) plus the [`IkJoint::angle`].
///
/// Reflected as an opaque value: the world inspector shows it, nothing edits it.
#[derive(Component, Debug, Clone, Reflect)]
#[reflect(Component, Debug, Clone, opaque)]
pub struct IkChainSolver {
    joints: Vec<Entity>,
    parent: Option<Entity>,
    rest: Vec<f64>,
    chain: ik::Chain,
    angles: Vec<f64>,
    previous: Vec<f64>,
    run: ChainRun,
    /// World units per unit of the parent's frame.
    scale: f64,
    /// The world affine of the parent's frame at the last tick.
    frame: Affine3A,
    /// A joint was edited since the last tick (set by `take_joint_edits`).
    edited: bool,
    ended: bool,
    running: bool,
    /// The chain's settings, offset and joint count when last read, to tell an edit from a
    /// write of the same values.
    seen: (ik::SolverSettings, Vec2, u32),
}

impl IkChainSolver {
    /// The chain's joint entities, root first.
    pub fn joints(&self) -> &[Entity] {
        &self.joints
    }

    /// The chain as the solver sees it, in the frame of the root joint's parent.
    pub fn chain(&self) -> &ik::Chain {
        &self.chain
    }

    /// The solver's joint angles at the last tick, radians (rest offsets included).
    pub fn angles(&self) -> &[f64] {
        &self.angles
    }

    /// The current run.
    pub fn run(&self) -> &ChainRun {
        &self.run
    }

    /// A point of the chain's frame in world coordinates.
    pub fn to_world(&self, p: Point) -> Vec2 {
        self.frame
            .transform_point3(Vec3::new(p.x as f32, p.y as f32, 0.0))
            .truncate()
    }

    /// The end effector in world coordinates.
    pub fn tip_world(&self) -> Vec2 {
        self.to_world(self.chain.tip(&self.angles))
    }
}

/// The rotation a joint had at rest, kept on the joint so that the chain can be measured
/// again (re-inserting its [`IkChain`]) after the solver has turned it.
#[derive(Component, Debug, Clone, Copy, Reflect)]
#[reflect(Component, Debug, Clone)]
pub(super) struct IkJointRest {
    rotation: Quat,
    /// The joint's place in its chain, 0 at the root.
    index: usize,
}

/// Local transforms and parents, for walking the hierarchy.
type Hierarchy<'w, 's> = Query<
    'w,
    's,
    (
        &'static Transform,
        Option<&'static ChildOf>,
        Option<&'static IkJointRest>,
    ),
>;

/// The affine of `entity` relative to `ancestor` (the world when `None`), composed from the
/// local transforms in between, with joints at their rest rotation when `at_rest`. `None`
/// when `ancestor` is not above `entity`.
fn relative_affine(
    hierarchy: &Hierarchy,
    ancestor: Option<Entity>,
    entity: Entity,
    at_rest: bool,
) -> Option<Affine3A> {
    let mut affine = Affine3A::IDENTITY;
    let mut at = entity;
    loop {
        if Some(at) == ancestor {
            return Some(affine);
        }
        let Ok((transform, parent, rest)) = hierarchy.get(at) else {
            // A broken link: `at` is not a transform entity.
            return None;
        };
        let mut local = *transform;
        if at_rest && let Some(rest) = rest {
            local.rotation = rest.rotation;
        }
        affine = local.compute_affine() * affine;
        match parent {
            Some(p) => at = p.parent(),
            None => return ancestor.is_none().then_some(affine),
        }
    }
}

/// The joints as measuring and reading a chain see them.
type Joints<'w, 's> = Query<
    'w,
    's,
    (
        Ref<'static, IkJoint>,
        &'static Transform,
        Option<&'static IkJointRest>,
        Option<&'static IkJointOf>,
    ),
>;

/// Called when an [`IkChain`] is inserted (again): the chain is measured afresh next tick.
pub(super) fn remeasure_on_insert(insert: On<Insert, IkChain>, mut commands: Commands) {
    commands.entity(insert.entity).remove::<IkChainSolver>();
}

/// Reads each chain's frame, target and edited joints, starting a new run when the target
/// moved, a joint or the chain's settings were edited, or none has run yet; and measures
/// each new chain (finding its joints up the hierarchy, linking them to it, and reading
/// its links and rest directions from the `Transform`s), which is then read the same way.
/// When the plugin last wrote the joints: an [`IkJoint`] changed after that was edited by
/// someone else.
#[derive(Resource, Debug, Default, Clone, Copy)]
pub(super) struct IkWritten(Tick);

#[allow(clippy::too_many_arguments)]
pub(super) fn prepare_chains(
    par_commands: ParallelCommands,
    ticks: SystemChangeTick,
    written: Res<IkWritten>,
    edits: Query<(Entity, &IkJointOf, &IkJointRest, Ref<IkJoint>)>,
    mut chains: Query<(Entity, &IkChain, &mut IkChainSolver, &mut IkStatus)>,
    mut new: Query<(Entity, &IkChain, &mut IkStatus), Without<IkChainSolver>>,
    joints: Joints,
    parents: Query<&ChildOf>,
    hierarchy: Hierarchy,
) {
    let this_run = ticks.this_run();
    take_joint_edits(this_run, written.0, &edits, &mut chains);
    let read = |(entity, chain, mut solver, mut status): (
        Entity,
        &IkChain,
        Mut<IkChainSolver>,
        Mut<IkStatus>,
    )| {
        let reshaped = read_chain(chain, &mut solver, &mut status, &joints, &hierarchy);
        if reshaped {
            // The chain's shape changed: measure it again next tick.
            par_commands.command_scope(|mut commands| {
                commands.entity(entity).remove::<IkChainSolver>();
            });
        }
    };
    if chains.iter().len() <= MIN_BATCH {
        chains.iter_mut().for_each(read);
    } else {
        chains
            .par_iter_mut()
            .batching_strategy(batches())
            .for_each(read);
    }
    if new.is_empty() {
        return;
    }
    par_commands.command_scope(|mut commands| {
        let mut claimed = HashSet::new();
        for (entity, chain, mut status) in &mut new {
            let mut members = Vec::new();
            let mut at = Some(entity);
            while let Some(e) = at {
                if let Ok((_, _, _, of)) = joints.get(e) {
                    let owned_elsewhere =
                        of.is_some_and(|of| of.0 != entity) || claimed.contains(&e);
                    if owned_elsewhere {
                        break;
                    }
                    members.push(e);
                    if chain.max_joints > 0 && members.len() >= chain.max_joints as usize {
                        break;
                    }
                }
                at = parents.get(e).ok().map(ChildOf::parent);
            }
            members.reverse();
            match measure(entity, chain, &members, &joints, &parents, &hierarchy) {
                Ok((mut solver, rest_rotations)) => {
                    claimed.extend(members.iter().copied());
                    for (index, (&joint, &rotation)) in
                        members.iter().zip(&rest_rotations).enumerate()
                    {
                        commands
                            .entity(joint)
                            .insert((IkJointOf(entity), IkJointRest { rotation, index }));
                    }
                    *status = IkStatus {
                        joints: members.len() as u32,
                        runs: status.runs,
                        ..IkStatus::default()
                    };
                    read_chain(chain, &mut solver, &mut status, &joints, &hierarchy);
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
    });
}

/// Links, rest directions and limits of the chain ending at `end` with joints `members`
/// (root first), in the frame of the root joint's parent; and each joint's rest rotation,
/// which the joint keeps (the solver does not need it).
fn measure(
    end: Entity,
    chain: &IkChain,
    members: &[Entity],
    joints: &Joints,
    parents: &Query<&ChildOf>,
    hierarchy: &Hierarchy,
) -> Result<(IkChainSolver, Vec<Quat>), String> {
    let Some(&root) = members.first() else {
        return Err("no IkJoint on this entity or above it: nothing to turn".into());
    };
    let parent = parents.get(root).ok().map(ChildOf::parent);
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
        let (joint, transform, rest_rot, _) = joints.get(entity).map_err(|_| broken())?;
        let d = (points[i + 1] - points[i]).as_dvec2();
        // Clockwise from +y, the solver's convention.
        let heading = d.x.atan2(d.y);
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
        seen: (chain.settings, chain.offset, chain.max_joints),
    };
    Ok((solver, rest_rotation))
}

/// `a` in (−π, π].
fn wrap_angle(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let wrapped = a - tau * (a / tau).round();
    if wrapped <= -std::f64::consts::PI {
        wrapped + tau
    } else {
        wrapped
    }
}

/// One chain's part of [`prepare_chains`] once it is measured. Returns whether the chain's
/// shape (its offset or joint count) changed, so that it must be measured again.
/// Puts joint `i`'s limits and angle (from its authored pose) into the solver's, in the
/// solver's frame, the angle held in its limits when `constraints` is on.
fn take_joint(solver: &mut IkChainSolver, i: usize, joint: &IkJoint, constraints: bool) {
    let limits = joint.limits();
    let offset = solver.rest[i];
    let link = &mut solver.chain.links[i];
    link.limits = ik::Limits {
        min: offset + limits.min,
        max: offset + limits.max,
    };
    let angle = if joint.angle.is_finite() {
        offset + f64::from(joint.angle)
    } else {
        offset
    };
    solver.angles[i] = if constraints {
        link.limits.clamp(angle)
    } else {
        angle
    };
}

/// Every joint edited since the plugin last wrote the joints goes into its chain's solver,
/// in one pass over the joints (edits are rare; most ticks this only reads change ticks).
fn take_joint_edits(
    this_run: Tick,
    written: Tick,
    edits: &Query<(Entity, &IkJointOf, &IkJointRest, Ref<IkJoint>)>,
    chains: &mut Query<(Entity, &IkChain, &mut IkChainSolver, &mut IkStatus)>,
) {
    for (entity, of, rest, joint) in edits {
        if !joint.last_changed().is_newer_than(written, this_run) {
            continue;
        }
        let Ok((_, chain, mut solver, _)) = chains.get_mut(of.0) else {
            continue;
        };
        if solver.joints.get(rest.index) == Some(&entity) {
            take_joint(&mut solver, rest.index, &joint, chain.settings.constraints);
            solver.edited = true;
        }
    }
}

fn read_chain(
    chain: &IkChain,
    solver: &mut IkChainSolver,
    status: &mut IkStatus,
    joints: &Joints,
    hierarchy: &Hierarchy,
) -> bool {
    {
        if (chain.offset, chain.max_joints) != (solver.seen.1, solver.seen.2) {
            return true;
        }
        let frame = match solver.parent {
            Some(parent) => relative_affine(hierarchy, None, parent, false),
            None => Some(Affine3A::IDENTITY),
        };
        let Some(frame) = frame else {
            return false;
        };
        let scale = f64::from(Vec3::from(frame.matrix3.x_axis).length());
        if !(scale.is_finite() && scale > 0.0) {
            set_invalid(status, "the chain's parent has a zero or non-finite scale");
            return false;
        }
        solver.frame = frame;
        solver.scale = scale;

        // New settings (limits switched on, say) take every joint afresh; otherwise the
        // joints edited since the last tick were taken by `take_joint_edits`.
        let resettled = chain.settings != solver.seen.0;
        solver.seen.0 = chain.settings;
        let edited = resettled || std::mem::take(&mut solver.edited);
        if resettled {
            for i in 0..solver.joints.len() {
                if let Ok((joint, ..)) = joints.get(solver.joints[i]) {
                    take_joint(solver, i, &joint, chain.settings.constraints);
                }
            }
        }

        let target_world = match chain.target {
            IkTarget::None => None,
            IkTarget::Point(p) => Some(p),
            IkTarget::Entity(e) => relative_affine(hierarchy, None, e, false)
                .map(|a| Vec3::from(a.translation).truncate()),
        };
        let Some(target_world) = target_world else {
            if edited {
                solver.previous.clone_from(&solver.angles);
            }
            return false;
        };
        let local = frame
            .inverse()
            .transform_point3(target_world.extend(0.0))
            .truncate()
            .as_dvec2();
        let goal = Point::new(local.x, local.y);
        let moved = !solver.running || solver.run.target() != goal;
        if !(edited || moved) {
            return false;
        }
        let settings = frame_settings(&chain.settings, scale);
        solver.previous.clone_from(&solver.angles);
        match solver
            .run
            .start(&solver.chain, &solver.angles, goal, &settings)
        {
            Ok(run_status) => {
                solver.running = true;
                solver.ended = false;
                status.runs += 1;
                status.problem = None;
                write_status(status, solver, run_status);
            }
            Err(e) => {
                solver.running = false;
                set_invalid(status, &e.to_string());
            }
        }
    }
    false
}

/// The chain's settings with every value made safe, and the threshold (world units) in the
/// units of the chain's frame.
fn frame_settings(settings: &ik::SolverSettings, scale: f64) -> ik::SolverSettings {
    let mut s = settings.mended();
    s.threshold /= scale;
    s
}

fn set_invalid(status: &mut IkStatus, problem: &str) {
    if status.problem.as_deref() != Some(problem) {
        warn!("IK chain: {problem}");
    }
    status.state = IkState::Invalid;
    status.problem = Some(problem.to_owned());
}

fn write_status(status: &mut IkStatus, solver: &IkChainSolver, run_status: RunStatus) {
    let run = &solver.run;
    status.state = match run_status {
        RunStatus::Moving => IkState::Moving,
        RunStatus::Reached => IkState::Reached,
        RunStatus::BestEffort(reason) => IkState::BestEffort(IkEndReason::from(reason)),
    };
    status.iterations = run.iterations();
    status.distance = (run.distance() * solver.scale) as f32;
    status.best_distance = (run.best_distance() * solver.scale) as f32;
}

/// Pause and single steps for every chain, for watching a solver work iteration by
/// iteration.
#[derive(Resource, Debug, Default, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Resource)]
pub struct IkControl {
    /// While paused no chain iterates, except for `steps`.
    pub paused: bool,
    /// Iterations each chain may still run while paused (spent at the next tick, up to a
    /// chain's own budget).
    pub steps: u32,
}

/// Runs each moving chain's iterations for this tick, chains in parallel.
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
        let settings = frame_settings(&chain.settings, solver.scale);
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
        write_status(&mut status, solver, run_status);
    };
    // A few chains are solved faster in place than by tasks on other threads.
    if chains.iter().len() <= MIN_BATCH {
        chains.iter_mut().for_each(step);
    } else {
        chains
            .par_iter_mut()
            .batching_strategy(batches())
            .for_each(step);
    }
}

/// How the parallel systems split their work (see [`MIN_BATCH`]).
fn batches() -> BatchingStrategy {
    BatchingStrategy::new()
        .batches_per_thread(8)
        .min_batch_size(MIN_BATCH)
}

/// How the parallel systems over joints split their work: as [`batches`], but no batch
/// under 256 joints, which cost less each than a chain.
/// Writes a joint's angle from its chain's solver (`last` caches the chain looked up last),
/// touching it only if it changed.
fn write_joint<'a>(
    chains: &'a Query<&IkChainSolver>,
    last: &mut Option<(Entity, &'a IkChainSolver)>,
    of: &IkJointOf,
    rest: &IkJointRest,
    mut joint: Mut<IkJoint>,
) {
    let solver = match *last {
        Some((chain, solver)) if chain == of.0 => solver,
        _ => match chains.get(of.0) {
            Ok(solver) => last.insert((of.0, solver)).1,
            Err(_) => return,
        },
    };
    let (Some(&angle), Some(&offset)) =
        (solver.angles.get(rest.index), solver.rest.get(rest.index))
    else {
        return;
    };
    let angle = (angle - offset) as f32;
    if joint.angle != angle {
        joint.angle = angle;
    }
}

/// The fewest joints a task of [`write_joints`] takes.
const MIN_JOINT_BATCH: usize = 256;

fn joint_batches() -> BatchingStrategy {
    BatchingStrategy::new()
        .batches_per_thread(8)
        .min_batch_size(MIN_JOINT_BATCH)
}

/// The fewest chains a parallel task takes. Several batches a thread, so that when a shared
/// machine holds one core back the others take its batches, but none so small that it is
/// not worth its task.
const MIN_BATCH: usize = 16;

/// Writes the solved angles to the joints (only those that changed), joints in parallel,
/// each finding its angle in its chain's solver by its place in the chain.
pub(super) fn write_joints(
    chains: Query<&IkChainSolver>,
    mut joints: Query<(&IkJointOf, &IkJointRest, &mut IkJoint)>,
) {
    // A chain's joints are mostly spawned together and so come one after another: each
    // batch keeps the last chain it looked up.
    let chains = &chains;
    // A few joints are written faster in place than by tasks on other threads.
    if joints.iter().len() <= MIN_JOINT_BATCH {
        let mut last = None;
        for (of, rest, joint) in &mut joints {
            write_joint(chains, &mut last, of, rest, joint);
        }
    } else {
        joints
            .par_iter_mut()
            .batching_strategy(joint_batches())
            .for_each_init(
                || None,
                |last, (of, rest, joint)| write_joint(chains, last, of, rest, joint),
            );
    }
}

/// Notes the tick of the write (so that later edits tell from it) and sends [`IkRunEnded`]
/// for the runs that ended this tick.
pub(super) fn end_ticks(
    mut commands: Commands,
    ticks: SystemChangeTick,
    mut written: ResMut<IkWritten>,
    mut chains: Query<(Entity, &mut IkChainSolver, &IkStatus)>,
) {
    written.0 = ticks.this_run();
    for (entity, mut solver, status) in &mut chains {
        if std::mem::take(&mut solver.bypass_change_detection().ended) {
            commands.trigger(IkRunEnded {
                entity,
                state: status.state,
                iterations: status.iterations,
                distance: status.distance,
            });
        }
    }
}

/// Whether the display blends between the last two ticks (the plugin runs in
/// `FixedUpdate`), and how far.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Resource)]
pub struct IkDisplay {
    /// Blend each joint's shown angle between the last two fixed ticks by the fixed
    /// clock's overstep; off shows the angle of the last tick.
    pub smoothing: bool,
}

/// Turns each joint's `Transform` to its angle, blended between the last two ticks; joints
/// in parallel.
pub(super) fn display_joints(
    display: Res<IkDisplay>,
    time: Res<Time<Fixed>>,
    chains: Query<&IkChainSolver>,
    mut joints: Query<(&IkJointOf, &IkJointRest, &mut Transform), With<IkJoint>>,
) {
    let blend = if display.smoothing {
        time.overstep_fraction_f64()
    } else {
        1.0
    };
    joints
        .par_iter_mut()
        .batching_strategy(joint_batches())
        .for_each(|(of, rest, mut transform)| {
            let Ok(solver) = chains.get(of.0) else {
                return;
            };
            let i = rest.index;
            let (Some(&before), Some(&now), Some(&offset)) = (
                solver.previous.get(i),
                solver.angles.get(i),
                solver.rest.get(i),
            ) else {
                return;
            };
            let shown = before + (now - before) * blend - offset;
            let rotation = Quat::from_rotation_z(-(shown as f32)) * rest.rotation;
            if transform.rotation != rotation {
                transform.rotation = rotation;
            }
        });
}

#[cfg(test)]
mod tests {
    use super::wrap_angle;
    use std::f64::consts::PI;

    #[test]
    fn wrapped_angles_stay_in_the_half_open_circle() {
        for a in [-7.0, -PI, -1.0, 0.0, 1.0, PI, 4.0, 13.0] {
            let w = wrap_angle(a);
            assert!(w > -PI - 1e-12 && w <= PI + 1e-12, "{a} -> {w}");
            assert!(
                ((a - w) / (2.0 * PI)).fract().abs() < 1e-9
                    || ((a - w) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9
            );
        }
        assert_eq!(wrap_angle(-PI), PI);
    }
}
