//! The playground's side of solving: its requests turned into edits of the arms' chain and
//! joint components before the plugin reads them, the convergence history recorded, the
//! solver's time measured, and the target marker placed.

use std::time::{Duration, Instant};

use bevy::prelude::*;

use super::{
    Arm, Comparison, MainArm, ResetPose, RestartRun, Retarget, SceneSystems, TargetMarker,
    rest_angle,
};
use bevy_ik2d::plugin::{IkChain, IkChainSolver, IkJoint, IkStatus, IkSystems, IkTarget};

pub use crate::arm_file::MAX_ITERATIONS_PER_TICK;

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<SolverTiming>()
        .add_systems(First, |mut t: ResMut<SolverTiming>| {
            t.this_frame = Duration::ZERO
        })
        .configure_sets(
            FixedUpdate,
            SceneSystems::Requests.before(IkSystems::Prepare),
        )
        .add_systems(
            FixedUpdate,
            (
                apply_requests.in_set(SceneSystems::Requests),
                record_histories.after(IkSystems::Solve),
            ),
        )
        .add_systems(
            PostUpdate,
            (
                (|mut t: ResMut<SolverTiming>| t.start()).before(IkSystems::Frame),
                (|mut t: ResMut<SolverTiming>| t.stop())
                    .after(IkSystems::Frame)
                    .before(IkSystems::Display),
            ),
        )
        .add_systems(Update, place_target_marker);
}

/// The playground's arms, main first: their chain, its solver state, and whether each is
/// the comparison arm.
type Arms<'w, 's> = Query<
    'w,
    's,
    (
        &'static mut IkChain,
        Option<&'static IkChainSolver>,
        Has<Comparison>,
    ),
    With<Arm>,
>;

/// Applies retarget, restart and reset requests to every arm: the target is set, a reset
/// puts every joint at rest, and the comparison arm starts from the main arm's pose. The
/// plugin sees the edits in the same tick and starts the new runs. (The first of the
/// solver systems: it starts the tick's [`SolverTiming`].)
fn apply_requests(
    mut timing: ResMut<SolverTiming>,
    mut retargets: MessageReader<Retarget>,
    mut restarts: MessageReader<RestartRun>,
    mut resets: MessageReader<ResetPose>,
    mut arms: Arms,
    mut joints: Query<&mut IkJoint>,
) {
    let new_target = retargets
        .read()
        .map(|r| r.target)
        .filter(|t| t.is_finite())
        .last();
    let restart = restarts.read().count() > 0;
    let reset = resets.read().count() > 0;
    timing.start();
    if new_target.is_none() && !restart && !reset {
        return;
    }
    let main_joints: Vec<Entity> = arms
        .iter()
        .find(|(_, _, compared)| !compared)
        .and_then(|(_, solver, _)| solver.map(|s| s.joints().to_vec()))
        .unwrap_or_default();
    if reset {
        for (_, solver, _) in &arms {
            for &entity in solver.map_or(&[][..], IkChainSolver::joints) {
                if let Ok(mut joint) = joints.get_mut(entity) {
                    joint.angle = rest_angle(&joint);
                }
            }
        }
    }
    let main_pose: Vec<f32> = main_joints
        .iter()
        .filter_map(|&e| joints.get(e).ok().map(|j| j.angle))
        .collect();
    for (mut chain, solver, compared) in &mut arms {
        if let Some(target) = new_target {
            chain.target = IkTarget::Point(target);
        }
        let Some(solver) = solver else {
            continue;
        };
        // Every request starts a new run, even one that changes nothing the plugin reads.
        if let Some(&first) = solver.joints().first()
            && let Ok(mut joint) = joints.get_mut(first)
        {
            joint.set_changed();
        }
        if compared && main_pose.len() == solver.joints().len() {
            for (&entity, &angle) in solver.joints().iter().zip(&main_pose) {
                if let Ok(mut joint) = joints.get_mut(entity) {
                    joint.angle = angle;
                }
            }
        }
    }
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
    /// The run (by the chain's count of runs started) the current history is of.
    run: u64,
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
            run: 0,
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

/// A history begins at the distance each new run started from, and each tick that
/// iterated adds its last point. (The last of the solver systems: it ends the tick's
/// [`SolverTiming`].)
fn record_histories(
    mut timing: ResMut<SolverTiming>,
    mut arms: Query<(&IkChainSolver, &IkStatus, &mut RunHistory)>,
) {
    for (solver, status, mut history) in &mut arms {
        if status.runs != history.run {
            history.run = status.runs;
            let run = solver.exact();
            history.begin(run.chain.tip(run.start).distance(run.target));
        }
        // The solver's own count: the status describes the frame's pose, written after
        // this tick.
        let run = solver.exact();
        if history
            .current
            .last()
            .is_some_and(|&(i, _)| i != run.iterations)
        {
            history.record(run.iterations, run.distance);
        }
    }
    timing.stop();
}

/// Wall-clock time spent in the solver systems (the playground's requests, the plugin's
/// sets from reading the chains to the end of the tick, and the frame's step), for the
/// frame-time and many-arms figures.
#[derive(Resource, Debug, Default, Clone, Copy)]
pub struct SolverTiming {
    /// Summed over this frame's fixed ticks and its frame step.
    pub this_frame: Duration,
    started: Option<Instant>,
}

impl SolverTiming {
    fn start(&mut self) {
        self.started = Some(Instant::now());
    }

    fn stop(&mut self) {
        if let Some(started) = self.started.take() {
            self.this_frame += started.elapsed();
        }
    }
}

/// Puts the star where the main arm reaches.
fn place_target_marker(
    arms: Query<&IkChain, MainArm>,
    mut markers: Query<&mut Transform, With<TargetMarker>>,
) {
    let Some(target) = arms.iter().next().and_then(super::target_point) else {
        return;
    };
    for mut transform in &mut markers {
        let at = target.extend(transform.translation.z);
        if transform.translation != at {
            transform.translation = at;
        }
    }
}
