//! What the walking examples (`spider`, `centipede`, `character`) share: the ground drawn
//! under them, the gizmos' key, and a camera that keeps the walker in the middle.

// Each example uses part of it.
#![allow(dead_code)]

use bevy::prelude::*;
use bevy_ik2d::prelude::*;

/// A strip of sprites along `points`, for the eye (the legs stand on an [`IkGround`] or a
/// collider of the same shape).
pub fn spawn_ground_sprites(commands: &mut Commands, points: &[Vec2], colour: Color) {
    for pair in points.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let mid = (a + b) / 2.0;
        commands.spawn((
            Sprite::from_color(colour, Vec2::new(a.distance(b) + 1.0, 6.0)),
            Transform::from_translation(mid.extend(-1.0))
                .with_rotation(Quat::from_rotation_z((b - a).to_angle())),
        ));
    }
}

/// G turns the IK's gizmos on and off.
pub fn toggle_gizmos(keys: Res<ButtonInput<KeyCode>>, mut store: ResMut<GizmoConfigStore>) {
    if keys.just_pressed(KeyCode::KeyG) {
        let (config, _) = store.config_mut::<IkGizmos>();
        config.enabled = !config.enabled;
    }
}

/// What the camera follows.
#[derive(Component)]
pub struct Followed;

/// The camera keeps the [`Followed`] entity in the middle of the window, across.
pub fn follow_camera(
    followed: Single<&Transform, (With<Followed>, Without<Camera2d>)>,
    mut camera: Single<&mut Transform, With<Camera2d>>,
) {
    camera.translation.x = followed.translation.x;
}
