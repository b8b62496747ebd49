//! A character as one body (`IkBody`): five chains on a pelvis that slides, a stiff spine,
//! two arms and two legs, solved together by priority (`IkPriority`), walking to and fro
//! over bumps, stairs and a slope.
//!
//! - level 0: the feet. They step by themselves (`IkLeg`): each finds the ground under its
//!   rest spot, stays planted until it strays a stride, steps along an arc to the ground
//!   ahead, and stands flat on it (an ankle turns the foot along the ground); the body
//!   rides on them (`IkRide`: the game moves only its x). **P** switches to the walking
//!   clip's own steps, scripted by the game, and back;
//! - level 1: the hips, while crouching (**C**): a goal on the pelvis (`IkSlider`), which
//!   lowers with the feet where they stand;
//! - level 2: the main hand on a two-handed sword, reaching towards the cursor with the
//!   blade pointing at it (`IkAim`); **R** reaches for the apple on the branch instead,
//!   beyond what the arm reaches alone, so the spine leans (the blade free);
//! - level 3: the off hand on the sword's handle, which the main hand carries.
//!
//! The body turns around (`scale.x = -1`) when the cursor passes it; every chain mirrors with
//! it. Bevy's `AnimationPlayer` swings the arms as it walks; the arms' IK sits on top of the
//! clip by its weight (`IkWeight`): **W** fades it between 1 (the hands on the sword) and 0
//! (the clip alone). **G** turns the IK's debug gizmos on and off.
//!
//! `cargo run --release -p bevy_ik2d --example character`

use std::f32::consts::{FRAC_PI_2, PI, TAU};

use bevy::animation::{AnimatedBy, AnimationTargetId, animated_field};
use bevy::prelude::*;
use bevy::window::PrimaryWindow;
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};
use bevy_ik2d::prelude::*;
use rig::{FOOT, HIPS, Limb, Pelvis, SHOULDERS, chain, spawn_rig};
use walk::spawn_ground_sprites;

mod rig;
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
        .init_resource::<Pose>()
        .add_systems(Startup, spawn_character)
        .add_systems(
            Update,
            (
                keys,
                switch_feet,
                face_cursor,
                walk,
                reach,
                crouch,
                fade_arm_weight,
            )
                .chain(),
        )
        .add_systems(EguiPrimaryContextPass, show_status)
        .run();
}

/// What the keys asked for, and the arms' IK weight fading towards `weight_wanted`.
#[derive(Resource)]
struct Pose {
    crouching: bool,
    reaching_high: bool,
    /// The feet stepping by themselves (`IkLeg`), or by the clip's script.
    procedural: bool,
    weight_wanted: f32,
    weight: f32,
}

impl Default for Pose {
    fn default() -> Self {
        Self {
            crouching: false,
            reaching_high: false,
            procedural: true,
            weight_wanted: 1.0,
            weight: 1.0,
        }
    }
}

const FADE_PER_SECOND: f32 = 1.5;
/// Seconds a walking cycle takes (a step of each leg; the arms swing once).
const CYCLE: f32 = TAU / 3.0;
/// The ground's height at its left end; the bumps, stairs and slope start from there.
const GROUND: f32 = -265.0;
/// The hips' height over the ground while crouching (the rig's `HIPS` at rest).
const CROUCHED: f32 = 115.0;
/// The apple R reaches for, in the body's frame (facing +x): forward and well above the
/// shoulders, beyond the arm's 136.
const APPLE: Vec2 = Vec2::new(110.0, 375.0);

/// The body's root: its `Transform` is the body's frame (on the ground, facing ±x).
#[derive(Component)]
struct Body;

/// The main hand's chain; the arms' chains (which the weight fades).
#[derive(Component)]
struct MainHand;

#[derive(Component)]
struct ArmChain;

#[derive(Component)]
struct Apple;

/// A leg's chain: its hip's x in the body's frame, its step's phase in the clip's walk,
/// and its gait group when it steps by itself.
#[derive(Component)]
struct Leg {
    x: f32,
    phase: f32,
    group: u8,
}

/// The ground: bumps on the left, three stairs up, a landing, a slope down, and flat.
fn ground_points() -> Vec<Vec2> {
    // Bumps 16 high, 90 apart, from -760 to -130.
    let mut points: Vec<Vec2> = (0..=42)
        .map(|k| {
            let x = -760.0 + 15.0 * k as f32;
            let phase = std::f32::consts::TAU * (x + 760.0) / 90.0;
            Vec2::new(x, GROUND + 8.0 * (1.0 - phase.cos()))
        })
        .collect();
    // Stairs of 18 up, 60 deep, from x -100.
    let mut y = GROUND;
    points.push(Vec2::new(-100.0, y));
    for step in 0..3 {
        let x = -100.0 + 60.0 * step as f32;
        y += 18.0;
        points.push(Vec2::new(x, y));
        points.push(Vec2::new(x + 60.0, y));
    }
    // The landing, the slope down (about 17°), flat to the right end.
    points.push(Vec2::new(200.0, y));
    points.push(Vec2::new(380.0, GROUND));
    points.push(Vec2::new(800.0, GROUND));
    points
}

/// The ground's top at `x` (a riser's top at its x).
fn ground_at(points: &[Vec2], x: f32) -> f32 {
    points
        .windows(2)
        .filter(|w| w[0].x <= x && x <= w[1].x)
        .map(|w| {
            if w[1].x == w[0].x {
                w[0].y.max(w[1].y)
            } else {
                w[0].y + (w[1].y - w[0].y) * (x - w[0].x) / (w[1].x - w[0].x)
            }
        })
        .fold(GROUND, f32::max)
}

/// The ground's points, for the clip's scripted feet.
#[derive(Resource)]
struct Ground(Vec<Vec2>);

/// A rotation curve over one walking cycle: `angle(phase)` radians about z, sampled.
fn swing(angle: impl Fn(f32) -> f32) -> UnevenSampleAutoCurve<Quat> {
    let samples = 16;
    let times = (0..=samples).map(|k| CYCLE * k as f32 / samples as f32);
    let values =
        (0..=samples).map(|k| Quat::from_rotation_z(angle(TAU * k as f32 / samples as f32)));
    UnevenSampleAutoCurve::new(times.zip(values)).expect("a curve of ordered samples")
}

/// The body's clip: the arms swing against each other as it walks (shoulders ±0.45 rad
/// about hanging down, elbows bending with them).
fn walking_clip() -> AnimationClip {
    let mut clip = AnimationClip::default();
    let mut rotate = |joint: &str, curve| {
        clip.add_curve_to_target(
            AnimationTargetId::from_name(&Name::new(joint.to_owned())),
            AnimatableCurve::new(animated_field!(Transform::rotation), curve),
        );
    };
    rotate("main shoulder", swing(|p| PI - 0.45 * p.sin()));
    rotate("main elbow", swing(|p| 0.45 + 0.25 * p.sin()));
    rotate("off shoulder", swing(|p| PI + 0.45 * p.sin()));
    rotate("off elbow", swing(|p| 0.45 - 0.25 * p.sin()));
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
    let points = ground_points();
    spawn_ground_sprites(&mut commands, &points, Color::srgb(0.3, 0.4, 0.3));
    commands.spawn(IkGround::new(points.iter().copied()));
    commands.insert_resource(Ground(points));
    // The branch and its apple, where R reaches (placed by `reach`).
    commands.spawn((
        Apple,
        Sprite::from_color(Color::srgb(0.85, 0.15, 0.1), Vec2::splat(24.0)),
        Transform::from_xyz(APPLE.x, GROUND + APPLE.y, 0.5),
        children![(
            Sprite::from_color(Color::srgb(0.45, 0.3, 0.2), Vec2::new(260.0, 10.0)),
            Transform::from_xyz(60.0, 20.0, -0.1),
        )],
    ));
    let body = commands
        .spawn((
            Name::new("body"),
            Body,
            IkBody::default(),
            Transform::from_xyz(0.0, GROUND, 0.0),
            Visibility::default(),
            player,
            AnimationGraphHandle(graphs.add(graph)),
        ))
        .id();
    let rig = spawn_rig(&mut commands, body);
    // The clip turns the shoulders and elbows, by the names the rig gave them.
    let animated = [rig.shoulders, rig.elbows].concat();
    let names = ["main shoulder", "off shoulder", "main elbow", "off elbow"];
    for (joint, name) in animated.into_iter().zip(names) {
        commands.entity(joint).insert((
            AnimationTargetId::from_name(&Name::new(name)),
            AnimatedBy(body),
        ));
    }
    commands.entity(rig.hands[0]).insert((
        MainHand,
        ArmChain,
        IkAim::angle(0.0).with_threshold(0.02),
    ));
    commands.entity(rig.hands[1]).insert(ArmChain);
    // The feet step by themselves, in alternating groups (or, with P, by the clip's walk,
    // each half a cycle after the other).
    for (group, (foot, (x, phase))) in rig
        .feet
        .into_iter()
        .zip([(-24.0, 0.0), (24.0, PI)])
        .enumerate()
    {
        let leg = Leg {
            x,
            phase,
            group: group as u8,
        };
        commands
            .entity(foot)
            .insert((leg_of(&leg), chain(IkTarget::None), leg));
    }
    commands.entity(body).insert(RIDE);
}

/// The body rides on its feet: its root (the ground's level, between the feet) a little
/// under the line through them, so that the knees bend as it walks; upright.
const RIDE: IkRide = IkRide {
    height: -12.0,
    tilt: 0.0,
    max_tilt: 0.8,
    ease: 0.12,
    max_speed: 400.0,
    max_turn: 3.0,
    clearance: 0.0,
};

/// A foot that steps by itself: resting under its hip (the toe a foot ahead of the ankle),
/// flat on the ground.
fn leg_of(leg: &Leg) -> IkLeg {
    IkLeg {
        rest: Vec2::new(leg.x + FOOT, 0.0),
        stride: 40.0,
        step_height: 22.0,
        step_time: 0.35,
        group: leg.group,
        probe: 220.0,
        flat: Some(0.0),
    }
}

fn cursor_world(window: &Window, camera: (&Camera, &GlobalTransform)) -> Option<Vec2> {
    let (camera, view) = camera;
    window
        .cursor_position()
        .and_then(|c| camera.viewport_to_world_2d(view, c).ok())
}

/// C crouches, R reaches high (one or the other, or neither: walking), P switches the
/// feet between stepping by themselves and the clip's steps, W flips the arms' wanted
/// weight, G the gizmos.
fn keys(
    keys: Res<ButtonInput<KeyCode>>,
    mut pose: ResMut<Pose>,
    mut store: ResMut<GizmoConfigStore>,
) {
    if keys.just_pressed(KeyCode::KeyC) {
        pose.crouching = !pose.crouching;
        pose.reaching_high = false;
    }
    if keys.just_pressed(KeyCode::KeyR) {
        pose.reaching_high = !pose.reaching_high;
        pose.crouching = false;
    }
    if keys.just_pressed(KeyCode::KeyP) {
        pose.procedural = !pose.procedural;
    }
    if keys.just_pressed(KeyCode::KeyW) {
        pose.weight_wanted = 1.0 - pose.weight_wanted;
    }
    if keys.just_pressed(KeyCode::KeyG) {
        let (config, _) = store.config_mut::<IkGizmos>();
        config.enabled = !config.enabled;
    }
}

/// The body faces the cursor: `scale.x = -1` once the cursor is behind it (not while it
/// reaches for the apple).
fn face_cursor(
    window: Single<&Window, With<PrimaryWindow>>,
    camera: Single<(&Camera, &GlobalTransform)>,
    pose: Res<Pose>,
    mut body: Single<&mut Transform, With<Body>>,
) {
    let Some(cursor) = cursor_world(&window, *camera) else {
        return;
    };
    let facing = if pose.reaching_high {
        1.0
    } else if cursor.x < body.translation.x - 20.0 {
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

/// The feet's mode, as P asked: the legs and the ride on, or off (and the flat feet's
/// aims, which the legs wrote).
fn switch_feet(
    mut commands: Commands,
    pose: Res<Pose>,
    body: Single<(Entity, Has<IkRide>), With<Body>>,
    legs: Query<(Entity, &Leg)>,
) {
    let (body, rides) = *body;
    if pose.procedural == rides {
        return;
    }
    for (foot, leg) in &legs {
        if pose.procedural {
            commands.entity(foot).insert(leg_of(leg));
        } else {
            commands.entity(foot).remove::<(IkLeg, IkAim)>();
        }
    }
    if pose.procedural {
        commands.entity(body).insert(RIDE);
    } else {
        commands.entity(body).remove::<IkRide>();
    }
}

/// The body drifts to and fro over the ground (the game moves its x). Its feet step by
/// themselves (`IkLeg`) and it rides on them; or, with P, each foot steps on the ground
/// below its hip half a step out of phase with the other, the clip's walk, and the body
/// keeps to the ground under it. Crouching or reaching high, it stands, its feet where
/// they are.
fn walk(
    time: Res<Time>,
    pose: Res<Pose>,
    ground: Res<Ground>,
    mut walked: Local<f32>,
    mut player: Single<&mut AnimationPlayer>,
    mut body: Single<&mut Transform, With<Body>>,
    mut legs: Query<(&mut IkChain, &Leg, Has<IkLeg>)>,
) {
    let standing = pose.crouching || pose.reaching_high;
    for (_, animation) in player.playing_animations_mut() {
        animation.set_speed(if standing { 0.0 } else { 1.0 });
    }
    if !standing {
        *walked += time.delta_secs();
        body.translation.x = 320.0 * (0.2 * *walked).sin();
    }
    if pose.procedural {
        return;
    }
    // The clip's walk: the body on the ground under it, the feet scripted.
    let at = |x: f32| ground_at(&ground.0, x);
    body.translation.y = at(body.translation.x);
    for (mut chain, leg, has_leg) in &mut legs {
        if has_leg {
            continue;
        }
        let target = if standing {
            // Both feet down where they stepped.
            match chain.target {
                IkTarget::Point(p) => IkTarget::Point(Vec2::new(p.x, at(p.x))),
                other => other,
            }
        } else {
            let s = 3.0 * *walked + leg.phase;
            let toe = body.translation.x + (leg.x + FOOT) * body.scale.x;
            let x = toe + 30.0 * s.sin() * body.scale.x;
            IkTarget::Point(Vec2::new(x, at(x) + 20.0 * s.cos().max(0.0)))
        };
        if chain.target != target {
            chain.target = target;
        }
    }
}

/// The main hand towards the cursor (within most of the arm's reach of the shoulder), the
/// blade pointing from the shoulder at the cursor; or, reaching high, on the apple with the
/// blade free (no `IkAim`: the hand's reach needs every degree of freedom). The blade lies
/// along the hand's +x, a quarter turn clockwise from its last link (counter-clockwise when
/// the body is mirrored), which is what `IkAim` points.
fn reach(
    mut commands: Commands,
    window: Single<&Window, With<PrimaryWindow>>,
    camera: Single<(&Camera, &GlobalTransform)>,
    pose: Res<Pose>,
    body: Single<&Transform, With<Body>>,
    mut apple: Single<&mut Transform, (With<Apple>, Without<Body>)>,
    mut hand: Single<(Entity, &mut IkChain, Option<&mut IkAim>), With<MainHand>>,
) {
    let apple_at = body.transform_point(APPLE.extend(0.0)).truncate();
    apple.translation = apple_at.extend(0.5);
    let (entity, chain, aim) = &mut *hand;
    if pose.reaching_high {
        let target = IkTarget::Point(apple_at);
        if chain.target != target {
            chain.target = target;
        }
        if aim.is_some() {
            commands.entity(*entity).remove::<IkAim>();
        }
        return;
    }
    let Some(cursor) = cursor_world(&window, *camera) else {
        return;
    };
    // Where the shoulder stands at rest (the hips lowered while crouching), not where it is
    // drawn: a target that followed the drawn shoulder would let the body sink with it.
    let hips = if pose.crouching { CROUCHED } else { HIPS };
    let shoulder = body
        .transform_point(Vec3::new(0.0, hips + SHOULDERS, 0.0))
        .truncate();
    let towards = cursor - shoulder;
    let goal = shoulder + towards.normalize_or(Vec2::X) * towards.length().min(110.0);
    let target = IkTarget::Point(goal);
    if chain.target != target {
        chain.target = target;
    }
    let wanted =
        IkAim::angle(towards.to_angle() + FRAC_PI_2 * body.scale.x.signum()).with_threshold(0.02);
    match aim {
        Some(aim) => {
            aim.set_if_neq(wanted);
        }
        None => {
            commands.entity(*entity).insert(wanted);
        }
    }
}

/// While crouching the pelvis carries a chain of its own (level 1) to a point over the
/// ground between the feet; standing, none.
fn crouch(
    mut commands: Commands,
    pose: Res<Pose>,
    body: Single<&Transform, With<Body>>,
    pelvis: Single<(Entity, Has<IkChain>), With<Pelvis>>,
) {
    let (pelvis, has) = *pelvis;
    if pose.crouching && !has {
        let low = body.translation.truncate() + Vec2::new(0.0, CROUCHED);
        commands.entity(pelvis).insert((
            Limb("hips"),
            chain(IkTarget::Point(low)).with_max_joints(1),
            IkPriority::level(1),
        ));
    } else if !pose.crouching && has {
        commands.entity(pelvis).remove::<(IkChain, Limb)>();
    }
}

/// The arms' weight fades towards the wanted one; both arms' chains take it.
fn fade_arm_weight(
    time: Res<Time>,
    mut pose: ResMut<Pose>,
    mut commands: Commands,
    mut arms: Query<(Entity, Option<&mut IkWeight>), With<ArmChain>>,
) {
    let step = FADE_PER_SECOND * time.delta_secs();
    pose.weight += (pose.weight_wanted - pose.weight).clamp(-step, step);
    let now = pose.weight;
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

/// Each chain's status, level by level, and the chain that held it back.
fn show_status(
    mut contexts: EguiContexts,
    pose: Res<Pose>,
    chains: Query<(&Limb, &IkStatus, Option<&IkPriority>)>,
    names: Query<&Limb>,
) -> Result {
    egui::Window::new("character").show(contexts.ctx_mut()?, |ui| {
        ui.label("C crouch, R reach for the apple, P feet: own steps / clip, W arms' IK weight, G gizmos");
        ui.label(format!(
            "{}; arms' IK weight {:.2} over the walking clip",
            match (pose.crouching, pose.reaching_high) {
                (true, _) => "crouching",
                (false, true) => "reaching for the apple",
                (false, false) if pose.procedural => "walking, the feet stepping by themselves",
                (false, false) => "walking, the feet on the clip's steps",
            },
            pose.weight
        ));
        let mut rows: Vec<_> = chains.iter().collect();
        rows.sort_by_key(|(limb, _, p)| (p.map_or(0, |p| p.level), limb.0));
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
