//! The solver against a peer: the `k` crate's `JacobianIkSolver` on the report's arm, its
//! limits and the reachable targets of `cargo bench --bench solvers` (the same seed), with
//! our `limit-aware` method timed in the same loop so that the ratio of the two medians
//! compares them under the same machine conditions.
//!
//! `cargo run --release --manifest-path benches/peers/Cargo.toml` (`ARM_IK_BENCH_TARGETS=N`
//! shrinks the set). Its own workspace: `k` stays out of the build the project shares.

use std::time::Instant;

#[path = "../../common/mod.rs"]
mod common;

use arm_ik::arm_file::ArmFile;
use bevy_ik2d::solver::{Chain, Method, Point, Run, SolverSettings, SplitMix64 as Rng};
use common::{TOLERANCE, quantile, reachable_targets, settings, sorted, target_count, timed_solve};

/// The `k` crate's chain for the same arm: revolute joints about +z (counter-clockwise),
/// each at the top centre of its parent, the same limits, a fixed tip.
fn k_chain(file: &ArmFile) -> k::SerialChain<f64> {
    use k::nalgebra::{Translation3, Vector3};
    let chain = file.chain();
    let mut nodes: Vec<k::Node<f64>> = Vec::new();
    let mut offset = Translation3::new(chain.base.x, chain.base.y, 0.0);
    for (i, link) in chain.links.iter().enumerate() {
        let node: k::Node<f64> = k::NodeBuilder::new()
            .name(&format!("joint{i}"))
            .joint_type(k::JointType::Rotational {
                axis: Vector3::z_axis(),
            })
            .translation(offset)
            .limits(Some(k::joint::Range::new(link.limits.min, link.limits.max)))
            .finalize()
            .into();
        if let Some(parent) = nodes.last() {
            node.set_parent(parent);
        }
        nodes.push(node);
        offset = Translation3::new(0.0, link.length, 0.0);
    }
    let tip: k::Node<f64> = k::NodeBuilder::new()
        .name("tip")
        .joint_type(k::JointType::Fixed)
        .translation(offset)
        .finalize()
        .into();
    tip.set_parent(nodes.last().expect("the arm has links"));
    k::SerialChain::from_end(&tip)
}

struct KOutcome {
    solved: usize,
    claimed: usize,
    micros: Vec<f64>,
}

/// Our best method timed in the same loop as the peer, in turns of [`SIDE_BY_SIDE_BLOCK`]
/// targets, so that the ratio of the two medians compares them under the same machine
/// conditions (this machine's speed drifts between one section and the next).
struct SideBySide<'a> {
    chain: &'a Chain,
    settings: SolverSettings,
    run: Run,
    start: Vec<f64>,
    angles: Vec<f64>,
    micros: Vec<f64>,
}

impl<'a> SideBySide<'a> {
    fn new(chain: &'a Chain, targets: usize) -> Self {
        let start = chain.rest_pose(true);
        Self {
            chain,
            settings: settings(Method::LimitAware),
            run: Run::default(),
            angles: start.clone(),
            start,
            micros: Vec::with_capacity(targets),
        }
    }

    fn time(&mut self, target: Point) {
        let dt = timed_solve(
            self.chain,
            &self.settings,
            &mut self.run,
            &self.start,
            &mut self.angles,
            target,
        );
        self.micros.push(dt.as_secs_f64() * 1e6);
    }
}

fn run_k(
    file: &ArmFile,
    solver: &k::JacobianIkSolver<f64>,
    targets: &[Point],
    ours: &mut SideBySide,
) -> KOutcome {
    let arm = k_chain(file);
    let chain = file.chain();
    let start = chain.rest_pose(true);
    let constraints = k::Constraints {
        position_z: false,
        rotation_x: false,
        rotation_y: false,
        rotation_z: false,
        ..k::Constraints::default()
    };
    let mut out = KOutcome {
        solved: 0,
        claimed: 0,
        micros: Vec::with_capacity(targets.len()),
    };
    // Alternating in blocks rather than target by target, so that neither runs with the
    // other's data in its caches.
    for block in targets.chunks(SIDE_BY_SIDE_BLOCK) {
        for &target in block {
            ours.time(target);
        }
        for &target in block {
            k_one(&arm, &chain, &start, solver, &constraints, target, &mut out);
        }
    }
    out
}

/// Targets each solver takes in turn before the other's turn, in the peer comparison.
const SIDE_BY_SIDE_BLOCK: usize = 100;

fn k_one(
    arm: &k::SerialChain<f64>,
    chain: &Chain,
    start: &[f64],
    solver: &k::JacobianIkSolver<f64>,
    constraints: &k::Constraints,
    target: Point,
    out: &mut KOutcome,
) {
    use k::InverseKinematicsSolver;
    use k::nalgebra::{Isometry3, Translation3, UnitQuaternion};
    arm.set_joint_positions_clamped(start);
    let pose = Isometry3::from_parts(
        Translation3::new(target.x, target.y, 0.0),
        UnitQuaternion::identity(),
    );
    let t0 = Instant::now();
    let result = solver.solve_with_constraints(arm, &pose, constraints);
    out.micros.push(t0.elapsed().as_secs_f64() * 1e6);
    out.claimed += usize::from(result.is_ok());
    // Judged by the same rule as ours: our forward kinematics of k's angles.
    let angles = arm.joint_positions();
    if chain.tip(&angles).distance(target) <= TOLERANCE {
        out.solved += 1;
    }
}

fn main() {
    let count = target_count();
    let file = ArmFile::builtin();
    let chain = file.chain();
    let reachable = reachable_targets(&chain, &mut Rng::new(0x5EED_2026), count);
    println!("the k crate's JacobianIkSolver on the same targets");
    println!(
        "  {:<34} {:>10} {:>12} {:>11} {:>11}",
        "settings", "solved", "k says ok", "median µs", "p99 µs"
    );
    for (name, solver) in [
        ("default (1e-3, 10 tries)", k::JacobianIkSolver::default()),
        (
            "tuned (1e-4, 100 tries)",
            k::JacobianIkSolver::new(TOLERANCE, 1.0, 0.5, 100),
        ),
    ] {
        let mut ours = SideBySide::new(&chain, count);
        let o = run_k(&file, &solver, &reachable, &mut ours);
        let us = sorted(o.micros);
        let median = quantile(&us, 0.5);
        let best_median = quantile(&sorted(ours.micros), 0.5);
        println!(
            "  {name:<34} {:>8.2} % {:>10.2} % {:>11.2} {:>11.2}   k median / limit-aware median = {:.1} (limit-aware {:.2} µs in the same loop)",
            100.0 * o.solved as f64 / count as f64,
            100.0 * o.claimed as f64 / count as f64,
            median,
            quantile(&us, 0.99),
            median / best_median,
            best_median
        );
    }
}
