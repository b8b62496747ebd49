//! How chains move, through the public API only, as a game drives them: the same motion at
//! any tick rate under a speed limit, no jump while a target moves (out of reach and round
//! the limits' blind side too), a soft reach, IK over a real `AnimationPlayer`'s clip by a
//! weight, and the debug gizmos for chains of every kind.
//!
//! Every app is `MinimalPlugins` + `TransformPlugin` + `IkPlugin` with manual time: one fixed
//! tick per `app.update()` at the rate the test asks for.

use std::f32::consts::TAU;

use bevy::prelude::*;
use bevy_ik2d::prelude::*;

use crate::harness::{
    Arm, angles, app_at, app_drawing, app_solving_in, app_with, chain_mut, drawn_tip, put, status,
};

/// A three-joint arm at the origin, links 1.0, 0.8 and 0.5 (reach 2.3), pointing up at rest,
/// each joint within ±2.5 rad, reaching for `target`. Returns (joints, chain).
fn spawn_arm(app: &mut App, target: IkTarget) -> (Vec<Entity>, Entity) {
    let arm = Arm::new(&[1.0, 0.8], 0.5).spawn(app.world_mut(), target);
    (arm.joints, arm.chain)
}

/// The largest turn of any joint between two poses, radians.
fn largest_turn(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// Under a speed limit a chain moves the same at 32 and at 128 ticks a second: the same pose
/// at the same moments, the same joint speed (the limit, never more), the same end pose; the
/// status says the speed limit, not the solver, held it back until it arrived.
#[test]
fn a_speed_limit_gives_the_same_motion_at_any_tick_rate() {
    let target = IkTarget::Point(Vec2::new(1.6, -0.9));
    let speed = 2.0;
    let mut runs = Vec::new();
    for hz in [32.0, 128.0] {
        let mut app = app_at(hz);
        let (joints, chain) = spawn_arm(&mut app, target);
        put(&mut app, chain, IkSpeedLimit(speed));
        let ticks_a_quarter = (hz / 4.0) as usize;
        let mut samples = Vec::new();
        let mut fastest = 0.0f32;
        let mut limited_ticks = 0;
        let mut last = angles(&app, &joints);
        let mut ended_at = None;
        for tick in 1..=(hz as usize * 4) {
            app.update();
            let now = angles(&app, &joints);
            fastest = fastest.max(largest_turn(&now, &last) * hz as f32);
            last = now.clone();
            let s = status(&app, chain);
            if s.speed_limited {
                limited_ticks += 1;
                assert_eq!(
                    s.state,
                    IkState::Moving,
                    "a chain held back is still moving"
                );
            }
            if tick % ticks_a_quarter == 0 && tick <= 4 * ticks_a_quarter {
                samples.push(now);
            }
            if ended_at.is_none() && s.state.is_finished() {
                ended_at = Some(tick as f64 / hz);
            }
        }
        let s = status(&app, chain);
        assert_eq!(s.state, IkState::Reached, "{hz} Hz: {s:?}");
        assert!(!s.speed_limited);
        assert!(
            limited_ticks > 0,
            "{hz} Hz: the limit never held the chain back"
        );
        assert!(
            (fastest - speed).abs() < 1e-3 * speed,
            "{hz} Hz: the fastest joint turned {fastest} rad/s, the limit is {speed}"
        );
        runs.push((samples, angles(&app, &joints), ended_at.unwrap()));
    }
    let (slow, fast) = (&runs[0], &runs[1]);
    for (k, (a, b)) in slow.0.iter().zip(&fast.0).enumerate() {
        assert!(
            largest_turn(a, b) < 1e-4,
            "at {} s: {a:?} at 32 Hz, {b:?} at 128 Hz",
            0.25 * (k + 1) as f32
        );
    }
    assert!(
        largest_turn(&slow.1, &fast.1) < 1e-5,
        "{:?} {:?}",
        slow.1,
        fast.1
    );
    // It arrives when the slowest joint's turn at the limit says, to a tick of either rate.
    assert!(
        (slow.2 - fast.2).abs() <= 1.0 / 32.0 + 1e-9,
        "{} s against {} s",
        slow.2,
        fast.2
    );
}

/// Solving in `Update` the speed limit counts the frame's time: at 30 and at 144 frames a
/// second the fastest joint turns at the limit, the arm arrives at the same moment (to a
/// frame) and ends in the same pose.
#[test]
fn a_speed_limit_in_update_gives_the_same_motion_at_30_and_144_frames_a_second() {
    let speed = 3.0;
    let mut runs = Vec::new();
    for hz in [30.0, 144.0] {
        let mut app = app_solving_in(IkPlugin::new(Update), hz, ());
        let (joints, chain) = spawn_arm(&mut app, IkTarget::Point(Vec2::new(-1.2, -1.1)));
        put(&mut app, chain, IkSpeedLimit(speed));
        let mut last = angles(&app, &joints);
        let (mut fastest, mut ended_at) = (0.0f32, None);
        for frame in 1..=(hz as usize * 3) {
            app.update();
            let now = angles(&app, &joints);
            fastest = fastest.max(largest_turn(&now, &last) * hz as f32);
            last = now;
            if ended_at.is_none() && status(&app, chain).state.is_finished() {
                ended_at = Some(frame as f64 / hz);
            }
        }
        assert_eq!(status(&app, chain).state, IkState::Reached);
        assert!(
            (fastest - speed).abs() < 1e-3 * speed,
            "{hz} Hz: {fastest} rad/s"
        );
        runs.push((angles(&app, &joints), ended_at.expect("arrived")));
    }
    assert!(largest_turn(&runs[0].0, &runs[1].0) < 1e-5, "{runs:?}");
    assert!(
        (runs[0].1 - runs[1].1).abs() <= 1.0 / 30.0 + 1e-9,
        "{runs:?}"
    );
}

/// A point on a figure-eight of half-width `w` around `c` at `phase` (one loop per 2π).
fn figure_eight(c: Vec2, w: f32, phase: f32) -> Vec2 {
    c + Vec2::new(w * phase.sin(), 0.5 * w * (2.0 * phase).sin())
}

/// The largest turn of any joint in one tick while the chain follows a target entity along
/// `path(t)` for `seconds` at 64 Hz; and the mean distance from the drawn tip to the target.
fn follow_path(
    app: &mut App,
    joints: &[Entity],
    chain: Entity,
    ball: Entity,
    path: impl Fn(f32) -> Vec2,
    seconds: f32,
) -> (f32, f32) {
    let mut last = angles(app, joints);
    let (mut worst, mut error) = (0.0f32, 0.0f32);
    let ticks = (seconds * 64.0) as u32;
    for tick in 0..ticks {
        let p = path(tick as f32 / 64.0);
        app.world_mut()
            .get_mut::<Transform>(ball)
            .unwrap()
            .translation = p.extend(0.0);
        app.update();
        let now = angles(app, joints);
        worst = worst.max(largest_turn(&now, &last));
        last = now;
        error += drawn_tip(app, chain).distance(p);
    }
    (worst, error / ticks as f32)
}

/// Out of the box, a chain following an entity along a figure-eight never turns a joint more
/// than 0.2 rad in a tick at 64 Hz: at three speeds, on a path inside the reach and on one
/// twice as wide around the root that leaves the reach on both sides and passes behind it,
/// where the limits block the way and the arm must come round. Lifting the speed limit
/// shows the jumps the default prevents.
#[test]
fn a_default_chain_tracks_a_figure_eight_without_a_jump() {
    for (name, centre, width) in [
        ("inside", Vec2::new(0.0, 1.3), 0.8),
        ("beyond the reach", Vec2::ZERO, 2.8),
    ] {
        for period in [6.0, 3.0, 1.5] {
            let mut app = app_at(64.0);
            let start = figure_eight(centre, width, 0.0);
            let ball = app
                .world_mut()
                .spawn(Transform::from_translation(start.extend(0.0)))
                .id();
            let (joints, chain) = spawn_arm(&mut app, IkTarget::Entity(ball));
            for _ in 0..64 {
                app.update();
            }
            let path = |t: f32| figure_eight(centre, width, TAU * t / period);
            let (worst, error) = follow_path(&mut app, &joints, chain, ball, path, 2.0 * period);
            assert!(
                worst <= 0.2,
                "{name}, a loop in {period} s: a joint turned {worst} rad in one tick"
            );
            assert!(worst <= IkSpeedLimit::DEFAULT.0 / 64.0 + 1e-5, "{worst}");
            if name == "inside" && period >= 3.0 {
                assert!(error < 0.1, "{name}, {period} s: mean distance {error}");
            }
            assert_eq!(status(&app, chain).invalid(), None);
        }
    }
    // The same fast, wide path with the limit lifted: the solver's own pose jumps.
    let mut app = app_at(64.0);
    let ball = app.world_mut().spawn(Transform::default()).id();
    let (joints, chain) = spawn_arm(&mut app, IkTarget::Entity(ball));
    put(&mut app, chain, IkSpeedLimit(f32::INFINITY));
    let path = |t: f32| figure_eight(Vec2::ZERO, 2.8, TAU * t / 1.5);
    let (worst, _) = follow_path(&mut app, &joints, chain, ball, path, 3.0);
    assert!(
        worst > 0.2,
        "without a limit the largest turn in a tick was {worst}"
    );
}

/// A joint's own speed limit holds where it is lower than its chain's; 0 holds the chain
/// still; a bad chain limit (NaN, a negative speed) is refused and the last good one kept,
/// never a NaN pose; a joint's NaN limit is none.
#[test]
fn a_joint_speed_limit_and_odd_speeds() {
    let mut app = app_at(64.0);
    let (joints, chain) = spawn_arm(&mut app, IkTarget::Point(Vec2::new(-1.5, 0.4)));
    app.world_mut()
        .get_mut::<IkJoint>(joints[0])
        .unwrap()
        .max_speed = 0.5;
    let mut last = angles(&app, &joints);
    for _ in 0..32 {
        app.update();
        let now = angles(&app, &joints);
        assert!(
            (now[0] - last[0]).abs() <= 0.5 / 64.0 + 1e-6,
            "{now:?} {last:?}"
        );
        last = now;
    }
    assert!(status(&app, chain).speed_limited);
    // 0: the chain holds still, and says the speed limit holds it.
    put(&mut app, chain, IkSpeedLimit(0.0));
    app.update();
    let held = angles(&app, &joints);
    app.update();
    assert_eq!(angles(&app, &joints), held);
    assert!(status(&app, chain).speed_limited);
    // Below 0 and NaN: refused, the chain keeps the 0 it had.
    for bad in [-1.0, f32::NAN] {
        put(&mut app, chain, IkSpeedLimit(bad));
        for _ in 0..3 {
            app.update();
            assert_eq!(angles(&app, &joints), held, "{bad}");
        }
        assert!(status(&app, chain).speed_limited);
    }
    // The default again, and a joint's NaN limit (none): it moves on at the chain's.
    put(&mut app, chain, IkSpeedLimit::DEFAULT);
    app.world_mut()
        .get_mut::<IkJoint>(joints[0])
        .unwrap()
        .max_speed = f32::NAN;
    let mut last = angles(&app, &joints);
    for _ in 0..200 {
        app.update();
        let now = angles(&app, &joints);
        assert!(now.iter().all(|a| a.is_finite()));
        assert!(largest_turn(&now, &last) <= IkSpeedLimit::DEFAULT.0 / 64.0 + 1e-5);
        last = now;
    }
    assert_eq!(status(&app, chain).state, IkState::Reached);
}

/// With a soft reach the end eases in as the target passes `reach − soft` instead of
/// snapping straight: the tip's distance from the root is continuous, slower than the
/// target's, and at full extension only when the target is `soft` beyond the reach.
#[test]
fn a_soft_reach_eases_the_end_towards_full_extension() {
    let reach = 2.3;
    let soft = 0.4;
    let mut app = app_at(64.0);
    let (_, chain) = spawn_arm(&mut app, IkTarget::Point(Vec2::new(0.0, 1.0)));
    put(
        &mut app,
        chain,
        (IkSoftReach(soft), IkSpeedLimit(f32::INFINITY)),
    );
    let tip_distance_for = |app: &mut App, d: f32| {
        chain_mut(app, chain).target = IkTarget::Point(Vec2::new(d * 0.6, d * 0.8));
        for _ in 0..8 {
            app.update();
        }
        drawn_tip(app, chain).length()
    };
    // Well inside: on the target.
    assert!((tip_distance_for(&mut app, reach - soft - 0.2) - (reach - soft - 0.2)).abs() < 2e-3);
    // At the reach: a quarter of the softness short (the quadratic ease), not straight.
    let at_reach = tip_distance_for(&mut app, reach);
    assert!(
        (at_reach - (reach - 0.25 * soft)).abs() < 2e-3,
        "{at_reach}"
    );
    // Straight only a softness beyond.
    assert!((tip_distance_for(&mut app, reach + soft) - reach).abs() < 2e-3);
    // In between the tip moves less than the target and never backwards.
    let mut last = tip_distance_for(&mut app, reach - soft);
    for k in 1..=20 {
        let d = reach - soft + k as f32 * 0.04;
        let now = tip_distance_for(&mut app, d);
        assert!(
            now >= last - 1e-4 && now - last <= 0.04 + 1e-3,
            "{d}: {last} -> {now}"
        );
        last = now;
    }
    // A bad value is refused (the chain keeps the soft reach it had), not a NaN target.
    put(&mut app, chain, IkSoftReach(f32::NAN));
    assert!((tip_distance_for(&mut app, reach + 1.0) - reach).abs() < 2e-3);
    assert_eq!(status(&app, chain).invalid(), None);
}

mod animation {
    //! A real `AnimationPlayer` turning the joints every frame, the IK over it by a weight.

    use super::*;
    use bevy::animation::{AnimatedBy, AnimationTargetId, animated_field};

    /// The clip's angle for a joint at `seconds` into a one-second loop from 0 to `swing`.
    fn clip_angle(swing: f32, seconds: f32) -> f32 {
        swing * seconds.rem_euclid(1.0)
    }

    fn z_angle(rotation: Quat) -> f32 {
        2.0 * rotation.z.atan2(rotation.w)
    }

    fn wrap(a: f32) -> f32 {
        (a + std::f32::consts::PI).rem_euclid(TAU) - std::f32::consts::PI
    }

    /// Weight 1 is the IK alone though the clip writes every frame (no fight, no jitter), 0
    /// is the clip alone, 0.5 the shortest-arc middle of the two for every joint, and back at
    /// 1 the IK pose is there at once: it kept solving at weight 0. In every drawn frame, at
    /// 30, 60 and 144 frames a second over the 64 Hz fixed clock.
    #[test]
    fn ik_over_an_animation_player_by_a_weight() {
        for fps in [30.0, 60.0, 144.0] {
            ik_over_an_animation_at(fps);
        }
    }

    fn ik_over_an_animation_at(fps: f64) {
        let mut app = app_drawing(
            fps,
            (AssetPlugin::default(), bevy::animation::AnimationPlugin),
        );

        // The clip swings the shoulder by 0.6 rad and the elbow by -0.9 rad each second.
        let swings = [0.6f32, -0.9];
        let names = [Name::new("shoulder"), Name::new("elbow")];
        let mut clip = AnimationClip::default();
        for (name, swing) in names.iter().zip(swings) {
            let curve = UnevenSampleAutoCurve::new(
                [0.0, 0.5, 1.0]
                    .into_iter()
                    .zip([0.0, 0.5 * swing, swing].map(Quat::from_rotation_z)),
            )
            .expect("a curve");
            clip.add_curve_to_target(
                AnimationTargetId::from_name(name),
                AnimatableCurve::new(animated_field!(Transform::rotation), curve),
            );
        }
        let clip = app
            .world_mut()
            .resource_mut::<Assets<AnimationClip>>()
            .add(clip);
        let (graph, node) = AnimationGraph::from_clip(clip);
        let graph = app
            .world_mut()
            .resource_mut::<Assets<AnimationGraph>>()
            .add(graph);
        let mut player = AnimationPlayer::default();
        player.play(node).repeat();
        // The clip starts once the chain is measured, so that its rest pose is the
        // hierarchy's own (the angles compared below are from rest).
        let body = app.world_mut().spawn(Transform::default()).id();
        let world = app.world_mut();
        let shoulder = world
            .spawn((
                names[0].clone(),
                AnimationTargetId::from_name(&names[0]),
                AnimatedBy(body),
                IkJoint::new(),
                Transform::default(),
                ChildOf(body),
            ))
            .id();
        let elbow = world
            .spawn((
                names[1].clone(),
                AnimationTargetId::from_name(&names[1]),
                AnimatedBy(body),
                IkJoint::new().with_limits(-2.8, 2.8),
                Transform::from_xyz(0.0, 1.0, 0.0),
                ChildOf(shoulder),
                IkChain::to_point(Vec2::new(0.9, 1.1)).with_offset(Vec2::new(0.0, 0.9)),
            ))
            .id();
        let joints = [shoulder, elbow];
        while app.world().get::<IkChainSolver>(elbow).is_none() {
            app.update();
        }
        app.world_mut()
            .entity_mut(body)
            .insert((player, AnimationGraphHandle(graph)));
        let seek = |app: &App| {
            app.world()
                .get::<AnimationPlayer>(body)
                .unwrap()
                .animation(node)
                .expect("playing")
                .seek_time()
        };
        let shown =
            |app: &App| joints.map(|e| z_angle(app.world().get::<Transform>(e).unwrap().rotation));
        let ik = |app: &App| joints.map(|e| app.world().get::<IkJoint>(e).unwrap().angle);

        // Weight 1: on the target at every frame while the clip plays on.
        for _ in 0..(fps as usize) {
            app.update();
        }
        assert_eq!(status(&app, elbow).state, IkState::Reached);
        for _ in 0..40 {
            app.update();
            assert!(drawn_tip(&app, elbow).distance(Vec2::new(0.9, 1.1)) < 2e-3);
            let (now, wanted) = (shown(&app), ik(&app));
            for j in 0..2 {
                assert!(
                    (now[j] - wanted[j]).abs() < 1e-5,
                    "{fps} fps: {now:?} {wanted:?}"
                );
            }
        }
        let reached_pose = ik(&app);

        // Weight 0: the clip's pose, frame by frame.
        put(&mut app, elbow, IkWeight(0.0));
        for _ in 0..40 {
            app.update();
            let (now, t) = (shown(&app), seek(&app));
            for j in 0..2 {
                let want = clip_angle(swings[j], t);
                assert!(
                    (wrap(now[j] - want)).abs() < 1e-3,
                    "joint {j} at {t} s: {} against {want}",
                    now[j]
                );
            }
        }
        assert!(
            drawn_tip(&app, elbow).distance(Vec2::new(0.9, 1.1)) > 0.1,
            "the clip alone does not reach the target"
        );
        assert_eq!(
            ik(&app),
            reached_pose,
            "the IK kept its pose under weight 0"
        );

        // Weight 0.5: the middle of the clip's angle and the IK's, the short way round.
        put(&mut app, elbow, IkWeight(0.5));
        for _ in 0..40 {
            app.update();
            let (now, t, wanted) = (shown(&app), seek(&app), ik(&app));
            for j in 0..2 {
                let base = clip_angle(swings[j], t);
                let want = base + 0.5 * wrap(wanted[j] - base);
                assert!(
                    wrap(now[j] - want).abs() < 1e-3,
                    "joint {j}: {} against {want}",
                    now[j]
                );
            }
        }

        // Back to 1: the IK pose at the next frame.
        put(&mut app, elbow, IkWeight(1.0));
        app.update();
        assert!(drawn_tip(&app, elbow).distance(Vec2::new(0.9, 1.1)) < 2e-3);
        assert_eq!(status(&app, elbow).state, IkState::Reached);
        // NaN and a weight outside [0, 1] are refused: the chain keeps the 1 it had.
        for bad in [f32::NAN, -3.0, 1.5] {
            put(&mut app, elbow, IkWeight(bad));
            app.update();
            let d = drawn_tip(&app, elbow).distance(Vec2::new(0.9, 1.1));
            assert!(d < 2e-3, "{bad}: the tip is {d} from the target");
        }
        // And 0 is the clip alone.
        put(&mut app, elbow, IkWeight(0.0));
        app.update();
        let (now, t) = (shown(&app), seek(&app));
        assert!(wrap(now[0] - clip_angle(swings[0], t)).abs() < 1e-3);
    }
}

mod gizmos {
    //! The debug gizmos on chains of every kind.

    use super::*;

    /// Every vertex drawn: the line lists', and the line strips' (whose NaN vertices are
    /// Bevy's separators between strips, left out).
    fn drawn(app: &App) -> Vec<Vec3> {
        app.world()
            .resource::<Assets<GizmoAsset>>()
            .iter()
            .flat_map(|(_, a)| {
                let strips = a
                    .strip_positions
                    .iter()
                    .filter(|p| !(p.x.is_nan() && p.y.is_nan()));
                a.list_positions.iter().chain(strips).copied()
            })
            .collect()
    }

    /// Two-bone, aimed with a pole, unlimited, without a target, with an invalid target, with
    /// a soft reach, on a mirrored body: drawn without a panic, lines where the chains and
    /// targets are, nothing once the group is turned off.
    #[test]
    fn the_gizmos_draw_every_kind_of_chain() {
        // What of Bevy's `GizmoPlugin` the group needs (the whole plugin wants meshes too,
        // which a headless app lacks): the assets the gizmos are collected into.
        let mut app = app_with(
            64.0,
            (AssetPlugin::default(), |app: &mut App| {
                app.init_asset::<GizmoAsset>();
            }),
        );
        app.add_plugins(IkGizmosPlugin);
        let (_, arm) = spawn_arm(&mut app, IkTarget::Point(Vec2::new(1.0, 1.0)));
        put(
            &mut app,
            arm,
            (
                IkAim::angle(0.3),
                IkBend::TowardPoint(Vec2::new(-2.0, 0.0)),
                IkSoftReach(0.3),
            ),
        );
        let world = app.world_mut();
        let mirrored = world
            .spawn(Transform::from_xyz(10.0, 0.0, 0.0).with_scale(Vec3::new(-1.0, 1.0, 1.0)))
            .id();
        let hip = world
            .spawn((IkJoint::new(), Transform::default(), ChildOf(mirrored)))
            .id();
        world.spawn((
            IkJoint::new().with_limits(0.0, 2.6),
            Transform::from_xyz(0.0, -1.0, 0.0),
            ChildOf(hip),
            IkChain::to_point(Vec2::new(10.5, -1.2)).with_offset(Vec2::new(0.0, -0.9)),
            IkBend::CounterClockwise,
        ));
        for (x, target) in [(-10.0, IkTarget::None), (-20.0, IkTarget::Point(Vec2::NAN))] {
            let root = world
                .spawn((IkJoint::new(), Transform::from_xyz(x, 0.0, 0.0)))
                .id();
            world.spawn((
                IkJoint::new(),
                Transform::from_xyz(0.0, 1.0, 0.0),
                ChildOf(root),
                IkChain::new(target).with_offset(Vec2::new(0.0, 1.0)),
            ));
        }
        for _ in 0..10 {
            app.update();
        }
        let points = drawn(&app);
        assert!(!points.is_empty(), "nothing drawn");
        assert!(points.iter().all(|p| p.is_finite()), "a NaN vertex");
        let near = |at: Vec2| points.iter().any(|p| p.truncate().distance(at) < 0.05);
        assert!(near(Vec2::new(10.0, 0.0)), "the mirrored hip");
        assert!(
            near(Vec2::new(-10.0, 2.0)),
            "the tip of the chain without a target"
        );
        assert!(near(Vec2::new(0.0, 0.0)), "the arm's root");

        app.world_mut()
            .resource_mut::<GizmoConfigStore>()
            .config_mut::<IkGizmos>()
            .0
            .enabled = false;
        for _ in 0..3 {
            app.update();
        }
        assert!(drawn(&app).is_empty(), "drawn while turned off");
    }
}

/// Under the default speed limit a knee bent one way stays on that side at every tick while
/// the foot's target sweeps across the line below the hip, past the hip and out of reach:
/// the shown pose turns to each new pose along a straight line in joint space, and a knee
/// angle positive at both ends is positive all the way.
#[test]
fn a_knee_keeps_its_anatomical_side_at_every_tick_under_the_speed_limit() {
    let mut app = app_at(64.0);
    let world = app.world_mut();
    let hip = world
        .spawn((IkJoint::new().with_limits(-2.0, 2.0), Transform::default()))
        .id();
    let knee = world
        .spawn((
            IkJoint::new().with_limits(-2.6, 2.6),
            Transform::from_xyz(0.0, -1.0, 0.0),
            ChildOf(hip),
            IkChain::to_point(Vec2::new(-0.5, -1.3)).with_offset(Vec2::new(0.0, -0.9)),
            IkBend::CounterClockwise,
        ))
        .id();
    let mut last = angles(&app, &[hip, knee]);
    for i in 0..=256 {
        let t = i as f32 / 256.0;
        let target = Vec2::new(-0.8 + 1.6 * t, -1.6 + 1.4 * (t * TAU).sin());
        chain_mut(&mut app, knee).target = IkTarget::Point(target);
        app.update();
        let now = angles(&app, &[hip, knee]);
        assert!(now[1] >= 0.0, "the knee crossed over at {target}: {now:?}");
        assert!(largest_turn(&now, &last) <= IkSpeedLimit::DEFAULT.0 / 64.0 + 1e-5);
        last = now;
    }
}
