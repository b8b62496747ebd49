//! Compare: a second arm, drawn translucent, solving the same targets from the same start
//! poses with another method, so that two methods can be watched side by side.

use bevy::prelude::*;

use super::{Arm, ArmSource, IkSettings, IkTarget, RestartRun, SolverMethod, spawn_arm};

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<CompareSettings>()
        .add_systems(Update, sync_comparison);
}

/// Whether a comparison arm is shown, and which method it uses.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Resource)]
pub struct CompareSettings {
    /// Show the comparison arm.
    pub enabled: bool,
    /// Its method.
    pub method: SolverMethod,
}

impl Default for CompareSettings {
    /// The report's method beside the scene's default, the comparison people ask for.
    fn default() -> Self {
        Self {
            enabled: false,
            method: SolverMethod::Report,
        }
    }
}

/// Marks the comparison arm and names its method.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Reflect)]
pub struct Comparison {
    /// The method this arm solves with.
    pub method: SolverMethod,
}

impl IkSettings {
    /// These settings with `method` instead, using that method's own damping and stall
    /// presets where the two differ (the report's λ = 0 and no stall detection).
    pub fn compared_with(&self, method: SolverMethod) -> Self {
        let mut s = *self;
        s.method = method;
        if method == SolverMethod::Report {
            let report = Self::report();
            s.damping = report.damping;
            s.stall_window = report.stall_window;
            s.restarts = report.restarts;
        } else if self.method == SolverMethod::Report {
            let defaults = Self::default();
            s.damping = defaults.damping;
            s.stall_window = defaults.stall_window;
            s.restarts = defaults.restarts;
        }
        s
    }
}

/// Spawns, updates or despawns the comparison arm to match [`CompareSettings`]. A new one
/// starts in the main arm's pose, reaching for its target.
fn sync_comparison(
    mut commands: Commands,
    compare: Res<CompareSettings>,
    source: Res<ArmSource>,
    main: Query<(&Arm, &IkTarget), Without<Comparison>>,
    mut existing: Query<(Entity, &mut Comparison)>,
    mut restart: MessageWriter<RestartRun>,
) {
    match (compare.enabled, existing.iter_mut().next()) {
        (false, Some((entity, _))) => {
            commands.entity(entity).despawn();
        }
        (true, Some((_, mut comparison))) => {
            if comparison.method != compare.method {
                comparison.method = compare.method;
                restart.write(RestartRun);
            }
        }
        (true, None) => {
            let Ok((_, target)) = main.single() else {
                return;
            };
            let entity = spawn_arm(&mut commands, &source.file);
            commands.entity(entity).insert((
                Name::new("Comparison arm"),
                Comparison {
                    method: compare.method,
                },
                IkTarget(target.0),
                // Behind the main arm.
                Transform::from_xyz(source.file.base.0 as f32, source.file.base.1 as f32, -0.5),
            ));
            // The main arm's pose is copied in when this restart is applied.
            restart.write(RestartRun);
        }
        (false, None) => {}
    }
}
