use proptest::prelude::*;

use super::*;
use bevy_ik2d::solver::{Point, Run, Solve, SolverSettings};

/// Values people might type: ordinary ones, zero, negatives, huge, NaN, infinities.
fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -400.0_f64..400.0,
        1 => Just(0.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(-1e300),
    ]
}

fn link() -> impl Strategy<Value = LinkDef> {
    (number(), number(), number(), number()).prop_map(|(length_ratio, width, min_deg, max_deg)| {
        LinkDef {
            name: "link".into(),
            length_ratio,
            width,
            min_deg,
            max_deg,
        }
    })
}

fn arm() -> impl Strategy<Value = ArmFile> {
    (
        (number(), number()),
        number(),
        (number(), number()),
        (number(), number(), number(), number()),
        prop::collection::vec(link(), 0..12),
    )
        .prop_map(
            |(base, reach, initial_target, (a, b, c, d), links)| ArmFile {
                name: "generated".into(),
                base,
                reach,
                initial_target,
                canvas: CanvasDef {
                    min: (a, b),
                    max: (c, d),
                },
                links,
                solver: None,
                iterations_per_tick: None,
            },
        )
}

proptest! {
    // Without proptest's `std` there is no failure file: a shrunk failure becomes a test
    // in tests.rs. Runs are reproducible, from proptest's fixed seed.
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn any_text_parses_or_errors_without_panicking(
        chars in prop::collection::vec(any::<char>(), 0..=200),
    ) {
        let text: String = chars.into_iter().collect();
        let _ = ArmFile::parse(&text, "fuzz.ron");
    }

    #[test]
    fn generated_files_are_either_rejected_naming_a_field_or_solve_within_limits(
        arm in arm(),
        tx in -5.0_f64..5.0,
        ty in -5.0_f64..5.0,
    ) {
        let text = ron::ser::to_string(&arm).unwrap();
        match ArmFile::parse(&text, "generated.ron") {
            Err(ArmFileError::Invalid { problems, .. }) => {
                prop_assert!(!problems.is_empty());
                for p in &problems {
                    prop_assert!(!p.field.is_empty() && !p.message.is_empty());
                }
            }
            // RON has no literal for some values (NaN round-trips, inf may not): a syntax
            // error with a position is an acceptable answer too.
            Err(ArmFileError::Syntax { line, .. }) => prop_assert!(line >= 1),
            Err(other) => prop_assert!(false, "unexpected {other}"),
            Ok(valid) => {
                let chain = valid.chain();
                let mut angles = chain.rest_pose(true);
                let settings = SolverSettings { max_iterations: 300, ..SolverSettings::default() };
                let mut run = Run::default();
                run.start(&chain, &angles, Point::new(tx, ty), &settings).unwrap();
                run.finish(&chain, &mut angles, &settings);
                for (a, l) in angles.iter().zip(&chain.links) {
                    prop_assert!(a.is_finite() && l.limits.contains(*a));
                }
            }
        }
    }
}
