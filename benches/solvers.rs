//! `cargo bench --bench solvers`: solver quality and speed on the report's arm, and the
//! scene's solver system with many arms (the peer comparison against the `k` crate is its
//! own program, `benches/peers`). Prints tables and writes the same figures to
//! `target/bench/solvers.json`.
//!
//! A custom harness rather than criterion: the figures are distributions over 10,000
//! different targets (solve rate, p99 iterations, median and p99 time with failures
//! included, gap to the true optimum), which criterion's one-closure model does not give.
//! Every solver sees the same seeded targets in the same run, so ratios compare like with
//! like on a noisy shared machine. `ARM_IK_BENCH_TARGETS=N` shrinks the sets for a quick look.

// The counting allocator below is the one piece of unsafe code: a GlobalAlloc is unsafe
// to implement, and it only forwards to the system allocator.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

mod common;

use arm_ik::ArmIkPlugin;
use arm_ik::arm_file::ArmFile;
use arm_ik::scene::{
    Arm, SCENE_ITERATIONS_PER_TICK, SolverTiming, file_chain, scene_settings, spawn_arm,
};
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_ik2d::plugin::{IkChain, IkState, IkStatus, IkTarget};
use bevy_ik2d::solver::{
    Aim, Chain, ChainRun, DEFAULT_MAX_SPEED, Limits, Link, Method, Point, Posture, Run, Solve,
    SolverSettings, SplitMix64 as Rng, follow, pose_to_follow, random_pose, resume_from_best,
    wrap_angle,
};
use serde_json::{Value, json};

use common::{TOLERANCE, quantile, reachable_targets, settings, sorted, target_count, timed_solve};

/// Counts heap allocations, to show that solver iterations make none.
struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// One method over a target set: final distances, iterations, times.
struct Outcome {
    distances: Vec<f64>,
    iterations: Vec<f64>,
    micros: Vec<f64>,
    total_iterations: u64,
    total_time: Duration,
    allocations: u64,
}

fn run_method(chain: &Chain, method: Method, targets: &[Point]) -> Outcome {
    let s = settings(method);
    let start = chain.rest_pose(true);
    let mut angles = start.clone();
    let mut run = Run::default();
    let mut out = Outcome {
        distances: Vec::with_capacity(targets.len()),
        iterations: Vec::with_capacity(targets.len()),
        micros: Vec::with_capacity(targets.len()),
        total_iterations: 0,
        total_time: Duration::ZERO,
        allocations: 0,
    };
    // Warm the scratch buffers once; later starts reuse them.
    run.start(chain, &angles, targets[0], &s).unwrap();
    for &target in targets {
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let dt = timed_solve(chain, &s, &mut run, &start, &mut angles, target);
        out.allocations += ALLOCATIONS.load(Ordering::Relaxed) - before;
        out.total_time += dt;
        out.total_iterations += u64::from(run.iterations());
        out.micros.push(dt.as_secs_f64() * 1e6);
        out.iterations.push(f64::from(run.iterations()));
        out.distances.push(chain.tip(&angles).distance(target));
    }
    out
}

/// The true smallest distance to each target under the limits: a dense grid over joint
/// space binned by tip position, then projected gradient descent (independent of the
/// solvers under test) from the grid poses nearest the target.
struct Optimum {
    cell: f64,
    origin: Point,
    cols: usize,
    rows: usize,
    poses: Vec<[f64; 8]>,
    grid: Vec<u32>,
}

const EMPTY: u32 = u32::MAX;

impl Optimum {
    fn build(chain: &Chain) -> Self {
        let n = chain.len();
        assert!(n <= 8, "the reference search handles up to 8 joints");
        let samples: Vec<usize> = chain
            .links
            .iter()
            .map(|l| ((l.limits.max - l.limits.min).to_degrees() / 7.5).ceil() as usize + 1)
            .collect();
        let cell = 0.01;
        let r = chain.reach();
        let origin = Point::new(chain.base.x - r, chain.base.y - r);
        let (cols, rows) = ((2.0 * r / cell) as usize + 1, (2.0 * r / cell) as usize + 1);
        let mut grid = vec![EMPTY; cols * rows];
        let mut poses = Vec::new();
        let mut index = vec![0usize; n];
        let mut angles = [0.0; 8];
        'all: loop {
            for j in 0..n {
                let l = chain.links[j].limits;
                angles[j] = l.min + (l.max - l.min) * index[j] as f64 / (samples[j] - 1) as f64;
            }
            let tip = chain.tip(&angles[..n]);
            let (cx, cy) = (
                ((tip.x - origin.x) / cell) as usize,
                ((tip.y - origin.y) / cell) as usize,
            );
            if cx < cols && cy < rows && grid[cy * cols + cx] == EMPTY {
                grid[cy * cols + cx] = poses.len() as u32;
                poses.push(angles);
            }
            for j in 0..n {
                index[j] += 1;
                if index[j] < samples[j] {
                    continue 'all;
                }
                index[j] = 0;
            }
            break;
        }
        Self {
            cell,
            origin,
            cols,
            rows,
            poses,
            grid,
        }
    }

    fn distance(&self, chain: &Chain, target: Point) -> f64 {
        let n = chain.len();
        let (tx, ty) = (
            (target.x - self.origin.x) / self.cell,
            (target.y - self.origin.y) / self.cell,
        );
        let (cx, cy) = (tx.floor() as i64, ty.floor() as i64);
        // Grow a square ring until it holds poses, then take three rings more.
        let mut candidates: Vec<(f64, u32)> = Vec::new();
        let mut found_at = None;
        let max_ring = (self.cols.max(self.rows) as i64) * 2;
        for ring in 0..max_ring {
            if found_at.is_some_and(|f| ring > f + 3) {
                break;
            }
            for dy in -ring..=ring {
                for dx in -ring..=ring {
                    if dx.abs() != ring && dy.abs() != ring {
                        continue;
                    }
                    let (x, y) = (cx + dx, cy + dy);
                    if x < 0 || y < 0 || x as usize >= self.cols || y as usize >= self.rows {
                        continue;
                    }
                    let id = self.grid[y as usize * self.cols + x as usize];
                    if id != EMPTY {
                        let d = chain.tip(&self.poses[id as usize][..n]).distance(target);
                        candidates.push((d, id));
                        found_at.get_or_insert(ring);
                    }
                }
            }
        }
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut best = candidates.first().map_or(f64::INFINITY, |c| c.0);
        for &(_, id) in candidates.iter().take(8) {
            let mut angles = self.poses[id as usize];
            best = best.min(refine(chain, &mut angles[..n], target));
        }
        best
    }
}

/// Projected gradient descent on ½|T − E|² inside the joint box, with backtracking.
fn refine(chain: &Chain, angles: &mut [f64], target: Point) -> f64 {
    let n = angles.len();
    let mut pivots = vec![Point::ZERO; n];
    let mut columns = vec![Point::ZERO; n];
    let mut trial = angles.to_vec();
    let mut step = 0.1;
    let mut tip = chain.jacobian(angles, &mut pivots, &mut columns);
    let mut f = 0.5 * (target - tip).dot(target - tip);
    for _ in 0..3_000 {
        let e = target - tip;
        let mut accepted = false;
        for _ in 0..40 {
            for i in 0..n {
                // The gradient of ½|T − E|² is −Jᵢ · (T − E).
                trial[i] = chain.links[i]
                    .limits
                    .clamp(angles[i] + step * columns[i].dot(e));
            }
            let t = chain.tip(&trial);
            let ft = 0.5 * (target - t).dot(target - t);
            if ft < f {
                angles.copy_from_slice(&trial);
                let gain = f - ft;
                f = ft;
                tip = chain.jacobian(angles, &mut pivots, &mut columns);
                step *= 2.0;
                accepted = gain > 1e-20;
                break;
            }
            step *= 0.5;
        }
        if !accepted {
            break;
        }
    }
    (2.0 * f).sqrt()
}

fn method_table_row(name: &str, o: &Outcome) -> Value {
    let solved = o.distances.iter().filter(|&&d| d <= TOLERANCE).count();
    let it = sorted(o.iterations.clone());
    let us = sorted(o.micros.clone());
    let mean_it = it.iter().sum::<f64>() / it.len() as f64;
    let ns_per_iteration = o.total_time.as_secs_f64() * 1e9 / o.total_iterations.max(1) as f64;
    println!(
        "  {name:<12} {:>8.2} % {:>9.1} {:>9.0} {:>11.2} {:>11.2} {:>9.1} {:>7}",
        100.0 * solved as f64 / o.distances.len() as f64,
        mean_it,
        quantile(&it, 0.99),
        quantile(&us, 0.5),
        quantile(&us, 0.99),
        ns_per_iteration,
        o.allocations
    );
    json!({
        "method": name,
        "solve_rate": solved as f64 / o.distances.len() as f64,
        "iterations_mean": mean_it,
        "iterations_p99": quantile(&it, 0.99),
        "time_median_us": quantile(&us, 0.5),
        "time_p99_us": quantile(&us, 0.99),
        "ns_per_iteration": ns_per_iteration,
        "heap_allocations_while_solving": o.allocations,
    })
}

/// Wall-clock instants at the plugin's set boundaries in the last fixed tick: before
/// Prepare, after Prepare, after Solve.
#[derive(Resource, Default)]
struct SetStamps([Option<Instant>; 3]);

fn stamp<const K: usize>(mut stamps: ResMut<SetStamps>) {
    stamps.0[K] = Some(Instant::now());
}

/// Milliseconds between consecutive stamps: Prepare, Solve.
fn set_ms(stamps: &SetStamps) -> [f64; 2] {
    let mut out = [f64::NAN; 2];
    for (k, ms) in out.iter_mut().enumerate() {
        if let (Some(a), Some(b)) = (stamps.0[k], stamps.0[k + 1]) {
            *ms = b.saturating_duration_since(a).as_secs_f64() * 1e3;
        }
    }
    out
}

fn ecs_scale(file: &ArmFile, targets: &[Point], arms: usize) -> Value {
    use bevy_ik2d::plugin::IkSystems;
    let mut app = App::new();
    app.add_plugins((MinimalPlugins.set(arm_ik::task_pools()), TransformPlugin))
        .add_plugins(ArmIkPlugin::default())
        .init_resource::<SetStamps>()
        .add_systems(
            FixedUpdate,
            (
                stamp::<0>
                    .after(arm_ik::SceneSystems::Requests)
                    .before(IkSystems::Prepare),
                stamp::<1>
                    .after(IkSystems::Prepare)
                    .before(IkSystems::Solve),
                stamp::<2>.after(IkSystems::Solve),
            ),
        );
    let step = app.world().resource::<Time<Fixed>>().timestep();
    app.insert_resource(TimeUpdateStrategy::ManualDuration(step));
    app.update();
    let point = |t: Point| Vec2::new(t.x as f32, t.y as f32);
    {
        let world = app.world_mut();
        let mut commands = world.commands();
        for i in 1..arms {
            let chain = file_chain(file, Some(point(targets[i % targets.len()])));
            spawn_arm(&mut commands, file, chain, None, false);
        }
        world.flush();
    }
    let mut main = app.world_mut().query_filtered::<&mut IkChain, With<Arm>>();
    if let Some(mut chain) = main.iter_mut(app.world_mut()).next() {
        chain.target = IkTarget::Point(point(targets[0]));
    }
    // The first update also runs no fixed step (zero delta); then one tick per update.
    app.update();
    let mut solver_ms = Vec::new();
    let mut frame_ms = Vec::new();
    let mut sets: [Vec<f64>; 2] = Default::default();
    for _ in 0..30 {
        let t0 = Instant::now();
        app.update();
        frame_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        for (v, ms) in sets
            .iter_mut()
            .zip(set_ms(app.world().resource::<SetStamps>()))
        {
            v.push(ms);
        }
        solver_ms.push(
            app.world()
                .resource::<SolverTiming>()
                .this_frame
                .as_secs_f64()
                * 1e3,
        );
    }
    let moving = app
        .world_mut()
        .query::<&IkStatus>()
        .iter(app.world())
        .filter(|s| s.state == IkState::Moving)
        .count();
    let solver_ms = sorted(solver_ms);
    let frame_ms = sorted(frame_ms);
    let per_tick = quantile(&solver_ms, 0.5);
    let worst = solver_ms.last().copied().unwrap_or(f64::NAN);
    let sets = sets.map(|v| quantile(&sorted(v), 0.5));
    println!(
        "  {arms:>6} {:>12.3} {:>12.3} {:>12.3} {:>12.1} {:>10}   {:.3} / {:.3}",
        per_tick,
        worst,
        quantile(&frame_ms, 0.5),
        per_tick * 1e6 / arms as f64,
        moving,
        sets[0],
        sets[1]
    );
    json!({
        "arms": arms,
        "solver_ms_per_tick_median": per_tick,
        "solver_ms_worst_tick": worst,
        "update_ms_median": quantile(&frame_ms, 0.5),
        "solver_ns_per_arm": per_tick * 1e6 / arms as f64,
        "iterations_per_tick": SCENE_ITERATIONS_PER_TICK,
        "still_moving_after_32_ticks": moving,
        "set_ms_median": {"prepare": sets[0], "solve": sets[1]},
    })
}

/// The FABRIK paper's set-up (Aristidou & Lasenby 2011, Table 1): ten links of length 1,
/// no limits, tolerance 0.01 of a link.
const PAPER_LINKS: usize = 10;
const PAPER_TOLERANCE: f64 = 0.01;

/// The paper's iteration counts (MATLAB on a 2.2 GHz dual core), reachable and unreachable.
fn paper_iterations(method: Method) -> (&'static str, &'static str) {
    match method {
        Method::Fabrik => ("15.5", "67.6"),
        Method::Ccd => ("26.3", "390"),
        Method::Transpose => ("1311", "6549"),
        Method::Dls => ("999 (DLS)", "-"),
        Method::Sdls => ("809 (SVD-DLS)", "-"),
        _ => ("-", "-"),
    }
}

/// Every method on the paper's chain: `count` reachable targets (tips of random poses) and
/// `count` unreachable ones (1.1 to 2 reaches from the base), each from its own random start
/// pose, the same for every method.
fn paper_section(rng: &mut Rng, count: usize) -> Value {
    let chain = Chain {
        base: Point::ZERO,
        links: vec![
            bevy_ik2d::solver::Link {
                length: 1.0,
                limits: bevy_ik2d::solver::Limits::FREE,
            };
            PAPER_LINKS
        ],
    };
    let pose = |rng: &mut Rng| -> Vec<f64> {
        (0..PAPER_LINKS)
            .map(|_| rng.range(-std::f64::consts::PI, std::f64::consts::PI))
            .collect()
    };
    let reach = chain.reach();
    let reachable: Vec<(Vec<f64>, Point)> = (0..count)
        .map(|_| {
            let target = chain.tip(&pose(rng));
            (pose(rng), target)
        })
        .collect();
    let unreachable: Vec<(Vec<f64>, Point)> = (0..count)
        .map(|_| {
            let heading = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
            let r = reach * rng.range(1.1, 2.0);
            (pose(rng), Point::new(r * heading.sin(), r * heading.cos()))
        })
        .collect();
    println!(
        "\n0. the FABRIK paper's set-up: {PAPER_LINKS} links of length 1, no limits, tolerance {PAPER_TOLERANCE}, {count} targets a set, random start poses"
    );
    println!(
        "  {:<12} {:>8} {:>9} {:>8} {:>10} {:>14} | {:>8} {:>9} {:>10} {:>10} {:>7}",
        "method",
        "solved",
        "it mean",
        "it p99",
        "median µs",
        "paper it",
        "it mean",
        "it p99",
        "median µs",
        "gap p99",
        "paper"
    );
    let mut rows = Vec::new();
    for method in Method::ITERATIVE {
        let s = SolverSettings {
            threshold: PAPER_TOLERANCE,
            constraints: false,
            ..SolverSettings::for_method(method)
        };
        let mut run = Run::default();
        let mut angles = vec![0.0; PAPER_LINKS];
        let mut measure = |set: &[(Vec<f64>, Point)]| {
            let (mut it, mut us, mut solved, mut gaps) = (Vec::new(), Vec::new(), 0, Vec::new());
            for (start, target) in set {
                let dt = timed_solve(&chain, &s, &mut run, start, &mut angles, *target);
                let d = chain.tip(&angles).distance(*target);
                solved += usize::from(d <= PAPER_TOLERANCE);
                // The best any pose can do beyond the reach: the straight chain towards it.
                gaps.push(d - bevy_ik2d::solver::out_of_reach(&chain, *target));
                it.push(f64::from(run.iterations()));
                us.push(dt.as_secs_f64() * 1e6);
            }
            (
                sorted(it),
                sorted(us),
                solved as f64 / set.len() as f64,
                sorted(gaps),
            )
        };
        let (it_r, us_r, rate_r, _) = measure(&reachable);
        let (it_u, us_u, _, gap_u) = measure(&unreachable);
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (paper_r, paper_u) = paper_iterations(method);
        println!(
            "  {:<12} {:>6.1} % {:>9.1} {:>8.0} {:>10.2} {:>14} | {:>8.1} {:>9.0} {:>10.2} {:>10.1e} {:>7}",
            method.name(),
            100.0 * rate_r,
            mean(&it_r),
            quantile(&it_r, 0.99),
            quantile(&us_r, 0.5),
            paper_r,
            mean(&it_u),
            quantile(&it_u, 0.99),
            quantile(&us_u, 0.5),
            quantile(&gap_u, 0.99),
            paper_u
        );
        rows.push(json!({
            "method": method.name(),
            "reachable": {
                "solve_rate": rate_r,
                "iterations_mean": mean(&it_r),
                "iterations_p99": quantile(&it_r, 0.99),
                "time_median_us": quantile(&us_r, 0.5),
                "time_mean_us": mean(&us_r),
                "paper_iterations": paper_r,
            },
            "unreachable": {
                "iterations_mean": mean(&it_u),
                "iterations_p99": quantile(&it_u, 0.99),
                "time_median_us": quantile(&us_u, 0.5),
                "time_mean_us": mean(&us_u),
                "gap_above_straight_p99": quantile(&gap_u, 0.99),
                "gap_above_straight_max": gap_u.last().copied().unwrap_or(f64::NAN),
                "paper_iterations": paper_u,
            },
        }));
    }
    println!(
        "  (paper: MATLAB on a 2.2 GHz dual core, so only iteration counts compare; an iteration is one sweep for CCD, one backward and forward pass for FABRIK)"
    );
    json!({
        "links": PAPER_LINKS,
        "tolerance": PAPER_TOLERANCE,
        "targets_per_set": count,
        "methods": rows,
    })
}

/// The report's upper arm and forearm alone (a two-joint limb with their limits), on the
/// tips of random in-limit poses: `two-bone` against `limit-aware`, in three alternating
/// rounds of the whole set; the medians of each round's median time.
fn two_bone_section(arm: &Chain, rng: &mut Rng, count: usize) -> Value {
    let limb = Chain {
        base: arm.base,
        links: arm.links[1..3].to_vec(),
    };
    let targets = reachable_targets(&limb, rng, count);
    println!(
        "\n5. two-bone limbs: the report's upper arm and forearm with their limits, {count} reachable targets, 3 alternating rounds"
    );
    println!(
        "  {:<12} {:>10} {:>9} {:>9} {:>11} {:>11} {:>9} {:>7}",
        "method", "solved", "it mean", "it p99", "median µs", "p99 µs", "ns/iter", "allocs"
    );
    let methods = [Method::TwoBone, Method::LimitAware];
    let mut medians = [Vec::new(), Vec::new()];
    let mut rows = Vec::new();
    for round in 0..3 {
        for (k, &method) in methods.iter().enumerate() {
            let o = run_method(&limb, method, &targets);
            medians[k].push(quantile(&sorted(o.micros.clone()), 0.5));
            if round == 2 {
                rows.push(method_table_row(method.name(), &o));
            }
        }
    }
    let [exact, iterative] = medians.map(|m| quantile(&sorted(m), 0.5));
    println!(
        "  median of round medians: two-bone {exact:.3} µs, limit-aware {iterative:.3} µs ({:.1}× faster)",
        iterative / exact
    );
    json!({
        "methods": rows,
        "two_bone_median_us": exact,
        "limit_aware_median_us": iterative,
    })
}

/// Position-and-angle goals on the report's arm with its limits: the tips and last-link
/// headings of random in-limit poses (so each pair can be met), every method from the rest
/// pose with an aim of threshold 0.01 rad; the share met (both within their thresholds).
fn aim_section(chain: &Chain, rng: &mut Rng, count: usize) -> Value {
    const AIM_THRESHOLD: f64 = 0.01;
    let goals: Vec<(Point, f64)> = (0..count)
        .map(|_| {
            let pose = random_pose(chain, rng);
            (chain.tip(&pose), pose.iter().sum())
        })
        .collect();
    println!(
        "\n6. position and angle together: the report's arm, {count} in-limit poses' tips and last-link headings, angle threshold {AIM_THRESHOLD} rad"
    );
    println!(
        "  {:<12} {:>10} {:>12} {:>9} {:>11} {:>11}",
        "method", "both met", "angle p50°", "it mean", "median µs", "p99 µs"
    );
    let start = chain.rest_pose(true);
    let mut rows = Vec::new();
    for method in Method::ITERATIVE {
        let s = settings(method);
        let mut run = Run::default();
        let mut angles = start.clone();
        let (mut met, mut iterations) = (0usize, 0u64);
        let mut micros = Vec::with_capacity(count);
        let mut angle_errors = Vec::with_capacity(count);
        for &(target, heading) in &goals {
            run.set_aim(Some(Aim {
                heading,
                weight: 1.0,
                threshold: AIM_THRESHOLD,
            }));
            let dt = timed_solve(chain, &s, &mut run, &start, &mut angles, target);
            micros.push(dt.as_secs_f64() * 1e6);
            iterations += u64::from(run.iterations());
            let angle = wrap_angle(heading - angles.iter().sum::<f64>()).abs();
            angle_errors.push(angle);
            if chain.tip(&angles).distance(target) <= s.threshold && angle <= AIM_THRESHOLD {
                met += 1;
            }
        }
        let us = sorted(micros);
        let angle_p50 = quantile(&sorted(angle_errors), 0.5).to_degrees();
        let share = met as f64 / count as f64;
        let mean_it = iterations as f64 / count as f64;
        println!(
            "  {:<12} {:>8.2} % {:>12.3} {:>9.1} {:>11.2} {:>11.2}",
            method.name(),
            100.0 * share,
            angle_p50,
            mean_it,
            quantile(&us, 0.5),
            quantile(&us, 0.99)
        );
        rows.push(json!({
            "method": method.name(),
            "both_met_share": share,
            "angle_error_median_deg": angle_p50,
            "iterations_mean": mean_it,
            "time_median_us": quantile(&us, 0.5),
            "time_p99_us": quantile(&us, 0.99),
        }));
    }
    json!(rows)
}

/// The preferred posture: a chain tracking `count` reachable targets in turn (each run from
/// the pose the last one left), with and without a pull (weight 0.5) towards its rest
/// pose; the solve rate, the mean distance of the final pose from the rest pose (the
/// Euclidean norm of the angle differences), iterations and time. The report's arm, and
/// ten links of length 0.4 within ±1.2 rad.
fn posture_section(arm: &Chain, rng: &mut Rng, count: usize) -> Value {
    let ten = ten_links();
    println!(
        "\n7. preferred posture: {count} reachable targets tracked in turn, pull 0.5 towards the rest pose"
    );
    println!(
        "  {:<22} {:<12} {:>8} {:>10} {:>12} {:>9} {:>11}",
        "chain", "method", "pull", "solved", "rad from it", "it mean", "median µs"
    );
    let mut rows = Vec::new();
    for (name, chain) in [("report's arm", arm), ("10 links, ±1.2 rad", &ten)] {
        let targets = reachable_targets(chain, rng, count);
        let rest = chain.rest_pose(true);
        let pull = Posture {
            weight: 0.5,
            preferred: rest.clone(),
            stiffness: vec![1.0; chain.len()],
        };
        for method in [Method::LimitAware, Method::Dls] {
            let s = settings(method);
            for posture in [None, Some(&pull)] {
                let mut run = Run::default();
                run.set_posture(posture);
                let mut angles = rest.clone();
                let (mut solved, mut away, mut iterations) = (0usize, 0.0, 0u64);
                let mut micros = Vec::with_capacity(count);
                for &target in &targets {
                    let t0 = Instant::now();
                    run.start(chain, &angles, target, &s).unwrap();
                    run.finish(chain, &mut angles, &s);
                    micros.push(t0.elapsed().as_secs_f64() * 1e6);
                    iterations += u64::from(run.iterations());
                    if chain.tip(&angles).distance(target) <= s.threshold {
                        solved += 1;
                    }
                    away += angles
                        .iter()
                        .zip(&rest)
                        .map(|(a, r)| (a - r).powi(2))
                        .sum::<f64>()
                        .sqrt();
                }
                let n = count as f64;
                let median = quantile(&sorted(micros), 0.5);
                let label = if posture.is_some() { "0.5" } else { "off" };
                println!(
                    "  {name:<22} {:<12} {label:>8} {:>8.2} % {:>12.3} {:>9.1} {:>11.2}",
                    method.name(),
                    100.0 * solved as f64 / n,
                    away / n,
                    iterations as f64 / n,
                    median
                );
                rows.push(json!({
                    "chain": name,
                    "method": method.name(),
                    "pull": posture.map_or(0.0, |p| p.weight),
                    "solve_rate": solved as f64 / n,
                    "mean_distance_from_rest_rad": away / n,
                    "iterations_mean": iterations as f64 / n,
                    "time_median_us": median,
                }));
            }
        }
    }
    json!(rows)
}

/// The tracking benchmark's ticks a second.
const TRACKING_HZ: f64 = 60.0;

/// A joint turning more than this in one tick is a jump, radians.
const JUMP: f64 = 0.2;

/// A point on a figure-eight (Gerono's lemniscate) of half-width `half_width` around
/// `centre`, at phase `phase` (one loop per 2π).
fn figure_eight(centre: Point, half_width: f64, phase: f64) -> Point {
    centre
        + Point::new(
            half_width * phase.sin(),
            0.5 * half_width * (2.0 * phase).sin(),
        )
}

/// One chain following a moving target as the plugin moves it, one tick at a time: a new
/// run at each new target from the solver's pose (the best of a run that had not ended), up
/// to `IkChain`'s default 64 iterations, then the shown pose following the run's best at no
/// more than `max_speed` rad/s.
struct Tracking {
    mean_error: f64,
    max_error: f64,
    max_speed: f64,
    jumps: u32,
    median_us: f64,
}

fn track(
    chain: &Chain,
    settings: &SolverSettings,
    max_speed: f64,
    path: impl Fn(f64) -> Point,
    seconds: f64,
) -> Tracking {
    let dt = 1.0 / TRACKING_HZ;
    let ticks = (seconds * TRACKING_HZ).round() as u32;
    // A second at the path's start first, so that the figures are the tracking's, not the
    // first reach from the rest pose.
    let settle = TRACKING_HZ as u32;
    let mut run = ChainRun::default();
    let mut solved = chain.rest_pose(settings.constraints);
    let mut shown = solved.clone();
    let (mut sum, mut max_error, mut fastest, mut jumps) = (0.0, 0.0f64, 0.0f64, 0u32);
    let mut micros = Vec::with_capacity(ticks as usize);
    for tick in 0..settle + ticks {
        let target = path(f64::from(tick.saturating_sub(settle)) * dt);
        let before = shown.clone();
        let t0 = Instant::now();
        if tick == 0 || run.target() != target {
            resume_from_best(&run, &mut solved);
            run.start(chain, &solved, target, settings).unwrap();
        }
        if !run.status().is_finished() {
            run.advance(
                chain,
                &mut solved,
                settings,
                IkChain::DEFAULT_ITERATIONS_PER_TICK,
            );
        }
        let heading_for = pose_to_follow(&run, &solved);
        follow(chain, settings.constraints, &mut shown, heading_for, |_| {
            max_speed * dt
        });
        let elapsed = t0.elapsed();
        if tick < settle {
            continue;
        }
        micros.push(elapsed.as_secs_f64() * 1e6);
        let error = chain.tip(&shown).distance(target);
        sum += error;
        max_error = max_error.max(error);
        let turn = shown
            .iter()
            .zip(&before)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        fastest = fastest.max(turn / dt);
        if turn > JUMP {
            jumps += 1;
        }
    }
    Tracking {
        mean_error: sum / f64::from(ticks),
        max_error,
        max_speed: fastest,
        jumps,
        median_us: quantile(&sorted(micros), 0.5),
    }
}

/// Section 8: every method following a target along a figure-eight at three speeds, at
/// 60 Hz, as the plugin moves a chain with default settings (the speed limit
/// `DEFAULT_MAX_SPEED`); the default method also with the limit lifted. Two paths on each
/// chain: one inside the reach, and one twice as wide around the root joint that leaves the
/// reach on both sides and crosses the side the limits block.
fn tracking_section(arm: &Chain) -> Value {
    let ten = ten_links();
    println!(
        "\n8. tracking: a target along a figure-eight at {TRACKING_HZ} Hz, two loops a speed; jump = a joint turning > {JUMP} rad in a tick"
    );
    println!(
        "  {:<20} {:<6} {:>7} {:<18} {:>10} {:>9} {:>10} {:>6} {:>9}",
        "chain", "path", "loop s", "method", "mean err", "max err", "max rad/s", "jumps", "µs/tick"
    );
    let mut rows = Vec::new();
    for (name, chain) in [("report's arm", arm), ("10 links, ±1.2 rad", &ten)] {
        let reach = chain.reach();
        let base = chain.base;
        let inside = base + Point::new(0.0, 0.55 * reach);
        let paths = [
            ("inside", inside, 0.35 * reach),
            ("beyond", base, 1.2 * reach),
        ];
        for (path_name, centre, half_width) in paths {
            for period in [6.0, 3.0, 1.5] {
                let omega = std::f64::consts::TAU / period;
                let path = |t: f64| figure_eight(centre, half_width, omega * t);
                let mut cases: Vec<(String, SolverSettings, f64)> = Method::ITERATIVE
                    .into_iter()
                    .map(|m| {
                        (
                            m.name().to_owned(),
                            SolverSettings::for_method(m),
                            DEFAULT_MAX_SPEED,
                        )
                    })
                    .collect();
                cases.push((
                    "limit-aware, no limit".to_owned(),
                    SolverSettings::default(),
                    f64::INFINITY,
                ));
                for (method, s, max_speed) in cases {
                    let t = track(chain, &s, max_speed, path, 2.0 * period);
                    println!(
                        "  {name:<20} {path_name:<6} {period:>7.1} {method:<18} {:>10.4} {:>9.4} {:>10.2} {:>6} {:>9.2}",
                        t.mean_error, t.max_error, t.max_speed, t.jumps, t.median_us
                    );
                    rows.push(json!({
                        "chain": name,
                        "path": path_name,
                        "loop_seconds": period,
                        "method": method,
                        "speed_limit_rad_s": if max_speed.is_finite() { json!(max_speed) } else { json!(null) },
                        "mean_error": t.mean_error,
                        "max_error": t.max_error,
                        "max_joint_speed_rad_s": t.max_speed,
                        "jumps": t.jumps,
                        "solver_median_us_a_tick": t.median_us,
                    }));
                }
            }
        }
    }
    json!(rows)
}

/// Ten links of length 0.4 within ±1.2 rad: the longer chain of sections 7 and 8.
fn ten_links() -> Chain {
    Chain {
        base: Point::ZERO,
        links: vec![
            Link {
                length: 0.4,
                limits: Limits {
                    min: -1.2,
                    max: 1.2
                },
            };
            10
        ],
    }
}

/// The same runs as the scene's solver system does for `arms` arms (same chain, targets,
/// settings and iterations a tick), kept in plain vectors and split over `threads` scoped
/// threads: what the machine gives without the ECS, so the ECS figure can be read against it.
fn plain_loop(file: &ArmFile, targets: &[Point], arms: usize, threads: usize) -> f64 {
    let chain = file.chain();
    let (settings, budget) = (
        scene_settings(Method::default()).mended(),
        SCENE_ITERATIONS_PER_TICK,
    );
    let rest = chain.rest_pose(settings.constraints);
    let mut state: Vec<(Vec<f64>, ChainRun)> = (0..arms)
        .map(|i| {
            let mut run = ChainRun::default();
            run.start(&chain, &rest, targets[i % targets.len()], &settings)
                .unwrap();
            (rest.clone(), run)
        })
        .collect();
    let per_thread = arms.div_ceil(threads.max(1));
    let mut ticks = Vec::new();
    for _ in 0..30 {
        let t0 = Instant::now();
        std::thread::scope(|scope| {
            for part in state.chunks_mut(per_thread) {
                let (chain, settings) = (&chain, &settings);
                scope.spawn(move || {
                    for (angles, run) in part {
                        run.advance(chain, angles, settings, budget);
                    }
                });
            }
        });
        ticks.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    quantile(&sorted(ticks), 0.5)
}

/// Section 4: the scene's FixedUpdate solver system with many arms, each its own target;
/// then the same runs for the most arms without the ECS, on one thread and on every core.
fn ecs_section(file: &ArmFile, targets: &[Point]) -> (Vec<Value>, Value) {
    println!(
        "\n4. the IK plugin's systems (IkSystems::Prepare and Solve) per fixed tick, {} iterations a tick, headless",
        SCENE_ITERATIONS_PER_TICK
    );
    println!(
        "  {:>6} {:>12} {:>12} {:>12} {:>12} {:>10}   ms in Prepare / Solve (medians)",
        "arms", "solver ms", "worst tick", "update ms", "ns per arm", "moving"
    );
    let rows = [1, 100, 1_000, 10_000]
        .into_iter()
        .map(|n| ecs_scale(file, targets, n))
        .collect();
    let arms = 10_000;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let one = plain_loop(file, targets, arms, 1);
    let all = plain_loop(file, targets, arms, cores);
    println!(
        "  the same {arms} runs in plain vectors, no ECS: {one:.3} ms a tick on 1 thread, \
         {all:.3} ms on {cores} threads ({:.2}x)",
        one / all
    );
    let plain = json!({
        "arms": arms,
        "ms_per_tick_one_thread_median": one,
        "threads": cores,
        "ms_per_tick_all_threads_median": all,
    });
    (rows, plain)
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument is not supported.
    let count = target_count();
    let file = ArmFile::builtin();
    let chain = file.chain();
    let mut rng = Rng::new(0x5EED_2026);

    println!(
        "arm_ik solver benchmark: the report's arm and limits, {count} targets a set, tolerance {TOLERANCE}"
    );
    println!(
        "machine: {} logical CPUs; one run, every solver on the same seeded targets",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );

    // For a quick look at the many-arms figures alone: no other section, no JSON written.
    if std::env::var_os("ARM_IK_BENCH_TRACKING_ONLY").is_some() {
        let _ = tracking_section(&chain);
        return;
    }
    if std::env::var_os("ARM_IK_BENCH_ECS_ONLY").is_some() {
        let reachable = reachable_targets(&chain, &mut rng, count);
        let _ = ecs_section(&file, &reachable);
        return;
    }

    let paper = paper_section(&mut Rng::new(0xFAB_2011), (count / 10).max(1));

    // 1. Reachable: forward kinematics of uniform in-limit configurations.
    let reachable = reachable_targets(&chain, &mut rng, count);
    println!("\n1. reachable targets, from the rest pose");
    println!(
        "  {:<12} {:>10} {:>9} {:>9} {:>11} {:>11} {:>9} {:>7}",
        "method", "solved", "it mean", "it p99", "median µs", "p99 µs", "ns/iter", "allocs"
    );
    let mut reach_rows = Vec::new();
    for method in Method::ITERATIVE {
        let o = run_method(&chain, method, &reachable);
        reach_rows.push(method_table_row(method.name(), &o));
    }

    // 2. The peer is a program of its own, so that its dependencies stay out of this build.
    println!(
        "\n2. the k crate's JacobianIkSolver on the same targets: cargo run --release --manifest-path benches/peers/Cargo.toml"
    );

    // 3. Any target in the canvas, against the true optimum under the limits.
    let canvas = file.canvas;
    let anywhere: Vec<Point> = (0..count)
        .map(|_| {
            Point::new(
                rng.range(canvas.min.0, canvas.max.0),
                rng.range(canvas.min.1, canvas.max.1),
            )
        })
        .collect();
    let t0 = Instant::now();
    let optimum = Optimum::build(&chain);
    let best: Vec<f64> = anywhere
        .iter()
        .map(|&t| optimum.distance(&chain, t))
        .collect();
    let reachable_share = best.iter().filter(|&&d| d <= TOLERANCE).count() as f64 / count as f64;
    println!(
        "\n3. any target in the canvas: gap above the best known distance (search: {} grid poses + projected gradient, {:.1} s; {:.1} % of targets reachable)",
        optimum.poses.len(),
        t0.elapsed().as_secs_f64(),
        100.0 * reachable_share
    );
    println!(
        "  {:<12} {:>12} {:>12} {:>14} {:>14}",
        "method", "gap mean", "gap p99", "within 1e-3", "beat search"
    );
    // The reference is a pose the search found, so it bounds the true optimum from above;
    // where a method found a closer pose, that one is the better bound. Gaps against the best
    // known are therefore lower bounds on the true gaps, and the tightest this run can give.
    let outcomes: Vec<(Method, Outcome)> = Method::ITERATIVE
        .into_iter()
        .map(|m| (m, run_method(&chain, m, &anywhere)))
        .collect();
    let best_known: Vec<f64> = (0..count)
        .map(|i| {
            outcomes
                .iter()
                .map(|(_, o)| o.distances[i])
                .fold(best[i], f64::min)
        })
        .collect();
    let mut any_rows = Vec::new();
    for (method, o) in &outcomes {
        let gaps: Vec<f64> = o
            .distances
            .iter()
            .zip(&best_known)
            .map(|(d, b)| d - b)
            .collect();
        let below = o
            .distances
            .iter()
            .zip(&best)
            .filter(|(d, b)| **d < **b - 1e-9)
            .count();
        let within = gaps.iter().filter(|&&g| g <= 1e-3).count() as f64 / count as f64;
        let gaps = sorted(gaps);
        let mean = gaps.iter().sum::<f64>() / count as f64;
        println!(
            "  {:<12} {:>12.2e} {:>12.2e} {:>12.2} % {:>14}",
            method.name(),
            mean,
            quantile(&gaps, 0.99),
            100.0 * within,
            below
        );
        any_rows.push(json!({
            "method": method.name(),
            "gap_mean": mean,
            "gap_p99": quantile(&gaps, 0.99),
            "share_within_1e-3": within,
            "targets_closer_than_the_search": below,
        }));
    }

    let (ecs_rows, plain_loop) = ecs_section(&file, &reachable);

    let two_bone = two_bone_section(&chain, &mut rng, count);
    let aimed = aim_section(&chain, &mut rng, count);
    let posture = posture_section(&chain, &mut rng, count);
    let tracking = tracking_section(&chain);

    let report = json!({
        "targets_per_set": count,
        "tolerance": TOLERANCE,
        "logical_cpus": std::thread::available_parallelism().map_or(0, |n| n.get()),
        "fabrik_paper_setup": paper,
        "reachable": reach_rows,
        "any_target": {"reachable_share": reachable_share, "methods": any_rows},
        "two_bone": two_bone,
        "position_and_angle": aimed,
        "posture": posture,
        "tracking": tracking,
        "ecs": ecs_rows,
        "plain_loop_no_ecs": plain_loop,
    });
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench");
    std::fs::create_dir_all(&dir).expect("target/bench can be created");
    let path = dir.join("solvers.json");
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&report).expect("figures serialize"),
    )
    .expect("the figures can be written");
    println!("\nfigures written to {}", path.display());
}
