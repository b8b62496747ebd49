//! A character whose two arms are two chains from one swaying torso, each with its own
//! limits (the left arm's elbow bends the other way) and its own target: the right hand
//! follows the cursor, the left hand a ball circling beside the body.
//!
//! `cargo run --release --example character`

use arm_ik::prelude::*;
use bevy::prelude::*;
use bevy::window::PrimaryWindow;
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};

fn main() {
    App::new()
        .add_plugins((DefaultPlugins, EguiPlugin::default(), IkPlugin::default()))
        .add_systems(Startup, spawn_character)
        .add_systems(Update, (sway_torso, circle_ball, follow_cursor))
        .add_systems(EguiPrimaryContextPass, show_status)
        .run();
}

#[derive(Component)]
struct Torso;

#[derive(Component)]
struct Ball;

#[derive(Component)]
struct Cursor;

const SKIN: Color = Color::srgb(0.93, 0.76, 0.62);
const SHIRT: Color = Color::srgb(0.25, 0.45, 0.8);

/// An arm hanging from `shoulder` (in the torso's frame): upper arm, forearm, hand, the
/// elbow bending one way (`elbow` degrees, counter-clockwise positive), reaching for `target`.
fn spawn_arm(
    commands: &mut Commands,
    torso: Entity,
    shoulder: Vec2,
    elbow: (f32, f32),
    target: Entity,
    name: &str,
) {
    let links = [
        (110.0, (-170.0, 170.0), SHIRT),
        (100.0, elbow, SKIN),
        (35.0, (-60.0, 60.0), SKIN),
    ];
    let mut parent = torso;
    let mut at = shoulder;
    for (length, (min, max), colour) in links {
        parent = commands
            .spawn((
                IkJoint::new().with_limits_deg(min, max),
                // Hanging down: each joint at the far (lower) end of its parent's link.
                Transform::from_translation(at.extend(0.1)),
                Visibility::default(),
                ChildOf(parent),
                children![(
                    Sprite::from_color(colour, Vec2::new(24.0, length)),
                    Transform::from_xyz(0.0, -length / 2.0, 0.0),
                )],
            ))
            .id();
        at = Vec2::new(0.0, -length);
    }
    commands.entity(parent).insert((
        Name::new(name.to_owned()),
        IkChain::following(target).with_offset(at),
    ));
}

fn spawn_character(mut commands: Commands) {
    commands.spawn(Camera2d);
    let torso = commands
        .spawn((
            Torso,
            Sprite::from_color(SHIRT, Vec2::new(140.0, 200.0)),
            Transform::from_xyz(0.0, 0.0, 0.0),
            children![(
                Sprite::from_color(SKIN, Vec2::new(80.0, 90.0)),
                Transform::from_xyz(0.0, 150.0, 0.0),
            )],
        ))
        .id();
    let ball = commands
        .spawn((
            Ball,
            Sprite::from_color(Color::srgb(1.0, 0.8, 0.1), Vec2::splat(26.0)),
            Transform::from_xyz(-250.0, 0.0, 1.0),
        ))
        .id();
    let cursor = commands
        .spawn((
            Cursor,
            Sprite::from_color(Color::srgb(0.9, 0.3, 0.3), Vec2::splat(14.0)),
            Transform::from_xyz(250.0, 0.0, 1.0),
        ))
        .id();
    spawn_arm(
        &mut commands,
        torso,
        Vec2::new(-82.0, 85.0),
        (0.0, 150.0),
        ball,
        "left arm",
    );
    spawn_arm(
        &mut commands,
        torso,
        Vec2::new(82.0, 85.0),
        (-150.0, 0.0),
        cursor,
        "right arm",
    );
}

fn sway_torso(time: Res<Time>, mut torso: Single<&mut Transform, With<Torso>>) {
    let t = time.elapsed_secs();
    torso.translation.x = 60.0 * (0.5 * t).sin();
    torso.rotation = Quat::from_rotation_z(0.12 * (0.8 * t).sin());
}

fn circle_ball(time: Res<Time>, mut ball: Single<&mut Transform, With<Ball>>) {
    let t = time.elapsed_secs();
    ball.translation = Vec3::new(-230.0 + 110.0 * t.cos(), -20.0 + 140.0 * t.sin(), 1.0);
}

fn follow_cursor(
    window: Single<&Window, With<PrimaryWindow>>,
    camera: Single<(&Camera, &GlobalTransform)>,
    mut cursor: Single<&mut Transform, With<Cursor>>,
) {
    let (camera, view) = *camera;
    if let Some(world) = window
        .cursor_position()
        .and_then(|c| camera.viewport_to_world_2d(view, c).ok())
    {
        cursor.translation = world.extend(1.0);
    }
}

/// Each arm's status, as game code reads it.
fn show_status(mut contexts: EguiContexts, chains: Query<(&Name, &IkStatus)>) -> Result {
    egui::Window::new("arms").show(contexts.ctx_mut()?, |ui| {
        for (name, status) in &chains {
            ui.label(format!(
                "{name}: {:?}, {} iterations, {:.1} px away",
                status.state, status.iterations, status.distance
            ));
        }
    });
    Ok(())
}
