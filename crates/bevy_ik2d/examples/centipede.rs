//! A centipede of twelve segments and 24 legs crawling after the cursor over hilly ground.
//! Each segment is a body ([`IkBody`]) with a leg before and one behind ([`IkLeg`]s in
//! alternating gait groups, the next segment's the other way round, so that the feet down
//! make a wave along it) and rides on them ([`IkRide`]). The game moves only the head
//! along x, towards the cursor; each segment follows the one before it along the path
//! the head took. G turns the IK's gizmos on and off.
//!
//! `cargo run --release -p bevy_ik2d --example centipede`

use std::collections::VecDeque;
use std::f32::consts::PI;

use bevy::prelude::*;
use bevy::window::PrimaryWindow;
use bevy_ik2d::prelude::*;
use walk::{Followed, follow_camera, spawn_ground_sprites, toggle_gizmos};

mod walk;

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
        .init_resource::<Trail>()
        .add_systems(Startup, spawn)
        .add_systems(Update, toggle_gizmos)
        .add_systems(
            PostUpdate,
            follow_camera.before(TransformSystems::Propagate),
        )
        .add_systems(FixedUpdate, crawl.before(IkWalkSystems::Plan))
        .run();
}

/// Segments, and the gap between two along the path.
const SEGMENTS: usize = 12;
const GAP: f32 = 30.0;
/// How high each segment rides over its feet; the head's speed, px a second.
const RIDE: f32 = 36.0;
const SPEED: f32 = 60.0;

/// The hills' height at `x`.
fn hills(x: f32) -> f32 {
    -120.0 + 30.0 * (x / 150.0).sin() + 10.0 * (x / 47.0).cos()
}

/// A segment, by its place from the head (0).
#[derive(Component)]
struct Segment(usize);

/// The head's antennae, mirrored to the way it goes.
#[derive(Component)]
struct Antennae;

/// The head's path: its x, newest first, a point every unit it went.
#[derive(Resource, Default)]
struct Trail(VecDeque<f32>);

fn spawn(mut commands: Commands, mut store: ResMut<GizmoConfigStore>) {
    // Closer in than the spider's: a centipede is small.
    commands.spawn((
        Camera2d,
        Projection::Orthographic(OrthographicProjection {
            scale: 0.55,
            ..OrthographicProjection::default_2d()
        }),
        Transform::from_xyz(0.0, -60.0, 0.0),
    ));
    store.config_mut::<IkGizmos>().0.enabled = false;
    let points: Vec<Vec2> = (-150..=150)
        .map(|k| {
            let x = k as f32 * 10.0;
            Vec2::new(x, hills(x))
        })
        .collect();
    spawn_ground_sprites(&mut commands, &points, Color::srgb(0.42, 0.36, 0.24));
    commands.spawn(IkGround::new(points));
    for s in 0..SEGMENTS {
        let x = -GAP * s as f32;
        let shade = 0.75 - 0.025 * s as f32;
        let mut body = commands.spawn((
            Segment(s),
            IkBody::default(),
            IkRide {
                height: RIDE,
                tilt: 0.7,
                ..IkRide::default()
            },
            Transform::from_xyz(x, hills(x) + RIDE, 0.0),
            Visibility::default(),
            children![(
                Sprite::from_color(Color::srgb(shade, 0.35, 0.15), Vec2::new(34.0, 20.0)),
                Transform::from_xyz(0.0, 0.0, 1.0),
            )],
        ));
        if s == 0 {
            body.insert(Followed);
        }
        let body = body.id();
        if s == 0 {
            // Antennae, turned the way the head goes.
            let antennae = commands
                .spawn((
                    Antennae,
                    Transform::default(),
                    Visibility::default(),
                    ChildOf(body),
                ))
                .id();
            for turn in [0.5f32, 0.8] {
                commands.spawn((
                    Sprite::from_color(Color::srgb(0.3, 0.2, 0.1), Vec2::new(3.0, 26.0)),
                    Transform::from_xyz(16.0, 8.0, 0.5).with_rotation(Quat::from_rotation_z(-turn)),
                    ChildOf(antennae),
                ));
            }
        }
        for (k, sign) in [-1.0f32, 1.0].into_iter().enumerate() {
            spawn_leg(&mut commands, body, sign, ((k + s) % 2) as u8);
        }
    }
}

/// A leg of a segment, towards `sign` (before or behind), straight at spawn: a hip turning
/// the thigh up and out, a knee folding the shin down.
fn spawn_leg(commands: &mut Commands, body: Entity, sign: f32, group: u8) {
    let colour = Color::srgb(0.55, 0.3, 0.12);
    let (thigh, shin) = (28.0, 34.0);
    let hip = commands
        .spawn((
            IkJoint::new().with_limits(-1.6, 1.6),
            Transform::from_xyz(6.0 * sign, -3.0, 0.5)
                .with_rotation(Quat::from_rotation_z(-sign * PI / 4.0)),
            Visibility::default(),
            ChildOf(body),
            children![(
                Sprite::from_color(colour, Vec2::new(4.0, thigh)),
                Transform::from_xyz(0.0, thigh / 2.0, 0.0),
            )],
        ))
        .id();
    let (min, max) = if sign > 0.0 { (-2.8, 0.0) } else { (0.0, 2.8) };
    let knee = commands
        .spawn((
            IkJoint::new().with_limits(min, max),
            Transform::from_xyz(0.0, thigh, 0.0),
            Visibility::default(),
            ChildOf(hip),
            children![(
                Sprite::from_color(colour, Vec2::new(3.0, shin)),
                Transform::from_xyz(0.0, shin / 2.0, 0.0),
            )],
        ))
        .id();
    commands.spawn((
        IkChain::new(IkTarget::None),
        IkLeg {
            rest: Vec2::new(14.0 * sign, -RIDE),
            stride: 16.0,
            step_height: 8.0,
            step_time: 0.15,
            group,
            probe: 90.0,
            ..IkLeg::default()
        },
        Transform::from_xyz(0.0, shin, 0.0),
        ChildOf(knee),
    ));
}

/// The game's part: the head goes after the cursor along x; each segment follows `GAP`
/// further back along the path the head took (so that turning round, it crawls back over
/// itself); their heights and tilts are the ride's.
fn crawl(
    time: Res<Time>,
    window: Single<&Window, With<PrimaryWindow>>,
    camera: Single<(&Camera, &GlobalTransform)>,
    mut trail: ResMut<Trail>,
    mut segments: Query<(&Segment, &mut Transform), Without<Antennae>>,
    mut antennae: Single<&mut Transform, With<Antennae>>,
) {
    let (camera, view) = *camera;
    let cursor = window
        .cursor_position()
        .and_then(|c| camera.viewport_to_world_2d(view, c).ok());
    let Some(head) = segments
        .iter()
        .find(|(s, _)| s.0 == 0)
        .map(|(_, t)| t.translation.x)
    else {
        return;
    };
    if trail.0.is_empty() {
        // The path as spawned: straight behind the head.
        let length = (GAP * SEGMENTS as f32) as usize;
        trail.0.extend((0..=length).map(|d| head - d as f32));
    }
    let mut x = head;
    if let Some(cursor) = cursor
        && (cursor.x - head).abs() > 4.0
    {
        let way = (cursor.x - head).clamp(-1.0, 1.0);
        x = (head + way * SPEED * time.delta_secs()).clamp(-1300.0, 1300.0);
        if antennae.scale.x != way.signum() {
            antennae.scale.x = way.signum();
        }
    }
    // A point every unit the head went, the oldest dropped past the tail.
    let last = trail.0[0];
    let steps = (x - last).abs().floor() as usize;
    for k in 1..=steps {
        trail.0.push_front(last + (x - last).signum() * k as f32);
    }
    trail.0.truncate((GAP * SEGMENTS as f32) as usize + 2);
    for (segment, mut transform) in &mut segments {
        let at = if segment.0 == 0 {
            x
        } else {
            trail.0[((GAP * segment.0 as f32) as usize).min(trail.0.len() - 1)]
        };
        if transform.translation.x != at {
            transform.translation.x = at;
        }
    }
}
