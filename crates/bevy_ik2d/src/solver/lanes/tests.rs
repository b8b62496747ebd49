//! The lanes against the single-chain solver: the same runs, bit for bit.

use super::super::chain::sin_cos_kernel;
use super::super::{Chain, Limits, Link, Run, Solve, SplitMix64, random_pose};
use super::vector::sin_cos;
use super::*;

/// sin and cos of `x` through the lane kernel of `simd`, lane by lane.
struct SinCos<'a>(&'a [f64], &'a mut Vec<(f64, f64)>);

impl WithSimd for SinCos<'_> {
    type Output = ();
    fn with_simd<S: Simd>(self, simd: S) {
        let w = S::F64_LANES;
        for chunk in self.0.chunks(w) {
            let mut padded = [0.0; BLOCK];
            padded[..chunk.len()].copy_from_slice(chunk);
            let x = S::as_simd_f64s(&padded[..w]).0[0];
            let (s, c) = sin_cos(simd, x);
            let (mut sines, mut cosines) = ([0.0; BLOCK], [0.0; BLOCK]);
            S::as_mut_simd_f64s(&mut sines[..w]).0[0] = s;
            S::as_mut_simd_f64s(&mut cosines[..w]).0[0] = c;
            for k in 0..chunk.len() {
                self.1.push((sines[k], cosines[k]));
            }
        }
    }
}

#[test]
fn the_lane_sincos_is_the_scalar_kernel_bit_for_bit() {
    let mut rng = SplitMix64::new(3);
    let mut x: Vec<f64> = (0..4000).map(|_| rng.range(-60.0, 60.0)).collect();
    x.extend([
        0.0,
        -0.0,
        1e-300,
        std::f64::consts::FRAC_PI_4,
        std::f64::consts::PI,
        12345.678,
    ]);
    for (name, dispatch) in [("dispatched", true), ("scalar", false)] {
        let mut out = Vec::new();
        if dispatch {
            Arch::new().dispatch(SinCos(&x, &mut out));
        } else {
            SinCos(&x, &mut out).with_simd(pulp::Scalar::new());
        }
        for (&v, &(s, c)) in x.iter().zip(&out) {
            let (ws, wc) = sin_cos_kernel(v);
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (ws.to_bits(), wc.to_bits()),
                "{name}: {v}"
            );
            assert!(
                (s - v.sin()).abs() < 1e-15 && (c - v.cos()).abs() < 1e-15,
                "{v}"
            );
        }
    }
}

/// The report's arm, or a random one of `n` joints with random limits.
fn chain_of(n: usize, rng: &mut SplitMix64) -> Chain {
    if n == 5 {
        return Chain::report_arm();
    }
    Chain {
        base: Point::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)),
        links: (0..n)
            .map(|_| {
                let span = rng.range(0.5, 3.0);
                let middle = rng.range(-0.5, 0.5);
                Link {
                    length: rng.range(0.3, 1.5),
                    limits: Limits {
                        min: middle - span,
                        max: middle + span,
                    },
                }
            })
            .collect(),
    }
}

/// One case: a chain, a start pose, a target.
struct Case {
    chain: Chain,
    start: Vec<f64>,
    target: Point,
}

fn cases(n: usize, count: usize, seed: u64) -> Vec<Case> {
    let mut rng = SplitMix64::new(seed);
    (0..count)
        .map(|i| {
            let chain = chain_of(n, &mut rng);
            let start = random_pose(&chain, &mut rng);
            let reach = chain.reach();
            // Most within reach (a random pose's tip), some beyond it.
            let target = if i % 5 == 4 {
                let a = rng.range(-3.0, 3.0);
                chain.base + Point::new(a.cos(), a.sin()) * (reach * rng.range(1.05, 1.5))
            } else {
                chain.tip(&random_pose(&chain, &mut rng))
            };
            Case {
                chain,
                start,
                target,
            }
        })
        .collect()
}

/// What a run ends with.
#[derive(Debug, PartialEq)]
struct Outcome {
    status: LaneStatus,
    iterations: u32,
    angles: Vec<f64>,
}

/// The single-chain solver's runs, each from its start, `budget` iterations at a time
/// (a tick's), to their end.
fn solved_alone(cases: &[Case], settings: &SolverSettings) -> Vec<(Outcome, u32)> {
    cases
        .iter()
        .map(|case| {
            let mut angles = case.start.clone();
            let mut run = Run::default();
            run.start(&case.chain, &angles, case.target, settings)
                .unwrap();
            let status = loop {
                let status = run.iterate(&case.chain, &mut angles, settings);
                if status.is_finished() {
                    break status;
                }
            };
            let outcome = Outcome {
                status: LaneStatus::Ended(status),
                iterations: run.iterations(),
                angles,
            };
            (outcome, run.restarts())
        })
        .collect()
}

/// The same runs in lanes, `budget` iterations a call.
fn solved_in_lanes(
    cases: &[Case],
    settings: &SolverSettings,
    budget: u32,
    vectors: bool,
) -> (Vec<Outcome>, bool) {
    let n = cases[0].chain.len();
    let mut lanes = Lanes::new(n, *settings).unwrap();
    let slots: Vec<usize> = cases
        .iter()
        .map(|case| {
            let slot = lanes.insert(&case.chain).unwrap();
            lanes
                .start(slot, &case.start, case.target, settings.threshold)
                .unwrap();
            slot
        })
        .collect();
    while slots.iter().any(|&s| lanes.status(s) == LaneStatus::Moving) {
        if vectors {
            lanes.iterate(budget);
        } else {
            lanes.iterate_scalar(budget);
        }
    }
    assert!(lanes.home.is_empty());
    let gathered = !lanes.spill.is_empty();
    let outcomes = slots
        .iter()
        .map(|&slot| {
            let mut angles = vec![0.0; n];
            lanes.angles(slot, &mut angles);
            Outcome {
                status: lanes.status(slot),
                iterations: lanes.iterations(slot),
                angles,
            }
        })
        .collect();
    (outcomes, gathered)
}

#[test]
fn lanes_run_the_single_chain_solvers_runs_bit_for_bit() {
    let settings = SolverSettings::default();
    let mut gathered = 0;
    // Gathered within a call's first round: a call that found most lanes at rest.
    let mut at_once = 0;
    // The joint counts the kernel unrolls (3 to 6), and others.
    for (n, count) in [(5, 400), (3, 400), (4, 100), (6, 100), (2, 200), (7, 200)] {
        let cases = cases(n, count, 17 + n as u64);
        let alone = solved_alone(&cases, &settings);
        for (vectors, budget) in [(true, 1000), (true, 3), (false, 7), (true, 2)] {
            let (lanes, spilled) = solved_in_lanes(&cases, &settings, budget, vectors);
            gathered += usize::from(spilled);
            at_once += usize::from(spilled && budget <= FIRST_ROUND);
            let mut searched = 0;
            for (i, ((want, restarts), got)) in alone.iter().zip(&lanes).enumerate() {
                let case = format!("{n} joints, case {i}, vectors {vectors}, budget {budget}");
                if got.status == LaneStatus::Search {
                    // Handed over where the run restarted: its first attempt was the lane's.
                    assert!(
                        *restarts > 0,
                        "{case}: searched, but the run never restarted"
                    );
                    assert!(want.iterations >= got.iterations, "{case}");
                    searched += 1;
                    continue;
                }
                assert_eq!(
                    *restarts, 0,
                    "{case}: the run restarted, the lane ended {got:?}"
                );
                assert_eq!(got.status, want.status, "{case}");
                assert_eq!(got.iterations, want.iterations, "{case}");
                for (a, b) in got.angles.iter().zip(&want.angles) {
                    assert!(
                        (a - b).abs() <= 1e-12,
                        "{case}: {:?} vs {:?}",
                        got.angles,
                        want.angles
                    );
                    assert_eq!(a.to_bits(), b.to_bits(), "{case}: not bit for bit");
                }
            }
            // Not a vacuous match: most runs end in lanes (the rest, the runs that restarted).
            assert!(
                searched * 2 < count,
                "{n} joints: {searched} of {count} searched"
            );
        }
    }
    // The gathered lanes were among those compared, those gathered at once too.
    assert!(gathered >= 6, "gathered in {gathered} of 24 runs");
    assert!(
        at_once >= 3,
        "gathered at once in {at_once} of 6 runs at budget 2"
    );
}

#[test]
fn a_chain_in_lanes_takes_a_few_hundred_bytes() {
    for n in 1..=5 {
        let bytes = Lanes::bytes_per_chain(n);
        assert!(bytes <= 1024, "{n} joints: {bytes} bytes");
    }
    assert!(Lanes::bytes_per_chain(3) <= 400);
}

#[test]
fn slots_are_reused_and_bad_input_is_refused() {
    let mut rng = SplitMix64::new(1);
    let chain = chain_of(3, &mut rng);
    assert_eq!(
        Lanes::new(3, SolverSettings::for_method(Method::Ccd)).unwrap_err(),
        LaneError::Settings
    );
    assert_eq!(
        Lanes::new(0, SolverSettings::default()).unwrap_err(),
        LaneError::Joints
    );
    let mut lanes = Lanes::new(3, SolverSettings::default()).unwrap();
    assert_eq!(
        lanes.insert(&chain_of(4, &mut rng)).unwrap_err(),
        LaneError::Shape
    );
    let slots: Vec<usize> = (0..10).map(|_| lanes.insert(&chain).unwrap()).collect();
    assert_eq!(slots, (0..10).collect::<Vec<_>>());
    lanes.remove(4).unwrap();
    assert_eq!(lanes.status(4), LaneStatus::Empty);
    assert_eq!(lanes.remove(4).unwrap_err(), LaneError::Slot);
    assert_eq!(lanes.insert(&chain).unwrap(), 4);
    let start = [0.0; 3];
    assert_eq!(
        lanes
            .start(4, &start, Point::new(f64::NAN, 0.0), 1e-3)
            .unwrap_err(),
        LaneError::Target
    );
    assert_eq!(lanes.len(), 10);
}

/// A [`ChainRun`](super::super::ChainRun) run in lanes, as the plugin runs it (each run
/// started in lanes, `budget` iterations a tick, taken back each tick, handed over to a
/// single-chain run where a lane asks for a search), against the same `ChainRun` alone,
/// tick by tick: the same angles, best pose, distances, status, iterations and restarts,
/// bit for bit, at every tick, through hand-overs. Half the cases track a target that
/// moves for a while, a new run each tick from the last one's best pose (so that runs
/// start on runs still moving, and take over their restarts).
#[test]
fn a_chain_run_in_lanes_is_the_chain_run_alone() {
    use super::super::{ChainRun, resume_from_best};
    let settings = SolverSettings::default();
    let budget = 8;
    let (mut handed_over, mut took_restarts, mut ticks_in_lanes) = (0, 0, 0);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for n in [3, 5, 7] {
        let cases = cases(n, 160, 91 + n as u64);
        let mut lanes = Lanes::new(n, settings).unwrap();
        for (i, case) in cases.iter().enumerate() {
            let what = format!("{n} joints, case {i}");
            let tracking = i % 2 == 1;
            let (mut alone, mut laned) = (ChainRun::default(), ChainRun::default());
            let (mut a, mut b) = (case.start.clone(), case.start.clone());
            let slot = lanes.insert(&case.chain).unwrap();
            let mut ticks = 0;
            loop {
                // A new run: at the first tick, and each tick of the tracking's first 30.
                if ticks == 0 || (tracking && ticks < 30) {
                    let t = f64::from(ticks) * 0.05;
                    let target = case.target + Point::new(t.cos() - 1.0, t.sin()) * 0.3;
                    resume_from_best(&alone, &mut a);
                    resume_from_best(&laned, &mut b);
                    assert_eq!(bits(&a), bits(&b), "{what}: tick {ticks}, start");
                    alone.start(&case.chain, &a, target, &settings).unwrap();
                    laned.start_in_lanes(&b, target, &settings).unwrap();
                    assert!(laned.in_lanes() && laned.status() == RunStatus::Moving);
                    assert_eq!(laned.start_angles(), &b[..]);
                    lanes.start(slot, &b, target, settings.threshold).unwrap();
                    took_restarts += usize::from(laned.restarts() > 0);
                }
                ticks += 1;
                assert!(ticks < 10_000, "{what}: never ends");
                alone.advance(&case.chain, &mut a, &settings, budget);
                if laned.in_lanes() {
                    ticks_in_lanes += 1;
                    lanes.iterate(budget);
                    let status =
                        laned.take_lanes(&lanes, slot, &case.chain, &mut b, &settings, budget);
                    if status == LaneStatus::Search {
                        handed_over += 1;
                        assert!(!laned.in_lanes(), "{what}");
                    }
                } else {
                    laned.advance(&case.chain, &mut b, &settings, budget);
                }
                let at = format!("{what}, tick {ticks}");
                assert_eq!(laned.status(), alone.status(), "{at}");
                assert_eq!(laned.iterations(), alone.iterations(), "{at}");
                assert_eq!(laned.restarts(), alone.restarts(), "{at}");
                assert_eq!(bits(&a), bits(&b), "{at}: {a:?} vs {b:?}");
                assert_eq!(bits(laned.best_angles()), bits(alone.best_angles()), "{at}");
                assert_eq!(
                    laned.distance().to_bits(),
                    alone.distance().to_bits(),
                    "{at}"
                );
                assert_eq!(
                    laned.best_distance().to_bits(),
                    alone.best_distance().to_bits(),
                    "{at}"
                );
                let done = !(tracking && ticks < 30);
                if done && alone.status().is_finished() {
                    break;
                }
            }
            lanes.remove(slot).unwrap();
        }
    }
    // Every way was taken, many times.
    assert!(handed_over >= 20, "{handed_over} handed over");
    assert!(
        took_restarts >= 5,
        "{took_restarts} runs took over restarts"
    );
    assert!(ticks_in_lanes >= 500, "{ticks_in_lanes} ticks in lanes");
}
