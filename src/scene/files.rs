//! Arm files in the running scene: hot reload of the file in use, loading another (a preset
//! or any path) and saving the current arm with its edited limits and solver settings.
//!
//! A file that fails to load never replaces the arm: the error goes to [`ArmLoadError`]
//! (the UI's banner) and the log, and the last good arm stays.

use std::path::{Path, PathBuf};
use std::time::SystemTime;

use bevy::ecs::system::SystemParam;
use bevy::prelude::*;

use super::{Arm, ArmLoadError, ArmSource, Canvas, Comparison, MainArm, file_chain, spawn_arm};
use crate::arm_file::{ArmFile, LinkDef};
use crate::ik::SolverSettings;
use crate::plugin::{IkChain, IkChainSolver, IkJoint};

pub(super) fn plugin(app: &mut App) {
    app.add_message::<LoadArm>()
        .add_message::<SaveArm>()
        .init_resource::<ArmNotice>()
        .init_resource::<ArmWatch>()
        .add_systems(Update, (watch_arm_file, load_arms, save_arms).chain());
}

/// Replaces the arm with the one in `path`, taking its solver settings if it has any.
#[derive(Message, Debug, Clone, PartialEq, Eq)]
pub struct LoadArm {
    /// The arm file.
    pub path: PathBuf,
}

/// Saves the current arm, its limits and the solver settings to `path`.
#[derive(Message, Debug, Clone, PartialEq, Eq)]
pub struct SaveArm {
    /// Where to write.
    pub path: PathBuf,
}

/// The last good news about arm files (saved, reloaded), for the UI.
#[derive(Resource, Debug, Default, Clone, PartialEq, Eq)]
pub struct ArmNotice(pub Option<String>);

/// When the file in use was last looked at, seconds ago.
#[derive(Resource, Debug, Default)]
pub struct ArmWatch {
    since_check: f32,
}

/// How often the file in use is looked at, seconds.
const WATCH_PERIOD: f32 = 0.25;

pub(super) fn modified(path: &Path) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// What replacing the arm touches: shared by reload and load.
#[derive(SystemParam)]
struct ArmSwap<'w, 's> {
    commands: Commands<'w, 's>,
    arms: Query<'w, 's, (&'static Arm, &'static IkChain, Has<Comparison>)>,
    error: ResMut<'w, ArmLoadError>,
    notice: ResMut<'w, ArmNotice>,
}

impl ArmSwap<'_, '_> {
    /// The main arm's chain.
    fn main_chain(&self) -> Option<IkChain> {
        self.arms
            .iter()
            .find(|(_, _, compared)| !compared)
            .map(|(_, chain, _)| chain.clone())
    }

    /// Puts the arm read from `path` in place of the current ones, with the chain `chain`
    /// makes of the new file, and returns the file; or reports why it could not be read
    /// and keeps the arms there are. (A comparison arm comes back on its own.)
    fn swap(
        &mut self,
        path: &Path,
        chain: impl FnOnce(&ArmFile) -> IkChain,
        done: &str,
    ) -> Option<ArmFile> {
        match ArmFile::load(path) {
            Ok(file) => {
                for (arm, _, _) in &self.arms {
                    self.commands.entity(arm.root).despawn();
                }
                spawn_arm(&mut self.commands, &file, chain(&file), None, false);
                self.commands
                    .insert_resource(Canvas(super::canvas_rect(&file)));
                info!("{done} {}", path.display());
                self.notice.0 = Some(format!("{done} {}", path.display()));
                self.error.0 = None;
                Some(file)
            }
            Err(e) => {
                let message = format!("{e} (keeping the arm loaded before)");
                error!("{message}");
                self.error.0 = Some(message);
                None
            }
        }
    }
}

/// Reloads the arm file in use when its modification time changes, keeping the target and
/// the solver settings.
fn watch_arm_file(
    time: Res<Time>,
    mut watch: ResMut<ArmWatch>,
    mut source: ResMut<ArmSource>,
    mut swap: ArmSwap,
) {
    watch.since_check += time.delta_secs();
    if watch.since_check < WATCH_PERIOD {
        return;
    }
    watch.since_check = 0.0;
    let Some(path) = source.path.clone() else {
        return;
    };
    let now = modified(&path);
    if now == source.modified {
        return;
    }
    // Whatever the outcome, this version of the file has been seen.
    source.modified = now;
    let kept = swap.main_chain();
    let chain = |file: &ArmFile| kept.unwrap_or_else(|| file_chain(file, None));
    if let Some(file) = swap.swap(&path, chain, "reloaded") {
        source.file = file;
    }
}

/// Loads the arm files asked for, with their solver settings; the last request of a frame
/// wins.
fn load_arms(
    mut requests: MessageReader<LoadArm>,
    mut source: ResMut<ArmSource>,
    mut swap: ArmSwap,
) {
    let Some(request) = requests.read().last().cloned() else {
        return;
    };
    if let Some(file) = swap.swap(&request.path, |file| file_chain(file, None), "loaded") {
        *source = ArmSource {
            modified: modified(&request.path),
            path: Some(request.path),
            file,
        };
    }
}

/// Saves the current arm where asked.
fn save_arms(
    mut requests: MessageReader<SaveArm>,
    source: Res<ArmSource>,
    mut error: ResMut<ArmLoadError>,
    mut notice: ResMut<ArmNotice>,
    arms: Query<(&IkChain, &IkChainSolver), MainArm>,
    joints: Query<&IkJoint>,
) {
    for request in requests.read() {
        let Ok((chain, solver)) = arms.single() else {
            continue;
        };
        let current: Vec<IkJoint> = solver
            .joints()
            .iter()
            .filter_map(|e| joints.get(*e).ok().copied())
            .collect();
        let target = super::target_point(chain).unwrap_or(Vec2::new(
            source.file.initial_target.0 as f32,
            source.file.initial_target.1 as f32,
        ));
        let file = current_arm_file(
            &source.file,
            &current,
            target,
            &chain.settings,
            chain.iterations_per_tick,
        );
        match file.save(&request.path) {
            Ok(()) => {
                info!("saved {}", request.path.display());
                notice.0 = Some(format!("saved {}", request.path.display()));
            }
            Err(e) => {
                error!("{e}");
                error.0 = Some(e.to_string());
            }
        }
    }
}

/// Degrees as saved: rounded to 1e-5°, finer than the f32 radians a joint holds resolve,
/// so that a limit read from a file in whole degrees saves as those degrees again.
fn saved_degrees(radians: f64) -> f64 {
    (radians.to_degrees() * 1e5).round() / 1e5
}

/// The arm file for the scene as it stands: `loaded` with the joints' current limits, the
/// current target as the initial one, and the solver settings.
pub fn current_arm_file(
    loaded: &ArmFile,
    joints: &[IkJoint],
    target: Vec2,
    settings: &SolverSettings,
    iterations_per_tick: u32,
) -> ArmFile {
    let links = loaded
        .links
        .iter()
        .zip(joints)
        .map(|(def, joint)| {
            let limits = joint.limits();
            LinkDef {
                min_deg: saved_degrees(limits.min),
                max_deg: saved_degrees(limits.max),
                ..def.clone()
            }
        })
        .collect();
    ArmFile {
        initial_target: (f64::from(target.x), f64::from(target.y)),
        links,
        solver: Some(*settings),
        iterations_per_tick: Some(iterations_per_tick),
        ..loaded.clone()
    }
}
