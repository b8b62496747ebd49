//! The playground's app: its headless core plugin, its window plugin and the windowed app
//! `cargo run` opens.

use std::path::{Path, PathBuf};

use bevy::prelude::*;

use crate::{automation, cli, input, scene, ui, view};

/// The headless scene: the IK plugin, the arm entities and the click path.
///
/// `arm` is the arm file to load; `None`, or a file that fails to load, gives the built-in
/// arm (the failure is kept in [`scene::ArmLoadError`] for the UI to show). Arm files are
/// assets: without an `AssetPlugin` in the app, the plugin adds [`scene::arm_assets`] for
/// the folder of `arm`.
#[derive(Default)]
pub struct ArmIkPlugin {
    /// The arm file to start with.
    pub arm: Option<PathBuf>,
}

impl Plugin for ArmIkPlugin {
    fn build(&self, app: &mut App) {
        if !app.is_plugin_added::<AssetPlugin>() {
            let folder = self.arm.as_deref().and_then(Path::parent);
            app.add_plugins(scene::arm_assets(folder.unwrap_or(Path::new("assets"))));
        }
        app.init_resource::<scene::ArmSource>()
            .init_resource::<scene::ArmLoadError>()
            .insert_resource(scene::StartArm(self.arm.clone()));
        app.add_plugins((
            bevy_ik2d::plugin::IkPlugin::default(),
            scene::plugin,
            input::plugin,
        ));
    }
}

/// Rendering, camera, the egui inspector and automation; needs `DefaultPlugins` and
/// [`ArmIkPlugin`].
pub struct ArmIkViewPlugin;

impl Plugin for ArmIkViewPlugin {
    fn build(&self, app: &mut App) {
        app.add_plugins((view::plugin, ui::plugin, automation::plugin));
    }
}

/// Task pools with every core in the compute pool, which runs the solver's parallel
/// iteration over arms. Bevy's default leaves a 2-core machine one compute thread (a
/// quarter each to I/O and async compute, at least one each).
pub fn task_pools() -> TaskPoolPlugin {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut options = TaskPoolOptions::default();
    options.compute.min_threads = cores;
    TaskPoolPlugin {
        task_pool_options: options,
    }
}

/// The windowed scene, as `cargo run` opens it.
pub fn scene_app(arm: &Path, options: &cli::SceneOptions) -> App {
    let mut app = App::new();
    app.add_plugins(
        DefaultPlugins
            .set(WindowPlugin {
                primary_window: Some(Window {
                    title: "Arm IK".into(),
                    resolution: (options.width.max(1), options.height.max(1)).into(),
                    ..default()
                }),
                ..default()
            })
            .set(task_pools())
            .set(scene::arm_assets(arm.parent().unwrap_or(Path::new(".")))),
    )
    .add_plugins((
        ArmIkPlugin {
            arm: Some(arm.to_path_buf()),
        },
        ArmIkViewPlugin,
    ))
    .insert_resource(automation::Automation::from(options))
    .insert_resource(view::Antialiasing(options.msaa));
    app.world_mut().resource_mut::<view::ReachMap>().enabled = options.reach_map;
    if let Some(method) = options.compare {
        *app.world_mut().resource_mut::<scene::CompareSettings>() = scene::CompareSettings {
            enabled: true,
            method,
        };
    }
    app
}
