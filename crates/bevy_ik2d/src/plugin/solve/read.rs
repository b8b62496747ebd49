//! Reading a measured chain at a tick: its frame, its target, the joints and settings a
//! game edited; a new run starts from the current pose when the target moved or something
//! was edited. The prepare stage takes the joints' edits ([`JointEdits`]); the solve stage
//! reads each chain that is due ([`read_due`](crate::plugin::sleep::read_due)) just before its iterations
//! ([`iterate_chain`], or in lanes where the run fits them: [`fits_lanes`]), so that a tick
//! goes over a chain's state once.

use bevy::ecs::system::{SystemChangeTick, SystemParam};
use bevy::math::Affine3A;
use bevy::prelude::*;
use bevy::utils::Parallel;

use crate::plugin::components::{
    IkChain, IkGoal, IkInvalid, IkJoint, IkJointOf, IkState, IkStatus, IkTarget,
};
use crate::plugin::diagnostics::{Stage, StageClock};
use crate::plugin::goals::{ChainGoalsItem, Goals, IkAim, IkBend};
use crate::plugin::settings;
use crate::plugin::sleep::IkAwake;
use crate::plugin::sleep::phase::Phase;
use crate::plugin::solve::space::{SolveSpace, aim_direction, checked_target};
use crate::plugin::state::{
    Hierarchy, IkChainSolver, IkJointRest, IkJointShown, IkWritten, LaneSlot, MeasuredChains,
    ShownRotations, changed_since, later, watched_affine,
};
use crate::solver::{self, EndReason, Point, RunStatus, Solve};

/// The joints edited since the plugin last wrote them, for the prepare stage.
#[derive(SystemParam)]
pub(in crate::plugin) struct JointEdits<'w, 's> {
    ticks: SystemChangeTick,
    written: ResMut<'w, IkWritten>,
    awake: Res<'w, IkAwake>,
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
    /// The joints' change ticks (a body's aside), scanned before the pass: every chain's
    /// joints, in their tables.
    ticks_of: Query<'w, 's, Ref<'static, IkJoint>, With<IkJointShown>>,
}

impl JointEdits<'_, '_> {
    /// Every joint edited since the plugin last wrote the joints goes into its chain's
    /// solver, in one pass over the joints (edits are rare; most ticks this only reads
    /// change ticks). Returns whether there was one.
    pub(in crate::plugin) fn take(&mut self, chains: &mut MeasuredChains) -> bool {
        let (this_run, written) = (self.ticks.this_run(), self.written.last);
        self.written.taken = this_run;
        // An edit is newer than the plugin's last write and than this system's last run:
        // when no joint's tick is, there is none, and no pass.
        let since = later(written, self.ticks.last_run(), this_run);
        if !changed_since(&self.ticks_of, since, this_run) {
            return false;
        }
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
    pub(in crate::plugin) fn awake(&self) -> bool {
        self.awake.0
    }
}

/// The joints and hierarchy as reading a chain sees them.
#[derive(SystemParam)]
pub(in crate::plugin) struct JointReader<'w, 's> {
    ticks: SystemChangeTick,
    joints: Query<'w, 's, &'static IkJoint>,
    hierarchy: Hierarchy<'w, 's>,
    /// The change ticks of the entities sleeping chains watch.
    watched: Query<'w, 's, (Ref<'static, Transform>, Option<Ref<'static, ChildOf>>)>,
    /// The frame's second pass: the joints the first pass moved, at their new rotations.
    pub(in crate::plugin) shown: Local<'s, ShownRotations>,
    /// Times each chain's stages for the diagnostics.
    pub(in crate::plugin) clock: Res<'w, StageClock>,
}

impl JointReader<'_, '_> {
    /// Whether `chain` or one of its goals was edited since the chain was last read.
    pub(in crate::plugin) fn edited_since_read(
        &self,
        chain: &Ref<IkChain>,
        goals: &ChainGoalsItem,
        solver: &IkChainSolver,
    ) -> bool {
        let this_run = self.ticks.this_run();
        chain
            .last_changed()
            .is_newer_than(solver.read_tick, this_run)
            || goals.changed_after(solver.read_tick, this_run)
    }

    /// Whether an entity `solver` watches moved, was reparented or is gone since its last
    /// read.
    pub(in crate::plugin) fn watched_moved(&self, solver: &IkChainSolver) -> bool {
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

/// Puts joint `i`'s limits and angle (from its authored pose) into the solver's, in the
/// solver's frame, the angle held in its limits when `constraints` is on. The first edit of
/// a tick puts the solver at the pose shown (what the joints say), so that the new run
/// starts from the pose the game sees, not from where the solver was heading.
fn take_joint(solver: &mut IkChainSolver, i: usize, joint: &IkJoint, constraints: bool) {
    if !solver.due.edited {
        solver.due.edited = true;
        solver.phase.wake();
        solver.solved.clone_from(&solver.shown);
    }
    // Its lane takes the new limits at its next start.
    solver.lane.reshaped = true;
    let limits = joint.limits();
    let offset = solver.rest[i];
    let link = &mut solver.chain.links[i];
    link.limits = solver::Limits {
        min: offset + limits.min,
        max: offset + limits.max,
    };
    let angle = offset + f64::from(joint.mended_angle());
    solver.solved[i] = if constraints {
        link.limits.clamp(angle)
    } else {
        angle
    };
    // An edit is a pose the game asked for: shown at once, not followed.
    solver.shown[i] = solver.solved[i];
    solver.speeds[i] = joint.speed_limit();
}

/// Whether a tick's read starts a run that fits the lanes in them.
#[derive(Clone, Copy)]
pub(in crate::plugin) enum LaneGate<'a> {
    /// No run in lanes (lanes off, or a frame's read).
    Closed,
    /// Every run that fits them in lanes.
    Open,
    /// [`IkLaneMode::Auto`](crate::plugin::IkLaneMode::Auto): in lanes where at least
    /// `crowd` runs of the chain's group started at the last tick (`counted`, by group);
    /// a run turned away is noted in `declined`, to be counted at this one.
    Auto {
        counted: &'a [u32],
        crowd: u32,
        declined: &'a Parallel<Vec<u32>>,
    },
}

impl LaneGate<'_> {
    /// Whether a run that fits the lanes, of a chain that holds `slot`, goes in them (a
    /// run turned away is counted towards its shape's crowd). A chain without a slot is
    /// not counted yet: its run goes in lanes, which give it one.
    pub(in crate::plugin) fn admits(&self, slot: Option<LaneSlot>) -> bool {
        match (*self, slot) {
            (LaneGate::Closed, _) => false,
            (
                LaneGate::Auto {
                    counted,
                    crowd,
                    declined,
                },
                Some(slot),
            ) => {
                let admitted = counted
                    .get(slot.group as usize)
                    .is_none_or(|&count| count >= crowd);
                if !admitted {
                    declined.scope(|declined| declined.push(slot.group));
                }
                admitted
            }
            _ => true,
        }
    }
}

/// Where a chain is read: at a tick, which warns of bad goal values and may start its run in
/// lanes, or in a frame, which does neither.
#[derive(Clone, Copy)]
pub(in crate::plugin) enum ReadAt<'a> {
    /// At a tick; `lanes`: whether a run it starts that fits them goes in lanes.
    Tick { lanes: LaneGate<'a> },
    /// In a frame's step.
    Frame,
}

/// The chain's goals taken into its solver and, if it is `due`, the chain read with them
/// (`at` a tick or in a frame); returns the status to write.
#[allow(clippy::too_many_arguments)]
pub(in crate::plugin) fn read_if_due(
    entity: Entity,
    chain: &IkChain,
    goals: &ChainGoalsItem,
    solver: &mut IkChainSolver,
    status: &IkStatus,
    reader: &JointReader,
    due: bool,
    at: ReadAt,
) -> IkStatus {
    // The status is written only where this changed it, so that a chain woken for
    // nothing (a watched entity written with the same values) is no news.
    let mut next = status.clone();
    let tick = matches!(at, ReadAt::Tick { .. });
    let goals = goals.read(entity, &solver.goals, tick);
    solver.goals = goals;
    if due {
        let lanes = match at {
            ReadAt::Tick { lanes } => lanes,
            ReadAt::Frame => LaneGate::Closed,
        };
        read_chain(entity, chain, &goals, solver, &mut next, reader, lanes);
    }
    next
}

/// Reads one chain (see the module's documentation), its status written to `status`. A
/// run it starts goes in lanes if it fits them ([`fits_lanes`]) and `lanes` lets it.
pub(in crate::plugin) fn read_chain(
    entity: Entity,
    chain: &IkChain,
    goals: &Goals,
    solver: &mut IkChainSolver,
    status: &mut IkStatus,
    reader: &JointReader,
    lanes: LaneGate,
) {
    solver.read_tick = reader.ticks.this_run();
    solver.due.read = false;
    // Watched afresh, each entity as a read walks it, and whether one is a joint.
    solver.watch.clear();
    solver.below_joints = false;
    if let Err(cause) = read_and_start(entity, chain, goals, solver, status, reader, lanes) {
        // The one way a chain stops: it holds its pose and says why; its entities are
        // watched, so mending the cause wakes it and a new run starts.
        solver.phase.stop();
        set_invalid(status, entity, cause);
    }
}

/// What a read asks of the run, in the chain's frame: a new run starts when any of it
/// differs from the current run's, or the chain was edited.
struct Wanted {
    /// The target, after any soft reach.
    goal: Point,
    bend: solver::Bend,
    aim: Option<solver::Aim>,
    /// The posture's pull, 0 to 1.
    posture: f64,
}

impl Wanted {
    fn differs(&self, solver: &IkChainSolver) -> bool {
        !solver.phase.run_stands()
            || solver.run.target() != self.goal
            || solver.bend != self.bend
            || solver.aim != self.aim
            || solver.posture.weight.to_bits() != self.posture.to_bits()
    }
}

/// The frame, the settings, the goals, and a new run if they ask for one; a cause for which
/// the chain cannot be solved as it stands is the error.
fn read_and_start(
    entity: Entity,
    chain: &IkChain,
    goals: &Goals,
    solver: &mut IkChainSolver,
    status: &mut IkStatus,
    reader: &JointReader,
    lanes: LaneGate,
) -> Result<(), IkInvalid> {
    let Some(frame) = read_frame(solver, reader)? else {
        return Ok(());
    };
    let edited = take_settings(entity, chain, solver, reader);
    if goals.weight != solver.weight {
        // Shown again at the new weight, though no angle changes.
        solver.weight = goals.weight;
        solver.due.shown = true;
        solver.phase.wake();
    }
    let Some(wanted) = read_goals(chain, goals, &frame, solver, reader)? else {
        return Ok(());
    };
    if edited || wanted.differs(solver) {
        reader.clock.lap(Stage::Gather);
        let started = start_run(solver, status, reader, wanted, edited, lanes);
        reader.clock.lap(Stage::Start);
        started?;
    }
    Ok(())
}

/// The space the chain is solved in (its root joint's parent's), into `solver`; `None` when
/// the parent has no `Transform` (yet), or why the chain cannot be solved in it
/// ([`SolveSpace::of`]).
fn read_frame(
    solver: &mut IkChainSolver,
    reader: &JointReader,
) -> Result<Option<SolveSpace>, IkInvalid> {
    let frame = match solver.parent {
        Some(parent) => watched_affine(&reader.hierarchy, &reader.shown, parent, solver.watching()),
        None => Some(Affine3A::IDENTITY),
    };
    let Some(frame) = frame else {
        return Ok(None);
    };
    let space = SolveSpace::of(frame)?;
    solver.frame = space.affine;
    solver.scale = space.scale;
    Ok(Some(space))
}

/// New settings (limits switched on, say) take every joint afresh; otherwise the joints
/// edited since the last tick were taken by [`JointEdits::take`]. Returns whether the chain
/// was edited (its settings, or a joint).
fn take_settings(
    entity: Entity,
    chain: &IkChain,
    solver: &mut IkChainSolver,
    reader: &JointReader,
) -> bool {
    let mut resettled = false;
    if !chain.settings.same_as(&solver.seen) {
        solver.seen = chain.settings;
        let settings = settings::take(entity, &chain.settings, &solver.settings);
        // A refused value keeps the settings as they were: no edit.
        resettled = settings != solver.settings;
        solver.settings = settings;
    }
    if resettled {
        let constraints = solver.settings.constraints;
        for i in 0..solver.joints.len() {
            if let Ok(joint) = reader.joints.get(solver.joints[i]) {
                take_joint(solver, i, joint, constraints);
            }
        }
    }
    if chain.iterations_per_tick != solver.seen_budget {
        solver.seen_budget = chain.iterations_per_tick;
        solver.budget = settings::take_budget(entity, chain.iterations_per_tick, solver.budget);
    }
    std::mem::take(&mut solver.due.edited) || resettled
}

/// The target, bend, aim and posture taken into `frame`, the entities they follow watched;
/// `None` without a target (the chain holds its pose).
fn read_goals(
    chain: &IkChain,
    goals: &Goals,
    space: &SolveSpace,
    solver: &mut IkChainSolver,
    reader: &JointReader,
) -> Result<Option<Wanted>, IkInvalid> {
    let world_point = |e: Entity, solver: &mut IkChainSolver| {
        watched_affine(&reader.hierarchy, &reader.shown, e, solver.watching())
            .map(|a| Vec3::from(a.translation).truncate())
    };
    let target_world = match chain.target {
        IkTarget::None => return Ok(None),
        IkTarget::Point(p) => p,
        // Despawned, or never a transform entity.
        IkTarget::Entity(e) => world_point(e, solver).ok_or(IkInvalid::TargetGone)?,
    };
    let to_frame = |world: Vec2| space.point(world);
    solver.goal = checked_target(to_frame(target_world), Some(target_world))?;
    let softness = f64::from(goals.softness);
    let goal = if softness > 0.0 {
        let reach = solver.chain.reach();
        solver::soften(
            solver.chain.base,
            solver.goal,
            reach,
            softness / solver.scale,
        )
    } else {
        solver.goal
    };
    let bend = match goals.bend {
        None => solver::Bend::Free,
        Some(IkBend::CounterClockwise) => solver::Bend::CounterClockwise,
        Some(IkBend::Clockwise) => solver::Bend::Clockwise,
        Some(IkBend::TowardPoint(p)) => solver::Bend::Toward(to_frame(p)),
        Some(IkBend::TowardEntity(e)) => {
            world_point(e, solver).map_or(solver::Bend::Free, |p| solver::Bend::Toward(to_frame(p)))
        }
    };
    if let solver::Bend::Toward(pole) = bend
        && !pole.is_finite()
    {
        return Err(IkInvalid::PoleNotFinite);
    }
    let aim = aim_in_frame(goals.aim, space, reader, solver.watching())?;
    Ok(Some(Wanted {
        goal,
        bend,
        aim,
        posture: f64::from(goals.posture),
    }))
}

/// A new run towards `wanted` from the current pose (from the last run's best, unless the
/// chain was `edited`); in lanes, if it fits them and `lanes` lets it.
fn start_run(
    solver: &mut IkChainSolver,
    status: &mut IkStatus,
    reader: &JointReader,
    wanted: Wanted,
    edited: bool,
    lanes: LaneGate,
) -> Result<(), IkInvalid> {
    solver.bend = wanted.bend;
    solver.aim = wanted.aim;
    solver.run.set_bend(wanted.bend);
    solver.run.set_aim(wanted.aim);
    take_posture(solver, wanted.posture, reader);
    let settings = frame_settings(&solver.settings, solver.scale, solver.joints.len());
    if !edited {
        solver::resume_from_best(&solver.run, &mut solver.solved);
    }
    let bad_target = |e: solver::BadTarget| IkInvalid::TargetNotFinite {
        x: e.x as f32,
        y: e.y as f32,
    };
    let run_status = if fits_lanes(solver, &settings) && lanes.admits(solver.lane.slot) {
        // Started in its slot after this pass; moving until the lanes say otherwise.
        solver
            .run
            .start_in_lanes(&solver.solved, wanted.goal, &settings)
            .map_err(bad_target)?;
        solver.lane.start = true;
        RunStatus::Moving
    } else {
        solver
            .run
            .start(&solver.chain, &solver.solved, wanted.goal, &settings)
            .map_err(bad_target)?
    };
    solver.started_from = Some(status.state);
    // A run that starts within the threshold, its pose shown, is over at once (and sends no
    // event); any other is written by the solve stage.
    let caught_up = solver.shown == solver.solved;
    solver.phase = Phase::of_run(run_status.is_finished(), caught_up, false);
    status.runs += 1;
    if solver.phase != Phase::Running {
        write_status(status, solver, run_status, caught_up, false);
    }
    Ok(())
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
                .map_or((0.0, 1.0), |j| (j.mended_preferred(), j.mended_stiffness()));
            posture.preferred.push(solver.rest[i] + preferred);
            posture.stiffness.push(stiffness);
        }
    }
    // A weight of 0 or NaN is no posture to the run.
    solver.run.set_posture(Some(&solver.posture));
}

/// The chain's aim as the solver takes it: the wanted world direction taken into the
/// chain's space, as a heading.
fn aim_in_frame(
    aim: Option<IkAim>,
    space: &SolveSpace,
    reader: &JointReader,
    (watch, joints): (&mut Vec<Entity>, &mut bool),
) -> Result<Option<solver::Aim>, IkInvalid> {
    let Some(aim) = aim else {
        return Ok(None);
    };
    let world = |e| {
        watched_affine(
            &reader.hierarchy,
            &reader.shown,
            e,
            (&mut *watch, &mut *joints),
        )
    };
    let Some(direction) = aim_direction(aim.direction, world) else {
        return Ok(None);
    };
    // Mended as settings are (a NaN is the default, values held in range), so that the aim
    // compares equal from one tick to the next and a NaN is one edit, not one a tick.
    Ok(Some(solver::Aim {
        heading: space.heading(direction)?,
        weight: f64::from(aim.weight),
        threshold: f64::from(aim.threshold),
    }))
}

/// `settings` as the solver takes them for a chain of `joints` joints in a frame of `scale`
/// world units per unit: the threshold in the frame's units, and `limit-aware` on
/// two joints solved exactly by `two-bone`.
pub(in crate::plugin) fn frame_settings(
    settings: &solver::SolverSettings,
    scale: f64,
    joints: usize,
) -> solver::SolverSettings {
    let mut s = *settings;
    s.threshold /= scale;
    if joints == 2 && s.method == solver::Method::LimitAware {
        s.method = solver::Method::TwoBone;
    }
    s
}

/// `status` made `Invalid` for `cause`, warned about once (a lone chain's or a body's).
pub(in crate::plugin) fn set_invalid(status: &mut IkStatus, chain: Entity, cause: IkInvalid) {
    if status.invalid() != Some(cause) {
        warn!("IK chain {chain}: {cause}");
    }
    status.state = IkState::Invalid(cause);
}

/// A chain's state from its run (lone or a body's): moving while the run goes on (or has
/// none yet) or the pose shown is `behind` it; reached where its goals are `met`; else best
/// effort, for the run's reason, having given up the angle where the position was met
/// (`position_met`), else the position.
pub(in crate::plugin) fn run_state(
    run: Option<RunStatus>,
    behind: bool,
    met: bool,
    position_met: bool,
) -> IkState {
    let given_up = if position_met {
        IkGoal::Angle
    } else {
        IkGoal::Position
    };
    match run {
        _ if behind => IkState::Moving,
        None | Some(RunStatus::Moving) => IkState::Moving,
        _ if met => IkState::Reached,
        Some(RunStatus::BestEffort(reason)) => IkState::BestEffort { reason, given_up },
        // Ended reached, but the pose shown does not meet the goals (a body's lower goal).
        Some(RunStatus::Reached) => IkState::BestEffort {
            reason: EndReason::Stalled,
            given_up,
        },
    }
}

/// `status` of `chain` from its run, which stands at `run_status`, and its shown pose. A
/// run whose shown pose has not caught up with the solver's (`caught_up` false: the speed
/// limit holds it back) is still moving.
pub(in crate::plugin) fn write_status(
    status: &mut IkStatus,
    solver: &IkChainSolver,
    run_status: RunStatus,
    caught_up: bool,
    speed_limited: bool,
) {
    // The chain's threshold, world units.
    let threshold = solver.settings.threshold;
    let run = &solver.run;
    // The position first: a best pose within the threshold gave up, with an aim, the angle.
    let position_met = solver.scale * run.best_distance() <= threshold && solver.aim.is_some();
    let met = run_status == RunStatus::Reached;
    status.state = run_state(Some(run_status), !caught_up, met, position_met);
    status.speed_limited = speed_limited;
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
    // The shown pose's too: mid-run, or held back by the speed limit, the solver's last
    // link may point elsewhere than the drawn one.
    status.angle_error = solver
        .aim
        .map(|aim| solver::wrap_angle(aim.heading - solver.shown.iter().sum::<f64>()).abs() as f32);
}

/// Whether a run of `solver`'s chain, with its goals as they stand and `settings` (its
/// frame settings), can run in lanes.
pub(in crate::plugin) fn fits_lanes(
    solver: &IkChainSolver,
    settings: &solver::SolverSettings,
) -> bool {
    settings.method == solver::Method::LimitAware
        && settings.constraints
        && settings.step_fraction >= 1.0
        && (3..=solver::lanes::MAX_LANE_JOINTS).contains(&solver.joints.len())
        && solver.bend == solver::Bend::Free
        && solver.aim.is_none()
        // A weight of 0 or NaN is no posture to a run.
        && (solver.posture.weight.is_nan() || solver.posture.weight <= 0.0)
}

/// An awake chain's iterations: its run goes on up to its budget (`allowance` while paused),
/// at a tick, and once more in the frame for a full-step run.
pub(in crate::plugin) fn iterate_chain(solver: &mut IkChainSolver, allowance: u32) {
    let stands = solver.phase.run_stands();
    let IkChainSolver {
        chain: geometry,
        solved,
        run,
        settings,
        scale,
        joints,
        budget,
        ..
    } = solver;
    let budget = (*budget).min(allowance);
    if budget > 0 && stands && !run.status().is_finished() {
        let settings = frame_settings(settings, *scale, joints.len());
        run.advance(geometry, solved, &settings, budget);
    }
}
