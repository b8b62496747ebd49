//! A body's run each tick and each frame, the shown pose following it, and the joints and
//! statuses written from the pose shown.

use bevy::ecs::change_detection::Tick;
use bevy::ecs::system::SystemChangeTick;
use bevy::math::Affine3A;
use bevy::prelude::*;

use super::build::{self, BodyReader, BodyShape};
use super::watch::Watch;
use super::{IkBody, IkBodyChains, IkBodyRest, IkBodySolver, IkSlider};
use crate::plugin::components::{
    IkChain, IkInvalid, IkJoint, IkRunEnded, IkState, IkStatus, IkTarget,
};
use crate::plugin::display::{animated_base, blended};
use crate::plugin::goals::IkAim;
use crate::plugin::resources::IkControl;
use crate::plugin::settings::IkSettings;
use crate::plugin::solve::read::{run_state, set_invalid};
use crate::plugin::solve::space::{SolveSpace, aim_direction, checked_target};
use crate::plugin::state::{IkJointRest, IkJointShown, later};
use crate::solver::{self, GoalTarget, Point, RunStatus};

impl BodyShape {
    /// Whether `other` is the same body: joints, chains, tree and goals (not the values).
    fn same_shape(&self, other: &Self) -> bool {
        self.joints == other.joints
            && self.chains == other.chains
            && self.body == other.body
            && self.goals == other.goals
            && self.rests == other.rests
            && self.speeds == other.speeds
            && self.soft == other.soft
            && self.constraints == other.constraints
    }
}

/// Measures the body again; a new shape starts the solver afresh from the joints' values,
/// the same one keeps its run, taking any value a game wrote to a joint since the last
/// write. Returns whether the solver must start a new run.
fn refresh(
    commands: &mut Commands,
    (root, members): (Entity, &[Entity]),
    (reader, watch, now): Sight,
    solver: &mut IkBodySolver,
) -> bool {
    // Unchanged since it was last measured or wrote its joints (the body's own writes are
    // not changes): nothing to measure, no edit to take.
    let since = later(solver.checked, solver.wrote, now);
    let measured = !solver.shape.chains.is_empty() || !solver.shape.joints.is_empty();
    solver.checked = now;
    if measured && solver.shape.read.holds(members, watch, (since, now)) {
        return false;
    }
    let shape = build::measure(root, members, (reader, watch), &solver.shape);
    if !shape.same_shape(&solver.shape)
        && let Some(from) = reordering(&solver.shape, &shape)
    {
        carry_over(solver, shape, &from);
        return true;
    }
    if !shape.same_shape(&solver.shape) {
        let old: Vec<Entity> = std::mem::take(&mut solver.shape.joints);
        solver
            .dropped
            .extend(old.into_iter().filter(|j| !shape.joints.contains(j)));
        let mut values = shape.values.clone();
        for (v, joint) in values.iter_mut().zip(&shape.body.joints) {
            if shape.constraints {
                *v = joint.limits.clamp(*v);
            }
        }
        for (&joint, &rest) in shape.joints.iter().zip(&shape.rests) {
            commands
                .entity(joint)
                .try_remove::<(IkJointShown, IkJointRest)>()
                .try_insert(build::rest_component(rest, None, 0.0));
        }
        // What the components hold now (before the limits): the next write puts the held
        // values there, and nothing reads the difference as a game's edit. The shown pose
        // stays where it stands and moves within the limits at the joints' speeds (a limb
        // whose pole took it to the other side crosses over, it does not snap).
        solver.written = shape.values.iter().map(|&v| v as f32).collect();
        solver.shown.clone_from(&shape.values);
        solver.solved = values;
        solver.shape = shape;
        solver.settings = solver::BodySettings {
            constraints: solver.shape.constraints,
            ..solver::BodySettings::default()
        };
        solver.goals.clear();
        solver.goal_chain.clear();
        return true;
    }
    // What is not the shape: the weights, and the sides the poles chose.
    solver.shape.weights = shape.weights;
    solver.shape.bend_signs = shape.bend_signs;
    // A value a game wrote since the body's last write: taken as where the joint stands.
    let mut edited = false;
    for (i, &now) in shape.values.iter().enumerate() {
        if solver.written.get(i).is_some_and(|&w| now as f32 != w) {
            solver.solved[i] = now;
            solver.shown[i] = now;
            solver.written[i] = now as f32;
            edited = true;
        }
    }
    edited
}

/// Where `new` holds the joints and chains of `old` in another order (alike limbs told
/// apart once their targets come, which the chains' order then follows): each new joint's
/// index in `old`.
fn reordering(old: &BodyShape, new: &BodyShape) -> Option<Vec<usize>> {
    let same_sets = old.joints.len() == new.joints.len()
        && old.chains.len() == new.chains.len()
        && new.chains.iter().all(|c| old.chains.contains(c))
        && (old.joints != new.joints || old.chains != new.chains);
    if !same_sets || old.values.len() != old.joints.len() {
        return None;
    }
    new.joints
        .iter()
        .map(|j| old.joints.iter().position(|o| o == j))
        .collect()
}

/// The solver's pose carried over joint by joint into `shape`, the same joints in the order
/// `from` gives (see [`reordering`]), from the run's best as a run that goes on starts: the
/// same numbers as a body whose chains came in that order from the start, whatever order
/// they were spawned in. A value a game wrote since the last write is taken, as ever.
fn carry_over(solver: &mut IkBodySolver, shape: BodyShape, from: &[usize]) {
    if solver.run.status().is_some() && solver.run.best().len() == solver.solved.len() {
        solver.solved.copy_from_slice(solver.run.best());
    }
    let permuted = |v: &[f64]| -> Vec<f64> { from.iter().map(|&o| v[o]).collect() };
    let mut solved = permuted(&solver.solved);
    let mut shown = permuted(&solver.shown);
    let mut written: Vec<f32> = from.iter().map(|&o| solver.written[o]).collect();
    for (i, &now) in shape.values.iter().enumerate() {
        if now as f32 != written[i] {
            (solved[i], shown[i], written[i]) = (now, now, now as f32);
        }
        if shape.constraints {
            solved[i] = shape.body.joints[i].limits.clamp(solved[i]);
        }
    }
    (solver.solved, solver.shown, solver.written) = (solved, shown, written);
    solver.shape = shape;
    solver.goals.clear();
    solver.goal_chain.clear();
}

/// Reads every chain's target (and aim) into the solver's goals, in the body's frame; a
/// chain whose target cannot be read has none this time, and is `Invalid`. Returns how the
/// goals moved from those the run has, if they did.
fn read_goals(root: Entity, reader: &BodyReader, solver: &mut IkBodySolver) -> Option<Moved> {
    let frame = BodyFrame::read(root, reader);
    solver.frame = frame.affine;
    solver.scale = frame.space.map_or(
        f64::from(Vec3::from(frame.affine.matrix3.x_axis).length()),
        |s| s.scale,
    );
    let mut goals = Vec::with_capacity(solver.shape.goals.len());
    let mut goal_chain = Vec::with_capacity(solver.shape.goals.len());
    solver.invalid.clear();
    for c in 0..solver.shape.chains.len() {
        let goal = match frame.space {
            Err(problem) => Err(problem),
            Ok(space) => read_goal(c, root, reader, solver, &space),
        };
        match goal {
            Ok(Some(goal)) => {
                goals.push(goal);
                goal_chain.push(c);
                solver.invalid.push(None);
            }
            Ok(None) => solver.invalid.push(None),
            Err(problem) => solver.invalid.push(Some(problem)),
        }
    }
    let news = if goal_chain != solver.goal_chain {
        Some(Moved::Jumped)
    } else {
        goals_moved(&goals, &solver.goals, solver.shape.body.size())
    };
    solver.goals = goals;
    solver.goal_chain = goal_chain;
    news
}

/// The body's space as the `Transform`s stand (its root's, [`SolveSpace::of`]), or why it
/// cannot be solved in.
struct BodyFrame {
    affine: Affine3A,
    space: Result<SolveSpace, IkInvalid>,
}

impl BodyFrame {
    fn read(root: Entity, reader: &BodyReader) -> Self {
        let affine = reader.world(root).unwrap_or(Affine3A::NAN);
        Self {
            affine,
            space: SolveSpace::of(affine),
        }
    }
}

/// Chain `c`'s goal as its components stand, in the body's frame: `None` without a target,
/// or why it cannot be solved.
fn read_goal(
    c: usize,
    root: Entity,
    reader: &BodyReader,
    solver: &IkBodySolver,
    frame: &SolveSpace,
) -> Result<Option<solver::BodyGoal>, IkInvalid> {
    let mut goal = solver.shape.goals[c]?;
    let (ik, _, aim, ..) = reader
        .chains
        .get(solver.shape.chains[c])
        .map_err(|_| IkInvalid::HierarchyBroken)?;
    let Some(target) = goal_target(ik, root, reader, solver, frame)? else {
        return Ok(None);
    };
    goal.target = match (target, solver.shape.soft[c]) {
        // Eased from where the chain's root joint stands in the solver's pose.
        (GoalTarget::Fixed(p), Some((root, reach, softness)))
            if solver.solved.len() == solver.shape.body.joints.len() =>
        {
            let base = solver.shape.body.point(&solver.solved, root, Point::ZERO);
            GoalTarget::Fixed(solver::soften(base, p, reach, softness / frame.scale))
        }
        _ => target,
    };
    goal.threshold /= frame.scale;
    if let (Some(aim), Some(link)) = (aim, goal.aim) {
        goal.aim = goal_aim(aim, link, reader, frame)?;
    }
    Ok(Some(goal))
}

/// Where a chain's target is, in the body's frame: on a joint of the body that carries it
/// (a grip on a sword the other hand holds), or fixed; `None` without a target.
fn goal_target(
    ik: &IkChain,
    root: Entity,
    reader: &BodyReader,
    solver: &IkBodySolver,
    frame: &SolveSpace,
) -> Result<Option<GoalTarget>, IkInvalid> {
    let target = match ik.target {
        IkTarget::None => return Ok(None),
        IkTarget::Point(p) => GoalTarget::Fixed(checked_target(frame.point(p), Some(p))?),
        IkTarget::Entity(e) => match build::holder(reader, root, &solver.shape.joints, e) {
            Some(joint) => {
                // Its origin at rest in the body's frame, into the joint's frame.
                let rest = reader.relative(root, e).ok_or(IkInvalid::TargetGone)?;
                let (origin, heading) = solver.shape.frames[joint];
                let at = Point::new(f64::from(rest.translation.x), f64::from(rest.translation.y));
                GoalTarget::On {
                    joint,
                    point: solver::turned(at - origin, -heading),
                }
            }
            None => {
                let world = reader.world(e).ok_or(IkInvalid::TargetGone)?;
                let world = Vec3::from(world.translation).truncate();
                GoalTarget::Fixed(checked_target(frame.point(world), Some(world))?)
            }
        },
    };
    if let GoalTarget::On { point, .. } = target {
        checked_target(point, None)?;
    }
    Ok(Some(target))
}

/// The heading a chain's last link (`link` its rest direction) is to take for its aim, in
/// the body's space; `None` when the entity it follows cannot be read.
fn goal_aim(
    aim: &IkAim,
    link: f64,
    reader: &BodyReader,
    frame: &SolveSpace,
) -> Result<Option<f64>, IkInvalid> {
    match aim_direction(aim.direction, |e| reader.world(e)) {
        Some(d) => Ok(Some(solver::wrap_angle(frame.heading(d)? - link))),
        None => Ok(None),
    }
}

/// How the goals moved since the last read: a step of a tenth of the body's `size` or more
/// is a new place to search from; less, a goal tracked (no restarts: they would jump the
/// pose away from the one it has).
fn goals_moved(
    goals: &[solver::BodyGoal],
    before: &[solver::BodyGoal],
    size: f64,
) -> Option<Moved> {
    if goals == before {
        return None;
    }
    let at = |g: &solver::BodyGoal| match g.target {
        GoalTarget::Fixed(p) | GoalTarget::On { point: p, .. } => p,
    };
    let far = goals
        .iter()
        .zip(before)
        .any(|(a, b)| at(a).distance(at(b)) > 0.1 * size || a.aim != b.aim);
    Some(if far { Moved::Jumped } else { Moved::Tracked })
}

/// How a body's goals moved since its run started.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Moved {
    /// A little: the run goes on from where it is, without restarts.
    Tracked,
    /// Far, or other goals: a new search, restarts and all.
    Jumped,
}

/// Runs the body's iterations for this tick or frame: a new run where the goals or the
/// shape changed, then up to `budget` iterations of an unfinished one.
fn advance(
    solver: &mut IkBodySolver,
    body: &IkBody,
    (reshaped, moved): (bool, Option<Moved>),
    budget: u32,
) -> bool {
    let IkBodySolver {
        shape,
        goals,
        solved,
        run,
        settings,
        ..
    } = solver;
    let mut started = false;
    let search = reshaped || moved == Some(Moved::Jumped) || run.status().is_none();
    if search || moved.is_some() {
        settings.restarts = if search { body.restarts } else { 0 };
        // 0 is refused where it is written (`warn_bad_bodies`).
        settings.max_iterations = match body.max_iterations {
            0 => IkBody::DEFAULT_MAX_ITERATIONS,
            n => n,
        };
        // From the best pose so far, not where a search's restart has jumped to.
        if run.status().is_some() && run.best().len() == solved.len() && !reshaped {
            solved.copy_from_slice(run.best());
        }
        if run.start(&shape.body, goals, solved).is_err() {
            return false;
        }
        started = true;
    }
    if budget > 0 && run.status() == Some(RunStatus::Moving) {
        run.advance(&shape.body, goals, solved, settings, budget);
    }
    started
}

/// The iterations a body may run now: its own budget, or while [`IkControl`] pauses, the
/// steps it allows (none in a frame).
fn budget(body: &IkBody, control: &IkControl, steps: u32) -> u32 {
    // 0 is refused where it is written (`warn_bad_bodies`).
    let own = match body.iterations_per_tick {
        0 => IkBody::DEFAULT_ITERATIONS_PER_TICK,
        n => n,
    };
    if control.paused { own.min(steps) } else { own }
}

/// A body whose `iterations_per_tick` or `max_iterations` was set to 0 is told once a
/// write what it runs instead.
pub(super) fn warn_bad_bodies(bodies: Query<(Entity, &IkBody), Changed<IkBody>>) {
    for (root, body) in &bodies {
        if body.iterations_per_tick == 0 {
            warn!(
                "IK body {root}: IkBody::iterations_per_tick = 0 is out of range (a tick runs at \
                 least one iteration; pause with IkControl::paused); running {}",
                IkBody::DEFAULT_ITERATIONS_PER_TICK
            );
        }
        if body.max_iterations == 0 {
            warn!(
                "IK body {root}: IkBody::max_iterations = 0 is out of range (a run takes at \
                 least one iteration); running {}",
                IkBody::DEFAULT_MAX_ITERATIONS
            );
        }
    }
}

/// The fields of a chain's [`IkSettings`] that a body's run does not take, named, where
/// `settings` sets one other than its default.
fn ignored_in_a_body(settings: &IkSettings) -> Vec<&'static str> {
    let default = IkSettings::default();
    let mut fields = Vec::new();
    if settings.method != default.method {
        fields.push("method");
    }
    if settings.damping.to_bits() != default.damping.to_bits() {
        fields.push("damping");
    }
    if settings.step_fraction.to_bits() != default.step_fraction.to_bits() {
        fields.push("step_fraction");
    }
    if settings.max_iterations != default.max_iterations {
        fields.push("max_iterations (IkBody::max_iterations is the body's)");
    }
    if settings.stall_window != default.stall_window {
        fields.push("stall_window");
    }
    if settings.restarts != default.restarts {
        fields.push("restarts (IkBody::restarts is the body's)");
    }
    fields
}

/// A chain of a body whose [`IkSettings`] set what a body's run does not take is told once
/// (again only when those fields change).
pub(super) fn warn_ignored_settings(
    chains: Query<(Entity, Ref<IkChain>, Ref<super::IkChainOf>)>,
    mut told: Local<bevy::platform::collections::HashMap<Entity, Vec<&'static str>>>,
) {
    for (chain, ik, of) in &chains {
        if !(ik.is_changed() || of.is_changed()) {
            continue;
        }
        let fields = ignored_in_a_body(&ik.settings);
        if told.get(&chain) == Some(&fields) {
            continue;
        }
        if !fields.is_empty() {
            warn!(
                "IK chain {chain} is solved in the body {}: its IkSettings' {} do not apply \
                 there (the body's run takes only each chain's threshold and constraints)",
                of.0,
                fields.join(", ")
            );
        }
        told.insert(chain, fields);
    }
}

/// Each tick: every body measured, its goals read, and its run taken on (while paused, by
/// the steps [`IkControl`] allows, which the lone chains then spend too).
pub(super) fn solve_bodies(
    (commands, ticks): (ParallelCommands, SystemChangeTick),
    control: Res<IkControl>,
    mut bodies: Query<BodyItem>,
    (reader, watch): (BodyReader, Watch),
    mut statuses: Query<&mut IkStatus>,
) {
    let budget = |body: &IkBody| budget(body, &control, control.steps);
    let sight = (&reader, &watch, ticks.this_run());
    take_on_all(&commands, &mut bodies, (sight, &mut statuses), budget, None);
    tell_all(&mut bodies, &mut statuses);
}

/// Each frame: the goals read as they stand now (a run taken on where they moved), the shown
/// pose moved towards the solver's best under the speed limits in the frame's time, and
/// every chain's status measured on the pose shown.
pub(super) fn show_bodies(
    (commands, ticks): (ParallelCommands, SystemChangeTick),
    (time, control): (Res<Time>, Res<IkControl>),
    mut bodies: Query<BodyItem>,
    (reader, watch): (BodyReader, Watch),
    mut statuses: Query<&mut IkStatus>,
) {
    let dt = time.delta_secs_f64();
    let budget = |body: &IkBody| budget(body, &control, 0);
    let sight = (&reader, &watch, ticks.this_run());
    take_on_all(
        &commands,
        &mut bodies,
        (sight, &mut statuses),
        budget,
        Some(dt),
    );
    tell_all(&mut bodies, &mut statuses);
}

/// How a body is seen: the hierarchy, the change ticks of what its measure reads, and the
/// tick now.
type Sight<'a, 'w, 's> = (&'a BodyReader<'w, 's>, &'a Watch<'w, 's>, Tick);

/// What the tick's and the frame's systems take of a body.
type BodyItem = (
    Entity,
    &'static IkBody,
    &'static IkBodyChains,
    Option<&'static mut IkBodySolver>,
);

/// Every body taken on ([`take_on`]): those with a solver in parallel (a body's run is
/// its own: nothing it reads or writes is another body's), then in place each new one,
/// its solver inserted and its news told at once.
fn take_on_all(
    commands: &ParallelCommands,
    bodies: &mut Query<BodyItem>,
    (sight, statuses): (Sight, &mut Query<&mut IkStatus>),
    budget: impl Fn(&IkBody) -> u32 + Sync,
    follow_for: Option<f64>,
) {
    bodies
        .par_iter_mut()
        .for_each(|(root, body, members, solver)| {
            if let Some(mut solver) = solver {
                commands.command_scope(|mut commands| {
                    let on = (sight, budget(body), follow_for);
                    take_on(&mut commands, (root, body, members), &mut solver, on);
                });
            }
        });
    for (root, body, members, solver) in bodies.iter_mut() {
        if solver.is_some() {
            continue;
        }
        let mut solver = IkBodySolver::default();
        commands.command_scope(|mut commands| {
            let on = (sight, budget(body), follow_for);
            take_on(&mut commands, (root, body, members), &mut solver, on);
            tell(&mut solver, statuses);
            commands.entity(root).insert(solver);
        });
    }
}

/// Each body's news for its chains' statuses, one body after another: the runs it
/// started, and in a frame every chain's status. (A new body's were told as its solver was
/// made: [`take_on_all`].)
fn tell_all(bodies: &mut Query<BodyItem>, statuses: &mut Query<&mut IkStatus>) {
    for (_, _, _, solver) in bodies.iter_mut() {
        if let Some(mut solver) = solver {
            tell(solver.bypass_change_detection(), statuses);
        }
    }
}

/// The body's news since it was taken on, into its chains' statuses.
fn tell(solver: &mut IkBodySolver, statuses: &mut Query<&mut IkStatus>) {
    if std::mem::take(&mut solver.started) {
        count_runs(solver, statuses);
    }
    if let Some(held) = solver.held.take() {
        write_statuses(solver, held, statuses);
    }
}

/// The part of a tick and a frame they share: the body measured, its goals read, its run
/// taken on; in a frame (`follow_for` its time), the shown pose followed. What its chains'
/// statuses are to be told is kept on the solver ([`tell`]).
fn take_on(
    commands: &mut Commands,
    (root, body, members): (Entity, &IkBody, &IkBodyChains),
    solver: &mut IkBodySolver,
    (sight, budget, follow_for): (Sight, u32, Option<f64>),
) {
    let reshaped = refresh(commands, (root, members.collection()), sight, solver);
    let moved = read_goals(root, sight.0, solver);
    if advance(solver, body, (reshaped, moved), budget) {
        solver.started = true;
    }
    if let Some(dt) = follow_for {
        solver.held = Some(follow(solver, dt));
    }
}

/// A new run for every chain with a goal.
fn count_runs(solver: &IkBodySolver, statuses: &mut Query<&mut IkStatus>) {
    for &c in &solver.goal_chain {
        if let Ok(mut status) = statuses.get_mut(solver.shape.chains[c]) {
            status.runs += 1;
        }
    }
}

/// Moves the shown values towards the run's best and the goals, no joint faster than its
/// speed limit in `dt` ([`solver::BodyFollower`]); returns whether a limit held it back.
fn follow(solver: &mut IkBodySolver, dt: f64) -> bool {
    let IkBodySolver {
        shape,
        goals,
        shown,
        run,
        follower,
        moves,
        ..
    } = solver;
    moves.clear();
    moves.extend(shape.speeds.iter().map(|s| s * dt));
    let best = run.best();
    // A joint outside its limits (a limb whose bend side just changed) crosses over along a
    // straight line in joint space, every joint arriving at once: no pose on the way can
    // keep the goals it met on the wrong side.
    let outside = shape.constraints
        && shown
            .iter()
            .zip(&shape.body.joints)
            .any(|(&v, joint)| !joint.limits.contains(v));
    if outside && best.len() == shown.len() {
        return solver::follow_line(shown, best, |j| moves[j], |_| false) < 1.0;
    }
    follower.follow(&shape.body, goals, shown, best, moves)
}

/// Every chain's status from the pose shown (`held`: a speed held it short of the
/// solver's best).
fn write_statuses(solver: &mut IkBodySolver, held: bool, statuses: &mut Query<&mut IkStatus>) {
    let [mut pose, mut best_pose] = std::mem::take(&mut solver.poses);
    pose.set(&solver.shape.body, &solver.shown);
    let best = (solver.run.best().len() == solver.shape.body.joints.len()).then(|| {
        best_pose.set(&solver.shape.body, solver.run.best());
        &best_pose
    });
    write_statuses_at(solver, (&pose, best), held, statuses);
    solver.poses = [pose, best_pose];
}

/// [`write_statuses`] with the poses measured: the one shown and the run's best.
fn write_statuses_at(
    solver: &IkBodySolver,
    (pose, best): (&solver::BodyPose, Option<&solver::BodyPose>),
    held: bool,
    statuses: &mut Query<&mut IkStatus>,
) {
    let run_status = solver.run.status();
    let outcomes = solver.run.outcomes();
    for (c, &chain) in solver.shape.chains.iter().enumerate() {
        let Ok(mut status) = statuses.get_mut(chain) else {
            continue;
        };
        let mut next = IkStatus {
            runs: status.runs,
            joints: solver.shape.goals[c].map_or(0, |g| g.joints),
            ..IkStatus::default()
        };
        // A chain that has no goal this frame, or none at all.
        let problem = solver.invalid.get(c).copied().flatten();
        if let Some(problem) = problem.or(solver.shape.goals[c].err()) {
            next.state = status.state;
            set_invalid(&mut next, chain, problem);
            status.set_if_neq(next);
            continue;
        }
        let Some(g) = solver.goal_chain.iter().position(|&gc| gc == c) else {
            status.set_if_neq(next);
            continue;
        };
        let goal = &solver.goals[g];
        let (effector, target) = pose.goal_ends(goal);
        let angle = goal
            .aim
            .map(|aim| solver::wrap_angle(aim - pose.heading(goal.joint)).abs());
        let distance = effector.distance(target);
        next.distance = (distance * solver.scale) as f32;
        // The run's best pose is the best for every goal of it (level by level).
        let best_distance = best.map_or(distance, |best| {
            let (effector, target) = best.goal_ends(goal);
            effector.distance(target)
        });
        next.best_distance = (best_distance * solver.scale) as f32;
        next.angle_error = angle.map(|a| a as f32);
        next.iterations = solver.run.iterations();
        next.restarts = solver.run.restarts();
        next.speed_limited = held;
        let met = distance <= goal.threshold && angle.is_none_or(|a| a <= goal.aim_threshold);
        let outcome = outcomes.get(g).copied().unwrap_or_default();
        next.held_by = outcome
            .held_by
            .and_then(|h| solver.goal_chain.get(h))
            .map(|&hc| solver.shape.chains[hc]);
        next.state = run_state(run_status, held, met, distance <= goal.threshold);
        status.set_if_neq(next);
    }
}

/// What the body writes of a joint.
type Written = (
    &'static mut Transform,
    Option<&'static mut IkJoint>,
    Option<&'static mut IkSlider>,
    Option<&'static mut IkBodyRest>,
);

/// The shown values written to the joints: `IkJoint::angle` / `IkSlider::position` and each
/// joint's `Transform` over its rest; joints the body let go of given back their rest.
pub(super) fn write_bodies(
    (mut commands, ticks): (Commands, SystemChangeTick),
    mut bodies: Query<&mut IkBodySolver>,
    mut joints: Query<Written>,
) {
    for mut solver in &mut bodies {
        let solver = &mut *solver;
        // What this writes is the body's own: no edit for its next measure.
        solver.wrote = ticks.this_run();
        for joint in solver.dropped.drain(..) {
            if let Ok((mut transform, _, _, Some(rest))) = joints.get_mut(joint) {
                transform.rotation = rest.rotation;
                transform.translation = rest.translation;
                commands.entity(joint).try_remove::<IkBodyRest>();
            }
        }
        for (i, &entity) in solver.shape.joints.iter().enumerate() {
            let Ok((mut transform, joint, slider, rest)) = joints.get_mut(entity) else {
                continue;
            };
            let value = solver.shown[i];
            let rest_pose = solver.shape.rests[i];
            let weight = solver.shape.weights.get(i).copied().unwrap_or(1.0);
            // The animated pose: the rotation found, where it is not the one written last.
            let base = match rest.as_deref() {
                Some(r) => animated_base(
                    transform.rotation,
                    r.written.map(|(w, _)| w),
                    r.base,
                    rest_pose.0,
                ),
                None => animated_base(transform.rotation, None, 0.0, rest_pose.0),
            };
            let (rotation, translation) = match slider {
                None if weight < 1.0 => {
                    build::written(rest_pose, None, blended(base, value, weight))
                }
                _ => build::written(rest_pose, slider.as_deref(), value),
            };
            if transform.rotation != rotation || transform.translation != translation {
                transform.rotation = rotation;
                transform.translation = translation;
            }
            if let Some(mut rest) = rest {
                let next = build::rest_component(rest_pose, Some((rotation, translation)), base);
                rest.set_if_neq(next);
            }
            let v = value as f32;
            if let Some(mut joint) = joint
                && joint.angle != v
            {
                joint.angle = v;
            }
            if let Some(mut slider) = slider
                && slider.position != v
            {
                slider.position = v;
            }
            solver.written[i] = v;
        }
    }
}

/// [`IkRunEnded`] for every chain of a body whose status has just become finished.
pub(super) fn end_body_runs(
    mut commands: Commands,
    chains: Query<(Entity, Ref<IkStatus>), With<super::IkChainOf>>,
    mut last: Local<bevy::platform::collections::HashMap<Entity, IkState>>,
) {
    for (entity, status) in &chains {
        if !status.is_changed() {
            continue;
        }
        let was = last.insert(entity, status.state);
        if status.state.is_finished() && was != Some(status.state) {
            commands.trigger(IkRunEnded::of(entity, &status));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::Method;

    #[test]
    fn a_body_names_the_settings_it_does_not_take() {
        assert!(ignored_in_a_body(&IkSettings::default()).is_empty());
        let own = IkSettings {
            threshold: 0.5,
            constraints: false,
            ..IkSettings::default()
        };
        assert!(
            ignored_in_a_body(&own).is_empty(),
            "threshold and limits apply"
        );
        let lone = IkSettings {
            method: Method::Ccd,
            restarts: 2,
            ..IkSettings::default()
        };
        let named = ignored_in_a_body(&lone);
        assert_eq!(named.len(), 2, "{named:?}");
        assert!(named[0] == "method" && named[1].starts_with("restarts"));
    }
}
