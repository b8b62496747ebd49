//! A spider of eight legs walking after the cursor over hilly ground: each leg an
//! [`IkLeg`] that finds the ground with its probe and steps by itself, the legs in two gait
//! groups that alternate (each one's neighbours in the other). The game moves only the
//! spider's body along x, towards the cursor; [`IkRide`] raises, lowers and tilts it over
//! its feet; the legs do the rest; the camera keeps it in the middle. G turns the IK's
//! gizmos on and off (the probes, the ground they found and the footholds, coloured by
//! gait group).
//!
//! With the `avian` feature the ground is an avian2d collider, and the legs find it by
//! avian's ray casts (`IkAvianGround`) instead of the polyline.
//!
//! `cargo run --release -p bevy_ik2d --example spider [--features avian]`

use std::f32::consts::PI;

use bevy::prelude::*;
use bevy::window::PrimaryWindow;
use bevy_ik2d::prelude::*;
use walk::{Followed, follow_camera, spawn_ground_sprites, toggle_gizmos};

mod walk;

fn main() {
    let mut app = App::new();
    app.add_plugins((
        // No files to load, so no file watcher (the workspace builds Bevy with one, for
        // the playground's hot reload).
        DefaultPlugins.set(AssetPlugin {
            watch_for_changes_override: Some(false),
            ..default()
        }),
        IkPlugin::default(),
        IkGizmosPlugin,
    ))
    .add_systems(Startup, (spawn, setup_ground))
    .add_systems(Update, toggle_gizmos)
    .add_systems(
        PostUpdate,
        follow_camera.before(TransformSystems::Propagate),
    )
    .add_systems(FixedUpdate, crawl.before(IkWalkSystems::Plan));
    // The physics world the legs' rays are cast in.
    #[cfg(feature = "avian")]
    app.add_plugins(avian2d::prelude::PhysicsPlugins::default());
    app.run();
}

/// The hills' height at `x`.
fn hills(x: f32) -> f32 {
    -200.0 + 40.0 * (x / 170.0).sin() + 18.0 * (x / 61.0).cos()
}

/// The spider's body, and where it is heading.
#[derive(Component)]
struct Spider;

/// How high the body rides over its feet.
const RIDE: f32 = 90.0;
/// Its speed along the ground, pixels a second.
const SPEED: f32 = 140.0;

fn spawn(mut commands: Commands, mut store: ResMut<GizmoConfigStore>) {
    commands.spawn(Camera2d);
    // The gizmos off to start with: G shows the legs' bones and targets.
    store.config_mut::<IkGizmos>().0.enabled = false;
    // The ground: sprites along it for the eye (`setup_ground` gives the legs its shape).
    spawn_ground_sprites(
        &mut commands,
        &ground_points(),
        Color::srgb(0.3, 0.42, 0.25),
    );
    let body = commands
        .spawn((
            Spider,
            Followed,
            IkBody::default(),
            IkRide {
                height: RIDE,
                tilt: 0.6,
                ..IkRide::default()
            },
            Transform::from_xyz(0.0, hills(0.0) + RIDE, 0.0),
            Visibility::default(),
            children![(
                Sprite::from_color(Color::srgb(0.55, 0.42, 0.72), Vec2::new(110.0, 40.0)),
                Transform::from_xyz(0.0, 0.0, 1.0),
            )],
        ))
        .id();
    // Eight legs along the body, their feet spread in front of and behind it; neighbours
    // in different gait groups.
    for i in 0..8 {
        let hip = Vec2::new(-42.0 + 12.0 * i as f32, -4.0);
        let foot = -150.0 + 300.0 / 7.0 * i as f32;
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
        Transform::from_xyz(0.0, shin, 0.0),
        ChildOf(knee),
        #[cfg(feature = "avian")]
        IkAvianGround::default(),
    ));
}

/// The ground's points: the hills every 10 across.
fn ground_points() -> Vec<Vec2> {
    (-120..=120)
        .map(|k| {
            let x = k as f32 * 10.0;
            Vec2::new(x, hills(x))
        })
        .collect()
}

/// The ground the legs stand on: a polyline ([`IkGround`]).
#[cfg(not(feature = "avian"))]
fn setup_ground(mut commands: Commands) {
    commands.spawn(IkGround::new(ground_points()));
}

/// The ground the legs stand on: an avian2d collider of the same shape, which the legs'
/// `IkAvianGround` finds by ray casts.
#[cfg(feature = "avian")]
fn setup_ground(mut commands: Commands) {
    use avian2d::prelude::*;
    commands.spawn((RigidBody::Static, Collider::polyline(ground_points(), None)));
}

/// The game's part: the body goes after the cursor along x; its height and tilt are the
/// ride's.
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
    if let Some(cursor) = cursor
        && (cursor.x - x).abs() > 4.0
    {
        let way = (cursor.x - x).clamp(-1.0, 1.0);
        // The hills end at ±1,200.
        spider.translation.x = (x + way * SPEED * time.delta_secs()).clamp(-1000.0, 1000.0);
    }
}
