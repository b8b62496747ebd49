//! The reachability overlay: the canvas coloured by the smallest distance the arm can reach
//! at each point under the current limits, computed off the main thread and recomputed
//! when the arm or its limits change.

use std::hash::{Hash, Hasher};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};

use bevy::asset::RenderAssetUsages;
use bevy::prelude::*;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};
use bevy::tasks::{AsyncComputeTaskPool, Task, futures::check_ready};

use crate::scene::{Canvas, MainArm};
use bevy_ik2d::plugin::{IkChain, IkChainSolver};
use bevy_ik2d::solver::reach::{self, Reach, classify};
use bevy_ik2d::solver::{Chain, Point};

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<ReachMap>()
        .add_systems(Update, update_reach_map);
}

/// Cells across and down the canvas.
pub const MAP_CELLS: u32 = 120;

/// The overlay's state, shown and switched in the inspector.
#[derive(Resource, Default)]
pub struct ReachMap {
    /// Whether the overlay is shown (and kept up to date).
    pub enabled: bool,
    /// Rows finished of the map being computed, and of how many; `None` when idle.
    pub progress: Option<(u32, u32)>,
    shown_key: Option<u64>,
    job: Option<Job>,
    sprite: Option<Entity>,
}

struct Job {
    key: u64,
    rows: Arc<AtomicU32>,
    cancel: Arc<AtomicBool>,
    task: Task<Vec<f64>>,
}

/// What the map depends on: the chain (base, lengths, limits) and whether limits apply.
fn key(chain: &Chain, constraints: bool, canvas: Rect) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    constraints.hash(&mut h);
    for v in [chain.base.x, chain.base.y] {
        v.to_bits().hash(&mut h);
    }
    for l in &chain.links {
        for v in [l.length, l.limits.min, l.limits.max] {
            v.to_bits().hash(&mut h);
        }
    }
    for v in [canvas.min.x, canvas.min.y, canvas.max.x, canvas.max.y] {
        v.to_bits().hash(&mut h);
    }
    h.finish()
}

/// Keeps the reachability map's sprite to the switch and the arm: a new map computed off
/// the main thread whenever the chain, its limits or the canvas change, shown once ready.
fn update_reach_map(
    mut commands: Commands,
    mut map: ResMut<ReachMap>,
    canvas: Res<Canvas>,
    arms: Query<(&IkChain, &IkChainSolver), MainArm>,
    mut images: ResMut<Assets<Image>>,
    mut sprites: Query<(&mut Sprite, &mut Visibility)>,
) {
    let map = &mut *map;
    if let Some(entity) = map.sprite
        && let Ok((_, mut visibility)) = sprites.get_mut(entity)
    {
        let wanted = if map.enabled {
            Visibility::Inherited
        } else {
            Visibility::Hidden
        };
        visibility.set_if_neq(wanted);
    }
    if !map.enabled {
        if let Some(job) = map.job.take() {
            job.cancel.store(true, Ordering::Relaxed);
        }
        map.progress = None;
        return;
    }
    let Ok((ik_chain, solver)) = arms.single() else {
        return;
    };
    let constraints = ik_chain.settings.constraints;
    let wanted = key(solver.exact().chain, constraints, canvas.0);
    if map.shown_key != Some(wanted) && map.job.as_ref().is_none_or(|j| j.key != wanted) {
        if let Some(old) = map.job.take() {
            old.cancel.store(true, Ordering::Relaxed);
        }
        map.job = Some(start_job(
            solver.exact().chain.clone(),
            constraints,
            canvas.0,
            wanted,
        ));
    }
    let Some(job) = map.job.as_mut() else {
        map.progress = None;
        return;
    };
    map.progress = Some((job.rows.load(Ordering::Relaxed), MAP_CELLS));
    let Some(values) = check_ready(&mut job.task) else {
        return;
    };
    let key = job.key;
    map.job = None;
    map.progress = None;
    map.shown_key = Some(key);
    let pixels = colours(&values, reach::map_settings(true).threshold, 110);
    let image = images.add(Image::new(
        Extent3d {
            width: MAP_CELLS,
            height: MAP_CELLS,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        pixels,
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::default(),
    ));
    show_map(&mut commands, map, &mut sprites, image, canvas.0);
}

/// The map of `chain` over `canvas` computed on the async pool, row by row, until done or
/// cancelled.
fn start_job(chain: Chain, constraints: bool, canvas: Rect, key: u64) -> Job {
    let grid = reach::Grid {
        min: Point::new(f64::from(canvas.min.x), f64::from(canvas.min.y)),
        max: Point::new(f64::from(canvas.max.x), f64::from(canvas.max.y)),
        cols: MAP_CELLS,
        rows: MAP_CELLS,
    };
    let solve = reach::map_settings(constraints);
    let rows = Arc::new(AtomicU32::new(0));
    let cancel = Arc::new(AtomicBool::new(false));
    let (r, x) = (rows.clone(), cancel.clone());
    let task = AsyncComputeTaskPool::get().spawn(async move {
        reach::reach_map(&chain, grid, &solve, &r, &|| x.load(Ordering::Relaxed))
    });
    Job {
        key,
        rows,
        cancel,
        task,
    }
}

/// `image` shown over the canvas: on the map's sprite, or a new one.
fn show_map(
    commands: &mut Commands,
    map: &mut ReachMap,
    sprites: &mut Query<(&mut Sprite, &mut Visibility)>,
    image: Handle<Image>,
    c: Rect,
) {
    match map.sprite.and_then(|e| sprites.get_mut(e).ok()) {
        Some((mut sprite, _)) => {
            sprite.image = image;
            sprite.custom_size = Some(c.size());
            // A new arm file may bring another canvas.
            commands
                .entity(map.sprite.expect("a sprite was found"))
                .insert(Transform::from_translation(c.center().extend(-5.0)));
        }
        None => {
            let entity = commands
                .spawn((
                    Name::new("Reachability map"),
                    Sprite {
                        image,
                        custom_size: Some(c.size()),
                        ..default()
                    },
                    Transform::from_translation(c.center().extend(-5.0)),
                ))
                .id();
            map.sprite = Some(entity);
        }
    }
}

/// RGBA colours of a map: reached green, near amber, far red, with `alpha`.
pub fn colours(map: &[f64], threshold: f64, alpha: u8) -> Vec<u8> {
    map.iter()
        .flat_map(|&d| {
            let [r, g, b] = match classify(d, threshold) {
                Reach::Reached => [40, 170, 90],
                Reach::Near => [220, 170, 40],
                Reach::Far => [190, 50, 50],
            };
            [r, g, b, alpha]
        })
        .collect()
}
