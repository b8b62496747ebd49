//! Chains that arrive sleep: a chain whose run has ended does no work at a tick where nothing
//! it depends on changed (its solver, status and joints are not touched, which Bevy's
//! change ticks show), and wakes at the tick something does — each cause a test of its own,
//! on a fresh scene, through the public API only, the result checked after it: the target
//! entity or its parent moving, an ancestor moving, turning or getting a new parent, a joint
//! or its limits edited, a setting edited, the target replaced, the pole moving, a joint
//! added above the root, the target despawned, a goal added or removed; and a chain on
//! another chain's joint, moved by that chain.

use crate::harness::{create_app, drawn_tip, status, world_point};
use bevy::ecs::change_detection::Tick;
use bevy::prelude::*;
use bevy_ik2d::prelude::*;

/// A body (turned and moved), a three-joint arm under it, a ball under a holder entity as
/// the target, another ball elsewhere, a pole entity for the elbow.
struct Scene {
    body: Entity,
    joints: Vec<Entity>,
    chain: Entity,
    holder: Entity,
    ball: Entity,
    other: Entity,
    pole: Entity,
    /// An entity no chain depends on.
    stranger: Entity,
}

fn spawn(app: &mut App) -> Scene {
    let world = app.world_mut();
    let body = world
        .spawn(Transform::from_xyz(1.0, -0.5, 0.0).with_rotation(Quat::from_rotation_z(0.3)))
        .id();
    let holder = world.spawn(Transform::from_xyz(0.5, 0.5, 0.0)).id();
    let ball = world
        .spawn((Transform::from_xyz(0.2, 1.2, 0.0), ChildOf(holder)))
        .id();
    let other = world.spawn(Transform::from_xyz(2.2, 0.4, 0.0)).id();
    let pole = world.spawn(Transform::from_xyz(3.0, 2.0, 0.0)).id();
    let stranger = world.spawn(Transform::default()).id();
    let shoulder = world
        .spawn((
            IkJoint::new().with_limits(-2.5, 2.5),
            Transform::default(),
            ChildOf(body),
        ))
        .id();
    let elbow = world
        .spawn((
            IkJoint::new().with_limits(-2.5, 2.5),
            Transform::from_xyz(0.0, 1.0, 0.0),
            ChildOf(shoulder),
        ))
        .id();
    let wrist = world
        .spawn((
            IkJoint::new().with_limits(-2.5, 2.5),
            Transform::from_xyz(0.0, 0.8, 0.0),
            ChildOf(elbow),
            IkChain::new(IkTarget::Entity(ball)).with_offset(Vec2::new(0.0, 0.5)),
            IkBend::TowardEntity(pole),
            IkSpeedLimit(f32::INFINITY),
        ))
        .id();
    Scene {
        body,
        joints: vec![shoulder, elbow, wrist],
        chain: wrist,
        holder,
        ball,
        other,
        pole,
        stranger,
    }
}

/// The change ticks of everything the plugin writes for `scene`'s chain: its solver, its
/// status, and each joint's `IkJoint` and `Transform`.
fn touched(app: &App, scene: &Scene) -> Vec<Tick> {
    let world = app.world();
    let chain = world.entity(scene.chain);
    let mut ticks = vec![
        chain.get_ref::<IkChainSolver>().unwrap().last_changed(),
        chain.get_ref::<IkStatus>().unwrap().last_changed(),
    ];
    for &j in &scene.joints {
        let e = world.entity(j);
        ticks.push(e.get_ref::<IkJoint>().unwrap().last_changed());
        ticks.push(e.get_ref::<Transform>().unwrap().last_changed());
    }
    ticks
}

/// Updates until the chain has come to rest (its run ended and shown, or refused), then
/// checks that
/// for 10 more ticks — an entity it does not depend on moving every tick —
/// the plugin touches nothing of it. Returns how many ticks it took to rest.
fn sleeps(app: &mut App, scene: &Scene) -> usize {
    let mut ticks = 0;
    loop {
        app.update();
        ticks += 1;
        assert!(ticks < 200, "no rest: {:?}", status(app, scene.chain));
        let state = status(app, scene.chain).state;
        if state.is_finished() || matches!(state, IkState::Invalid(_)) {
            break;
        }
    }
    // A tick to settle the blend between the last two ticks.
    app.update();
    app.update();
    let before = touched(app, scene);
    for k in 0..10 {
        app.world_mut()
            .get_mut::<Transform>(scene.stranger)
            .unwrap()
            .translation
            .x += 0.01 * k as f32;
        app.update();
    }
    assert_eq!(
        touched(app, scene),
        before,
        "a sleeping chain was worked on: {:?}",
        status(app, scene.chain)
    );
    ticks
}

/// One waking cause: `cause` changes something, the next tick must touch the chain (its
/// solver at least), and `check` sees the result once it sleeps again.
fn wakes(
    app: &mut App,
    scene: &Scene,
    what: &str,
    cause: impl FnOnce(&mut World),
    check: impl FnOnce(&App),
) {
    let before = touched(app, scene);
    let runs = status(app, scene.chain).runs;
    cause(app.world_mut());
    app.update();
    let after = touched(app, scene);
    assert_ne!(after[0], before[0], "{what}: the chain did not wake");
    sleeps(app, scene);
    check(app);
    let s = status(app, scene.chain);
    assert!(
        s.runs > runs || s.invalid().is_some(),
        "{what}: no new run: {s:?}"
    );
}

fn on_ball(app: &App, scene: &Scene, ball: Entity, what: &str) {
    let d = drawn_tip(app, scene.chain).distance(world_point(app, ball));
    assert!(
        d < 2e-3,
        "{what}: the tip is {d} from the ball: {:?}",
        status(app, scene.chain)
    );
}

/// A fresh scene whose chain has come to rest on its ball: each waking cause below starts
/// from one of its own.
fn asleep() -> (App, Scene) {
    let mut app = create_app();
    let scene = spawn(&mut app);
    sleeps(&mut app, &scene);
    on_ball(&app, &scene, scene.ball, "at first");
    (app, scene)
}

#[test]
fn the_target_entity_moving_wakes_it() {
    let (mut app, s) = asleep();
    let ball = s.ball;
    wakes(
        &mut app,
        &s,
        "the target entity moving",
        |w| w.get_mut::<Transform>(ball).unwrap().translation.x += 0.3,
        |app| on_ball(app, &s, s.ball, "target moved"),
    );
}

/// A watched entity written with the values it had: the chain is looked at, but its status,
/// joints and pose stay untouched.
#[test]
fn a_watched_entity_written_with_the_same_values_is_no_news() {
    let (mut app, s) = asleep();
    let before = touched(&app, &s);
    app.world_mut()
        .get_mut::<Transform>(s.body)
        .unwrap()
        .set_changed();
    app.update();
    app.update();
    let after = touched(&app, &s);
    assert_eq!(
        after[1..],
        before[1..],
        "a write of the same values was news"
    );
}

/// A game writing the chain the target it already has, every tick (as a system that sets the
/// target from a cursor that stands still does): no new run, and its status and joints stay
/// untouched, so game code need not guard its writes.
#[test]
fn the_same_target_written_again_is_no_news() {
    let (mut app, s) = asleep();
    let before = touched(&app, &s);
    let runs = status(&app, s.chain).runs;
    let target = app.world().get::<IkChain>(s.chain).unwrap().target;
    for _ in 0..5 {
        app.world_mut().get_mut::<IkChain>(s.chain).unwrap().target = target;
        app.update();
    }
    let after = touched(&app, &s);
    assert_eq!(
        after[1..],
        before[1..],
        "a write of the same target was news"
    );
    assert_eq!(status(&app, s.chain).runs, runs);
}

#[test]
fn the_targets_parent_moving_wakes_it() {
    let (mut app, s) = asleep();
    let holder = s.holder;
    wakes(
        &mut app,
        &s,
        "the target's parent moving",
        |w| w.get_mut::<Transform>(holder).unwrap().translation.y -= 0.4,
        |app| on_ball(app, &s, s.ball, "target's parent moved"),
    );
}

#[test]
fn an_ancestor_moving_wakes_it() {
    let (mut app, s) = asleep();
    let body = s.body;
    wakes(
        &mut app,
        &s,
        "an ancestor moving",
        |w| w.get_mut::<Transform>(body).unwrap().translation.x -= 0.3,
        |app| on_ball(app, &s, s.ball, "body moved"),
    );
}

#[test]
fn an_ancestor_turning_wakes_it() {
    let (mut app, s) = asleep();
    let body = s.body;
    wakes(
        &mut app,
        &s,
        "an ancestor turning",
        |w| w.get_mut::<Transform>(body).unwrap().rotate_z(-0.5),
        |app| on_ball(app, &s, s.ball, "body turned"),
    );
}

#[test]
fn an_ancestor_getting_a_new_parent_wakes_it() {
    let (mut app, s) = asleep();
    let body = s.body;
    wakes(
        &mut app,
        &s,
        "an ancestor getting a new parent",
        |w| {
            let carrier = w.spawn(Transform::from_xyz(0.4, 0.1, 0.0)).id();
            w.entity_mut(body).insert(ChildOf(carrier));
        },
        |app| on_ball(app, &s, s.ball, "body reparented"),
    );
}

#[test]
fn a_joint_edited_wakes_it() {
    let (mut app, s) = asleep();
    let elbow = s.joints[1];
    wakes(
        &mut app,
        &s,
        "a joint edited",
        |w| w.get_mut::<IkJoint>(elbow).unwrap().angle += 0.7,
        |app| on_ball(app, &s, s.ball, "joint edited"),
    );
}

#[test]
fn a_limit_edited_wakes_it() {
    let (mut app, s) = asleep();
    let shoulder = s.joints[0];
    wakes(
        &mut app,
        &s,
        "a limit edited",
        |w| {
            let mut j = w.get_mut::<IkJoint>(shoulder).unwrap();
            j.max = j.angle - 0.2;
        },
        |app| {
            let j = app.world().get::<IkJoint>(shoulder).unwrap();
            assert!(j.angle <= j.max + 1e-6, "limit edited: {j:?}");
        },
    );
}

#[test]
fn a_setting_edited_wakes_it() {
    let (mut app, s) = asleep();
    let chain = s.chain;
    wakes(
        &mut app,
        &s,
        "a setting edited",
        |w| w.get_mut::<IkChain>(chain).unwrap().settings.threshold = 1e-4,
        |app| on_ball(app, &s, s.ball, "threshold edited"),
    );
}

#[test]
fn the_target_replaced_wakes_it() {
    let (mut app, s) = asleep();
    let (chain, other) = (s.chain, s.other);
    wakes(
        &mut app,
        &s,
        "the target replaced",
        |w| w.get_mut::<IkChain>(chain).unwrap().target = IkTarget::Entity(other),
        |app| on_ball(app, &s, s.other, "target replaced"),
    );
}

#[test]
fn the_pole_moving_across_wakes_it_and_the_elbow_follows() {
    let (mut app, s) = asleep();
    let (shoulder, ball, pole) = (s.joints[0], s.ball, s.pole);
    let side = |app: &App| {
        // Which side of the root–target line the elbow lies on.
        let root = world_point(app, s.joints[0]);
        let elbow = world_point(app, s.joints[1]);
        let target = world_point(app, s.ball);
        (target - root).perp_dot(elbow - root).signum()
    };
    let was = side(&app);
    wakes(
        &mut app,
        &s,
        "the pole moving across",
        |w| {
            // Far off the root–target line, on the side the elbow is not.
            let at = |e: Entity| {
                w.get::<GlobalTransform>(e)
                    .unwrap()
                    .translation()
                    .truncate()
            };
            let (root, target) = (at(shoulder), at(ball));
            let across = (root + target) / 2.0 - (target - root).perp().normalize() * 2.0 * was;
            w.get_mut::<Transform>(pole).unwrap().translation = across.extend(0.0);
        },
        |app| on_ball(app, &s, s.ball, "pole moved"),
    );
    assert_ne!(side(&app), was, "the elbow did not follow the pole across");
}

#[test]
fn a_joint_added_above_the_root_wakes_it_and_joins() {
    let (mut app, s) = asleep();
    let (body, chain) = (s.body, s.chain);
    wakes(
        &mut app,
        &s,
        "a joint added above the root",
        |w| {
            w.entity_mut(body).insert(IkJoint::new());
        },
        |app| {
            let joints = app.world().get::<IkChainJoints>(chain).map(|j| j.len());
            assert_eq!(joints, Some(4), "the body did not join the chain");
            on_ball(app, &s, s.ball, "joint added");
        },
    );
}

#[test]
fn the_target_despawned_wakes_it_to_say_so() {
    let (mut app, s) = asleep();
    let (ball, chain) = (s.ball, s.chain);
    wakes(
        &mut app,
        &s,
        "the target despawned",
        |w| {
            w.entity_mut(ball).despawn();
        },
        |app| {
            let st = status(app, chain);
            assert_eq!(st.invalid(), Some(IkInvalid::TargetGone), "{st:?}");
        },
    );
}

#[test]
fn a_goal_added_wakes_it() {
    let (mut app, s) = asleep();
    let chain = s.chain;
    wakes(
        &mut app,
        &s,
        "an aim added",
        |w| {
            w.entity_mut(chain).insert(IkAim::angle(1.0));
        },
        |app| {
            let st = status(app, chain);
            assert!(st.state.is_finished(), "{st:?}");
            assert!(st.angle_error.is_none_or(f32::is_finite), "{st:?}");
        },
    );
}

#[test]
fn a_goal_removed_wakes_it() {
    let (mut app, s) = asleep();
    let chain = s.chain;
    // The elbow's pole taken away: the next run is free to bend either way, and reaches.
    wakes(
        &mut app,
        &s,
        "the bend removed",
        |w| {
            w.entity_mut(chain).remove::<IkBend>();
        },
        |app| on_ball(app, &s, s.ball, "bend removed"),
    );
}

/// A crowd at rest wakes only the chain whose target moved: the others stay untouched.
#[test]
fn only_the_chain_whose_target_moved_wakes() {
    let mut app = create_app();
    let a = spawn(&mut app);
    let b = spawn(&mut app);
    sleeps(&mut app, &a);
    let b_before = touched(&app, &b);
    wakes(
        &mut app,
        &a,
        "a's ball moving",
        |w| w.get_mut::<Transform>(a.ball).unwrap().translation.x += 0.2,
        |app| on_ball(app, &a, a.ball, "a's ball moved"),
    );
    assert_eq!(touched(&app, &b), b_before, "b was worked on");
}

/// A chain on a joint of another chain (a finger on the arm's hand) sleeps while the arm
/// sleeps, and wakes when the arm moves it: the arm's joints are its frame's ancestors. It
/// reaches its own target again from where the arm took it.
#[test]
fn a_chain_on_another_chain_wakes_when_that_chain_moves_it() {
    let mut app = create_app();
    let arm = spawn(&mut app);
    let world = app.world_mut();
    let ball = world.spawn(Transform::from_xyz(0.9, 2.0, 0.0)).id();
    let knuckle = world
        .spawn((
            IkJoint::new().with_limits(-2.5, 2.5),
            Transform::from_xyz(0.0, 0.5, 0.0),
            ChildOf(arm.chain),
        ))
        .id();
    let tip = world
        .spawn((
            IkJoint::new().with_limits(-2.5, 2.5),
            Transform::from_xyz(0.0, 0.3, 0.0),
            ChildOf(knuckle),
            IkChain::new(IkTarget::Entity(ball)).with_offset(Vec2::new(0.0, 0.3)),
            IkSpeedLimit(f32::INFINITY),
        ))
        .id();
    let finger = Scene {
        body: arm.body,
        joints: vec![knuckle, tip],
        chain: tip,
        holder: arm.holder,
        ball,
        other: arm.other,
        pole: arm.pole,
        stranger: arm.stranger,
    };
    // Each chain has its own joints, measured in the same tick: the finger's stop below
    // the arm's end.
    app.update();
    let joints =
        |app: &App, chain: Entity| app.world().get::<IkChainJoints>(chain).map(|j| j.len());
    assert_eq!(
        (joints(&app, arm.chain), joints(&app, tip)),
        (Some(3), Some(2)),
        "the arm's and the finger's joints"
    );
    sleeps(&mut app, &arm);
    sleeps(&mut app, &finger);
    on_ball(&app, &arm, arm.ball, "the arm at first");
    on_ball(&app, &finger, ball, "the finger at first");
    let finger_before = touched(&app, &finger);
    let runs = status(&app, tip).runs;

    // The arm's target moves: the arm follows, and the finger with it.
    app.world_mut()
        .get_mut::<Transform>(arm.ball)
        .unwrap()
        .translation
        .x += 0.3;
    // Nothing else moves meanwhile: only the arm's joints can wake the finger.
    for _ in 0..4 {
        app.update();
    }
    assert_ne!(
        touched(&app, &finger)[0],
        finger_before[0],
        "the finger did not wake"
    );
    sleeps(&mut app, &arm);
    sleeps(&mut app, &finger);
    on_ball(&app, &arm, arm.ball, "the arm after its target moved");
    on_ball(&app, &finger, ball, "the finger after the arm moved");
    assert!(status(&app, tip).runs > runs, "{:?}", status(&app, tip));
}

/// A joint no chain owns (above a chain limited to two joints) is part of the chain's
/// frame like any other entity: turned by someone else, it wakes the sleeping chain, which
/// reaches its ball again.
#[test]
fn a_free_joint_above_a_sleeping_chain_turning_wakes_it() {
    let mut app = create_app();
    let arm = spawn(&mut app);
    app.world_mut()
        .get_mut::<IkChain>(arm.chain)
        .unwrap()
        .max_joints = std::num::NonZeroU32::new(2);
    let shoulder = arm.joints[0];
    let short = Scene {
        joints: arm.joints[1..].to_vec(),
        ..arm
    };
    sleeps(&mut app, &short);
    on_ball(&app, &short, short.ball, "at first");
    wakes(
        &mut app,
        &short,
        "the free shoulder turning",
        |w| w.get_mut::<Transform>(shoulder).unwrap().rotate_z(-0.3),
        |app| on_ball(app, &short, short.ball, "shoulder turned"),
    );
}
