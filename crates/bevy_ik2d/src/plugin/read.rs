//! Reading a measured chain at a tick: its frame, its target, the joints and settings a
//! game edited; a new run starts from the current pose when the target moved or something
//! was edited. The prepare stage takes the joints' edits ([`JointEdits`]); the solve stage
//! reads each chain that is due ([`read_due`]) just before its iterations, so that a tick
//! goes over a chain's state once.

use bevy::ecs::system::{SystemChangeTick, SystemParam};
use bevy::math::Affine3A;
use bevy::prelude::*;

use super::components::{
    IkChain, IkGoal, IkInvalid, IkJoint, IkJointOf, IkState, IkStatus, IkTarget,
};
use super::goals::{ChainGoalsItem, Goals, IkAim, IkAimDirection, IkBend};
use super::measure::Measured;
use super::state::{Hierarchy, IkChainSolver, IkJointRest, IkWritten, watched_affine};
use super::wake::Wake;
use crate::solver::{self, Point, RunStatus, Solve};

/// The joints edited since the plugin last wrote them, for the prepare stage.
#[derive(SystemParam)]
pub(super) struct JointEdits<'w, 's> {
    ticks: SystemChangeTick,
    written: Res<'w, IkWritten>,
    edits: Query<
        'w,
        's,
        (
            Entity,
            &'static IkJointOf,
            &'static IkJointRest,
            Ref<'static, IkJoint>,
        ),
        Changed<IkJoint>,
    >,
}

impl JointEdits<'_, '_> {
    /// Every joint edited since the plugin last wrote the joints goes into its chain's
    /// solver, in one pass over the joints (edits are rare; most ticks this only reads
    /// change ticks). Returns whether there was one.
    pub(super) fn take(&self, chains: &mut Measured) -> bool {
        let (this_run, written) = (self.ticks.this_run(), self.written.last);
        let mut any = false;
        for (entity, of, rest, joint) in &self.edits {
            if !joint.last_changed().is_newer_than(written, this_run) {
                continue;
            }
            any = true;
            let Ok((_, chain, mut solver, _)) = chains.get_mut(of.0) else {
                continue;
            };
            if solver.joints.get(rest.index) == Some(&entity) {
                take_joint(&mut solver, rest.index, &joint, chain.settings.constraints);
            }
        }
        any
    }

    /// Whether any chain was awake at the last tick.
    pub(super) fn awake(&self) -> bool {
        self.written.awake
    }
}

/// The joints and hierarchy as reading a chain sees them.
#[derive(SystemParam)]
pub(super) struct JointReader<'w, 's> {
    ticks: SystemChangeTick,
    joints: Query<'w, 's, &'static IkJoint>,
    hierarchy: Hierarchy<'w, 's>,
    /// The change ticks of the entities resting chains watch.
    watched: Query<'w, 's, (Ref<'static, Transform>, Option<Ref<'static, ChildOf>>)>,
}

impl JointReader<'_, '_> {
    /// Whether an entity `solver` watches moved, was reparented or is gone since its last
    /// read.
    fn watched_moved(&self, solver: &IkChainSolver) -> bool {
        let this_run = self.ticks.this_run();
        solver.watch.iter().any(|&e| match self.watched.get(e) {
            Ok((transform, parent)) => {
                transform
                    .last_changed()
                    .is_newer_than(solver.read_tick, this_run)
                    || parent
                        .is_some_and(|p| p.last_changed().is_newer_than(solver.read_tick, this_run))
            }
            // No transform (yet): one added later is a change, as a despawn is a removal.
            Err(_) => false,
        })
    }
}

/// Whether a chain is to be read this tick: something its last read depended on changed.
/// An edit of its [`IkChain`] or of one of its joints, or a change to an entity it watches
/// (`wake`), is one; a chain with none (a resting chain, or one still moving towards a
/// target that stands still) would find what it found then.
pub(super) fn read_due(
    chain: &Ref<IkChain>,
    goals: &ChainGoalsItem,
    solver: &IkChainSolver,
    wake: Wake,
    reader: &JointReader,
) -> bool {
    solver.edited
        || solver.unread
        || wake.all
        || chain.is_changed()
        || goals.is_changed()
        || (wake.moved && reader.watched_moved(solver))
}

/// Puts joint `i`'s limits and angle (from its authored pose) into the solver's, in the
/// solver's frame, the angle held in its limits when `constraints` is on. The first edit of
/// a tick puts the solver at the pose shown (what the joints say), so that the new run
/// starts from the pose the game sees, not from where the solver was heading.
fn take_joint(solver: &mut IkChainSolver, i: usize, joint: &IkJoint, constraints: bool) {
    if !solver.edited {
        solver.edited = true;
        solver.resting = false;
        solver.solved.clone_from(&solver.shown);
    }
    let limits = joint.limits();
    let offset = solver.rest[i];
    let link = &mut solver.chain.links[i];
    link.limits = solver::Limits {
        min: offset + limits.min,
        max: offset + limits.max,
    };
    let angle = if joint.angle.is_finite() {
        offset + f64::from(joint.angle)
    } else {
        offset
    };
    solver.solved[i] = if constraints {
        link.limits.clamp(angle)
    } else {
        angle
    };
    // An edit is a pose the game asked for: shown at once, not followed.
    solver.shown[i] = solver.solved[i];
    solver.speeds[i] = joint.speed_limit();
}

/// Reads one chain (see the module's documentation), its status written to `status`.
pub(super) fn read_chain(
    chain: &IkChain,
    goals: &Goals,
    solver: &mut IkChainSolver,
    status: &mut IkStatus,
    reader: &JointReader,
) {
    solver.read_tick = reader.ticks.this_run();
    solver.unread = false;
    solver.watch.clear();
    let frame = match solver.parent {
        Some(parent) => watched_affine(&reader.hierarchy, parent, &mut solver.watch),
        None => Some(Affine3A::IDENTITY),
    };
    let Some(frame) = frame else {
        return;
    };
    let scale = f64::from(Vec3::from(frame.matrix3.x_axis).length());
    // A frame with nothing to solve in: the chain holds its pose until it is mended (its
    // entities are watched, so the fix wakes it). Checked here, before any point is taken
    // into it, so that the status names the cause rather than the target, pole or aim it
    // would spoil.
    let unusable = if !frame.is_finite() {
        Some(IkInvalid::FrameNotFinite)
    } else if !(scale.is_finite() && scale > 0.0) {
        Some(IkInvalid::FrameScale)
    } else {
        None
    };
    if let Some(problem) = unusable {
        solver.running = false;
        set_invalid(status, problem);
        return;
    }
    solver.frame = frame;
    solver.scale = scale;

    // New settings (limits switched on, say) take every joint afresh; otherwise the
    // joints edited since the last tick were taken by `take_joint_edits`.
    let resettled = !chain.settings.same_as(&solver.seen);
    solver.seen = chain.settings;
    if resettled {
        for i in 0..solver.joints.len() {
            if let Ok(joint) = reader.joints.get(solver.joints[i]) {
                take_joint(solver, i, joint, chain.settings.constraints);
            }
        }
    }
    let edited = std::mem::take(&mut solver.edited) || resettled;

    let world_point = |e: Entity, watch: &mut Vec<Entity>| {
        watched_affine(&reader.hierarchy, e, watch).map(|a| Vec3::from(a.translation).truncate())
    };
    let target_world = match chain.target {
        IkTarget::None => None,
        IkTarget::Point(p) => Some(p),
        IkTarget::Entity(e) => world_point(e, &mut solver.watch),
    };
    let weight = goals.weight;
    if weight != solver.weight {
        // Shown again at the new weight, though no angle changes.
        solver.weight = weight;
        solver.touched = true;
        solver.resting = false;
    }
    let Some(target_world) = target_world else {
        if matches!(chain.target, IkTarget::Entity(_)) {
            // Despawned, or never a transform entity: the chain holds its pose and says so.
            solver.running = false;
            set_invalid(status, IkInvalid::TargetGone);
        }
        return;
    };
    let inverse = frame.inverse();
    let to_frame = |world: Vec2| {
        let local = inverse
            .transform_point3(world.extend(0.0))
            .truncate()
            .as_dvec2();
        Point::new(local.x, local.y)
    };
    solver.goal = to_frame(target_world);
    let softness = f64::from(goals.softness);
    let goal = if softness > 0.0 {
        let reach = solver.chain.reach();
        solver::soften(solver.chain.base, solver.goal, reach, softness / scale)
    } else {
        solver.goal
    };
    let bend = match goals.bend {
        None => solver::Bend::Free,
        Some(IkBend::CounterClockwise) => solver::Bend::CounterClockwise,
        Some(IkBend::Clockwise) => solver::Bend::Clockwise,
        Some(IkBend::TowardPoint(p)) => solver::Bend::Toward(to_frame(p)),
        Some(IkBend::TowardEntity(e)) => world_point(e, &mut solver.watch)
            .map_or(solver::Bend::Free, |p| solver::Bend::Toward(to_frame(p))),
    };
    if let solver::Bend::Toward(pole) = bend
        && !pole.is_finite()
    {
        solver.running = false;
        set_invalid(status, IkInvalid::PoleNotFinite);
        return;
    }
    let aim = match aim_in_frame(goals.aim, &inverse, reader, &mut solver.watch) {
        Ok(aim) => aim,
        Err(problem) => {
            solver.running = false;
            set_invalid(status, problem);
            return;
        }
    };
    let posture_weight = f64::from(goals.posture);
    let moved = !solver.running
        || solver.run.target() != goal
        || solver.bend != bend
        || solver.aim != aim
        || solver.posture.weight.to_bits() != posture_weight.to_bits();
    if !(edited || moved) {
        return;
    }
    solver.bend = bend;
    solver.aim = aim;
    solver.run.set_bend(bend);
    solver.run.set_aim(aim);
    take_posture(solver, posture_weight, reader);
    let settings = frame_settings(&chain.settings, scale, solver.joints.len());
    if !edited {
        solver::resume_from_best(&solver.run, &mut solver.solved);
    }
    match solver
        .run
        .start(&solver.chain, &solver.solved, goal, &settings)
    {
        Ok(run_status) => {
            solver.running = true;
            solver.ended = false;
            solver.resting = false;
            solver.started_from = Some(status.state);
            // A run that starts within the threshold, its pose shown, is over at once
            // (and sends no event); any other is written by the solve stage.
            let caught_up = solver.shown == solver.solved;
            solver.settled = run_status.is_finished() && caught_up;
            status.runs += 1;
            if solver.settled {
                write_status(status, solver, chain, run_status, caught_up);
            }
        }
        Err(e) => {
            solver.running = false;
            set_invalid(
                status,
                IkInvalid::TargetNotFinite {
                    x: e.x as f32,
                    y: e.y as f32,
                },
            );
        }
    }
}

/// The joints' preferred posture for the next run, in the solver's angles (each joint's
/// rest direction added), kept in the solver so that no run allocates.
fn take_posture(solver: &mut IkChainSolver, weight: f64, reader: &JointReader) {
    solver.posture.weight = weight;
    let posture = &mut solver.posture;
    posture.preferred.clear();
    posture.stiffness.clear();
    if weight > 0.0 {
        for (i, &entity) in solver.joints.iter().enumerate() {
            let (preferred, stiffness) = reader
                .joints
                .get(entity)
                .map_or((0.0, 1.0), |j| (j.preferred, j.stiffness));
            let preferred = if preferred.is_finite() {
                f64::from(preferred)
            } else {
                0.0
            };
            posture.preferred.push(solver.rest[i] + preferred);
            posture.stiffness.push(f64::from(stiffness));
        }
    }
    // A weight of 0 or NaN is no posture to the run.
    solver.run.set_posture(Some(&solver.posture));
}

/// The chain's aim as the solver takes it: the wanted world direction taken into the
/// chain's frame (`inverse` maps the world into it), as a heading.
fn aim_in_frame(
    aim: Option<IkAim>,
    inverse: &Affine3A,
    reader: &JointReader,
    watch: &mut Vec<Entity>,
) -> Result<Option<solver::Aim>, IkInvalid> {
    let Some(aim) = aim else {
        return Ok(None);
    };
    let world = match aim.direction {
        IkAimDirection::Angle(angle) => Vec2::from_angle(angle),
        IkAimDirection::RotationOf(e) => {
            let Some(affine) = watched_affine(&reader.hierarchy, e, watch) else {
                return Ok(None);
            };
            let (_, rotation, _) = affine.to_scale_rotation_translation();
            (rotation * Vec3::X).truncate()
        }
    };
    let local = inverse
        .transform_vector3(world.extend(0.0))
        .truncate()
        .as_dvec2();
    if !(local.is_finite() && local.length() > 0.0) {
        return Err(IkInvalid::AimNotFinite);
    }
    // Mended as settings are (a NaN is the default, values held in range), so that the aim
    // compares equal from one tick to the next and a NaN is one edit, not one a tick.
    Ok(Some(solver::Aim {
        heading: solver::heading(Point::new(local.x, local.y)),
        weight: f64::from(aim.weight),
        threshold: f64::from(aim.threshold),
    }))
}

/// `settings` as the solver takes them for a chain of `joints` joints in a frame of `scale`
/// world units per unit: mended, the threshold in the frame's units, and `limit-aware` on
/// two joints solved exactly by `two-bone`.
pub(super) fn frame_settings(
    settings: &solver::SolverSettings,
    scale: f64,
    joints: usize,
) -> solver::SolverSettings {
    let mut s = settings.mended();
    s.threshold /= scale;
    if joints == 2 && s.method == solver::Method::LimitAware {
        s.method = solver::Method::TwoBone;
    }
    s
}

fn set_invalid(status: &mut IkStatus, cause: IkInvalid) {
    if status.invalid() != Some(cause) {
        warn!("IK chain: {cause}");
    }
    status.state = IkState::Invalid(cause);
}

/// `status` of `chain` from its run, which stands at `run_status`, and its shown pose. A
/// run whose shown pose has not caught up with the solver's (`caught_up` false: the speed
/// limit holds it back) is still moving.
pub(super) fn write_status(
    status: &mut IkStatus,
    solver: &IkChainSolver,
    chain: &IkChain,
    run_status: RunStatus,
    caught_up: bool,
) {
    // The chain's threshold, world units.
    let threshold = chain.settings.mended().threshold;
    let run = &solver.run;
    status.state = match run_status {
        _ if !caught_up => IkState::Moving,
        RunStatus::Moving => IkState::Moving,
        RunStatus::Reached => IkState::Reached,
        // The position first: its best pose short of the threshold gave up the position;
        // else, with an aim, the angle.
        RunStatus::BestEffort(reason) => IkState::BestEffort {
            reason,
            given_up: if solver.scale * run.best_distance() <= threshold && solver.aim.is_some() {
                IkGoal::Angle
            } else {
                IkGoal::Position
            },
        },
    };
    status.speed_limited = !caught_up;
    status.iterations = run.iterations();
    status.restarts = run.restarts();
    // The shown pose's: mid-run the solver may stand in an attempt it will not keep, and
    // a pose that has caught up is the run's best so far (its last, once it ended).
    let distance = match (caught_up, run_status.is_finished()) {
        (true, true) => run.distance(),
        (true, false) => run.best_distance(),
        (false, _) => solver.chain.tip(&solver.shown).distance(run.target()),
    };
    status.distance = (distance * solver.scale) as f32;
    status.best_distance = (run.best_distance() * solver.scale) as f32;
    status.angle_error = run.angle_error() as f32;
}
