//! Any line of a targets file: a point, nothing (blank or comment) or an error, never a
//! panic; a point it accepts solves to finite numbers on the report's arm.
#![no_main]

use arm_ik::arm_file::ArmFile;
use bevy_ik2d::solver::{Point, Run, Solve, SolverSettings};
use arm_ik::targets::parse_line;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(line) = std::str::from_utf8(data) else {
        return;
    };
    let Some(Ok((x, y))) = parse_line(line) else {
        return;
    };
    assert!(x.is_finite() && y.is_finite());
    let chain = ArmFile::builtin().chain();
    let mut settings = SolverSettings::default();
    settings.max_iterations = 50;
    settings.restarts = 1;
    let mut angles = chain.rest_pose(true);
    let mut run = Run::default();
    run.start(&chain, &angles, Point::new(x, y), &settings)
        .expect("a parsed target is accepted");
    run.finish(&chain, &mut angles, &settings);
    assert!(run.distance().is_finite(), "distance {}", run.distance());
    assert!(run.best_distance().is_finite());
});
