//! `cargo bench -p bevy_ik2d --bench lanes`: the lane kernel (`bevy_ik2d::solver::lanes`) against the
//! single-chain solver, on the same runs in one process, one thread.
//!
//! Chains of the report's five-link arm and of three-joint arms (links 1, 0.9, 0.3 with
//! limits), each with its own target:
//!
//! - **tracking**: every target moves a little each tick (along a small circle); each tick
//!   every chain starts a run from where it stands and iterates to its end;
//! - **searching**: every chain on a new random target (a random pose's tip, reachable)
//!   from the rest pose, 8 iterations a tick, so that most are still searching;
//! - **reaching**: the same targets, each tick's runs to their end, so that a group's runs
//!   end at very different iterations.
//!
//! Three ways, side by side at 1, 100, 1,000, 10,000 and 100,000 chains: **alone** (a
//! `Run` a chain, as the plugin holds them), **lanes** (dispatched: the widest vectors this
//! CPU has) and **lanes, one at a time** (the same kernel in one lane, pulp's scalar
//! backend). Figures: ms a tick (median over the ticks), ns a chain-iteration (the whole
//! tick's, and the kernel's alone: `Lanes::iterate` or the runs' iterations), the **lane
//! use** (the chain-iterations the kernel made over the lane-iterations its groups ran: a
//! group runs as long as its longest lane, until the moving lanes are gathered), the tick's shares of starting the runs, the
//! kernel and the search (the lanes that went on to a `Run`), and the state a chain holds
//! (heap bytes a chain, counted by an allocator). Beside them the CPU's estimate: the
//! kernel's vector operations an iteration over the lanes a vector holds, at two a cycle,
//! at the clock `/proc/cpuinfo` gives.
//!
//! `ARM_IK_LANES_MAX=N` stops at N chains; `ARM_IK_LANES_TICKS=N` measures N ticks a case;
//! `ARM_IK_LANES_CASES=searching` and `ARM_IK_LANES_WAYS=alone,lanes` run those alone.

use std::time::Instant;

use bevy_ik2d::solver::lanes::{LaneStatus, Lanes};
use bevy_ik2d::solver::{Chain, Limits, Link, Point, Run, Solve, SolverSettings, SplitMix64};

#[path = "../../../benches/common/heap.rs"]
mod heap;
use heap::live_bytes;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[v.len() / 2]
}

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A three-joint arm with limits.
fn arm3() -> Chain {
    Chain {
        base: Point::ZERO,
        links: [(1.0, 2.6), (0.9, 2.6), (0.3, 0.8)]
            .iter()
            .map(|&(length, limit)| Link {
                length,
                limits: Limits {
                    min: -limit,
                    max: limit,
                },
            })
            .collect(),
    }
}

/// The crowd in one of the three ways.
enum Crowd {
    Alone {
        runs: Vec<Run>,
        angles: Vec<Vec<f64>>,
    },
    Lanes {
        lanes: Lanes,
        vectors: bool,
        angles: Vec<f64>,
    },
}

const WAYS: [&str; 3] = ["alone", "lanes", "lanes, one at a time"];

impl Crowd {
    fn new(way: usize, chain: &Chain, count: usize, settings: &SolverSettings) -> Self {
        let rest = vec![0.0; chain.len()];
        match way {
            0 => Self::Alone {
                runs: (0..count)
                    .map(|_| {
                        let mut run = Run::default();
                        let target = chain.tip(&rest);
                        run.start(chain, &rest, target, settings).unwrap();
                        run
                    })
                    .collect(),
                angles: vec![rest; count],
            },
            _ => {
                let mut lanes = Lanes::new(chain.len(), *settings).unwrap();
                for _ in 0..count {
                    lanes.insert(chain).unwrap();
                }
                Self::Lanes {
                    lanes,
                    vectors: way == 1,
                    angles: rest,
                }
            }
        }
    }

    /// Each chain `i` starts a run towards `targets[i]` (`fresh`: from the rest pose, else
    /// from where it stands), then iterates up to `budget` times.
    fn tick(
        &mut self,
        chain: &Chain,
        targets: &[Point],
        settings: &SolverSettings,
        budget: u32,
        fresh: bool,
    ) -> Tick {
        let mut tick = Tick::default();
        match self {
            Self::Alone { runs, angles } => {
                let clock = Instant::now();
                for ((run, a), &t) in runs.iter_mut().zip(angles.iter_mut()).zip(targets) {
                    if fresh {
                        a.fill(0.0);
                    }
                    run.start(chain, a, t, settings).unwrap();
                }
                tick.start = clock.elapsed().as_secs_f64();
                let clock = Instant::now();
                for (run, a) in runs.iter_mut().zip(angles.iter_mut()) {
                    for _ in 0..budget {
                        if run.iterate(chain, a, settings).is_finished() {
                            break;
                        }
                    }
                }
                tick.kernel = clock.elapsed().as_secs_f64();
                tick.made = runs.iter().map(|r| u64::from(r.iterations())).sum();
                tick.kernel_made = tick.made;
                tick.lane_use = 1.0;
            }
            Self::Lanes {
                lanes,
                vectors,
                angles,
            } => {
                let clock = Instant::now();
                for (slot, &t) in targets.iter().enumerate() {
                    if fresh {
                        lanes.start(slot, at_rest(angles), t, settings.threshold)
                    } else {
                        lanes.retarget(slot, t, settings.threshold)
                    }
                    .unwrap();
                }
                tick.start = clock.elapsed().as_secs_f64();
                let ran = lanes.lane_iterations();
                let clock = Instant::now();
                if *vectors {
                    lanes.iterate(budget);
                } else {
                    lanes.iterate_scalar(budget);
                }
                tick.kernel = clock.elapsed().as_secs_f64();
                let ran = lanes.lane_iterations() - ran;
                let count = targets.len();
                tick.kernel_made = (0..count).map(|s| u64::from(lanes.iterations(s))).sum();
                tick.lane_use = tick.kernel_made as f64 / ran.max(1) as f64;
                let clock = Instant::now();
                search(lanes, chain, targets, settings, budget, angles);
                tick.search = clock.elapsed().as_secs_f64();
                tick.made = (0..count).map(|s| u64::from(lanes.iterations(s))).sum();
            }
        }
        tick
    }
}

/// The rest pose, in `angles`.
fn at_rest(angles: &mut [f64]) -> &[f64] {
    angles.fill(0.0);
    angles
}

/// What a tick cost, by part (seconds), and the chain-iterations it made (in the kernel
/// alone, and with the search's).
#[derive(Default)]
struct Tick {
    start: f64,
    kernel: f64,
    search: f64,
    made: u64,
    kernel_made: u64,
    /// The share of the kernel's lane-iterations that moved a chain.
    lane_use: f64,
}

impl Tick {
    fn seconds(&self) -> f64 {
        self.start + self.kernel + self.search
    }
}

/// The clock, GHz, as `/proc/cpuinfo` gives it.
fn clock_ghz() -> Option<f64> {
    let info = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("cpu MHz"))?;
    line.split(':')
        .nth(1)?
        .trim()
        .parse::<f64>()
        .ok()
        .map(|mhz| mhz / 1000.0)
}

/// The kernel's vector operations an iteration of a chain of `n` joints, counted from its
/// code: kinematics ≈ 40 a joint (the sincos 30, the pivots 10), the 2×2 solve and damping
/// ≈ 40, one active-set pass ≈ 25 a joint, the bookkeeping ≈ 60.
fn kernel_operations(n: usize) -> f64 {
    (40 * n + 40 + 25 * n + 60) as f64
}

fn main() {
    let max = env_usize("ARM_IK_LANES_MAX", 100_000);
    let ticks = env_usize("ARM_IK_LANES_TICKS", 20);
    let only = |name: &str, value: &str| {
        std::env::var(name).map_or(true, |list| list.split(',').any(|v| v.trim() == value))
    };
    let (instructions, width) = Lanes::instructions();
    println!("lanes: {instructions}, {width} f64 lanes a vector; one thread");
    let clock = clock_ghz();
    let settings = SolverSettings::default();
    for (name, chain) in [
        ("report arm (5 joints)", Chain::report_arm()),
        ("3-joint arm", arm3()),
    ] {
        let n = chain.len();
        let estimate = clock.map(|ghz| kernel_operations(n) / width as f64 / 2.0 / ghz);
        println!();
        println!(
            "{name}: {} bytes a chain in lanes; CPU estimate {} ns a chain-iteration",
            Lanes::bytes_per_chain(n),
            estimate.map_or("?".to_owned(), |e| format!("{e:.1}"))
        );
        println!(
            "| case | chains | way | ms a tick | ns a chain-iteration | kernel ns a chain-iteration | lane use | start / kernel / search | iterations a tick | heap bytes a chain |"
        );
        println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
        for case in ["tracking", "searching", "reaching"] {
            if !only("ARM_IK_LANES_CASES", case) {
                continue;
            }
            for count in [1, 100, 1_000, 10_000, 100_000] {
                if count > max {
                    break;
                }
                let reach = chain.reach();
                let mut rng = SplitMix64::new(7);
                // Each chain's own place on a circle, and the random poses' tips.
                let phases: Vec<f64> = (0..count)
                    .map(|_| rng.range(0.0, std::f64::consts::TAU))
                    .collect();
                let searched: Vec<Vec<Point>> = (0..ticks + 1)
                    .map(|_| {
                        (0..count)
                            .map(|_| {
                                let pose: Vec<f64> = chain
                                    .links
                                    .iter()
                                    .map(|l| {
                                        rng.range(l.limits.min.max(-2.0), l.limits.max.min(2.0))
                                    })
                                    .collect();
                                chain.tip(&pose)
                            })
                            .collect()
                    })
                    .collect();
                let target = |tick: usize, i: usize| {
                    if case != "tracking" {
                        return searched[tick][i];
                    }
                    let a = phases[i] + 0.02 * tick as f64;
                    Point::new(
                        0.55 * reach + 0.05 * reach * a.cos(),
                        0.3 * reach + 0.05 * reach * a.sin(),
                    )
                };
                for (way, way_name) in WAYS.iter().enumerate() {
                    if !only("ARM_IK_LANES_WAYS", way_name) {
                        continue;
                    }
                    let before = live_bytes();
                    let mut crowd = Crowd::new(way, &chain, count, &settings);
                    let mut targets: Vec<Point> = (0..count).map(|i| target(0, i)).collect();
                    // Warm: the first tick's runs to their end.
                    crowd.tick(&chain, &targets, &settings, 10_000, true);
                    let bytes = (live_bytes() - before) as f64 / count as f64;
                    let mut millis = Vec::new();
                    let mut per = Vec::new();
                    let mut kernel_per = Vec::new();
                    let mut shares = [Vec::new(), Vec::new(), Vec::new()];
                    let mut made_all = Vec::new();
                    let mut lane_use = Vec::new();
                    for tick in 1..=ticks {
                        for (i, t) in targets.iter_mut().enumerate() {
                            *t = target(tick, i);
                        }
                        // Tracking: each chain from where it stands to its moved target, to
                        // the run's end. Searching: from rest, 8 iterations a tick. Reaching:
                        // from rest, each run to its end (its first attempt's, in lanes).
                        let (budget, fresh) = match case {
                            "searching" => (8, true),
                            "reaching" => (10_000, true),
                            _ => (30, false),
                        };
                        let t = crowd.tick(&chain, &targets, &settings, budget, fresh);
                        let seconds = t.seconds();
                        millis.push(seconds * 1e3);
                        per.push(seconds * 1e9 / t.made.max(1) as f64);
                        kernel_per.push(t.kernel * 1e9 / t.kernel_made.max(1) as f64);
                        for (share, part) in shares.iter_mut().zip([t.start, t.kernel, t.search]) {
                            share.push(100.0 * part / seconds);
                        }
                        made_all.push(t.made as f64);
                        lane_use.push(100.0 * t.lane_use);
                    }
                    let [start, kernel, search] = shares.map(median);
                    println!(
                        "| {case} | {count} | {way_name} | {:.3} | {:.1} | {:.1} | {:.0} % | {start:.0} / {kernel:.0} / {search:.0} % | {:.0} | {:.0} |",
                        median(millis),
                        median(per),
                        median(kernel_per),
                        median(lane_use),
                        median(made_all),
                        bytes
                    );
                    drop(crowd);
                }
            }
        }
    }
    // What ends in lanes and what goes to the search: the lanes' status over the report
    // arm's searching targets.
    let chain = Chain::report_arm();
    let mut lanes = Lanes::new(chain.len(), settings).unwrap();
    let mut rng = SplitMix64::new(9);
    let count = 10_000.min(max.max(1));
    for _ in 0..count {
        let slot = lanes.insert(&chain).unwrap();
        let pose: Vec<f64> = chain
            .links
            .iter()
            .map(|l| rng.range(l.limits.min.max(-2.0), l.limits.max.min(2.0)))
            .collect();
        lanes
            .start(slot, &[0.0; 5], chain.tip(&pose), settings.threshold)
            .unwrap();
    }
    lanes.iterate(10_000);
    let searched = (0..count)
        .filter(|&s| lanes.status(s) == LaneStatus::Search)
        .count();
    println!();
    println!(
        "report arm, {count} reachable targets from rest: {:.1} % end in lanes, {:.1} % go on to the search",
        100.0 * (count - searched) as f64 / count as f64,
        100.0 * searched as f64 / count as f64
    );
}

/// The lanes whose first attempt ended short, solved by a `Run` from their start as the
/// plugin would (the same run the single-chain solver makes), up to `budget` iterations.
fn search(
    lanes: &mut Lanes,
    chain: &Chain,
    targets: &[Point],
    settings: &SolverSettings,
    budget: u32,
    angles: &mut [f64],
) {
    let mut run = Run::default();
    for (slot, &t) in targets.iter().enumerate() {
        if lanes.status(slot) != LaneStatus::Search {
            continue;
        }
        lanes.start_angles(slot, angles);
        run.start(chain, angles, t, settings).unwrap();
        let mut status = run.status();
        for _ in 0..budget {
            status = run.iterate(chain, angles, settings);
            if status.is_finished() {
                break;
            }
        }
        lanes
            .set_result(slot, angles, status, run.iterations(), run.distance())
            .unwrap();
    }
}
