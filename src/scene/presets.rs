//! Every solver-settings preset of the scene in one place: the scene's own (animated), the
//! one an arm file gives, the report's, the comparison arm's and the race's.

use crate::arm_file::ArmFile;
use bevy_ik2d::plugin::IkSettings;
use bevy_ik2d::solver::{Method, SolverSettings};

/// Iterations per fixed tick in the scene unless an arm file says otherwise: at the
/// report's 1/100 step a retarget across the canvas then settles in about 1.5 s.
pub const SCENE_ITERATIONS_PER_TICK: u32 = 8;

/// The scene's solver settings for `method`: that method's preset, animated (the report's
/// 1/100 step, a stall window of 200 iterations) for every method but the report's, whose
/// preset is animated already.
pub fn scene_settings(method: Method) -> SolverSettings {
    match method {
        Method::PseudoInverse => SolverSettings::report(),
        _ => SolverSettings {
            step_fraction: 0.01,
            stall_window: 200,
            ..SolverSettings::for_method(method)
        },
    }
}

/// The solver settings and iterations per tick an arm file saves, or the scene's defaults.
pub fn file_settings(file: &ArmFile) -> (SolverSettings, u32) {
    (
        file.solver
            .unwrap_or_else(|| scene_settings(Method::default())),
        file.iterations_per_tick
            .unwrap_or(SCENE_ITERATIONS_PER_TICK),
    )
}

/// The report's method exactly, keeping whether the limits are on.
pub fn report_settings(current: &SolverSettings) -> SolverSettings {
    SolverSettings {
        constraints: current.constraints,
        ..SolverSettings::report()
    }
}

/// The main arm's settings with `method` instead, using that method's own damping, stall
/// window and restarts where the two differ (the report's λ = 0 and no stall detection).
pub fn compared_with(main: &IkSettings, method: Method) -> IkSettings {
    let mut s = *main;
    s.method = method;
    let own = if method == Method::PseudoInverse {
        Some(IkSettings::for_method(Method::PseudoInverse))
    } else if main.method == Method::PseudoInverse {
        Some(IkSettings::from(scene_settings(method)))
    } else {
        None
    };
    if let Some(own) = own {
        s.damping = own.damping;
        s.stall_window = own.stall_window;
        s.restarts = own.restarts;
    }
    s
}

/// What the race runs `method` with: its own preset at full steps, with the main arm's
/// threshold and limits.
pub fn race_settings(method: Method, base: &SolverSettings) -> SolverSettings {
    SolverSettings {
        threshold: base.threshold,
        constraints: base.constraints,
        ..SolverSettings::for_method(method)
    }
}
