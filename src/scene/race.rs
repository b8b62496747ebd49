//! The race: every method solving the main arm's last target from the same start pose, each
//! at its own preset (full steps but for the report's), their distance recorded per
//! iteration for one plot. Off until the inspector asks for it.

use bevy::prelude::*;

use super::{MainArm, race_settings};
use bevy_ik2d::plugin::{IkChain, IkChainSolver, IkStatus, IkSystems};
use bevy_ik2d::solver::{Chain, Method, Point, Run, RunStatus, Solve, SolverSettings};

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<Race>()
        .add_systems(FixedUpdate, race_new_runs.after(IkSystems::Solve));
}

/// The race of the main arm's last run, when enabled.
#[derive(Resource, Debug, Default, Clone)]
pub struct Race {
    /// Whether each new run of the main arm is raced.
    pub enabled: bool,
    /// The run raced (the main arm's `IkStatus::runs`); 0 before any.
    run: u64,
    /// One curve a method, in [`Method::ITERATIVE`]'s order.
    pub curves: Vec<RaceCurve>,
}

/// One method's run in the race.
#[derive(Debug, Clone, PartialEq)]
pub struct RaceCurve {
    /// The method.
    pub method: Method,
    /// (iteration, distance) points: every iteration up to 100, then about a hundred a
    /// decade, and the last.
    pub points: Vec<(u32, f64)>,
    /// How the run ended.
    pub status: RunStatus,
    /// Its best distance.
    pub distance: f64,
    /// Its iterations.
    pub iterations: u32,
}

/// Every method from `start` towards `target` on `chain`, each at its preset with the
/// limits on or off as `base` has them and `base`'s threshold.
pub fn race_methods(
    chain: &Chain,
    start: &[f64],
    target: Point,
    base: &SolverSettings,
) -> Vec<RaceCurve> {
    Method::ITERATIVE
        .iter()
        .map(|&method| {
            let settings = race_settings(method, base);
            let mut angles = start.to_vec();
            let mut run = Run::default();
            let mut points = Vec::new();
            if run.start(chain, &angles, target, &settings).is_ok() {
                points.push((0, run.distance()));
                while !run.iterate(chain, &mut angles, &settings).is_finished() {
                    let i = run.iterations();
                    if i <= 100 || i % (i / 100).max(1) == 0 {
                        points.push((i, run.distance()));
                    }
                }
                points.push((run.iterations(), run.best_distance()));
            }
            RaceCurve {
                method,
                points,
                status: run.status(),
                distance: run.best_distance(),
                iterations: run.iterations(),
            }
        })
        .collect()
}

/// Races each new run of the main arm, from the pose it started from.
fn race_new_runs(
    mut race: ResMut<Race>,
    arms: Query<(&IkChain, &IkChainSolver, &IkStatus), MainArm>,
) {
    if !race.enabled {
        return;
    }
    let Ok((chain, solver, status)) = arms.single() else {
        return;
    };
    if status.runs == race.run {
        return;
    }
    race.run = status.runs;
    race.curves = race_methods(
        solver.exact().chain,
        solver.exact().start,
        solver.exact().target,
        &SolverSettings::from(&chain.settings),
    );
}
