//! What the solver benchmark and the peer comparison share: the tolerance, the statistics,
//! the timed solve and the reachable targets, so that both judge and time alike.

use std::time::{Duration, Instant};

use bevy_ik2d::solver::{
    Chain, Method, Point, Run, Solve, SolverSettings, SplitMix64, random_pose,
};

/// How many targets a set holds: `ARM_IK_BENCH_TARGETS`, or 10,000.
pub fn target_count() -> usize {
    std::env::var("ARM_IK_BENCH_TARGETS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000)
}

/// A solve counts as reached within this distance, world units.
pub const TOLERANCE: f64 = 1e-4;

/// The `q` quantile of values sorted in ascending order (NaN for none).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// `v` in ascending order.
pub fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

/// `method`'s preset, to the benchmark's tolerance.
pub fn settings(method: Method) -> SolverSettings {
    SolverSettings {
        threshold: TOLERANCE,
        ..SolverSettings::for_method(method)
    }
}

/// One solve from `start` to `target` to its end, reusing `run`'s buffers; the time of the
/// solve alone (setting `angles` to `start` is not timed).
pub fn timed_solve(
    chain: &Chain,
    settings: &SolverSettings,
    run: &mut Run,
    start: &[f64],
    angles: &mut [f64],
    target: Point,
) -> Duration {
    angles.copy_from_slice(start);
    let t0 = Instant::now();
    run.start(chain, angles, target, settings).unwrap();
    run.finish(chain, angles, settings);
    t0.elapsed()
}

/// Targets that can be reached: the tips of uniformly random in-limit poses (the solver
/// benchmark's first set, from the same seed).
pub fn reachable_targets(chain: &Chain, rng: &mut SplitMix64, count: usize) -> Vec<Point> {
    (0..count)
        .map(|_| chain.tip(&random_pose(chain, rng)))
        .collect()
}
