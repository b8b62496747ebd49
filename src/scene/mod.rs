//! The ECS arm: a base entity, one entity per link carrying its [`Joint`] and [`LinkShape`],
//! each a child of the previous so that transform propagation places it, and a tip marker.

use std::path::PathBuf;

use bevy::prelude::*;

use crate::arm_file::ArmFile;
use crate::ik;

mod compare;
mod files;
mod solve;

pub use compare::{CompareSettings, Comparison};
pub use files::{ArmNotice, LoadArm, SaveArm, current_arm_file};
pub use solve::{
    HISTORY_POINTS, IkSettings, MAX_ITERATIONS_PER_TICK, RunHistory, SolverControl, SolverMethod,
    SolverTiming,
};

pub(super) fn plugin(app: &mut App) {
    app.add_message::<Retarget>()
        .add_message::<RestartRun>()
        .add_message::<ResetPose>()
        .add_systems(Startup, spawn_scene_arm);
    solve::plugin(app);
    files::plugin(app);
    compare::plugin(app);
}

/// The arm file in use, and where it came from.
#[derive(Resource, Debug, Clone)]
pub struct ArmSource {
    /// Path it was read from; `None` for the built-in arm.
    pub path: Option<PathBuf>,
    /// The validated definition.
    pub file: ArmFile,
    /// The file's modification time when it was read, to notice later saves.
    pub modified: Option<std::time::SystemTime>,
}

/// The last error from loading an arm file, for the UI's banner; `None` when all is well.
#[derive(Resource, Debug, Default, Clone, PartialEq, Eq)]
pub struct ArmLoadError(pub Option<String>);

impl ArmSource {
    /// Loads `path`, falling back to the built-in arm. The error, if any, is logged and
    /// returned for the UI.
    pub fn load(path: Option<PathBuf>) -> (Self, ArmLoadError) {
        let Some(path) = path else {
            return (Self::builtin(), ArmLoadError(None));
        };
        let modified = files::modified(&path);
        match ArmFile::load(&path) {
            Ok(file) => (
                Self {
                    path: Some(path),
                    file,
                    modified,
                },
                ArmLoadError(None),
            ),
            Err(err) => {
                let message = format!("{err} (using the built-in arm instead)");
                error!("{message}");
                (Self::builtin(), ArmLoadError(Some(message)))
            }
        }
    }

    fn builtin() -> Self {
        Self {
            path: None,
            file: ArmFile::builtin(),
            modified: None,
        }
    }
}

/// The world rectangle always shown whole, world units.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Reflect)]
pub struct Canvas(pub Rect);

/// Marks the base of an arm, and lists its links in chain order.
#[derive(Component, Debug, Clone, Reflect)]
pub struct Arm {
    /// The link entities, from the base outwards.
    pub links: Vec<Entity>,
    /// The tip marker entity (top centre of the last link).
    pub tip: Entity,
}

/// Where an arm is reaching, world units.
#[derive(Component, Debug, Clone, Copy, PartialEq, Reflect)]
pub struct IkTarget(pub Vec2);

/// The solver's working state for one arm (not reflected: it is scratch, kept in step with
/// the joints, whose edits it reads each tick).
#[derive(Component, Debug, Clone)]
pub struct ArmSolver {
    /// The chain as the solver sees it: base, lengths, and limits copied from the joints.
    pub chain: ik::Chain,
    /// Joint angles at the end of the last fixed step, radians.
    pub angles: Vec<f64>,
    /// Joint angles at the end of the fixed step before, radians (for display blending).
    pub previous: Vec<f64>,
    /// The current run.
    pub run: ik::Run,
    /// How many runs this arm has started (the first, at spawn, is 1).
    pub runs_started: u64,
}

/// A joint at the bottom centre of its link.
#[derive(Component, Debug, Clone, Copy, PartialEq, Reflect)]
pub struct Joint {
    /// Angle relative to the parent link, radians, clockwise positive, 0 = straight on.
    pub angle: f64,
    /// Lower limit, radians, clockwise positive.
    pub min: f64,
    /// Upper limit, radians, clockwise positive; `min <= max`.
    pub max: f64,
}

impl Joint {
    /// The limits as the solver takes them; a swapped or NaN pair is mended, never trusted.
    pub fn limits(&self) -> ik::Limits {
        let min = if self.min.is_nan() {
            f64::NEG_INFINITY
        } else {
            self.min
        };
        let max = if self.max.is_nan() {
            f64::INFINITY
        } else {
            self.max
        };
        ik::Limits {
            min: min.min(max),
            max: max.max(min),
        }
    }
}

/// Which arm a link belongs to, and where in its chain.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Reflect)]
pub struct JointOf {
    /// The arm's base entity.
    pub arm: Entity,
    /// Position in the chain, 0 at the base.
    pub index: usize,
}

/// The rigid part of a link.
#[derive(Component, Debug, Clone, PartialEq, Reflect)]
pub struct LinkShape {
    /// Length from this joint to the next, world units.
    pub length: f32,
    /// Drawn width, world units.
    pub width: f32,
}

/// The end effector: the top centre of the last link.
#[derive(Component, Debug, Clone, Copy, Default, Reflect)]
pub struct ArmTip;

/// The marker drawn at an arm's target.
#[derive(Component, Debug, Clone, Copy, Reflect)]
pub struct TargetMarker {
    /// The arm whose target this shows.
    pub arm: Entity,
}

/// Moves the target of every arm to `target` (world units) and starts a new run.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub struct Retarget {
    /// The new target, world units.
    pub target: Vec2,
}

/// Starts a new run towards the current target (after limits or settings were edited).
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

fn spawn_scene_arm(
    mut commands: Commands,
    source: Res<ArmSource>,
    mut settings: ResMut<IkSettings>,
    mut restart: MessageWriter<RestartRun>,
) {
    let file = &source.file;
    commands.insert_resource(Canvas(canvas_rect(file)));
    if let Some(saved) = &file.solver {
        *settings = settings.with_file(saved);
    }
    // The run spawn_arm starts uses the solver's own defaults; restart it with the scene's.
    restart.write(RestartRun);
    let arm = spawn_arm(&mut commands, file);
    commands.spawn((
        Name::new("Target"),
        TargetMarker { arm },
        Transform::from_xyz(
            file.initial_target.0 as f32,
            file.initial_target.1 as f32,
            1.0,
        ),
        Visibility::default(),
    ));
}

/// Spawns the arm of `file` at rest, reaching for its initial target; returns the base entity.
pub fn spawn_arm(commands: &mut Commands, file: &ArmFile) -> Entity {
    let chain = file.chain();
    let rest = chain.rest_pose(true);
    let target = Vec2::new(file.initial_target.0 as f32, file.initial_target.1 as f32);
    let mut run = ik::Run::default();
    // The target comes from a validated file, so it is finite.
    let _ = run.start(
        &chain,
        &rest,
        ik::Point::new(target.x as f64, target.y as f64),
        &ik::SolverSettings::default(),
    );

    let base = commands
        .spawn((
            Name::new(file.name.clone()),
            Transform::from_xyz(chain.base.x as f32, chain.base.y as f32, 0.0),
            Visibility::default(),
        ))
        .id();
    let mut parent = base;
    let mut links = Vec::with_capacity(file.links.len());
    let mut previous_length = 0.0;
    for (index, ((def, link), &angle)) in file.links.iter().zip(&chain.links).zip(&rest).enumerate()
    {
        let entity = commands
            .spawn((
                Name::new(def.name.clone()),
                Joint {
                    angle,
                    min: link.limits.min,
                    max: link.limits.max,
                },
                LinkShape {
                    length: link.length as f32,
                    width: def.width as f32,
                },
                JointOf { arm: base, index },
                link_transform(previous_length, angle),
                Visibility::default(),
                ChildOf(parent),
            ))
            .id();
        links.push(entity);
        parent = entity;
        previous_length = link.length as f32;
    }
    let tip = commands
        .spawn((
            Name::new("Tip"),
            ArmTip,
            Transform::from_xyz(0.0, previous_length, 0.0),
            ChildOf(parent),
        ))
        .id();
    let mut history = RunHistory::new();
    history.begin(run.distance());
    commands.entity(base).insert((
        history,
        Arm { links, tip },
        IkTarget(target),
        ArmSolver {
            chain,
            angles: rest.clone(),
            previous: rest,
            run,
            runs_started: 1,
        },
    ));
    base
}

/// Depth step between a link and its child, so each link draws over its parent.
pub const LINK_DEPTH_STEP: f32 = 0.01;

/// A link's local transform: at the top centre of its parent (`parent_length` up the
/// parent's +y), turned clockwise by `angle` radians.
pub fn link_transform(parent_length: f32, angle: f64) -> Transform {
    Transform::from_xyz(0.0, parent_length, LINK_DEPTH_STEP)
        .with_rotation(Quat::from_rotation_z(-(angle as f32)))
}
