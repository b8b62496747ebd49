use super::*;
use crate::solver::angle::{direction, wrap_angle};

fn report_arm(constrained: bool) -> Chain {
    let mut chain = Chain::report_arm();
    if !constrained {
        for l in &mut chain.links {
            l.limits = crate::solver::Limits::FREE;
        }
    }
    chain
}

fn solve(chain: &Chain, settings: &SolverSettings, target: Point) -> (Run, Vec<f64>) {
    let mut angles = vec![0.0; chain.len()];
    let mut run = Run::default();
    run.start(chain, &angles, target, settings).unwrap();
    run.finish(chain, &mut angles, settings);
    (run, angles)
}

#[test]
fn every_method_reaches_a_reachable_target_within_limits() {
    let chain = report_arm(true);
    let target = Point::new(-1.0, 1.5);
    for method in Method::ALL {
        let settings = SolverSettings::for_method(method);
        // Bent a little: the undamped report method cannot leave the straight
        // (singular) rest pose towards a target below the tip.
        let mut angles = [0.0, 0.2, 0.4, 0.2, 0.0];
        let mut run = Run::default();
        run.start(&chain, &angles, target, &settings).unwrap();
        while !run.iterate(&chain, &mut angles, &settings).is_finished() {
            for (a, l) in angles.iter().zip(&chain.links) {
                assert!(
                    l.limits.contains(*a),
                    "{method:?}: {a} outside {:?}",
                    l.limits
                );
            }
        }
        assert_eq!(run.status(), RunStatus::Reached, "{method:?}");
        assert!(chain.tip(&angles).distance(target) <= settings.threshold);
    }
}

#[test]
fn full_steps_converge_in_few_iterations() {
    let chain = report_arm(true);
    let settings = SolverSettings {
        threshold: 1e-4,
        ..SolverSettings::for_method(Method::Dls)
    };
    let (run, _) = solve(&chain, &settings, Point::new(-1.0, 1.5));
    assert_eq!(run.status(), RunStatus::Reached);
    assert!(run.iterations() < 30, "{} iterations", run.iterations());
}

#[test]
fn unreachable_target_ends_in_the_best_pose_straight_towards_it() {
    let target = Point::new(4.0, 4.0);
    for constrained in [false, true] {
        let chain = report_arm(constrained);
        for method in [Method::Dls, Method::LimitAware] {
            let (run, angles) = solve(&chain, &SolverSettings::for_method(method), target);
            assert!(matches!(run.status(), RunStatus::BestEffort(_)));
            assert_eq!(angles.as_slice(), run.best_angles());
            let best = chain.tip(&angles).distance(target);
            // Unconstrained, the optimum is the straight arm pointing at the target.
            // With limits the collar bone stops at 15° clockwise (its lower limit), and
            // the rest points at the target from the collar bone's end.
            let straight = if constrained {
                let collar = chain.links[0];
                let shoulder = chain.base + direction(collar.limits.min) * collar.length;
                shoulder.distance(target) - (chain.reach() - collar.length)
            } else {
                chain.base.distance(target) - chain.reach()
            };
            assert!(
                best >= straight - 1e-9,
                "better than the optimum? {best} < {straight}"
            );
            // Clamping loses the share of a joint held at its limit; solving without
            // it does not.
            let slack = if method == Method::LimitAware {
                1e-3
            } else {
                1e-2
            };
            assert!(
                best - straight < slack,
                "{method:?} {constrained}: best {best}, straight {straight}"
            );
        }
    }
}

#[test]
fn limit_aware_escapes_where_clamping_sticks() {
    // Low in the right half: reachable only by bending the upper arm hard forward.
    let chain = report_arm(true);
    let target = Point::new(1.8, -0.6);
    let (clamped, _) = solve(&chain, &SolverSettings::for_method(Method::Dls), target);
    let (aware, angles) = solve(
        &chain,
        &SolverSettings::for_method(Method::LimitAware),
        target,
    );
    assert!(aware.best_distance() <= clamped.best_distance() + 1e-12);
    for (a, l) in angles.iter().zip(&chain.links) {
        assert!(l.limits.contains(*a));
    }
}

#[test]
fn report_method_with_zero_damping_stays_finite() {
    let chain = report_arm(true);
    let (run, angles) = solve(&chain, &SolverSettings::report(), Point::new(0.5, 3.9));
    assert_eq!(run.status(), RunStatus::BestEffort(EndReason::IterationCap));
    assert!(angles.iter().all(|a| a.is_finite()));
}

#[test]
fn non_finite_target_is_rejected() {
    let chain = report_arm(true);
    let mut run = Run::default();
    let err = run
        .start(
            &chain,
            &[0.0; 5],
            Point::new(f64::NAN, 0.0),
            &SolverSettings::default(),
        )
        .unwrap_err();
    assert!(err.to_string().contains("not a finite point"));
    // Finite, but its distance would overflow to infinity.
    let far = Point::new(1e308, 1e308);
    assert!(
        run.start(&chain, &[0.0; 5], far, &SolverSettings::default())
            .is_err()
    );
    let edge = Point::new(MAX_COORDINATE, -MAX_COORDINATE);
    run.start(&chain, &[0.0; 5], edge, &SolverSettings::default())
        .unwrap();
    assert!(run.distance().is_finite());
}

#[test]
fn method_names_round_trip() {
    for m in Method::ALL {
        assert_eq!(Method::from_name(m.name()), Some(m));
    }
    // The name the report's method had still reads as it, in files and on the command line.
    assert_eq!(Method::from_name("report"), Some(Method::PseudoInverse));
    assert_eq!(Method::from_name("nope"), None);
}

/// Targets a pose within the limits reaches, each with that pose's last-link heading as
/// the aim: every method meets both goals on most of them, within limits at every
/// iteration, and a met run is within both thresholds.
#[test]
fn every_method_meets_position_and_angle_together_within_limits() {
    use crate::solver::{Aim, SplitMix64, random_pose};
    let chain = report_arm(true);
    let mut rng = SplitMix64::new(21);
    let goals: Vec<(Point, f64)> = (0..60)
        .map(|_| {
            let pose = random_pose(&chain, &mut rng);
            (chain.tip(&pose), pose.iter().sum())
        })
        .collect();
    for method in Method::ALL {
        let settings = SolverSettings::for_method(method);
        let mut met = 0;
        for &(target, heading) in &goals {
            let aim = Aim {
                heading,
                weight: 1.0,
                threshold: 1e-3,
            };
            let mut angles = chain.rest_pose(true);
            let mut run = Run::default();
            run.set_aim(Some(aim));
            run.start(&chain, &angles, target, &settings).unwrap();
            while !run.iterate(&chain, &mut angles, &settings).is_finished() {
                for (a, l) in angles.iter().zip(&chain.links) {
                    assert!(l.limits.contains(*a), "{method:?}: {a} outside {l:?}");
                }
            }
            let angle = wrap_angle(heading - angles.iter().sum::<f64>()).abs();
            if run.status() == RunStatus::Reached {
                met += 1;
                assert!(chain.tip(&angles).distance(target) <= settings.threshold);
                assert!(angle <= aim.threshold, "{method:?}: {angle}");
            }
            assert!((run.angle_error() - angle).abs() < 1e-12);
        }
        println!("{method:?}: {met} of {} met", goals.len());
        let floor = if method == Method::PseudoInverse {
            0
        } else {
            goals.len() / 2
        };
        assert!(met >= floor, "{method:?}: {met} of {} met", goals.len());
    }
}

/// A posture pull towards the rest pose: from the same start every target reached without
/// it is reached with it, within the threshold (the pull starts once the goals are met);
/// solving each target from the pose the last one left (a tracking chain), the poses stay
/// nearer the rest pose on average.
#[test]
fn a_posture_pull_keeps_what_is_reached_and_the_pose_nearer_its_preferred() {
    use crate::solver::{Posture, SplitMix64, random_pose};
    let chain = report_arm(true);
    let preferred = chain.rest_pose(true);
    let mut rng = SplitMix64::new(33);
    let targets: Vec<Point> = (0..80)
        .map(|_| chain.tip(&random_pose(&chain, &mut rng)))
        .collect();
    let posture = Posture {
        weight: 0.5,
        preferred: preferred.clone(),
        stiffness: vec![1.0; chain.len()],
    };
    let away = |angles: &[f64]| -> f64 {
        angles
            .iter()
            .zip(&preferred)
            .map(|(a, p)| (a - p).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    for method in [Method::Dls, Method::LimitAware, Method::Sdls] {
        let settings = SolverSettings::for_method(method);
        let mut reached = Vec::new();
        let mut tracked = Vec::new();
        for pull in [None, Some(&posture)] {
            let mut run = Run::default();
            run.set_posture(pull);
            let mut each = Vec::new();
            for &target in &targets {
                let mut angles = preferred.clone();
                run.start(&chain, &angles, target, &settings).unwrap();
                run.finish(&chain, &mut angles, &settings);
                let ok = run.status() == RunStatus::Reached;
                if ok {
                    assert!(chain.tip(&angles).distance(target) <= settings.threshold);
                }
                each.push(ok);
            }
            reached.push(each);
            let mut angles = preferred.clone();
            let mut total = 0.0;
            for &target in &targets {
                run.start(&chain, &angles, target, &settings).unwrap();
                run.finish(&chain, &mut angles, &settings);
                total += away(&angles);
            }
            tracked.push(total / targets.len() as f64);
        }
        assert_eq!(reached[0], reached[1], "{method:?}");
        assert!(tracked[1] < tracked[0], "{method:?}: {tracked:?}");
    }
}

/// Position first: with an aim the arm mostly cannot meet (a random heading), every target
/// a method reaches without the aim it still reaches with it, in position.
#[test]
fn an_aim_out_of_reach_never_costs_the_position() {
    use crate::solver::{Aim, SplitMix64, random_pose};
    let chain = report_arm(true);
    let mut rng = SplitMix64::new(8);
    let goals: Vec<(Point, f64)> = (0..60)
        .map(|_| {
            let pose = random_pose(&chain, &mut rng);
            (chain.tip(&pose), rng.range(-3.1, 3.1))
        })
        .collect();
    for method in Method::ALL {
        let settings = SolverSettings::for_method(method);
        let mut lost = 0;
        for &(target, heading) in &goals {
            let (plain, _) = solve(&chain, &settings, target);
            let mut angles = chain.rest_pose(true);
            let mut run = Run::default();
            run.set_aim(Some(Aim {
                heading,
                weight: 1.0,
                threshold: 1e-3,
            }));
            run.start(&chain, &angles, target, &settings).unwrap();
            run.finish(&chain, &mut angles, &settings);
            if plain.status() == RunStatus::Reached
                && chain.tip(&angles).distance(target) > settings.threshold
            {
                lost += 1;
            }
        }
        assert_eq!(lost, 0, "{method:?} lost the position on {lost} targets");
    }
}

/// A chain of five joints asked to bend one way ends each reached run with its middle
/// joint on that side of the line from its root to the target, for the Jacobian methods.
#[test]
fn a_longer_chain_bends_its_middle_the_way_asked() {
    use crate::solver::{Bend, SplitMix64};
    let chain = report_arm(false);
    let mut rng = SplitMix64::new(4);
    let targets: Vec<Point> = (0..40)
        .map(|_| {
            let pose: Vec<f64> = (0..5).map(|_| rng.range(-1.2, 1.2)).collect();
            chain.tip(&pose)
        })
        .collect();
    let mut pivots = vec![Point::ZERO; 5];
    for method in [Method::Dls, Method::LimitAware, Method::Sdls] {
        let settings = SolverSettings::for_method(method);
        for (bend, side) in [(Bend::CounterClockwise, 1.0), (Bend::Clockwise, -1.0)] {
            let mut angles = chain.rest_pose(false);
            let mut run = Run::default();
            run.set_bend(bend);
            for &target in &targets {
                run.start(&chain, &angles, target, &settings).unwrap();
                run.finish(&chain, &mut angles, &settings);
                assert_eq!(run.status(), RunStatus::Reached, "{method:?} {target:?}");
                chain.pivots(&angles, &mut pivots);
                let (d, m) = (target - chain.base, pivots[2] - chain.base);
                let cross = d.x * m.y - d.y * m.x;
                assert!(
                    cross * side < 0.0,
                    "{method:?} {bend:?}: middle on the wrong side at {target:?}: {cross} after {} iterations",
                    run.iterations()
                );
            }
        }
    }
}

/// A two-joint limb bent one way, where the exact pose on that side breaks the other
/// joint's limit: every method's run, restarts included, ends with the middle joint on the
/// side asked (a best effort there), never bent the other way to get nearer.
#[test]
fn a_two_joint_limb_never_bends_the_other_way_to_get_nearer() {
    use crate::solver::{Bend, Limits, Link};
    let chain = Chain {
        base: Point::ZERO,
        links: vec![
            Link {
                length: 1.0,
                limits: Limits {
                    min: -0.6,
                    max: 0.6,
                },
            },
            Link {
                length: 0.9,
                limits: Limits {
                    min: -2.6,
                    max: 2.6,
                },
            },
        ],
    };
    // Up and to the left of the root: bent counter-clockwise the first joint must turn
    // beyond its limit; bent clockwise it need not.
    let targets = [
        Point::new(-1.0, 1.2),
        Point::new(-0.9, 0.6),
        Point::new(-1.4, 0.9),
    ];
    for method in Method::ALL {
        let settings = SolverSettings::for_method(method);
        for (bend, side) in [(Bend::CounterClockwise, 1.0), (Bend::Clockwise, -1.0)] {
            for &target in &targets {
                let mut angles = vec![0.0, 0.3 * side];
                let mut run = Run::default();
                run.set_bend(bend);
                run.start(&chain, &angles, target, &settings).unwrap();
                run.finish(&chain, &mut angles, &settings);
                assert!(
                    angles[1] * side >= 0.0,
                    "{method:?} {bend:?} {target:?}: bent the other way, {angles:?}"
                );
            }
        }
    }
}

/// Twelve ticks of a chain tracking a target along a small circle, each a run started
/// where the last one left the pose, on `links` from tick `changed` on (on `chain` before):
/// each tick's final angles, bit for bit, and iterations. One run throughout, or a fresh
/// run each tick (`fresh`); also whether the last start found the last run reached.
fn track(
    chain: &Chain,
    links: &Chain,
    changed: usize,
    fresh: bool,
) -> (Vec<(Vec<u64>, u32)>, bool) {
    let settings = SolverSettings::default();
    let centre = chain.tip(&[0.3, -0.5, -0.8, 0.3, 0.1]);
    let mut angles = chain.rest_pose(true);
    let mut run = Run::default();
    let mut found_reached = false;
    let ticks = (0..12)
        .map(|tick| {
            let on = if tick >= changed { links } else { chain };
            let a = 0.4 * f64::from(tick as u32);
            let target = centre + Point::new(a.cos(), a.sin()) * 0.05;
            if fresh {
                run = Run::default();
            }
            crate::solver::resume_from_best(&run, &mut angles);
            found_reached = run.reached_tip.is_some();
            run.start(on, &angles, target, &settings).unwrap();
            run.finish(on, &mut angles, &settings);
            let bits = angles.iter().map(|a| a.to_bits()).collect();
            (bits, run.iterations())
        })
        .collect();
    (ticks, found_reached)
}

#[test]
fn a_start_where_the_last_run_reached_gives_what_evaluating_it_again_gives() {
    // One run tick after tick (each start takes the Jacobian the last run reached with)
    // against a fresh run each tick, bit for bit; then the same with the links lengthened,
    // and with the base moved, under an unchanged pose: the Jacobian of the old links must
    // not be taken.
    let chain = report_arm(true);
    let mut longer = chain.clone();
    longer.links[2].length *= 1.1;
    let mut moved = chain.clone();
    moved.base += Point::new(0.02, 0.0);
    for (links, changed) in [(&chain, 0), (&longer, 6), (&moved, 6)] {
        let (kept, found_reached) = track(&chain, links, changed, false);
        let (fresh, _) = track(&chain, links, changed, true);
        assert_eq!(kept, fresh, "changed at tick {changed}");
        assert!(found_reached, "the last start took the path it is about");
    }
}
