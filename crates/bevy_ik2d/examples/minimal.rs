//! The smallest use of the plugin: a three-sprite arm whose hand follows the cursor. G
//! turns the IK's debug gizmos (bones, limit arcs, target, reach) on and off.
//!
//! `cargo run --release --example minimal`

use bevy::prelude::*;
use bevy::window::PrimaryWindow;
use bevy_ik2d::prelude::*;

fn main() {
    App::new()
        .add_plugins((
            // No files to load, so no file watcher (the workspace builds Bevy with one, for
            // the playground's hot reload).
            DefaultPlugins.set(AssetPlugin {
                watch_for_changes_override: Some(false),
                ..default()
            }),
            IkPlugin::default(),
            IkGizmosPlugin,
        ))
        .add_systems(Startup, spawn_arm)
        .add_systems(Update, (follow_cursor, toggle_gizmos))
        .run();
}

fn toggle_gizmos(keys: Res<ButtonInput<KeyCode>>, mut store: ResMut<GizmoConfigStore>) {
    if keys.just_pressed(KeyCode::KeyG) {
        let (config, _) = store.config_mut::<IkGizmos>();
        config.enabled = !config.enabled;
    }
}

/// Upper arm, forearm and hand: length (pixels), limits (degrees, counter-clockwise positive,
/// as `Quat::from_rotation_z` turns: the elbow bends one way only).
const LINKS: [(f32, f32, f32); 3] = [
    (150.0, -180.0, 180.0),
    (120.0, 0.0, 150.0),
    (50.0, -70.0, 70.0),
];

fn spawn_arm(mut commands: Commands) {
    commands.spawn(Camera2d);
    // The shoulder at (0, -200); each further joint at the far end of its parent's link.
    let mut parent: Option<Entity> = None;
    let mut at = Vec3::new(0.0, -200.0, 0.0);
    for (i, &(length, min, max)) in LINKS.iter().enumerate() {
        let colour = Color::hsl(210.0 + 30.0 * i as f32, 0.6, 0.55);
        let mut link = commands.spawn((
            IkJoint::new().with_limits_deg(min, max),
            Transform::from_translation(at),
            Visibility::default(),
            children![(
                Sprite::from_color(colour, Vec2::new(22.0, length)),
                Transform::from_xyz(0.0, length / 2.0, 0.0),
            )],
        ));
        if let Some(parent) = parent {
            link.insert(ChildOf(parent));
        }
        parent = Some(link.id());
        at = Vec3::new(0.0, length, 0.0);
    }
    // The hand's far end reaches for the cursor.
    if let Some(hand) = parent {
        commands
            .entity(hand)
            .insert(IkChain::to_point(Vec2::ZERO).with_offset(at.truncate()));
    }
}

fn follow_cursor(
    window: Single<&Window, With<PrimaryWindow>>,
    camera: Single<(&Camera, &GlobalTransform)>,
    mut chain: Single<&mut IkChain>,
) {
    let (camera, view) = *camera;
    let Some(world) = window
        .cursor_position()
        .and_then(|c| camera.viewport_to_world_2d(view, c).ok())
    else {
        return;
    };
    // Written every frame, the cursor still or not: the same target again is no news to
    // the chain (no new run, its status untouched).
    chain.target = IkTarget::Point(world);
}
