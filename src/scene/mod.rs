//! The playground's arm, built on the plugin like any game's: one entity per link carrying
//! its [`IkJoint`] and [`LinkShape`], each a child of the previous so that transform
//! propagation places it, and the tip entity carrying the [`IkChain`] (marked [`Arm`]).
//!
//! The plugin ([`bevy_ik2d::plugin::IkPlugin`]) solves every chain; this module spawns arms
//! from arm files, turns the playground's requests (retarget, restart, reset) into edits
//! of those components, records the convergence history and keeps the comparison arm.

use std::path::PathBuf;

use bevy::prelude::*;

use crate::arm_file::ArmFile;
use bevy_ik2d::plugin::{IkChain, IkJoint, IkTarget};

mod compare;
mod files;
mod presets;
mod race;
mod requests;
mod tour;

pub use compare::{CompareSettings, Comparison};
pub use files::{
    ArmAsset, ArmFileLoader, ArmFolder, ArmNotice, LoadArm, SaveArm, StartArm, arm_assets,
    current_arm_file,
};
pub use presets::{
    SCENE_ITERATIONS_PER_TICK, compared_with, file_settings, race_settings, report_settings,
    scene_settings,
};
pub use race::{Race, RaceCurve, race_methods};
pub use requests::{HISTORY_POINTS, MAX_ITERATIONS_PER_TICK, RunHistory, SolverTiming};
pub use tour::{FigureEight, TipTrail};

pub(super) fn plugin(app: &mut App) {
    app.add_message::<Retarget>()
        .add_message::<RestartRun>()
        .add_message::<ResetPose>()
        .add_systems(Startup, spawn_scene_arm);
    requests::plugin(app);
    files::plugin(app);
    compare::plugin(app);
    race::plugin(app);
    tour::plugin(app);
}

/// The arm file in use, and where it came from.
#[derive(Resource, Debug, Clone)]
pub struct ArmSource {
    /// Path it was read from; `None` for the built-in arm.
    pub path: Option<PathBuf>,
    /// The validated definition.
    pub file: ArmFile,
    /// The file's asset, kept loaded so that a save reloads it.
    handle: Option<Handle<files::ArmAsset>>,
    /// The file asked for that has not loaded yet.
    pending: Option<files::PendingArm>,
}

impl Default for ArmSource {
    /// The built-in arm.
    fn default() -> Self {
        Self {
            path: None,
            file: ArmFile::builtin(),
            handle: None,
            pending: None,
        }
    }
}

/// The last error from loading an arm file, for the UI's banner; `None` when all is well.
#[derive(Resource, Debug, Default, Clone, PartialEq, Eq)]
pub struct ArmLoadError(pub Option<String>);

/// The world rectangle always shown whole, world units.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Reflect)]
pub struct Canvas(pub Rect);

/// A playground arm, on its chain entity (the tip): the arm file's name and where the
/// arm's hierarchy starts, so that it can be replaced whole.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Component)]
pub struct Arm {
    /// The first link's entity, the root of the arm's hierarchy.
    pub root: Entity,
}

/// The query filter for the main arm's chain entity (not the comparison arm).
pub type MainArm = (With<Arm>, Without<Comparison>);

/// The playground's system sets, besides the plugin's [`IkSystems`](bevy_ik2d::plugin::IkSystems).
///
/// `Input` runs in `RunFixedMainLoop` before the fixed loop, so that `FixedUpdate` sees each
/// click once whether a frame runs zero, one or several fixed steps; `Requests` runs in
/// `FixedUpdate` before `IkSystems::Prepare`, so that the plugin starts the runs the
/// requests ask for in the same tick.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SceneSystems {
    /// Mouse and keyboard turned into messages and controls.
    Input,
    /// Retarget, restart and reset messages turned into edits of the arms' components.
    Requests,
}

/// The rigid part of a link, as drawn.
#[derive(Component, Debug, Clone, PartialEq, Reflect)]
#[reflect(Component)]
pub struct LinkShape {
    /// Length from this joint to the next, world units.
    pub length: f32,
    /// Drawn width, world units.
    pub width: f32,
    /// Drawn see-through (the comparison arm's links).
    pub see_through: bool,
}

/// The marker drawn at the main arm's target.
#[derive(Component, Debug, Clone, Copy, Default, Reflect)]
#[reflect(Component)]
pub struct TargetMarker;

/// Moves the target of every arm to `target` (world units) and starts a new run.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub struct Retarget {
    /// The new target, world units.
    pub target: Vec2,
}

/// Starts new runs towards the current target from the current pose.
#[derive(Message, Debug, Clone, Copy, Default, PartialEq)]
pub struct RestartRun;

/// Puts every joint back to its rest angle (0, or the nearest limit) and starts a new run.
#[derive(Message, Debug, Clone, Copy, Default, PartialEq)]
pub struct ResetPose;

/// The canvas of `file` as a world rectangle.
pub fn canvas_rect(file: &ArmFile) -> Rect {
    Rect::new(
        file.canvas.min.0 as f32,
        file.canvas.min.1 as f32,
        file.canvas.max.0 as f32,
        file.canvas.max.1 as f32,
    )
}

/// The canvas and the target marker, from the built-in arm until an arm file loads (the
/// arm itself comes from [`files`]).
fn spawn_scene_arm(mut commands: Commands, source: Res<ArmSource>) {
    let file = &source.file;
    commands.insert_resource(Canvas(canvas_rect(file)));
    commands.spawn((
        Name::new("Target"),
        TargetMarker,
        Transform::from_xyz(
            file.initial_target.0 as f32,
            file.initial_target.1 as f32,
            1.0,
        ),
        Visibility::default(),
    ));
}

/// The chain an arm file asks for: its saved solver settings (or the scene's), reaching for
/// `target` or else the file's initial target.
pub fn file_chain(file: &ArmFile, target: Option<Vec2>) -> IkChain {
    let (settings, per_tick) = file_settings(file);
    let initial = Vec2::new(file.initial_target.0 as f32, file.initial_target.1 as f32);
    IkChain::to_point(target.unwrap_or(initial))
        .with_settings(settings)
        .with_iterations_per_tick(per_tick)
}

/// Spawns the arm of `file` with `chain` on its tip, its joints at rest or at `start`
/// (radians, counter-clockwise positive, one per joint), drawn `see_through` behind a main arm;
/// returns the chain (tip) entity.
pub fn spawn_arm(
    commands: &mut Commands,
    file: &ArmFile,
    chain: IkChain,
    start: Option<&[f32]>,
    see_through: bool,
) -> Entity {
    let geometry = file.chain();
    let rest = geometry.rest_pose(true);
    let mut parent = None;
    let mut previous_length = 0.0;
    let mut root = Entity::PLACEHOLDER;
    for (index, ((def, link), &angle)) in file
        .links
        .iter()
        .zip(&geometry.links)
        .zip(&rest)
        .enumerate()
    {
        // The root link stands at the base in the world (a see-through one behind); each
        // other one at the top centre of its parent, a little in front of it.
        let transform = if index == 0 {
            let depth = if see_through { -0.5 } else { 0.0 };
            Transform::from_xyz(geometry.base.x as f32, geometry.base.y as f32, depth)
        } else {
            Transform::from_xyz(0.0, previous_length, LINK_DEPTH_STEP)
        };
        let angle = start
            .filter(|s| s.len() == file.links.len())
            .map_or(angle as f32, |s| s[index]);
        let mut entity = commands.spawn((
            Name::new(def.name.clone()),
            IkJoint::new()
                .with_limits(link.limits.min as f32, link.limits.max as f32)
                .with_angle(angle),
            LinkShape {
                length: link.length as f32,
                width: def.width as f32,
                see_through,
            },
            transform,
            Visibility::default(),
        ));
        if let Some(parent) = parent {
            entity.insert(ChildOf(parent));
        } else {
            root = entity.id();
        }
        parent = Some(entity.id());
        previous_length = link.length as f32;
    }
    let mut tip = commands.spawn((
        Name::new(file.name.clone()),
        Arm { root },
        chain,
        RunHistory::new(),
        Transform::from_xyz(0.0, previous_length, 0.0),
        Visibility::default(),
    ));
    if let Some(parent) = parent {
        tip.insert(ChildOf(parent));
    }
    tip.id()
}

/// Depth step between a link and its child, so each link draws over its parent.
pub const LINK_DEPTH_STEP: f32 = 0.01;

/// The rest angle of a joint with `limits`: 0, or the nearest limit.
pub fn rest_angle(joint: &IkJoint) -> f32 {
    joint.limits().clamp(0.0) as f32
}

/// The target a chain reaches for, if it is a point.
pub fn target_point(chain: &IkChain) -> Option<Vec2> {
    match chain.target {
        IkTarget::Point(p) => Some(p),
        _ => None,
    }
}
