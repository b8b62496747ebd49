//! Any text given to the arm-file reader: it returns an arm or an error, never panics, and
//! an arm it accepts solves to finite numbers.
#![no_main]

use arm_ik::arm_file::ArmFile;
use bevy_ik2d::solver::{Point, Run, Solve, SolverSettings};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match ArmFile::parse(text, "fuzz.ron") {
        Err(e) => {
            let message = e.to_string();
            assert!(message.starts_with("fuzz.ron"), "{message}");
        }
        Ok(arm) => {
            let chain = arm.chain();
            assert!(chain.reach().is_finite() && chain.reach() > 0.0);
            let start = chain.rest_pose(true);
            let target = Point::new(arm.initial_target.0, arm.initial_target.1);
            let mut settings = SolverSettings::default();
            settings.max_iterations = 50;
            settings.restarts = 1;
            let mut angles = start.clone();
            let mut run = Run::default();
            run.start(&chain, &angles, target, &settings)
                .expect("a validated file's target is accepted");
            run.finish(&chain, &mut angles, &settings);
            assert!(run.distance().is_finite(), "distance {}", run.distance());
            assert!(angles.iter().all(|a| a.is_finite()));
            for (a, link) in angles.iter().zip(&chain.links) {
                assert!(link.limits.contains(*a), "{a} outside {:?}", link.limits);
            }
            // What it saves, it reads back.
            let saved = ron::ser::to_string(&arm).expect("an arm serializes");
            assert_eq!(
                ArmFile::parse(&saved, "saved.ron").expect("reads back"),
                arm
            );
        }
    }
});
