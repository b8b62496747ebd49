//! A spider of eight legs walking after the cursor over hilly ground: each leg an
//! [`IkLeg`] that finds the ground with its probe and steps by itself, the legs in two gait
//! groups that alternate (each one's neighbours in the other). The game moves only the
//! spider's body, towards the cursor, its height over the ground under it; the legs do the
//! rest; the camera keeps it in the middle. G turns the IK's gizmos on and off.
//!
//! `cargo run --release --example spider`

use std::f32::consts::PI;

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
        .add_systems(Startup, spawn)
        .add_systems(Update, toggle_gizmos)
        .add_systems(
            PostUpdate,
            follow_camera.before(TransformSystems::Propagate),
        )
        .add_systems(FixedUpdate, crawl.before(IkWalkSystems::Plan))
        .run();
}

/// The hills' height at `x`.
fn hills(x: f32) -> f32 {
    -200.0 + 40.0 * (x / 170.0).sin() + 18.0 * (x / 61.0).cos()
}

/// The spider's body, and where it is heading.
#[derive(Component)]
struct Spider;

/// How high the body rides over the ground under it.
const RIDE: f32 = 90.0;
/// Its speed along the ground, pixels a second.
const SPEED: f32 = 140.0;

fn toggle_gizmos(keys: Res<ButtonInput<KeyCode>>, mut store: ResMut<GizmoConfigStore>) {
    if keys.just_pressed(KeyCode::KeyG) {
        let (config, _) = store.config_mut::<IkGizmos>();
        config.enabled = !config.enabled;
    }
}

fn spawn(mut commands: Commands, mut store: ResMut<GizmoConfigStore>) {
    commands.spawn(Camera2d);
    // The gizmos off to start with: G shows the legs' bones and targets.
    store.config_mut::<IkGizmos>().0.enabled = false;
    // The ground: a polyline the legs stand on, and a sprite a segment for the eye.
    let points: Vec<Vec2> = (-120..=120)
        .map(|k| {
            let x = k as f32 * 10.0;
            Vec2::new(x, hills(x))
        })
        .collect();
    for pair in points.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let mid = (a + b) / 2.0;
        commands.spawn((
            Sprite::from_color(
                Color::srgb(0.3, 0.42, 0.25),
                Vec2::new(a.distance(b) + 1.0, 6.0),
            ),
            Transform::from_translation(mid.extend(-1.0))
                .with_rotation(Quat::from_rotation_z((b - a).to_angle())),
        ));
    }
    commands.spawn(IkGround::new(points));
    let body = commands
        .spawn((
            Spider,
            IkBody::default(),
            Transform::from_xyz(0.0, hills(0.0) + RIDE, 0.0),
            Visibility::default(),
            children![(
                Sprite::from_color(Color::srgb(0.55, 0.42, 0.72), Vec2::new(110.0, 40.0)),
                Transform::from_xyz(0.0, 0.0, 1.0),
            )],
        ))
        .id();
    // Eight legs along the body, their feet spread wide in front of and behind it;
    // neighbours in different gait groups.
    for i in 0..8 {
        let hip = Vec2::new(-42.0 + 12.0 * i as f32, -4.0);
        let foot = -190.0 + 54.0 * i as f32;
        spawn_leg(&mut commands, body, (hip, foot), (i % 2) as u8);
    }
}

/// A leg from `hip` on the body to a rest spot on the ground at `foot` (x, the body's
/// space): a hip turning its thigh up and out, a knee bending down, straight at spawn as a
/// game spawns one.
fn spawn_leg(commands: &mut Commands, body: Entity, (hip, foot): (Vec2, f32), group: u8) {
    let colour = Color::srgb(0.78, 0.68, 0.88);
    let (thigh, shin) = (80.0, 110.0);
    // Out towards the foot's side: +1 right, -1 left.
    let sign = if foot > hip.x { 1.0 } else { -1.0 };
    let joint = commands
        .spawn((
            IkJoint::new().with_limits(-1.8, 1.8),
            Transform::from_translation(hip.extend(0.5))
                .with_rotation(Quat::from_rotation_z(-sign * PI / 4.0)),
            Visibility::default(),
            ChildOf(body),
            children![(
                Sprite::from_color(colour, Vec2::new(8.0, thigh)),
                Transform::from_xyz(0.0, thigh / 2.0, 0.0),
            )],
        ))
        .id();
    // The knee folds the shin down on the foot's side.
    let (min, max) = if sign > 0.0 { (-2.8, 0.0) } else { (0.0, 2.8) };
    let knee = commands
        .spawn((
            IkJoint::new().with_limits(min, max),
            Transform::from_xyz(0.0, thigh, 0.0),
            Visibility::default(),
            ChildOf(joint),
            children![(
                Sprite::from_color(colour, Vec2::new(6.0, shin)),
                Transform::from_xyz(0.0, shin / 2.0, 0.0),
            )],
        ))
        .id();
    commands.spawn((
        IkChain::new(IkTarget::None),
        IkLeg {
            rest: Vec2::new(foot, -RIDE),
            stride: 50.0,
            step_height: 26.0,
            step_time: 0.2,
            group,
            probe: 200.0,
            ..IkLeg::default()
        },
        IkSpeedLimit(40.0),
        Transform::from_xyz(0.0, shin, 0.0),
        ChildOf(knee),
    ));
}

/// The game's part: the body goes after the cursor along the ground, riding at its height
/// over the ground under it.
fn crawl(
    time: Res<Time>,
    window: Single<&Window, With<PrimaryWindow>>,
    camera: Single<(&Camera, &GlobalTransform)>,
    mut spider: Single<&mut Transform, With<Spider>>,
) {
    let (camera, view) = *camera;
    let cursor = window
        .cursor_position()
        .and_then(|c| camera.viewport_to_world_2d(view, c).ok());
    let x = spider.translation.x;
    if let Some(cursor) = cursor {
        let way = (cursor.x - x).clamp(-1.0, 1.0);
        if (cursor.x - x).abs() > 4.0 {
            spider.translation.x += way * SPEED * time.delta_secs();
        }
    }
    // The hills end at ±1,200.
    spider.translation.x = spider.translation.x.clamp(-1000.0, 1000.0);
    let x = spider.translation.x;
    // Its tilt along the slope under it, its height over the ground there.
    let slope = (hills(x + 30.0) - hills(x - 30.0)) / 60.0;
    spider.rotation = Quat::from_rotation_z(slope.atan() * 0.6);
    spider.translation.y = hills(x) + RIDE;
}

/// The camera keeps the spider in the middle of the window.
fn follow_camera(
    spider: Single<&Transform, (With<Spider>, Without<Camera2d>)>,
    mut camera: Single<&mut Transform, With<Camera2d>>,
) {
    camera.translation.x = spider.translation.x;
}
