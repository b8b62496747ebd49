//! One body, many goals: a figure whose chains share a pelvis and a spine, solved together
//! by priority (`IkBody`, `IkPriority`).
//!
//! - level 0: the feet, planted on the ground;
//! - level 1: the hips, while crouching (**C**): a goal on the pelvis, which slides
//!   (`IkSlider`);
//! - level 2: the main hand on a two-handed sword, reaching for the yellow ball;
//! - level 3: the off hand on the sword's handle, which the main hand carries.
//!
//! Drag the ball or a foot's ring with the mouse; **R** puts the ball high and far, where
//! only a leaning torso gets the hands there (the spine's joints are stiff: it leans only as
//! far as the arms cannot reach alone). Every chain is met within 0.1 px. Each chain's status names the chain that held it back.
//! **G** turns the gizmos (bones, and one ring round each target per priority level) off;
//! **F2** opens Bevy's world inspector, where each joint's limits, each chain's priority
//! and the slider's range are edited live (every entity named).
//!
//! `cargo run --release -p bevy_ik2d --example body`

use bevy::input::common_conditions::input_toggle_active;
use bevy::prelude::*;
use bevy::window::PrimaryWindow;
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};
use bevy_ik2d::prelude::*;
use bevy_inspector_egui::quick::WorldInspectorPlugin;
use rig::{Limb, Pelvis, chain, spawn_rig};

mod rig;

fn main() {
    App::new()
        .add_plugins((
            // No files to load, so no file watcher (the workspace builds Bevy with one, for
            // the playground's hot reload).
            DefaultPlugins.set(AssetPlugin {
                watch_for_changes_override: Some(false),
                ..default()
            }),
            EguiPlugin::default(),
            IkPlugin::default(),
            IkGizmosPlugin,
        ))
        .add_plugins(WorldInspectorPlugin::new().run_if(input_toggle_active(false, KeyCode::F2)))
        .init_resource::<Dragging>()
        .add_systems(Startup, spawn)
        .add_systems(Update, (keys, drag, place_goals).chain())
        .add_systems(EguiPrimaryContextPass, panel)
        .run();
}

const GROUND: f32 = -260.0;

/// A goal a person moves: the ball the main hand reaches for, and the feet's plants.
#[derive(Component)]
struct Handle;

/// The ball and the two plants, and the chains that reach for them.
#[derive(Component)]
struct Goal {
    chain: Entity,
}

#[derive(Resource, Default)]
struct Dragging(Option<Entity>);

/// Whether the figure crouches.
#[derive(Component)]
struct Crouch(bool);

fn spawn(mut commands: Commands) {
    commands.spawn(Camera2d);
    commands.spawn((
        Sprite::from_color(Color::srgb(0.2, 0.28, 0.2), Vec2::new(2000.0, 12.0)),
        Transform::from_xyz(0.0, GROUND - 6.0, -1.0),
    ));
    let root = commands
        .spawn((
            Name::new("body"),
            IkBody::default(),
            Transform::from_xyz(0.0, GROUND, 0.0),
            Visibility::default(),
            Crouch(false),
        ))
        .id();
    let rig = spawn_rig(&mut commands, root);
    // The ball the main hand reaches for.
    commands.spawn((
        Handle,
        Goal {
            chain: rig.hands[0],
        },
        Sprite::from_color(Color::srgb(1.0, 0.8, 0.1), Vec2::splat(22.0)),
        Transform::from_xyz(110.0, 20.0, 1.0),
    ));
    // The feet's plants, twice as far apart as the hips.
    for (foot, x) in rig.feet.into_iter().zip([-24.0, 24.0]) {
        commands.spawn((
            Handle,
            Goal { chain: foot },
            Sprite::from_color(Color::srgb(0.9, 0.3, 0.3), Vec2::new(30.0, 6.0)),
            Transform::from_xyz(x * 2.0, GROUND, 1.0),
        ));
    }
}

/// C crouches (a goal on the pelvis, level 1, or none); R puts the ball overhead; G gizmos.
fn keys(
    keys: Res<ButtonInput<KeyCode>>,
    mut commands: Commands,
    mut root: Single<(&mut Crouch, &Transform), With<IkBody>>,
    pelvis: Single<Entity, With<Pelvis>>,
    mut balls: Query<(&Goal, &mut Transform), Without<IkBody>>,
    limbs: Query<&Limb>,
    mut store: ResMut<GizmoConfigStore>,
) {
    if keys.just_pressed(KeyCode::KeyC) {
        let (crouch, at) = &mut *root;
        crouch.0 = !crouch.0;
        if crouch.0 {
            let low = at.translation.truncate() + Vec2::new(0.0, 115.0);
            commands.entity(*pelvis).insert((
                Limb("hips"),
                chain(IkTarget::Point(low)).with_max_joints(1),
                IkPriority::level(1),
            ));
        } else {
            commands.entity(*pelvis).remove::<(IkChain, Limb)>();
        }
    }
    if keys.just_pressed(KeyCode::KeyR) {
        for (goal, mut at) in &mut balls {
            if limbs.get(goal.chain).is_ok_and(|l| l.0 == "main hand") {
                at.translation = Vec3::new(120.0, 120.0, 1.0);
            }
        }
    }
    if keys.just_pressed(KeyCode::KeyG) {
        let (config, _) = store.config_mut::<IkGizmos>();
        config.enabled = !config.enabled;
    }
}

/// The left mouse drags the ball or a plant: the nearest within 40 px of the press.
fn drag(
    buttons: Res<ButtonInput<MouseButton>>,
    window: Single<&Window, With<PrimaryWindow>>,
    camera: Single<(&Camera, &GlobalTransform)>,
    mut dragging: ResMut<Dragging>,
    mut handles: Query<(Entity, &mut Transform), With<Handle>>,
) {
    let (camera, view) = *camera;
    let Some(cursor) = window
        .cursor_position()
        .and_then(|c| camera.viewport_to_world_2d(view, c).ok())
    else {
        return;
    };
    if buttons.just_pressed(MouseButton::Left) {
        dragging.0 = handles
            .iter()
            .map(|(e, t)| (e, t.translation.truncate().distance(cursor)))
            .filter(|&(_, d)| d < 40.0)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(e, _)| e);
    }
    if buttons.just_released(MouseButton::Left) {
        dragging.0 = None;
    }
    if let Some(e) = dragging.0
        && let Ok((_, mut at)) = handles.get_mut(e)
    {
        at.translation = cursor.extend(1.0);
    }
}

/// Each goal's chain reaches for where its handle stands.
fn place_goals(goals: Query<(&Goal, &Transform)>, mut chains: Query<&mut IkChain>) {
    for (goal, at) in &goals {
        if let Ok(mut chain) = chains.get_mut(goal.chain) {
            let target = IkTarget::Point(at.translation.truncate());
            if chain.target != target {
                chain.target = target;
            }
        }
    }
}

/// Each chain's status, level by level, and the chain that held it back.
fn panel(
    mut contexts: EguiContexts,
    chains: Query<(&Limb, &IkStatus, Option<&IkPriority>)>,
    names: Query<&Limb>,
) -> Result {
    egui::Window::new("body").show(contexts.ctx_mut()?, |ui| {
        ui.label("drag the ball or a foot's ring; C crouch, R reach high, G gizmos, F2 inspector");
        let mut rows: Vec<_> = chains.iter().collect();
        rows.sort_by_key(|(_, _, p)| p.map_or(0, |p| p.level));
        for (Limb(name), status, priority) in rows {
            let held = status
                .held_by
                .and_then(|h| names.get(h).ok())
                .map_or(String::new(), |l| format!(", held by the {}", l.0));
            ui.label(format!(
                "level {} {name}: {}, {:.1} px away{held}",
                priority.map_or(0, |p| p.level),
                status.state,
                status.distance
            ));
        }
    });
    Ok(())
}
