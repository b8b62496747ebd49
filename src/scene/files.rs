//! Arm files in the running scene, through Bevy's asset system: the file in use is an
//! [`ArmAsset`] read by [`ArmFileLoader`] and reloaded when it is saved (Bevy's
//! `file_watcher` watches the arm folder, see [`arm_assets`]); another file (a preset or
//! any path) loads on [`LoadArm`]; [`SaveArm`] writes the current arm with its edited
//! limits and solver settings.
//!
//! A file that fails to load never replaces the arm: the error, naming the file, line and
//! field, goes to [`ArmLoadError`] (the UI's banner) and the log, and the last good arm
//! stays. Files outside the arm folder load and save, but are not watched.

use std::path::{Path, PathBuf};

use bevy::asset::io::Reader;
use bevy::asset::io::file::FileAssetReader;
use bevy::asset::{
    AssetLoadError, AssetLoadFailedEvent, AssetLoader, AssetPath, LoadContext, UnapprovedPathMode,
};
use bevy::ecs::system::SystemParam;
use bevy::prelude::*;

use super::{Arm, ArmLoadError, ArmSource, Canvas, Comparison, MainArm, file_chain, spawn_arm};
use crate::arm_file::{ArmFile, ArmFileError, LinkDef, limits_to_file};
use bevy_ik2d::plugin::{IkChain, IkChainSolver, IkJoint};
use bevy_ik2d::solver::SolverSettings;

pub(super) fn plugin(app: &mut App) {
    let root = ArmFolder::of(app);
    app.init_asset::<ArmAsset>()
        .register_asset_loader(ArmFileLoader {
            root: root.0.clone(),
        })
        .insert_resource(root)
        .add_message::<LoadArm>()
        .add_message::<SaveArm>()
        .init_resource::<ArmNotice>()
        .add_systems(Startup, load_start_arm)
        .add_systems(Update, (load_arms, apply_arm_assets, save_arms).chain());
}

/// The asset plugin the playground wants: arm files read from `folder` (any path; relative
/// ones from the working directory), watched for changes, and files elsewhere allowed
/// (arm files are the only assets, and the user names them).
pub fn arm_assets(folder: &Path) -> AssetPlugin {
    let folder = std::path::absolute(folder).unwrap_or_else(|_| folder.to_path_buf());
    AssetPlugin {
        file_path: folder.display().to_string(),
        watch_for_changes_override: Some(true),
        unapproved_path_mode: UnapprovedPathMode::Allow,
        meta_check: bevy::asset::AssetMetaCheck::Never,
        ..default()
    }
}

/// An arm file as a Bevy asset.
#[derive(Asset, TypePath, Debug, Clone)]
pub struct ArmAsset(pub ArmFile);

/// Reads and validates arm files (RON) as [`ArmAsset`]s, with the same errors as
/// [`ArmFile::load`], naming the file as the user knows it.
#[derive(TypePath)]
pub struct ArmFileLoader {
    root: PathBuf,
}

impl AssetLoader for ArmFileLoader {
    type Asset = ArmAsset;
    type Settings = ();
    type Error = ArmFileError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        _settings: &(),
        load_context: &mut LoadContext<'_>,
    ) -> Result<ArmAsset, ArmFileError> {
        let origin = self
            .root
            .join(load_context.path().path())
            .display()
            .to_string();
        let mut bytes = Vec::new();
        reader
            .read_to_end(&mut bytes)
            .await
            .map_err(|source| ArmFileError::Io {
                path: origin.clone(),
                source,
            })?;
        let text = String::from_utf8(bytes).map_err(|e| ArmFileError::Io {
            path: origin.clone(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, e),
        })?;
        ArmFile::parse(&text, &origin).map(ArmAsset)
    }

    fn extensions(&self) -> &[&str] {
        &["ron"]
    }
}

/// The watched arm folder (the asset plugin's root), absolute.
#[derive(Resource, Debug, Clone, PartialEq, Eq)]
pub struct ArmFolder(pub PathBuf);

impl ArmFolder {
    fn of(app: &App) -> Self {
        let folder = app
            .get_added_plugins::<AssetPlugin>()
            .first()
            .map_or_else(|| "assets".to_owned(), |p| p.file_path.clone());
        let root = FileAssetReader::new(folder).root_path().clone();
        Self(std::path::absolute(&root).unwrap_or(root))
    }

    /// The asset path of the file at `path`: relative inside the folder (watched), absolute
    /// outside it; and whether it is watched.
    fn asset_path(&self, path: &Path) -> (AssetPath<'static>, bool) {
        let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        match absolute.strip_prefix(&self.0) {
            Ok(inside) => (AssetPath::from_path_buf(inside.to_path_buf()), true),
            Err(_) => (AssetPath::from_path_buf(absolute), false),
        }
    }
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

/// The arm file asked for that has not loaded yet.
#[derive(Debug, Clone)]
pub(super) struct PendingArm {
    path: PathBuf,
    handle: Handle<ArmAsset>,
    watched: bool,
}

/// The arm file the scene starts with, if any, is loaded like any other; until it is, the
/// scene has no arm (and if it fails, the built-in arm).
fn load_start_arm(
    start: Res<StartArm>,
    source: Res<ArmSource>,
    mut load: MessageWriter<LoadArm>,
    mut commands: Commands,
) {
    match &start.0 {
        Some(path) => {
            load.write(LoadArm { path: path.clone() });
        }
        None => {
            let file = &source.file;
            spawn_arm(&mut commands, file, file_chain(file, None), None, false);
        }
    }
}

/// The arm file the scene starts with; `None` for the built-in arm.
#[derive(Resource, Debug, Clone, Default, PartialEq, Eq)]
pub struct StartArm(pub Option<PathBuf>);

/// Starts loading the arm files asked for; the last request of a frame wins. A file already
/// loaded is read again.
fn load_arms(
    mut requests: MessageReader<LoadArm>,
    mut source: ResMut<ArmSource>,
    folder: Res<ArmFolder>,
    server: Res<AssetServer>,
) {
    let Some(request) = requests.read().last().cloned() else {
        return;
    };
    let (asset_path, watched) = folder.asset_path(&request.path);
    let handle = server.load::<ArmAsset>(asset_path.clone());
    if server.is_loaded(&handle) {
        server.reload(asset_path);
    }
    source.pending = Some(PendingArm {
        path: request.path,
        handle,
        watched,
    });
}

/// What replacing the arm touches.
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

    /// Puts the arm of `file` in place of the current ones, with `chain`. (A comparison arm
    /// comes back on its own.)
    fn swap(&mut self, file: &ArmFile, chain: IkChain, news: String) {
        for (arm, _, _) in &self.arms {
            self.commands.entity(arm.root).despawn();
        }
        spawn_arm(&mut self.commands, file, chain, None, false);
        self.commands
            .insert_resource(Canvas(super::canvas_rect(file)));
        info!("{news}");
        self.notice.0 = Some(news);
        self.error.0 = None;
    }

    /// Reports a file that could not be used; the scene keeps its arm, or gets the built-in
    /// one if it has none yet.
    fn fail(&mut self, error: &AssetLoadError) {
        let first = self.arms.is_empty();
        let message = format!(
            "{} ({})",
            load_error_message(error),
            if first {
                "using the built-in arm instead"
            } else {
                "keeping the arm loaded before"
            }
        );
        if self.error.0.as_ref() != Some(&message) {
            error!("{message}");
        }
        if first {
            let builtin = ArmFile::builtin();
            spawn_arm(
                &mut self.commands,
                &builtin,
                file_chain(&builtin, None),
                None,
                false,
            );
            self.commands
                .insert_resource(Canvas(super::canvas_rect(&builtin)));
        }
        self.error.0 = Some(message);
    }
}

/// The loader's own message when it has one (file, line, field), else the asset server's.
fn load_error_message(error: &AssetLoadError) -> String {
    if let AssetLoadError::AssetLoaderError(e) = error
        && let Some(arm) = e.error().downcast_ref::<ArmFileError>()
    {
        return arm.to_string();
    }
    error.to_string()
}

/// Puts loaded arm files in the scene: the file asked for with its own solver settings, the
/// file in use again (saved since) keeping the target and the settings. A failure keeps the
/// arm there is.
fn apply_arm_assets(
    mut events: MessageReader<AssetEvent<ArmAsset>>,
    mut failures: MessageReader<AssetLoadFailedEvent<ArmAsset>>,
    assets: Res<Assets<ArmAsset>>,
    mut source: ResMut<ArmSource>,
    mut swap: ArmSwap,
) {
    let pending_id = source.pending.as_ref().map(|p| p.handle.id());
    let current_id = source.handle.as_ref().map(Handle::id);
    let (mut loaded, mut reloaded) = (false, false);
    for event in events.read() {
        if let AssetEvent::LoadedWithDependencies { id } | AssetEvent::Modified { id } = event {
            loaded |= Some(*id) == pending_id;
            reloaded |= Some(*id) == current_id && Some(*id) != pending_id;
        }
    }
    for failure in failures.read() {
        if Some(failure.id) == pending_id {
            source.pending = None;
            swap.fail(&failure.error);
            loaded = false;
        } else if Some(failure.id) == current_id {
            swap.fail(&failure.error);
            reloaded = false;
        }
    }
    if loaded
        && let Some(pending) = source.pending.take()
        && let Some(ArmAsset(file)) = assets.get(&pending.handle)
    {
        let mut news = format!("loaded {}", pending.path.display());
        if !pending.watched {
            news.push_str(" (outside the arm folder: not watched for changes)");
        }
        swap.swap(file, file_chain(file, None), news);
        *source = ArmSource {
            path: Some(pending.path),
            file: file.clone(),
            handle: Some(pending.handle),
            pending: None,
        };
    } else if reloaded && let Some(ArmAsset(file)) = current_id.and_then(|id| assets.get(id)) {
        // One save can come as several file events; the same arm again only clears the
        // error of a bad save in between.
        if *file == source.file {
            swap.error.0 = None;
            return;
        }
        let chain = swap.main_chain().unwrap_or_else(|| file_chain(file, None));
        let path = source.path.as_deref().unwrap_or(Path::new("?"));
        swap.swap(file, chain, format!("reloaded {}", path.display()));
        source.file = file.clone();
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
            &SolverSettings::from(&chain.settings),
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
fn saved_degrees(degrees: f64) -> f64 {
    (degrees * 1e5).round() / 1e5 + 0.0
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
            let (min_deg, max_deg) = limits_to_file(joint.limits());
            LinkDef {
                min_deg: saved_degrees(min_deg),
                max_deg: saved_degrees(max_deg),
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
