//! Property tests over random chains, limits, targets and methods.

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

use super::{Chain, Limits, Link, Method, Point, Run, STALL_IMPROVEMENT, Solve, SolverSettings};

/// A chain of 1 to 8 links with lengths in [0.05, 2] and either random limits (some
/// narrow, some not containing 0) or none.
fn chain() -> impl Strategy<Value = Chain> {
    let link = (
        0.05_f64..2.0,
        -200.0_f64..200.0,
        0.0_f64..220.0,
        any::<bool>(),
    )
        .prop_map(|(length, lo, width, free)| Link {
            length,
            limits: if free {
                Limits::FREE
            } else {
                Limits::from_degrees(lo, (lo + width).min(360.0))
            },
        });
    (
        prop::collection::vec(link, 1..=8),
        -2.0_f64..2.0,
        -2.0_f64..2.0,
    )
        .prop_map(|(links, x, y)| Chain {
            base: Point::new(x, y),
            links,
        })
}

/// A target anywhere within 1.5 reaches of the base, many of them out of reach.
fn target_for(chain: &Chain) -> impl Strategy<Value = Point> + use<> {
    let (base, r) = (chain.base, 1.5 * chain.reach());
    (-r..r, -r..r).prop_map(move |(dx, dy)| base + Point::new(dx, dy))
}

fn method() -> impl Strategy<Value = Method> {
    prop::sample::select(Method::ALL.to_vec())
}

/// A short run budget keeps the report method (which rarely stalls) quick.
fn settings(method: Method) -> SolverSettings {
    SolverSettings {
        max_iterations: 2_000,
        ..SolverSettings::for_method(method)
    }
}

fn final_distance(chain: &Chain, method: Method, target: Point) -> f64 {
    let s = settings(method);
    let mut angles = chain.rest_pose(true);
    let mut run = Run::default();
    run.start(chain, &angles, target, &s).unwrap();
    run.finish(chain, &mut angles, &s);
    chain.tip(&angles).distance(target)
}

/// A run from the rest pose keeps every angle finite and within its limits at every
/// iteration, and ends no further from the target than it started, at the distance it reports.
fn angles_stay_finite_and_within_limits(
    chain: &Chain,
    target: Point,
    method: Method,
) -> Result<(), TestCaseError> {
    let s = settings(method);
    let mut angles = chain.rest_pose(true);
    let start = chain.tip(&angles).distance(target);
    let mut run = Run::default();
    run.start(chain, &angles, target, &s).unwrap();
    while !run.iterate(chain, &mut angles, &s).is_finished() {
        for (a, l) in angles.iter().zip(&chain.links) {
            prop_assert!(a.is_finite(), "non-finite angle {a}");
            prop_assert!(l.limits.contains(*a), "{a} outside {:?}", l.limits);
        }
    }
    for (a, l) in angles.iter().zip(&chain.links) {
        prop_assert!(a.is_finite() && l.limits.contains(*a));
    }
    let end = chain.tip(&angles).distance(target);
    prop_assert!(end <= start + 1e-12, "ended at {end}, started at {start}");
    prop_assert!(
        (end - run.distance()).abs() < 1e-9,
        "reported {} but is {end}",
        run.distance()
    );
    Ok(())
}

/// `limit-aware` reaches wherever plain clamping (`dls`) does, and elsewhere ends no further.
fn limit_aware_no_worse_than_clamping(chain: &Chain, target: Point) -> Result<(), TestCaseError> {
    let clamped = final_distance(chain, Method::Dls, target);
    let aware = final_distance(chain, Method::LimitAware, target);
    let threshold = settings(Method::LimitAware).threshold;
    if clamped <= threshold {
        prop_assert!(
            aware <= threshold,
            "clamping reached ({clamped}), limit-aware did not ({aware})"
        );
    } else {
        // Both stop within the stall test's relative precision of where they settle.
        let slack = 1e-9 + STALL_IMPROVEMENT * clamped;
        prop_assert!(
            aware <= clamped + slack,
            "limit-aware {aware} vs clamping {clamped}"
        );
    }
    Ok(())
}

proptest! {
    // proptest without `std` has no failure file: a failure's shrunk case is added below as
    // a test of its own. Runs are reproducible, from proptest's fixed seed.
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn angles_stay_finite_and_within_limits_and_the_end_is_no_worse_than_the_start(
        (chain, target) in chain().prop_flat_map(|c| { let t = target_for(&c); (Just(c), t) }),
        method in method(),
    ) {
        angles_stay_finite_and_within_limits(&chain, target, method)?;
    }

    #[test]
    fn limit_aware_is_never_worse_than_clamping_alone(
        (chain, target) in chain().prop_flat_map(|c| { let t = target_for(&c); (Just(c), t) }),
    ) {
        limit_aware_no_worse_than_clamping(&chain, target)?;
    }
}

/// Cases the property tests once shrank a failure to.
mod regressions {
    use super::*;

    #[test]
    fn a_fixed_joint_then_a_free_one_next_to_the_base() {
        let chain = Chain {
            base: Point::new(-0.1191206300506985, -0.8457292590529458),
            links: vec![
                Link {
                    length: 0.05,
                    limits: Limits { min: 0.0, max: 0.0 },
                },
                Link {
                    length: 0.05,
                    limits: Limits::FREE,
                },
            ],
        };
        let target = Point::new(-0.12154303097701712, -0.8457292590529458);
        limit_aware_no_worse_than_clamping(&chain, target).unwrap();
        for method in Method::ALL {
            angles_stay_finite_and_within_limits(&chain, target, method).unwrap();
        }
    }

    #[test]
    fn fabrik_on_one_link_whose_limits_leave_out_zero() {
        let chain = Chain {
            base: Point::ZERO,
            links: vec![Link {
                length: 0.05,
                limits: Limits {
                    min: -0.9625687023939314,
                    max: -0.2594930649378124,
                },
            }],
        };
        let target = Point::new(0.0, -0.05766584024886885);
        angles_stay_finite_and_within_limits(&chain, target, Method::Fabrik).unwrap();
        limit_aware_no_worse_than_clamping(&chain, target).unwrap();
    }
}
