//! A character built from four chains on one body: a sword arm whose hand reaches towards
//! the cursor with the blade pointing at it (`IkAim`), a free arm reaching for a ball
//! circling beside the body, and two legs whose knees bend forward (`IkBend`) while the
//! feet step on the ground. The body turns around (`scale.x = -1`) when the cursor passes
//! it; every chain mirrors with it, limits, knees and sword alike.
//!
//! The body is animated by Bevy's `AnimationPlayer`: a clip swings both arms as it walks
//! and bobs the head as it breathes. The arms' IK sits on top of the clip by its weight
//! (`IkWeight`): **W** fades it between 1 (the hands reach) and 0 (the clip alone).
//! **G** turns the IK's debug gizmos on and off.
//!
//! `cargo run --release --example character`

use std::f32::consts::TAU;

use bevy::animation::{AnimatedBy, AnimationTargetId, animated_field};
use bevy::prelude::*;
use bevy::window::PrimaryWindow;
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};
use bevy_ik2d::prelude::*;

fn main() {
    App::new()
        .add_plugins((
            DefaultPlugins,
            EguiPlugin::default(),
            IkPlugin::default(),
            IkGizmosPlugin,
        ))
        .insert_gizmo_config(
            IkGizmos::default(),
            GizmoConfig {
                enabled: false,
                ..default()
            },
        )
        .init_resource::<ArmWeight>()
        .add_systems(Startup, spawn_character)
        .add_systems(
            Update,
            (
                follow_cursor,
                face_cursor,
                walk,
                circle_ball,
                fade_arm_weight,
                toggle_gizmos,
            )
                .chain(),
        )
        .add_systems(EguiPrimaryContextPass, show_status)
        .run();
}

/// The arms' IK weight, fading towards `wanted` (W flips it) at [`FADE_PER_SECOND`].
#[derive(Resource)]
struct ArmWeight {
    wanted: f32,
    now: f32,
}

impl Default for ArmWeight {
    fn default() -> Self {
        Self {
            wanted: 1.0,
            now: 1.0,
        }
    }
}

const FADE_PER_SECOND: f32 = 1.5;

/// The arms' chains: the ones the weight fades.
#[derive(Component)]
struct ArmChain;

/// Seconds a walking cycle takes (a step of each leg; the arms swing once).
const CYCLE: f32 = TAU / 3.0;

#[derive(Component)]
struct Body;

#[derive(Component)]
struct Ball;

/// The sword arm's chain: it reaches towards the cursor and points its blade at it.
#[derive(Component)]
struct SwordArm {
    shoulder: Vec2,
}

/// A leg's chain and the hip it hangs from (in the body's frame), its step's phase.
#[derive(Component)]
struct Leg {
    hip: Vec2,
    phase: f32,
}

const SKIN: Color = Color::srgb(0.93, 0.76, 0.62);
const SHIRT: Color = Color::srgb(0.25, 0.45, 0.8);
const TROUSERS: Color = Color::srgb(0.3, 0.3, 0.38);
const STEEL: Color = Color::srgb(0.85, 0.87, 0.92);
const GROUND: f32 = -265.0;

/// A chain of links hanging from `at` (in `parent`'s frame), each `(length, limits in
/// degrees counter-clockwise, colour)`, the last carrying `chain`; returns the last joint.
fn spawn_limb(
    commands: &mut Commands,
    parent: Entity,
    at: Vec2,
    links: &[(f32, (f32, f32), Color)],
    chain: IkChain,
    name: &str,
) -> Entity {
    let body = parent;
    let (mut parent, mut at) = (parent, at);
    for (i, &(length, (min, max), colour)) in links.iter().enumerate() {
        // Each joint named, and a target of the body's animation player by that name.
        let joint_name = Name::new(format!("{name} {i}"));
        parent = commands
            .spawn((
                AnimationTargetId::from_name(&joint_name),
                AnimatedBy(body),
                joint_name,
                IkJoint::new().with_limits_deg(min, max),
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
    commands
        .entity(parent)
        .insert((Limb(name.to_owned()), chain.with_offset(at)));
    parent
}

/// A limb's name, on its chain's entity.
#[derive(Component)]
struct Limb(String);

/// A rotation curve over one walking cycle: `angle(phase)` radians about z, sampled.
fn swing(angle: impl Fn(f32) -> f32) -> UnevenSampleAutoCurve<Quat> {
    let samples = 16;
    let times = (0..=samples).map(|k| CYCLE * k as f32 / samples as f32);
    let values =
        (0..=samples).map(|k| Quat::from_rotation_z(angle(TAU * k as f32 / samples as f32)));
    UnevenSampleAutoCurve::new(times.zip(values)).expect("a curve of ordered samples")
}

/// The body's clip: the arms swing against each other as it walks (upper arms ±0.45 rad,
/// elbows bending with them), and the head bobs as it breathes.
fn walking_clip() -> AnimationClip {
    let mut clip = AnimationClip::default();
    let mut rotate = |joint: &str, curve| {
        clip.add_curve_to_target(
            AnimationTargetId::from_name(&Name::new(joint.to_owned())),
            AnimatableCurve::new(animated_field!(Transform::rotation), curve),
        );
    };
    rotate("sword arm 0", swing(|p| -0.45 * p.sin()));
    rotate("sword arm 1", swing(|p| 0.45 + 0.25 * p.sin()));
    rotate("free arm 0", swing(|p| 0.45 * p.sin()));
    rotate("free arm 1", swing(|p| -0.45 + 0.25 * p.sin()));
    let bob = (0..=16).map(|k| {
        let p = TAU * k as f32 / 16.0;
        (
            CYCLE * k as f32 / 16.0,
            Vec3::new(10.0, 150.0 + 4.0 * (2.0 * p).sin(), 0.0),
        )
    });
    clip.add_curve_to_target(
        AnimationTargetId::from_name(&Name::new("head")),
        AnimatableCurve::new(
            animated_field!(Transform::translation),
            UnevenSampleAutoCurve::new(bob).expect("a curve of ordered samples"),
        ),
    );
    clip
}

fn spawn_character(
    mut commands: Commands,
    mut clips: ResMut<Assets<AnimationClip>>,
    mut graphs: ResMut<Assets<AnimationGraph>>,
) {
    commands.spawn(Camera2d);
    let (graph, walking) = AnimationGraph::from_clip(clips.add(walking_clip()));
    let mut player = AnimationPlayer::default();
    player.play(walking).repeat();
    commands.spawn((
        Sprite::from_color(Color::srgb(0.2, 0.28, 0.2), Vec2::new(2000.0, 12.0)),
        Transform::from_xyz(0.0, GROUND - 6.0, -1.0),
    ));
    let body = commands
        .spawn((
            Body,
            Sprite::from_color(SHIRT, Vec2::new(120.0, 200.0)),
            Transform::default(),
            player,
            AnimationGraphHandle(graphs.add(graph)),
        ))
        .id();
    let head = Name::new("head");
    commands.spawn((
        AnimationTargetId::from_name(&head),
        AnimatedBy(body),
        head,
        Sprite::from_color(SKIN, Vec2::new(80.0, 90.0)),
        Transform::from_xyz(10.0, 150.0, 0.0),
        ChildOf(body),
    ));
    let ball = commands
        .spawn((
            Ball,
            Sprite::from_color(Color::srgb(1.0, 0.8, 0.1), Vec2::splat(26.0)),
            Transform::from_xyz(-250.0, 0.0, 1.0),
        ))
        .id();
    // The sword arm: upper arm, forearm, hand; the hand's end is the grip, and the last
    // link (wrist to grip) points where the blade does.
    let shoulder = Vec2::new(60.0, 85.0);
    let hand = spawn_limb(
        &mut commands,
        body,
        shoulder,
        &[
            (100.0, (-170.0, 170.0), SHIRT),
            (90.0, (0.0, 150.0), SKIN),
            (30.0, (-70.0, 70.0), SKIN),
        ],
        IkChain::to_point(Vec2::new(200.0, 60.0)),
        "sword arm",
    );
    commands
        .entity(hand)
        .insert((SwordArm { shoulder }, ArmChain, IkAim::angle(0.0)));
    commands.spawn((
        Sprite::from_color(STEEL, Vec2::new(8.0, 150.0)),
        Transform::from_xyz(0.0, -30.0 - 75.0, 0.2),
        ChildOf(hand),
    ));
    let free_hand = spawn_limb(
        &mut commands,
        body,
        Vec2::new(-60.0, 85.0),
        &[
            (100.0, (-170.0, 170.0), SHIRT),
            (90.0, (-150.0, 0.0), SKIN),
            (30.0, (-60.0, 60.0), SKIN),
        ],
        IkChain::following(ball),
        "free arm",
    );
    commands.entity(free_hand).insert(ArmChain);
    // The legs: the knees bend forward, which facing +x is clockwise (the knee to the left
    // of hip → foot, looking down the leg), in the body's frame: a turned body turns them.
    for (x, phase, name) in [
        (-25.0, 0.0, "back leg"),
        (25.0, std::f32::consts::PI, "front leg"),
    ] {
        let hip = Vec2::new(x, -95.0);
        let foot = spawn_limb(
            &mut commands,
            body,
            hip,
            &[
                (90.0, (-100.0, 100.0), TROUSERS),
                (90.0, (-150.0, 150.0), TROUSERS),
            ],
            IkChain::to_point(Vec2::new(x, GROUND)),
            name,
        );
        commands
            .entity(foot)
            .insert((Leg { hip, phase }, IkBend::Clockwise));
    }
}

fn cursor_world(window: &Window, camera: (&Camera, &GlobalTransform)) -> Option<Vec2> {
    let (camera, view) = camera;
    window
        .cursor_position()
        .and_then(|c| camera.viewport_to_world_2d(view, c).ok())
}

/// The sword hand reaches for the cursor (within most of the arm's reach of the shoulder)
/// and the blade points at it.
fn follow_cursor(
    window: Single<&Window, With<PrimaryWindow>>,
    camera: Single<(&Camera, &GlobalTransform)>,
    body: Single<&GlobalTransform, With<Body>>,
    mut arm: Single<(&mut IkChain, &mut IkAim, &SwordArm)>,
) {
    let Some(cursor) = cursor_world(&window, *camera) else {
        return;
    };
    let shoulder = body.transform_point(arm.2.shoulder.extend(0.0)).truncate();
    let towards = cursor - shoulder;
    let reach = towards.length().min(150.0);
    let grip = shoulder + towards.normalize_or(Vec2::X) * reach;
    let (chain, aim, _) = &mut *arm;
    chain.set_if_neq(IkChain {
        target: IkTarget::Point(grip),
        ..chain.clone()
    });
    aim.set_if_neq(IkAim::angle(towards.to_angle()));
}

/// The body faces the cursor: `scale.x = -1` once the cursor is behind it.
fn face_cursor(
    window: Single<&Window, With<PrimaryWindow>>,
    camera: Single<(&Camera, &GlobalTransform)>,
    mut body: Single<&mut Transform, With<Body>>,
) {
    let Some(cursor) = cursor_world(&window, *camera) else {
        return;
    };
    let facing = if cursor.x < body.translation.x - 20.0 {
        -1.0
    } else if cursor.x > body.translation.x + 20.0 {
        1.0
    } else {
        body.scale.x
    };
    if body.scale.x != facing {
        body.scale.x = facing;
    }
}

/// The body bobs and drifts; each foot steps on the ground below its hip, half a step out
/// of phase with the other.
fn walk(
    time: Res<Time>,
    mut body: Single<&mut Transform, With<Body>>,
    mut legs: Query<(&mut IkChain, &Leg)>,
) {
    let t = time.elapsed_secs();
    body.translation.x = 80.0 * (0.3 * t).sin();
    body.translation.y = 6.0 * (4.0 * t).sin();
    for (mut chain, leg) in &mut legs {
        let s = 3.0 * t + leg.phase;
        let hip = body.transform_point(leg.hip.extend(0.0)).truncate();
        let foot = Vec2::new(
            hip.x + 30.0 * s.sin() * body.scale.x,
            GROUND + 20.0 * s.cos().max(0.0),
        );
        chain.target = IkTarget::Point(foot);
    }
}

fn circle_ball(time: Res<Time>, mut ball: Single<&mut Transform, With<Ball>>) {
    let t = time.elapsed_secs();
    ball.translation = Vec3::new(-230.0 + 110.0 * t.cos(), -20.0 + 140.0 * t.sin(), 1.0);
}

/// W flips the arms' wanted weight; the weight fades towards it.
fn fade_arm_weight(
    time: Res<Time>,
    keys: Res<ButtonInput<KeyCode>>,
    mut weight: ResMut<ArmWeight>,
    mut commands: Commands,
    mut arms: Query<(Entity, Option<&mut IkWeight>), With<ArmChain>>,
) {
    if keys.just_pressed(KeyCode::KeyW) {
        weight.wanted = 1.0 - weight.wanted;
    }
    let step = FADE_PER_SECOND * time.delta_secs();
    let now = weight.now + (weight.wanted - weight.now).clamp(-step, step);
    weight.now = now;
    for (arm, shown) in &mut arms {
        match shown {
            Some(mut shown) => {
                shown.set_if_neq(IkWeight(now));
            }
            // Absent: the IK alone, until W first fades it.
            None if now < 1.0 => {
                commands.entity(arm).insert(IkWeight(now));
            }
            None => {}
        }
    }
}

/// G turns the IK's debug gizmos on and off.
fn toggle_gizmos(keys: Res<ButtonInput<KeyCode>>, mut store: ResMut<GizmoConfigStore>) {
    if keys.just_pressed(KeyCode::KeyG) {
        let (config, _) = store.config_mut::<IkGizmos>();
        config.enabled = !config.enabled;
    }
}

/// Each chain's status, as game code reads it.
fn show_status(
    mut contexts: EguiContexts,
    weight: Res<ArmWeight>,
    chains: Query<(&Limb, Has<IkAim>, &IkStatus)>,
) -> Result {
    egui::Window::new("chains").show(contexts.ctx_mut()?, |ui| {
        ui.label(format!(
            "arms' IK weight {:.2} over the walking clip (W fades it); G: debug gizmos",
            weight.now
        ));
        // In the order of their names: an IkWeight inserted moves a chain in the query.
        let mut rows: Vec<_> = chains.iter().collect();
        rows.sort_by(|a, b| a.0.0.cmp(&b.0.0));
        for (Limb(name), aims, status) in rows {
            let aim = if aims {
                format!(", {:.1}° off its aim", status.angle_error.to_degrees())
            } else {
                String::new()
            };
            ui.label(format!(
                "{name}: {}, {:.1} px away{aim}",
                status.state, status.distance
            ));
        }
    });
    Ok(())
}
