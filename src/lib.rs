//! An interactive inverse-kinematics playground: the 5-link planar right arm of the
//! arm-ik report, solved by an iterative damped pseudo-inverse under joint limits.
//!
//! - [`ik`]: the solver, plain Rust over slices, shared by every front end;
//! - [`arm_file`]: the RON arm definition and its validation;
//! - [`scene`]: the ECS arm (entities, components, the `FixedUpdate` solver systems, arm
//!   files in the running scene, the comparison arm);
//! - [`input`]: clicks, drags and keys turned into messages and controls;
//! - [`view`] and [`ui`]: what is drawn (arm, overlays, reachability map) and the egui
//!   inspector (windowed runs only);
//! - [`automation`]: screenshots, exit and frame-time figures for scripts and CI;
//! - [`cli`]: the command line (`solve`, `reach`).
//!
//! [`ArmIkPlugin`] is the headless core that tests add to `MinimalPlugins`;
//! [`ArmIkViewPlugin`] adds rendering and the inspector on top of `DefaultPlugins`.

use std::path::{Path, PathBuf};

use bevy::prelude::*;

pub mod arm_file;
pub mod automation;
pub mod cli;
pub mod ik;
pub mod input;
pub mod scene;
pub mod ui;
pub mod view;

/// The scene's system sets, in the order they run each frame.
///
/// `Input` runs in `RunFixedMainLoop` before the fixed loop; `ReadTarget` and `Solve` run
/// chained in `FixedUpdate` (zero or more times a frame); `WriteBack` runs after the fixed
/// loop, so it can blend the last two fixed steps, and before transform propagation.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum IkSystems {
    /// Mouse and keyboard turned into messages.
    Input,
    /// Joints edited from outside the solver read into it; retarget, restart and reset
    /// messages applied to the arms' runs.
    ReadTarget,
    /// Solver iterations on each arm.
    Solve,
    /// Joint angles written to the links' `Transform`s.
    WriteBack,
}

/// The headless scene: the arm entities, the solver systems and the click path.
///
/// `arm` is the arm file to load; `None`, or a file that fails to load, gives the built-in
/// arm (the failure is kept in [`scene::ArmLoadError`] for the UI to show).
#[derive(Default)]
pub struct ArmIkPlugin {
    /// The arm file to start with.
    pub arm: Option<PathBuf>,
}

impl Plugin for ArmIkPlugin {
    fn build(&self, app: &mut App) {
        let (source, error) = scene::ArmSource::load(self.arm.clone());
        app.insert_resource(source).insert_resource(error);
        app.add_plugins((scene::plugin, input::plugin));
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
            .set(task_pools()),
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
