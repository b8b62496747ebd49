//! Compare: a second arm, drawn see-through, solving the same targets from the same start
//! poses with another method, so that two methods can be watched side by side. To the
//! plugin it is just another chain with other settings.

use bevy::prelude::*;

use super::{Arm, ArmSource, MainArm, RestartRun, compared_with, spawn_arm};
use bevy_ik2d::plugin::{IkChain, IkChainSolver, IkJoint, IkSettings};
use bevy_ik2d::solver::Method;

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<CompareSettings>()
        .add_systems(Update, (sync_comparison, follow_main_settings).chain());
}

/// Whether a comparison arm is shown, and which method it uses.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Resource)]
pub struct CompareSettings {
    /// Show the comparison arm.
    pub enabled: bool,
    /// Its method.
    pub method: Method,
}

impl Default for CompareSettings {
    /// The report's method beside the scene's default, the comparison people ask for.
    fn default() -> Self {
        Self {
            enabled: false,
            method: Method::PseudoInverse,
        }
    }
}

/// Marks the comparison arm (on its chain entity) and names its method.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Component)]
pub struct Comparison {
    /// The method this arm solves with.
    pub method: Method,
}

/// The main arm: its chain, and its solver state once the plugin has measured it.
type MainArmChain<'w, 's> =
    Query<'w, 's, (&'static IkChain, Option<&'static IkChainSolver>), MainArm>;

/// Spawns, updates or despawns the comparison arm to match [`CompareSettings`]. A new one
/// starts in the main arm's pose, reaching for its target.
fn sync_comparison(
    mut commands: Commands,
    compare: Res<CompareSettings>,
    source: Res<ArmSource>,
    main: MainArmChain,
    joints: Query<&IkJoint>,
    mut existing: Query<(&Arm, &mut Comparison, &mut IkChain)>,
    mut restart: MessageWriter<RestartRun>,
) {
    let Ok((main_chain, main_solver)) = main.single() else {
        return;
    };
    match (compare.enabled, existing.iter_mut().next()) {
        (false, Some((arm, _, _))) => {
            commands.entity(arm.root).despawn();
        }
        (true, Some((_, mut comparison, mut chain))) => {
            if comparison.method != compare.method {
                comparison.method = compare.method;
                chain.settings = compared_with(&main_chain.settings, compare.method);
                restart.write(RestartRun);
            }
        }
        (true, None) => {
            let start: Vec<f32> = main_solver
                .map(|s| {
                    s.joints()
                        .iter()
                        .filter_map(|&e| joints.get(e).ok().map(|j| j.angle))
                        .collect()
                })
                .unwrap_or_default();
            let chain = IkChain {
                settings: compared_with(&main_chain.settings, compare.method),
                ..main_chain.clone()
            };
            let entity = spawn_arm(&mut commands, &source.file, chain, Some(&start), true);
            commands.entity(entity).insert((
                Name::new("Comparison arm"),
                Comparison {
                    method: compare.method,
                },
            ));
        }
        (false, None) => {}
    }
}

/// The comparison arm takes the main arm's settings, with its own method, whenever the main
/// arm's change (the keys, and the inspector unless it is editing the comparison arm); its
/// own edits stand until then.
fn follow_main_settings(
    main: MainArmChain,
    mut seen: Local<Option<(IkSettings, u32)>>,
    mut compared: Query<(&Comparison, &mut IkChain)>,
) {
    let Ok((main_chain, _)) = main.single() else {
        return;
    };
    let current = (main_chain.settings, main_chain.iterations_per_tick);
    if *seen == Some(current) {
        return;
    }
    *seen = Some(current);
    for (comparison, mut chain) in &mut compared {
        let wanted = compared_with(&main_chain.settings, comparison.method);
        if chain.settings != wanted || chain.iterations_per_tick != main_chain.iterations_per_tick {
            chain.settings = wanted;
            chain.iterations_per_tick = main_chain.iterations_per_tick;
        }
    }
}
