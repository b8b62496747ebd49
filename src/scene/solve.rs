//! The solver systems: requests applied and iterations run in `FixedUpdate`, joint angles
//! written to the links' `Transform`s after the fixed loop.

use std::time::{Duration, Instant};

use bevy::ecs::batching::BatchingStrategy;
use bevy::ecs::change_detection::Tick;
use bevy::ecs::system::SystemChangeTick;
use bevy::prelude::*;

use super::{
    Arm, ArmSolver, Comparison, IkTarget, Joint, JointOf, ResetPose, RestartRun, Retarget,
    TargetMarker,
};
use crate::IkSystems;
use crate::ik;

pub use crate::arm_file::MAX_ITERATIONS_PER_TICK;
use crate::arm_file::SolverFile;

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<IkSettings>()
        .init_resource::<SolverTiming>()
        .init_resource::<SolverControl>()
        .add_systems(First, |mut t: ResMut<SolverTiming>| {
            t.this_frame = Duration::ZERO
        })
        .configure_sets(
            FixedUpdate,
            (IkSystems::ReadTarget, IkSystems::Solve).chain(),
        )
        .configure_sets(
            RunFixedMainLoop,
            IkSystems::WriteBack.in_set(RunFixedMainLoopSystems::AfterFixedMainLoop),
        )
        .init_resource::<JointSync>()
        .add_systems(
            FixedUpdate,
            (read_joint_edits, apply_requests)
                .chain()
                .in_set(IkSystems::ReadTarget),
        )
        .add_systems(
            FixedUpdate,
            (step_solvers, write_joint_angles)
                .chain()
                .in_set(IkSystems::Solve),
        )
        .add_systems(RunFixedMainLoop, write_back.in_set(IkSystems::WriteBack));
}

/// The solver's update rule, as the inspector offers it (see [`ik::Method`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Reflect)]
pub enum SolverMethod {
    /// The report's pseudo-inverse with clamping.
    Report,
    /// Adaptive damped least squares with bounded steps, clamping.
    Dls,
    /// Adaptive damped least squares with limits in the solve and restarts.
    #[default]
    LimitAware,
}

impl SolverMethod {
    /// Every method, in the order the inspector lists them.
    pub const ALL: [Self; 3] = [Self::Report, Self::Dls, Self::LimitAware];

    /// The solver's own method.
    pub fn ik(self) -> ik::Method {
        match self {
            Self::Report => ik::Method::Report,
            Self::Dls => ik::Method::Dls,
            Self::LimitAware => ik::Method::LimitAware,
        }
    }

    /// Name shown to people.
    pub fn label(self) -> &'static str {
        self.ik().name()
    }
}

/// The solver settings the inspector edits (lengths in world units).
#[derive(Resource, Debug, Clone, Copy, PartialEq, Reflect)]
#[reflect(Resource)]
pub struct IkSettings {
    /// The update rule.
    pub method: SolverMethod,
    /// `limit-aware` only: restarts from other poses allowed after a stall.
    pub restarts: u32,
    /// Damping λ of the right inverse, world units; 0 is the report's undamped method.
    pub damping: f64,
    /// Share of the remaining error each iteration asks for, in (0, 1]; the report's 0.01.
    pub step_fraction: f64,
    /// Distance at which a run counts as reached, world units.
    pub threshold: f64,
    /// Iterations after which a run ends best effort.
    pub max_iterations: u32,
    /// Iterations without enough improvement after which a run ends best effort (see
    /// [`ik::ANIMATED_STALL_SHARE`]); 0 = never.
    pub stall_window: u32,
    /// Iterations run per fixed tick (64 ticks a second), at most [`MAX_ITERATIONS_PER_TICK`].
    pub iterations_per_tick: u32,
    /// Whether joint limits are applied.
    pub constraints: bool,
    /// Blend the display between fixed ticks (off shows the raw fixed steps).
    pub smoothing: bool,
}

impl Default for IkSettings {
    /// The best method, animated: the report's 1/100 step fraction, so that a retarget across
    /// the canvas takes about 1.5 s at 8 iterations a tick.
    fn default() -> Self {
        let s = ik::SolverSettings::for_method(ik::Method::LimitAware);
        Self {
            method: SolverMethod::LimitAware,
            restarts: s.restarts,
            damping: s.damping,
            step_fraction: 0.01,
            threshold: s.threshold,
            max_iterations: s.max_iterations,
            stall_window: 200,
            iterations_per_tick: 8,
            constraints: s.constraints,
            smoothing: true,
        }
    }
}

impl IkSettings {
    /// The report's method exactly, animated as in the report (1/100 steps).
    pub fn report() -> Self {
        let s = ik::SolverSettings::report();
        Self {
            method: SolverMethod::Report,
            restarts: s.restarts,
            damping: s.damping,
            step_fraction: s.step_fraction,
            threshold: s.threshold,
            max_iterations: s.max_iterations,
            stall_window: s.stall_window,
            ..Self::default()
        }
    }
}

impl IkSettings {
    /// The settings as the solver takes them, with every out-of-range value mended
    /// (NaN or negative damping and threshold become 0, the step fraction is kept in
    /// (0, 1]), so that nothing typed into the inspector can break a run.
    pub fn solver(&self) -> ik::SolverSettings {
        let non_negative = |v: f64| if v.is_finite() && v > 0.0 { v } else { 0.0 };
        let step_fraction = if self.step_fraction.is_finite() && self.step_fraction > 0.0 {
            self.step_fraction.min(1.0)
        } else {
            ik::SolverSettings::default().step_fraction
        };
        ik::SolverSettings {
            method: self.method.ik(),
            restarts: self.restarts,
            damping: non_negative(self.damping),
            step_fraction,
            threshold: non_negative(self.threshold),
            max_iterations: self.max_iterations,
            stall_window: self.stall_window,
            constraints: self.constraints,
        }
    }

    /// The settings as an arm file saves them.
    pub fn to_file(&self) -> SolverFile {
        SolverFile {
            method: self.method.label().to_owned(),
            damping: self.damping,
            step_fraction: self.step_fraction,
            threshold: self.threshold,
            max_iterations: self.max_iterations,
            stall_window: self.stall_window,
            restarts: self.restarts,
            iterations_per_tick: self.iterations_per_tick,
            constraints: self.constraints,
        }
    }

    /// These settings with those of a (validated) arm file; smoothing is the scene's own.
    pub fn with_file(&self, file: &SolverFile) -> Self {
        let method = SolverMethod::ALL
            .into_iter()
            .find(|m| m.label() == file.method)
            .unwrap_or(self.method);
        Self {
            method,
            damping: file.damping,
            step_fraction: file.step_fraction,
            threshold: file.threshold,
            max_iterations: file.max_iterations,
            stall_window: file.stall_window,
            restarts: file.restarts,
            iterations_per_tick: file.iterations_per_tick,
            constraints: file.constraints,
            smoothing: self.smoothing,
        }
    }

    /// Iterations per tick within `1..=MAX_ITERATIONS_PER_TICK`.
    pub fn budget(&self) -> u32 {
        self.iterations_per_tick.clamp(1, MAX_ITERATIONS_PER_TICK)
    }
}

/// Copies the joints' angles and limits into the solver (limits enforced when on).
fn gather(arm: &Arm, solver: &mut ArmSolver, joints: &Query<&Joint>, constraints: bool) {
    for (index, entity) in arm.links.iter().enumerate() {
        if let Ok(joint) = joints.get(*entity) {
            take_joint(solver, index, joint, constraints);
        }
    }
}

/// Copies one joint's angle and limits into its place in the solver.
fn take_joint(solver: &mut ArmSolver, index: usize, joint: &Joint, constraints: bool) {
    let (Some(link), Some(angle)) = (
        solver.chain.links.get_mut(index),
        solver.angles.get_mut(index),
    ) else {
        return;
    };
    link.limits = joint.limits();
    *angle = if constraints {
        link.limits.clamp(joint.angle)
    } else if joint.angle.is_finite() {
        joint.angle
    } else {
        0.0
    };
}

/// The change tick at which [`write_joint_angles`] last ran: a joint changed after it was
/// edited by something else (the inspector, reflection, another system).
#[derive(Resource, Debug, Default)]
struct JointSync {
    written: Tick,
}

/// Copies the joints edited since the solver last wrote them into their arms' solvers (all
/// of them when the settings change, e.g. limits switched on), instead of looking every
/// joint up through its arm each tick. The scan of change ticks is sequential: about 0.3 ms
/// for 50,000 joints here, and a parallel one was slower (its tasks cost more than they
/// save).
fn read_joint_edits(
    sync: Res<JointSync>,
    ticks: SystemChangeTick,
    settings: Res<IkSettings>,
    joints: Query<(&JointOf, Ref<Joint>)>,
    mut arms: Query<&mut ArmSolver>,
    mut timing: ResMut<SolverTiming>,
) {
    let started = Instant::now();
    let everything = settings.is_changed();
    for (of, joint) in &joints {
        let edited = joint
            .last_changed()
            .is_newer_than(sync.written, ticks.this_run());
        if (everything || edited)
            && let Ok(mut solver) = arms.get_mut(of.arm)
        {
            take_joint(&mut solver, of.index, &joint, settings.constraints);
        }
    }
    timing.this_frame += started.elapsed();
}

/// Copies the solver's angles back into the joints (touching only those that changed).
fn scatter(arm: &Arm, angles: &[f64], joints: &mut Query<&mut Joint>) {
    for (entity, &angle) in arm.links.iter().zip(angles) {
        if let Ok(mut joint) = joints.get_mut(*entity)
            && joint.angle != angle
        {
            joint.angle = angle;
        }
    }
}

/// What applying a request touches on each arm.
type ArmRequestData = (
    &'static Arm,
    &'static mut IkTarget,
    &'static mut ArmSolver,
    Option<&'static mut RunHistory>,
    Option<&'static Comparison>,
);

/// Applies retarget, restart and reset requests: each starts a new run.
fn apply_requests(
    mut retargets: MessageReader<Retarget>,
    mut restarts: MessageReader<RestartRun>,
    mut resets: MessageReader<ResetPose>,
    settings: Res<IkSettings>,
    mut arms: Query<ArmRequestData>,
    mut joints: Query<&mut Joint>,
    mut timing: ResMut<SolverTiming>,
) {
    let started = Instant::now();
    let new_target = retargets
        .read()
        .map(|r| r.target)
        .filter(|t| t.is_finite())
        .last();
    let restart = restarts.read().count() > 0;
    let reset = resets.read().count() > 0;
    if new_target.is_none() && !restart && !reset {
        timing.this_frame += started.elapsed();
        return;
    }
    // Main arms first: a comparison arm starts each run from the main arm's pose.
    let mut main_start: Option<Vec<f64>> = None;
    let mut order: Vec<_> = arms.iter_mut().collect();
    order.sort_by_key(|item| item.4.is_some());
    for (arm, mut target, mut solver, history, comparison) in order {
        let solver_settings = match comparison {
            Some(c) => settings.compared_with(c.method).solver(),
            None => settings.solver(),
        };
        if let Some(t) = new_target {
            target.0 = t;
        }
        if comparison.is_some()
            && let Some(start) = &main_start
            && start.len() == arm.links.len()
        {
            for (entity, &angle) in arm.links.iter().zip(start) {
                if let Ok(mut joint) = joints.get_mut(*entity) {
                    joint.angle = angle;
                }
            }
        }
        if reset {
            for entity in &arm.links {
                if let Ok(mut joint) = joints.get_mut(*entity) {
                    joint.angle = joint.limits().clamp(0.0);
                }
            }
        }
        let solver = &mut *solver;
        gather(
            arm,
            solver,
            &joints.as_readonly(),
            solver_settings.constraints,
        );
        scatter(arm, &solver.angles, &mut joints);
        solver.previous.clone_from(&solver.angles);
        if comparison.is_none() {
            main_start = Some(solver.angles.clone());
        }
        let goal = ik::Point::new(target.0.x as f64, target.0.y as f64);
        solver.runs_started += 1;
        // Targets were filtered to finite points above.
        let _ = solver
            .run
            .start(&solver.chain, &solver.angles, goal, &solver_settings);
        if let Some(mut history) = history {
            history.begin(solver.run.distance());
        }
    }
    timing.this_frame += started.elapsed();
}

/// Pause and single-step, for watching a run iteration by iteration.
#[derive(Resource, Debug, Default, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Resource)]
pub struct SolverControl {
    /// While paused no iterations run, except those asked for by `steps`.
    pub paused: bool,
    /// Iterations still to run while paused (one per press of `.`).
    pub steps: u32,
}

/// Most points a run's convergence history keeps; beyond, every other point is dropped.
pub const HISTORY_POINTS: usize = 4_096;

/// Distance against iteration for an arm's current run and the one before, for the plot.
#[derive(Component, Debug, Default, Clone, PartialEq)]
pub struct RunHistory {
    /// (iteration, distance in world units) of the current run, from its start.
    pub current: Vec<(u32, f64)>,
    /// The same for the previous run.
    pub previous: Vec<(u32, f64)>,
}

/// Points each of a history's two buffers holds from the start: a run of 1,000 animated
/// iterations records about 130 (one a tick), so most runs never grow them — with many arms
/// they would otherwise all grow in the same ticks.
const HISTORY_RESERVE: usize = 256;

impl RunHistory {
    /// An empty history with room for a typical run in both buffers.
    pub fn new() -> Self {
        Self {
            current: Vec::with_capacity(HISTORY_RESERVE),
            previous: Vec::with_capacity(HISTORY_RESERVE),
        }
    }

    /// Begins a new run's history at `distance`; the current one becomes the previous (the
    /// buffers swap, so neither is given up).
    pub fn begin(&mut self, distance: f64) {
        std::mem::swap(&mut self.previous, &mut self.current);
        self.current.clear();
        self.current.push((0, distance));
    }

    /// Adds a point, thinning the history when it grows past [`HISTORY_POINTS`].
    pub fn record(&mut self, iteration: u32, distance: f64) {
        if self.current.last().is_some_and(|&(i, _)| i == iteration) {
            return;
        }
        if self.current.len() >= HISTORY_POINTS {
            let mut keep = false;
            self.current.retain(|_| {
                keep = !keep;
                keep
            });
        }
        self.current.push((iteration, distance));
    }
}

/// Wall-clock time spent in the solver systems (edits and requests read, iterations run,
/// joints written), for the frame-time and many-arms figures.
#[derive(Resource, Debug, Default, Clone, Copy)]
pub struct SolverTiming {
    /// Summed over this frame's fixed ticks.
    pub this_frame: Duration,
}

/// How the parallel solver systems split their work: several batches a thread, so that when
/// a shared machine holds one core back, the others take its batches (with one batch a
/// thread the tick waits for the late one), but no batch smaller than `min`, so that a
/// batch is worth the task it costs.
fn batches(min: usize) -> BatchingStrategy {
    BatchingStrategy::new()
        .batches_per_thread(8)
        .min_batch_size(min)
}

/// Runs this tick's iterations on every arm, arms in parallel.
fn step_solvers(
    settings: Res<IkSettings>,
    mut timing: ResMut<SolverTiming>,
    mut control: ResMut<SolverControl>,
    mut arms: Query<(&mut ArmSolver, Option<&mut RunHistory>, Option<&Comparison>)>,
) {
    let started = Instant::now();
    let main_settings = settings.solver();
    let budget = if control.paused {
        let steps = control.steps.min(settings.budget());
        control.steps -= steps;
        steps
    } else {
        settings.budget()
    };
    arms.par_iter_mut().batching_strategy(batches(16)).for_each(
        |(mut solver, history, comparison)| {
            let solver_settings = match comparison {
                Some(c) => settings.compared_with(c.method).solver(),
                None => main_settings,
            };
            let solver = &mut *solver;
            solver.previous.clone_from(&solver.angles);
            let ArmSolver {
                chain, angles, run, ..
            } = solver;
            if run.advance(chain, angles, &solver_settings, budget) > 0
                && let Some(mut history) = history
            {
                history.record(run.iterations(), run.distance());
            }
        },
    );
    timing.this_frame += started.elapsed();
}

/// Copies each arm's solved angles into its joints (touching only those that changed), and
/// notes the tick for [`read_joint_edits`]. An arm's links are spawned together, so they
/// mostly come one after another: each batch keeps the last arm it looked up.
fn write_joint_angles(
    mut timing: ResMut<SolverTiming>,
    mut sync: ResMut<JointSync>,
    ticks: SystemChangeTick,
    arms: Query<&ArmSolver>,
    mut joints: Query<(&JointOf, &mut Joint)>,
) {
    let started = Instant::now();
    joints
        .par_iter_mut()
        .batching_strategy(batches(256))
        .for_each_init(
            || None::<(Entity, &ArmSolver)>,
            |last, (of, mut joint)| {
                let solver = match *last {
                    Some((arm, solver)) if arm == of.arm => solver,
                    _ => match arms.get(of.arm) {
                        Ok(solver) => last.insert((of.arm, solver)).1,
                        Err(_) => return,
                    },
                };
                if let Some(&angle) = solver.angles.get(of.index)
                    && joint.angle != angle
                {
                    joint.angle = angle;
                }
            },
        );
    sync.written = ticks.this_run();
    timing.this_frame += started.elapsed();
}

/// Writes each link's rotation from its joint angle, blended between the last two fixed
/// steps when smoothing is on, and places each target marker.
fn write_back(
    time: Res<Time<Fixed>>,
    settings: Res<IkSettings>,
    arms: Query<(&Arm, &ArmSolver)>,
    targets: Query<&IkTarget>,
    mut links: Query<(&Joint, &mut Transform), Without<TargetMarker>>,
    mut markers: Query<(&TargetMarker, &mut Transform)>,
) {
    let blend = if settings.smoothing {
        time.overstep_fraction_f64()
    } else {
        1.0
    };
    for (arm, solver) in &arms {
        for (i, entity) in arm.links.iter().enumerate() {
            let Ok((joint, mut transform)) = links.get_mut(*entity) else {
                continue;
            };
            let current = joint.angle;
            let before = solver.previous.get(i).copied().unwrap_or(current);
            let shown = before + (current - before) * blend;
            let rotation = Quat::from_rotation_z(-(shown as f32));
            if transform.rotation != rotation {
                transform.rotation = rotation;
            }
        }
    }
    for (marker, mut transform) in &mut markers {
        if let Ok(target) = targets.get(marker.arm) {
            let at = target.0.extend(transform.translation.z);
            if transform.translation != at {
                transform.translation = at;
            }
        }
    }
}
