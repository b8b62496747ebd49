//! `cargo bench --bench body`: a body's goals solved together against each chain solved
//! alone, one after another, the way Spine's constraint order, Unity's `IKManager2D` list
//! and Godot's modification stack solve them.
//!
//! Two bodies (`bevy_ik2d::solver::figure`):
//! - **torso**: two spine joints (±0.5 rad) carrying two three-joint arms, both hands at
//!   one level;
//! - **figure**: a pelvis that slides (−60 to +5), two spine joints, two three-joint arms and
//!   two two-joint legs, 13 degrees of freedom; feet at level 0, hands at level 1.
//!
//! Each goal set is the limbs' ends of a random pose within every limit, so that every set
//! can be met. **together**: one run over every goal from the rest pose, spawned
//! **straight** (every elbow and knee on its one-way limit) or **bent** (elbows 0.8 rad,
//! knees −0.8); **no restarts**: the same run with none, as a tracking tick runs it. **in order**: each
//! chain (its end up to the root, its joints only) solved alone to its end from where the
//! chain before left the body, feet first, then the hands, left before right; once ("1
//! pass", one frame of an engine) and ten times over (ten frames on the same goals); and for
//! the torso, **lone chains**: a joint in one chain only, as the plugin solves chains outside a
//! body (the first hand's chain has the spine, the second only its arm). A goal
//! is met within 0.01 units (the body is about 200 tall). Then the warm case: the same body
//! following its goal sets as they move 1 unit a tick, each tick's run starting from the last
//! tick's pose, from the straight rest pose; with the run's restarts, without them, and in
//! order.
//!
//! Last, the plugin's rows ([`plugin`]): whole updates of 1, 10, 100 and 1,000 figures
//! tracking against the same world without the IK.
//!
//! `ARM_IK_BODY_SETS=N` sets the number of goal sets (default 1,000);
//! `ARM_IK_BODY_FIGURES=1,100` the plugin rows' figure counts (empty: none).

use std::time::Instant;

#[path = "../crates/bevy_ik2d/tests/plugin/harness/mod.rs"]
mod harness;
#[path = "body/plugin.rs"]
mod plugin;
#[path = "common/updates.rs"]
mod updates;

use bevy_ik2d::solver::figure::{self, Figure};
use bevy_ik2d::solver::{BodyGoal, BodyRun, BodySettings, GoalTarget, Point, SplitMix64};

const THRESHOLD: f64 = 0.01;

/// What one way of solving did over the goal sets.
#[derive(Default)]
struct Tally {
    met: usize,
    sets: usize,
    /// Each goal's final distance, goal by goal.
    residuals: Vec<Vec<f64>>,
    iterations: Vec<f64>,
    micros: Vec<f64>,
}

impl Tally {
    fn add(&mut self, distances: &[f64], iterations: u32, micros: f64) {
        self.sets += 1;
        if distances.iter().all(|&d| d <= THRESHOLD) {
            self.met += 1;
        }
        self.residuals.resize(distances.len(), Vec::new());
        for (r, &d) in self.residuals.iter_mut().zip(distances) {
            r.push(d);
        }
        self.iterations.push(f64::from(iterations));
        self.micros.push(micros);
    }

    fn print(&mut self, body: &str, way: &str, names: &[&str]) {
        let share = 100.0 * self.met as f64 / self.sets.max(1) as f64;
        let residuals: Vec<String> = self
            .residuals
            .iter_mut()
            .zip(names)
            .map(|(r, name)| {
                format!(
                    "{name} {:.3}/{:.2}",
                    quantile(r, 0.99),
                    r.iter().copied().fold(0.0, f64::max)
                )
            })
            .collect();
        println!(
            "  {body:<7} {way:<27} {:>5}/{:<5} {share:>6.1} % {:>8.1} {:>8.1} {:>9.1} {:>9.1}   {}",
            self.met,
            self.sets,
            mean(&self.iterations),
            quantile(&mut self.iterations, 0.99),
            quantile(&mut self.micros, 0.5),
            quantile(&mut self.micros, 0.99),
            residuals.join("  ")
        );
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Every goal's distance to its target at `values`.
fn distances(figure: &Figure, goals: &[BodyGoal], values: &[f64]) -> Vec<f64> {
    goals
        .iter()
        .map(|g| {
            let at = figure.body.point(values, g.joint, g.point);
            match g.target {
                GoalTarget::Fixed(p) => at.distance(p),
                GoalTarget::On { joint, point } => {
                    at.distance(figure.body.point(values, joint, point))
                }
            }
        })
        .collect()
}

/// One run over every goal from `values`; its iterations.
fn together(
    figure: &Figure,
    goals: &[BodyGoal],
    values: &mut [f64],
    run: &mut BodyRun,
    settings: &BodySettings,
) -> u32 {
    run.start(&figure.body, goals, values).expect("a good body");
    run.finish(&figure.body, goals, values, settings);
    run.iterations()
}

/// Each goal's chain solved alone, in order, `passes` times; the iterations of them all.
fn in_order(
    figure: &Figure,
    goals: &[BodyGoal],
    values: &mut [f64],
    run: &mut BodyRun,
    settings: &BodySettings,
    passes: u32,
) -> u32 {
    let mut iterations = 0;
    for _ in 0..passes {
        for goal in goals {
            // The chain alone: its own joints, the others where the last chain left them.
            let one = [BodyGoal { level: 0, ..*goal }];
            run.start(&figure.body, &one, values).expect("a good body");
            run.finish(&figure.body, &one, values, settings);
            iterations += run.iterations();
        }
    }
    iterations
}

fn main() {
    let sets: usize = std::env::var("ARM_IK_BODY_SETS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    let settings = BodySettings::default();
    println!(
        "body benchmark: {sets} attainable goal sets a body, met within {THRESHOLD}; one thread"
    );
    println!(
        "  {:<7} {:<27} {:>11} {:>8} {:>8} {:>8} {:>9} {:>9}   residual p99/max by goal",
        "body", "solved", "met", "share", "iters", "p99 it", "µs med", "µs p99"
    );
    for (name, figure, hand_level, names) in [
        (
            "torso",
            figure::torso(),
            0,
            &["left hand", "right hand"][..],
        ),
        (
            "figure",
            figure::figure(),
            1,
            &["left foot", "right foot", "left hand", "right hand"][..],
        ),
    ] {
        let mut rng = SplitMix64::new(0xB0D1);
        let poses: Vec<Vec<f64>> = (0..sets).map(|_| figure.random_pose(&mut rng)).collect();
        let goal_sets: Vec<Vec<BodyGoal>> = poses
            .iter()
            .map(|pose| figure.goals_of(pose, hand_level, THRESHOLD))
            .collect();
        let mut run = BodyRun::default();
        if name == "torso" {
            // Lone chains, as the plugin solves them outside a body: a joint turns for one
            // chain, so the first hand's chain has the spine and the second only its arm.
            let mut tally = Tally::default();
            for goals in &goal_sets {
                let mut goals = goals.clone();
                goals[1].joints = 3;
                let mut values = figure.rest_pose();
                let start = Instant::now();
                let iterations = in_order(&figure, &goals, &mut values, &mut run, &settings, 1);
                let micros = start.elapsed().as_secs_f64() * 1e6;
                tally.add(&distances(&figure, &goals, &values), iterations, micros);
            }
            tally.print(name, "lone chains", names);
        }
        // Cold: each set from the rest pose, spawned straight (every elbow and knee on its
        // one-way limit) or bent; together with the run's restarts and without them.
        let no_restarts = BodySettings {
            restarts: 0,
            ..settings
        };
        let ways: [(&str, u32, &BodySettings, bool); 6] = [
            ("together, straight", 0, &settings, false),
            ("together, bent", 0, &settings, true),
            ("no restarts, straight", 0, &no_restarts, false),
            ("no restarts, bent", 0, &no_restarts, true),
            ("in order, 1 pass", 1, &settings, false),
            ("in order, 10", 10, &settings, false),
        ];
        for (way, passes, settings, bent) in ways {
            let mut tally = Tally::default();
            for goals in &goal_sets {
                let mut values = if bent {
                    figure.bent_pose()
                } else {
                    figure.rest_pose()
                };
                let start = Instant::now();
                let iterations = if passes == 0 {
                    together(&figure, goals, &mut values, &mut run, settings)
                } else {
                    in_order(&figure, goals, &mut values, &mut run, settings, passes)
                };
                let micros = start.elapsed().as_secs_f64() * 1e6;
                tally.add(&distances(&figure, goals, &values), iterations, micros);
            }
            tally.print(name, &format!("{way}, cold"), names);
        }
        // Warm: the body in a game, its goals moving. The pose that made one goal set is
        // turned towards the next one's, so that the limbs' ends move at most 1 unit a tick
        // and every tick's goals can be met; each tick's run starts from the last tick's pose.
        for (way, passes, settings) in [
            ("together", 0, &settings),
            ("no restarts", 0, &no_restarts),
            ("in order, 1 pass", 1, &settings),
        ] {
            let mut tally = Tally::default();
            let mut values = figure.rest_pose();
            let mut pose = poses[0].clone();
            let mut goals = figure.goals_of(&pose, hand_level, THRESHOLD);
            together(&figure, &goals, &mut values, &mut run, settings);
            for next in poses.iter().skip(1).take(50) {
                let from = pose.clone();
                let ends = |p: &[f64]| -> Vec<Point> {
                    figure
                        .goals_of(p, hand_level, THRESHOLD)
                        .iter()
                        .map(target)
                        .collect()
                };
                let moved = ends(&from)
                    .iter()
                    .zip(ends(next))
                    .map(|(a, b)| a.distance(b))
                    .fold(0.0, f64::max);
                let ticks = moved.ceil().max(1.0) as u32;
                for tick in 1..=ticks {
                    let t = f64::from(tick) / f64::from(ticks);
                    for ((p, a), b) in pose.iter_mut().zip(&from).zip(next) {
                        *p = a + (b - a) * t;
                    }
                    goals = figure.goals_of(&pose, hand_level, THRESHOLD);
                    let start = Instant::now();
                    let iterations = if passes == 0 {
                        together(&figure, &goals, &mut values, &mut run, settings)
                    } else {
                        in_order(&figure, &goals, &mut values, &mut run, settings, passes)
                    };
                    let micros = start.elapsed().as_secs_f64() * 1e6;
                    tally.add(&distances(&figure, &goals, &values), iterations, micros);
                }
            }
            tally.print(name, &format!("{way}, warm"), names);
        }
    }
    println!(
        "  met: goal sets with every goal within {THRESHOLD}; iters: iterations a set (in order: of every chain's run); µs: a set's solve (warm: a tick's)"
    );
    let figures: Vec<usize> = std::env::var("ARM_IK_BODY_FIGURES")
        .ok()
        .map(|s| s.split(',').filter_map(|n| n.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![1, 10, 100, 1000]);
    if !figures.is_empty() {
        plugin::rows(&figures);
    }
}

fn target(goal: &BodyGoal) -> Point {
    match goal.target {
        GoalTarget::Fixed(p) => p,
        GoalTarget::On { .. } => Point::ZERO,
    }
}
