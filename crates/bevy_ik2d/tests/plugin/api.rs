//! The plugin on hand-built hierarchies, through its public API only: `MinimalPlugins`,
//! `TransformPlugin` and `IkPlugin`, one fixed tick per `app.update()` (manual time of
//! exactly one fixed step).
//!
//! Frame timeline of every test: update N runs the fixed loop once (`IkSystems::Prepare`
//! measures new chains and takes the joints' edits, `Solve` reads targets and settings and
//! iterates), then in `PostUpdate` `IkSystems::Frame`
//! brings the chains to their goals as they stand, writes the joints' angles and statuses
//! and sends `IkRunEnded`, `IkSystems::Display` turns the joints' `Transform`s and Bevy
//! propagates them to `GlobalTransform`.

use std::sync::{Arc, Mutex};

use crate::harness::{angles, create_app, drawn_tip, put, set_target, status, world_point};
use bevy::prelude::*;
use bevy_ik2d::prelude::*;

/// A skeleton under a rotated, moved, scaled body: three joints with unequal links whose
/// rest directions are not straight on (each child sits off its parent's axis), the last
/// joint carrying the chain with the end effector at an offset. Returns (joints, chain).
fn spawn_skeleton(app: &mut App, target: IkTarget) -> (Vec<Entity>, Entity) {
    let world = app.world_mut();
    let body = world
        .spawn(
            Transform::from_xyz(4.0, -2.0, 0.0)
                .with_rotation(Quat::from_rotation_z(0.4))
                .with_scale(Vec3::splat(1.5)),
        )
        .id();
    let shoulder = world
        .spawn((
            IkJoint::new().with_limits(-1.2, 1.0),
            Transform::from_xyz(0.5, 0.2, 0.0).with_rotation(Quat::from_rotation_z(-0.3)),
            ChildOf(body),
        ))
        .id();
    let elbow = world
        .spawn((
            IkJoint::new().with_limits(-2.0, 0.2),
            // 2.5 long, 0.6 rad off the shoulder's axis.
            Transform::from_xyz(2.5 * 0.6f32.sin(), 2.5 * 0.6f32.cos(), 0.0)
                .with_rotation(Quat::from_rotation_z(0.25)),
            ChildOf(shoulder),
        ))
        .id();
    // A rigid, non-joint piece between the elbow and the wrist.
    let spacer = world
        .spawn((
            Transform::from_xyz(0.0, 0.8, 0.0).with_rotation(Quat::from_rotation_z(-0.5)),
            ChildOf(elbow),
        ))
        .id();
    let wrist = world
        .spawn((
            IkJoint::new().with_limits(-0.8, 0.8),
            Transform::from_xyz(0.3, 0.6, 0.0),
            ChildOf(spacer),
            IkChain::new(target).with_offset(Vec2::new(0.15, 0.7)),
        ))
        .id();
    (vec![shoulder, elbow, wrist], wrist)
}

fn joint(app: &App, e: Entity) -> IkJoint {
    *app.world().get::<IkJoint>(e).expect("a joint")
}

/// Lifts the chain's speed limit, for tests of what the solver reaches in a tick (the
/// speed limit's own tests are in [`crate::motion`]).
fn lift_speed_limit(app: &mut App, chain: Entity) {
    app.world_mut().entity_mut(chain).remove::<IkSpeedLimit>();
}

fn assert_within_limits(app: &App, joints: &[Entity]) {
    for &e in joints {
        let j = joint(app, e);
        assert!(
            j.min <= j.angle && j.angle <= j.max,
            "angle {} outside [{}, {}]",
            j.angle,
            j.min,
            j.max
        );
    }
}

/// Updates until the chain's run ends, checking the limits at every tick.
fn run_to_end(app: &mut App, chain: Entity, joints: &[Entity]) -> IkStatus {
    for _ in 0..2_000 {
        app.update();
        assert_within_limits(app, joints);
        let s = status(app, chain);
        if s.state.is_finished() {
            return s;
        }
    }
    panic!(
        "the run did not end in 2,000 ticks: {:?}",
        status(app, chain)
    );
}

/// A reachable target: where Bevy's own propagation puts the end effector with the joints
/// turned to `angles` (in their limits), the solver not involved.
fn tip_at(app: &mut App, joints: &[Entity], chain: Entity, angles: &[f32]) -> Vec2 {
    for (&e, &a) in joints.iter().zip(angles) {
        app.world_mut().get_mut::<IkJoint>(e).unwrap().angle = a;
    }
    app.update();
    app.update();
    drawn_tip(app, chain)
}

/// [`tip_at`], then the joints put back at rest: a target the chain can reach from there.
fn reachable_from_rest(app: &mut App, joints: &[Entity], chain: Entity, angles: &[f32]) -> Vec2 {
    let target = tip_at(app, joints, chain, angles);
    for &e in joints {
        app.world_mut().get_mut::<IkJoint>(e).unwrap().angle = 0.0;
    }
    target
}

#[test]
fn a_skeleton_with_unequal_links_and_rest_angles_reaches_its_target_within_limits() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    assert_eq!(status(&app, chain).joints, 3, "{:?}", status(&app, chain));
    let rest_tip = drawn_tip(&app, chain);
    let target = tip_at(&mut app, &joints, chain, &[0.7, -1.5, 0.5]);
    assert!(
        target.distance(rest_tip) > 1.0,
        "the target is the rest pose"
    );
    tip_at(&mut app, &joints, chain, &[0.0, 0.0, 0.0]);
    assert!(
        drawn_tip(&app, chain).distance(rest_tip) < 1e-4,
        "back at rest"
    );

    set_target(&mut app, chain, IkTarget::Point(target));
    let end = run_to_end(&mut app, chain, &joints);
    assert_eq!(end.state, IkState::Reached, "{end:?}");
    assert!(end.iterations > 0);
    // The threshold is 1e-3 world units; the drawn tip is one display update behind.
    app.update();
    let tip = drawn_tip(&app, chain);
    assert!(
        tip.distance(target) < 2e-3,
        "drawn tip {tip} vs target {target}"
    );
}

#[test]
fn two_chains_do_not_disturb_each_other() {
    let mut app = create_app();
    let (joints_a, a) = spawn_skeleton(&mut app, IkTarget::None);
    let (joints_b, b) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    let target = reachable_from_rest(&mut app, &joints_a, a, &[0.4, -1.0, 0.3]);
    set_target(&mut app, a, IkTarget::Point(target));
    assert_eq!(run_to_end(&mut app, a, &joints_a).state, IkState::Reached);
    let settled: Vec<IkJoint> = joints_a.iter().map(|&e| joint(&app, e)).collect();
    let runs_a = status(&app, a).runs;

    // B chases targets around A's for a while.
    for k in 0..40 {
        let t = k as f32 * 0.3;
        set_target(
            &mut app,
            b,
            IkTarget::Point(target + Vec2::new(t.cos(), t.sin()) * 0.8),
        );
        app.update();
        assert_within_limits(&app, &joints_b);
    }
    assert!(status(&app, b).runs >= 40, "{:?}", status(&app, b));
    let now: Vec<IkJoint> = joints_a.iter().map(|&e| joint(&app, e)).collect();
    assert_eq!(now, settled, "B's runs moved A");
    assert_eq!(status(&app, a).runs, runs_a, "B's runs restarted A");
    assert_eq!(status(&app, a).state, IkState::Reached);
}

#[test]
fn a_chain_follows_a_moving_entity_target() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    let centre = tip_at(&mut app, &joints, chain, &[0.3, -1.2, 0.2]);
    let ball = app
        .world_mut()
        .spawn(Transform::from_translation(centre.extend(0.0)))
        .id();
    set_target(&mut app, chain, IkTarget::Entity(ball));
    let mut worst: f32 = 0.0;
    for k in 0..240 {
        // A slow circle (about 0.1 world units a tick) around a reachable point.
        let t = k as f32 * 0.05;
        let at = centre + Vec2::new(t.cos() - 1.0, t.sin()) * 0.5;
        app.world_mut()
            .get_mut::<Transform>(ball)
            .unwrap()
            .translation = at.extend(0.0);
        app.update();
        assert_within_limits(&app, &joints);
        if k >= 20 {
            // The solver saw the ball where it was at this tick's start.
            let s = status(&app, chain);
            worst = worst.max(s.distance);
        }
    }
    assert!(worst < 2e-3, "fell {worst} behind the ball");
    assert!(status(&app, chain).runs > 200, "{:?}", status(&app, chain));
}

/// A new run starts from the pose the last one ended in, and the solver says so after its
/// first tick: a game system after `IkSystems::Solve` sees the pose a run started from, its
/// target, and the run counted.
#[test]
fn a_run_says_the_pose_it_started_from() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    let first = tip_at(&mut app, &joints, chain, &[0.3, -1.2, 0.2]);
    let second = tip_at(&mut app, &joints, chain, &[-0.4, -0.6, 0.5]);
    lift_speed_limit(&mut app, chain);
    set_target(&mut app, chain, IkTarget::Point(first));
    run_to_end(&mut app, chain, &joints);
    let solver = app.world().get::<IkChainSolver>(chain).unwrap();
    let ended_at = solver.exact().solved.to_vec();
    let runs = status(&app, chain).runs;
    set_target(&mut app, chain, IkTarget::Point(second));
    app.update();
    let solver = app.world().get::<IkChainSolver>(chain).unwrap();
    assert_eq!(solver.exact().start, &ended_at[..]);
    assert_ne!(
        solver.exact().solved,
        &ended_at[..],
        "the first tick iterated"
    );
    assert!(solver.to_world(solver.target()).distance(second) < 1e-4);
    assert_eq!(status(&app, chain).runs, runs + 1);
}

#[test]
fn the_status_and_the_end_of_run_event_say_what_happened() {
    let mut app = create_app();
    let ended: Arc<Mutex<Vec<IkRunEnded>>> = Arc::default();
    let seen = ended.clone();
    app.add_observer(move |event: On<IkRunEnded>| seen.lock().unwrap().push(*event));
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    assert_eq!(status(&app, chain).state, IkState::Idle);
    let reachable = reachable_from_rest(&mut app, &joints, chain, &[0.5, -0.9, 0.0]);
    app.update();
    assert!(ended.lock().unwrap().is_empty(), "no run yet: {ended:?}");

    set_target(&mut app, chain, IkTarget::Point(reachable));
    let end = run_to_end(&mut app, chain, &joints);
    {
        let events = ended.lock().unwrap();
        assert_eq!(events.len(), 1, "{events:?}");
        let e = events[0];
        assert_eq!((e.entity, e.state), (chain, IkState::Reached));
        assert_eq!(e.iterations, end.iterations);
        assert!(e.distance <= 1e-3 && e.distance == end.distance);
    }

    // Far beyond the reach: best effort, and the end effector as close as it got.
    let far = Vec2::new(400.0, 300.0);
    set_target(&mut app, chain, IkTarget::Point(far));
    let end = run_to_end(&mut app, chain, &joints);
    assert!(matches!(end.state, IkState::BestEffort { .. }), "{end:?}");
    app.update();
    let events = ended.lock().unwrap();
    assert_eq!(events.len(), 2, "{events:?}");
    assert_eq!(events[1].state, end.state);
    let tip = drawn_tip(&app, chain);
    assert!(
        (tip.distance(far) - end.distance).abs() < 1e-2,
        "status says {}, drawn {}",
        end.distance,
        tip.distance(far)
    );
    assert!(end.best_distance <= end.distance + 1e-6);
}

#[test]
fn a_bad_target_or_a_chain_without_joints_is_reported_and_the_app_runs_on() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::Point(Vec2::new(f32::NAN, 1.0)));
    let lonely = app
        .world_mut()
        .spawn((Transform::default(), IkChain::to_point(Vec2::ONE)))
        .id();
    app.update();
    let s = status(&app, chain);
    assert!(
        matches!(s.invalid(), Some(IkInvalid::TargetNotFinite { x, .. }) if x.is_nan()),
        "{s:?}"
    );
    let l = status(&app, lonely);
    assert_eq!(l.invalid(), Some(IkInvalid::NoJoints), "{l:?}");
    // The joints hold their pose, and a good target afterwards is solved.
    assert!(joints.iter().all(|&e| joint(&app, e).angle == 0.0));
    let good = reachable_from_rest(&mut app, &joints, chain, &[0.2, -0.5, 0.1]);
    set_target(&mut app, chain, IkTarget::Point(good));
    assert_eq!(run_to_end(&mut app, chain, &joints).state, IkState::Reached);
    assert_eq!(status(&app, chain).invalid(), None);
}

/// The joints' angles, as the plugin wrote them.
/// The chain is `Invalid` for `cause`, its joints at `held`.
fn assert_held_invalid(
    app: &App,
    chain: Entity,
    joints: &[Entity],
    held: &[f32],
    cause: IkInvalid,
) {
    let s = status(app, chain);
    assert_eq!(s.state, IkState::Invalid(cause), "{s:?}");
    assert_eq!(angles(app, joints), held, "{cause}: the pose is held");
}

#[test]
fn a_broken_frame_mid_run_holds_the_pose_says_so_and_mends() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    let body = app.world().get::<ChildOf>(joints[0]).unwrap().parent();
    app.update();
    let target = reachable_from_rest(&mut app, &joints, chain, &[0.6, -1.6, 0.4]);
    app.update();
    set_target(&mut app, chain, IkTarget::Point(target));
    type Break = fn(&mut Transform);
    let breaks: [(IkInvalid, Break, Break); 3] = [
        (
            IkInvalid::FrameNotFinite,
            |t| t.translation.x = f32::NAN,
            |t| t.translation.x = 4.0,
        ),
        (
            IkInvalid::FrameNotFinite,
            |t| t.rotation.z = f32::INFINITY,
            |t| {
                t.rotation = Quat::from_rotation_z(0.4);
            },
        ),
        (
            IkInvalid::FrameScale,
            |t| t.scale = Vec3::ZERO,
            |t| {
                t.scale = Vec3::splat(1.5);
            },
        ),
    ];
    for (cause, break_it, mend) in breaks {
        // Mid-run: a few ticks into a run that takes more.
        set_target(&mut app, chain, IkTarget::Point(Vec2::new(4.0, 2.0)));
        run_to_end(&mut app, chain, &joints);
        set_target(&mut app, chain, IkTarget::Point(target));
        app.update();
        app.update();
        assert_eq!(status(&app, chain).state, IkState::Moving, "{cause}");
        break_it(&mut app.world_mut().get_mut::<Transform>(body).unwrap());
        app.update();
        let held = angles(&app, &joints);
        for _ in 0..5 {
            app.update();
            assert_held_invalid(&app, chain, &joints, &held, cause);
            assert!(held.iter().all(|a| a.is_finite()), "{held:?}");
        }
        mend(&mut app.world_mut().get_mut::<Transform>(body).unwrap());
        let end = run_to_end(&mut app, chain, &joints);
        assert_eq!(end.state, IkState::Reached, "{cause}: {end:?}");
        // The display shows the tick before (blended between the last two), one update on.
        app.update();
        let d = drawn_tip(&app, chain).distance(target);
        assert!(d < 1e-3, "{cause}: the drawn tip is {d} from the target");
    }
}

#[test]
fn a_non_finite_offset_is_named_and_the_chain_mends_with_it() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    let target = tip_at(&mut app, &joints, chain, &[0.4, -1.0, 0.3]);
    set_target(&mut app, chain, IkTarget::Point(target));
    assert_eq!(run_to_end(&mut app, chain, &joints).state, IkState::Reached);
    let held = angles(&app, &joints);
    let runs = status(&app, chain).runs;
    let offset = app.world().get::<IkChain>(chain).unwrap().offset;
    app.world_mut().get_mut::<IkChain>(chain).unwrap().offset.x = f32::NAN;
    for _ in 0..3 {
        app.update();
        assert_held_invalid(&app, chain, &joints, &held, IkInvalid::OffsetNotFinite);
        let s = status(&app, chain);
        assert_eq!(s.runs, runs, "the runs are still counted: {s:?}");
    }
    app.world_mut().get_mut::<IkChain>(chain).unwrap().offset = offset;
    let end = run_to_end(&mut app, chain, &joints);
    assert_eq!(end.state, IkState::Reached, "{end:?}");
    assert!(end.runs > runs, "{end:?}");
}

#[test]
fn a_chain_on_another_chains_joint_says_whose_joint_it_is() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    // The elbow is one of the wrist chain's joints: a chain put on it has none of its own.
    let elbow = joints[1];
    app.world_mut()
        .entity_mut(elbow)
        .insert(IkChain::to_point(Vec2::new(1.0, 1.0)));
    app.update();
    let s = status(&app, elbow);
    assert_eq!(
        s.invalid(),
        Some(IkInvalid::JointsTaken {
            joint: joints[1],
            owner: Some(chain)
        }),
        "{s:?}"
    );
    // The message names the chain that has the joint.
    assert!(
        s.state.to_string().contains(&chain.to_string()),
        "{}",
        s.state
    );
    // The wrist chain keeps its joints and solves on.
    assert_eq!(status(&app, chain).joints, 3);
    let target = reachable_from_rest(&mut app, &joints, chain, &[0.2, -0.5, 0.1]);
    set_target(&mut app, chain, IkTarget::Point(target));
    assert_eq!(run_to_end(&mut app, chain, &joints).state, IkState::Reached);
}

#[test]
fn a_limit_edited_mid_run_clamps_the_joint_and_the_chain_solves_on() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    let target = tip_at(&mut app, &joints, chain, &[0.6, -1.6, 0.4]);
    set_target(&mut app, chain, IkTarget::Point(target));
    assert_eq!(run_to_end(&mut app, chain, &joints).state, IkState::Reached);
    let elbow = joints[1];
    assert!(joint(&app, elbow).angle < -1.0);
    // Tighten the elbow so that its solved angle is outside.
    let runs = status(&app, chain).runs;
    app.world_mut().get_mut::<IkJoint>(elbow).unwrap().min = -0.5;
    app.update();
    assert!(joint(&app, elbow).angle >= -0.5, "{:?}", joint(&app, elbow));
    assert_eq!(status(&app, chain).runs, runs + 1, "the edit starts a run");
    let end = run_to_end(&mut app, chain, &joints);
    assert!(end.state.is_finished());
    assert!(joint(&app, elbow).angle >= -0.5);
}

#[test]
fn chain_membership_is_a_relationship_bevy_keeps() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    for &e in &joints {
        assert_eq!(app.world().get::<IkJointOf>(e), Some(&IkJointOf(chain)));
    }
    let members = app
        .world()
        .get::<IkChainJoints>(chain)
        .expect("chain joints");
    let mut listed: Vec<Entity> = members.iter().collect();
    listed.sort();
    let mut expected = joints.clone();
    expected.sort();
    assert_eq!(listed, expected);
}

#[test]
fn a_chain_forms_without_moving_an_entity_out_of_its_table() {
    // A crowd's entities moving table when their chains form would leave the tables they
    // were spawned in at the crowd's capacity, empty.
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::Point(Vec2::new(3.0, 2.0)));
    let table = |app: &App, e: Entity| app.world().entity(e).location().table_id;
    let mut entities = joints.clone();
    entities.push(chain);
    let before: Vec<_> = entities.iter().map(|&e| table(&app, e)).collect();
    for _ in 0..3 {
        app.update();
    }
    assert!(
        app.world().get::<IkChainJoints>(chain).is_some(),
        "measured"
    );
    assert!(status(&app, chain).runs > 0, "solved");
    let after: Vec<_> = entities.iter().map(|&e| table(&app, e)).collect();
    assert_eq!(before, after, "the joints' and the chain's tables");
}

#[test]
fn every_component_is_registered_for_reflection() {
    use bevy::ecs::reflect::ReflectComponent;
    use std::any::TypeId;

    let app = create_app();
    let registry = app.world().resource::<AppTypeRegistry>().read();
    for (name, id) in [
        ("IkJoint", TypeId::of::<IkJoint>()),
        ("IkChain", TypeId::of::<IkChain>()),
        ("IkStatus", TypeId::of::<IkStatus>()),
        ("IkJointOf", TypeId::of::<IkJointOf>()),
        ("IkChainJoints", TypeId::of::<IkChainJoints>()),
        (
            "IkChainSolver",
            TypeId::of::<bevy_ik2d::plugin::IkChainSolver>(),
        ),
    ] {
        let registration = registry
            .get(id)
            .unwrap_or_else(|| panic!("{name} is not registered"));
        assert!(
            registration.data::<ReflectComponent>().is_some(),
            "{name} is not reflected as a component"
        );
    }
}

/// Frame timeline: a chain reaches its target; at tick N a NaN damping is written, then a
/// damping of 0.5: the NaN is refused (no run, the chain keeps its damping, and the same NaN
/// read again at later ticks is no edit), the good value starts one run.
#[test]
fn a_nan_setting_is_refused_and_a_good_one_taken() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    let target = reachable_from_rest(&mut app, &joints, chain, &[0.3, -0.9, 0.4]);
    set_target(&mut app, chain, IkTarget::Point(target));
    assert_eq!(run_to_end(&mut app, chain, &joints).state, IkState::Reached);
    let before = status(&app, chain).runs;
    let set_damping = |app: &mut App, damping: f32| {
        app.world_mut()
            .get_mut::<IkChain>(chain)
            .unwrap()
            .settings
            .damping = damping;
    };
    set_damping(&mut app, f32::NAN);
    for _ in 0..20 {
        app.update();
    }
    let after = status(&app, chain);
    assert_eq!(after.runs, before, "a refused value is no edit");
    assert_eq!(after.state, IkState::Reached, "{after:?}");
    set_damping(&mut app, 0.5);
    for _ in 0..20 {
        app.update();
    }
    let after = status(&app, chain);
    assert_eq!(after.runs, before + 1, "a good value, one run");
    assert_eq!(after.state, IkState::Reached, "{after:?}");
}

/// The old sentinels are refused, not taken: 0 iterations a tick keeps the chain's budget
/// (it still arrives within its first tick, where a budget of 1 would leave it two
/// iterations in, one at the tick and one in the frame), and `with_max_joints(0)` keeps
/// every joint up to the root.
#[test]
fn zero_iterations_a_tick_or_zero_joints_are_refused() {
    assert_eq!(
        IkChain::to_point(Vec2::ZERO).with_max_joints(0).max_joints,
        None
    );
    assert_eq!(
        IkChain::to_point(Vec2::ZERO)
            .with_max_joints(2)
            .with_max_joints(0)
            .max_joints,
        std::num::NonZeroU32::new(2)
    );
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    lift_speed_limit(&mut app, chain);
    app.update();
    let target = reachable_from_rest(&mut app, &joints, chain, &[0.3, -0.9, 0.4]);
    app.world_mut()
        .get_mut::<IkChain>(chain)
        .unwrap()
        .iterations_per_tick = 0;
    set_target(&mut app, chain, IkTarget::Point(target));
    app.update();
    let s = status(&app, chain);
    assert_eq!(s.state, IkState::Reached, "{s:?}");
    assert!(s.iterations > 2, "{s:?}");
}

/// Removing a chain unlinks its joints, so that a chain put on the same joints later owns
/// all of them.
#[test]
fn removing_a_chain_frees_its_joints_for_another() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    assert_eq!(status(&app, chain).joints, 3);
    app.world_mut().entity_mut(chain).remove::<IkChain>();
    app.update();
    for &e in &joints {
        assert_eq!(app.world().get::<IkJointOf>(e), None, "still linked");
    }
    // A new chain whose end is a fingertip below the wrist.
    let tip = app
        .world_mut()
        .spawn((
            Transform::from_xyz(0.0, 0.5, 0.0),
            ChildOf(chain),
            IkChain::new(IkTarget::None),
        ))
        .id();
    app.update();
    assert_eq!(status(&app, tip).joints, 3, "{:?}", status(&app, tip));
    let target = reachable_from_rest(&mut app, &joints, tip, &[-0.4, -1.1, 0.5]);
    set_target(&mut app, tip, IkTarget::Point(target));
    assert_eq!(run_to_end(&mut app, tip, &joints).state, IkState::Reached);
    // The drawn tip is one display update behind.
    app.update();
    assert!(drawn_tip(&app, tip).distance(target) < 2e-3);
    // Despawning the chain's entity frees them too.
    app.world_mut().entity_mut(tip).despawn();
    app.update();
    for &e in &joints {
        assert_eq!(
            app.world().get::<IkJointOf>(e),
            None,
            "linked after despawn"
        );
    }
}

/// Frame timeline: a chain runs towards a target in body A; at tick N its root joint gets
/// body B as its new parent (the arm picked up by another body) and a target at the same
/// place relative to B; the chain solves in B's frame from tick N on and reaches it.
#[test]
fn a_new_parent_of_the_root_joint_is_followed() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    let target_a = reachable_from_rest(&mut app, &joints, chain, &[0.5, -1.3, -0.3]);
    set_target(&mut app, chain, IkTarget::Point(target_a));
    app.update();
    let body_a = app.world().get::<ChildOf>(joints[0]).unwrap().parent();
    let a = *app.world().get::<GlobalTransform>(body_a).unwrap();
    let b_transform = Transform::from_xyz(-30.0, 12.0, 0.0)
        .with_rotation(Quat::from_rotation_z(-1.1))
        .with_scale(Vec3::splat(0.8));
    let body_b = app.world_mut().spawn(b_transform).id();
    app.world_mut()
        .entity_mut(joints[0])
        .insert(ChildOf(body_b));
    let relative = a.affine().inverse().transform_point3(target_a.extend(0.0));
    let target_b = b_transform
        .compute_affine()
        .transform_point3(relative)
        .truncate();
    set_target(&mut app, chain, IkTarget::Point(target_b));
    let end = run_to_end(&mut app, chain, &joints);
    assert_eq!(end.state, IkState::Reached, "{end:?}");
    app.update();
    assert!(
        drawn_tip(&app, chain).distance(target_b) < 2e-3,
        "{} from the target",
        drawn_tip(&app, chain).distance(target_b)
    );
}

/// The game reshapes the skeleton: the forearm lengthened (the wrist moved along its
/// parent), then a joint added, one removed, and a new parent put between two joints. Each
/// change is measured again by itself and the chain reaches a target only the new shape
/// reaches; while nothing changes, no tick starts a run.
#[test]
fn a_reshaped_skeleton_is_measured_again_by_itself() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    let spacer = app.world().get::<ChildOf>(joints[2]).unwrap().parent();
    let reach_for = |app: &mut App, joints: &[Entity], angles: &[f32]| {
        let target = reachable_from_rest(app, joints, chain, angles);
        set_target(app, chain, IkTarget::Point(target));
        let end = run_to_end(app, chain, joints);
        assert_eq!(end.state, IkState::Reached, "{end:?}");
        app.update();
        let off = drawn_tip(app, chain).distance(target);
        assert!(off < 2e-3, "{off} from a target the new shape reaches");
        set_target(app, chain, IkTarget::None);
        app.update();
    };

    // Lengthened: the wrist 2.5 times as far from the spacer.
    app.world_mut()
        .get_mut::<Transform>(joints[2])
        .unwrap()
        .translation *= 2.5;
    app.update();
    reach_for(&mut app, &joints, &[0.2, -1.5, 0.6]);

    // Nothing changes: no run starts, the joints stay.
    let quiet = status(&app, chain);
    for _ in 0..30 {
        app.update();
    }
    assert_eq!(
        status(&app, chain).runs,
        quiet.runs,
        "runs while nothing changed"
    );

    // A joint added: the spacer turns too.
    app.world_mut()
        .entity_mut(spacer)
        .insert(IkJoint::new().with_limits(-0.5, 0.5));
    app.update();
    assert_eq!(status(&app, chain).joints, 4);
    let four = [joints[0], joints[1], spacer, joints[2]];
    reach_for(&mut app, &four, &[0.3, -1.2, 0.4, -0.5]);

    // A joint removed: the elbow is rigid now.
    app.world_mut().entity_mut(joints[1]).remove::<IkJoint>();
    app.update();
    assert_eq!(status(&app, chain).joints, 3);
    let three = [joints[0], spacer, joints[2]];
    reach_for(&mut app, &three, &[0.6, 0.3, -0.4]);

    // A new parent between the spacer and the wrist, 1.5 further out.
    let extension = app
        .world_mut()
        .spawn((Transform::from_xyz(0.0, 1.5, 0.0), ChildOf(spacer)))
        .id();
    app.world_mut()
        .entity_mut(joints[2])
        .insert(ChildOf(extension));
    app.update();
    assert_eq!(status(&app, chain).joints, 3);
    reach_for(&mut app, &three, &[-0.2, 0.4, 0.5]);
}

/// A leg under `body`: a hip joint at the body's origin, a knee 1.0 below it (bending only
/// counter-clockwise, up to 2.6 rad), the foot 0.9 below the knee, bending `bend`'s way.
/// Returns ([hip, knee], chain).
fn spawn_leg(app: &mut App, body: Entity, target: Vec2, bend: IkBend) -> (Vec<Entity>, Entity) {
    let world = app.world_mut();
    let hip = world
        .spawn((
            IkJoint::new().with_limits(-2.0, 2.0),
            Transform::default(),
            ChildOf(body),
        ))
        .id();
    let knee = world
        .spawn((
            IkJoint::new().with_limits(0.0, 2.6),
            Transform::from_xyz(0.0, -1.0, 0.0),
            ChildOf(hip),
            IkChain::to_point(target).with_offset(Vec2::new(0.0, -0.9)),
            bend,
        ))
        .id();
    (vec![hip, knee], knee)
}

/// Which side of the line from `root` to `target` the point `middle` is on: +1 left, −1
/// right, 0 on it (a straight limb, to rounding).
fn side(root: Vec2, target: Vec2, middle: Vec2) -> f32 {
    let (t, m) = (target - root, middle - root);
    let cross = t.perp_dot(m);
    if cross.abs() <= 1e-4 * t.length() * m.length() {
        0.0
    } else {
        cross.signum()
    }
}

/// A two-joint limb is solved exactly: reached at the first tick in one iteration, the knee
/// on the side asked for, within its limits; the same bend asked the other way is within
/// the limits only iteratively (the knee bends one way) and says so by its iterations.
#[test]
fn a_two_joint_limb_is_solved_exactly_in_one_iteration() {
    let mut app = create_app();
    let body = app.world_mut().spawn(Transform::default()).id();
    let target = Vec2::new(0.6, -1.2);
    let (joints, chain) = spawn_leg(&mut app, body, target, IkBend::CounterClockwise);
    lift_speed_limit(&mut app, chain);
    app.update();
    app.update();
    let s = status(&app, chain);
    assert_eq!(s.state, IkState::Reached, "{s:?}");
    assert_eq!(s.iterations, 1, "{s:?}");
    assert!(drawn_tip(&app, chain).distance(target) < 1e-3);
    assert_within_limits(&app, &joints);
    assert!(joint(&app, joints[1]).angle > 0.0);
    // Counter-clockwise: the knee to the right of hip → foot target.
    let (hip, knee) = (world_point(&app, joints[0]), world_point(&app, joints[1]));
    assert_eq!(side(hip, target, knee), -1.0);
}

/// Along a target path that sweeps across the line below the hip (and past the hip itself,
/// out of reach and back), a limb with a bend sign keeps its knee on that side at every
/// tick; with a pole close to the line, the side first taken holds while the target swings
/// a little either way of the hip–pole line, where a rule without hysteresis flips.
#[test]
fn the_knee_keeps_its_side_at_every_tick_along_a_path_across_the_root_line() {
    let mut app = create_app();
    let body = app.world_mut().spawn(Transform::default()).id();
    let (joints, chain) = spawn_leg(
        &mut app,
        body,
        Vec2::new(-0.5, -1.3),
        IkBend::CounterClockwise,
    );
    lift_speed_limit(&mut app, chain);
    let path: Vec<Vec2> = (0..=120)
        .map(|i| {
            let t = i as f32 / 120.0;
            Vec2::new(
                -0.8 + 1.6 * t,
                -1.6 + 1.2 * (t * std::f32::consts::TAU).sin(),
            )
        })
        .collect();
    for &target in &path {
        set_target(&mut app, chain, IkTarget::Point(target));
        app.update();
        app.update();
        assert_within_limits(&app, &joints);
        let (hip, knee) = (world_point(&app, joints[0]), world_point(&app, joints[1]));
        // Out of reach the leg lies straight: on the line, never across it.
        assert!(side(hip, target, knee) <= 0.0, "knee flipped at {target}");
    }

    // A pole just right of straight below the hip, the knee now free to bend either way:
    // it starts on the pole's side, and holds there while the target swings to a hair
    // either way of the hip–pole line.
    app.world_mut().get_mut::<IkJoint>(joints[1]).unwrap().min = -2.6;
    let pole = Vec2::new(0.05, -1.5);
    put(&mut app, chain, IkBend::TowardPoint(pole));
    let mut naive_flips = 0;
    let mut previous_naive = 0.0;
    for i in 0..=80 {
        let x = 0.03 + 0.08 * (i as f32 * 0.2).sin();
        let target = Vec2::new(x, -1.4);
        set_target(&mut app, chain, IkTarget::Point(target));
        app.update();
        app.update();
        let (hip, knee) = (world_point(&app, joints[0]), world_point(&app, joints[1]));
        // The knee towards the pole: on the pole's side of hip → target, by a naive rule.
        let naive = side(hip, target, pole);
        if previous_naive != 0.0 && naive != previous_naive {
            naive_flips += 1;
        }
        previous_naive = naive;
        assert_eq!(side(hip, target, knee), -1.0, "knee flipped at {target}");
    }
    assert!(naive_flips >= 4, "the path crosses the line: {naive_flips}");
}

/// A body turned around by `scale.x = -1`, at spawn or mid-run: the leg reaches its world
/// target and its knee bends the anatomical way, on the same side in the body's own frame
/// as on a body facing the other way; a pole mirrors with the body as well.
#[test]
fn a_mirrored_body_bends_its_knee_the_anatomical_way() {
    let mut app = create_app();
    let facing = |x: f32| Transform::from_xyz(0.0, 0.5, 0.0).with_scale(Vec3::new(x, 1.0, 1.0));
    let right = app.world_mut().spawn(facing(1.0)).id();
    let left = app.world_mut().spawn(facing(-1.0)).id();
    // The same target in each body's own frame: (0.6, -1.7) local.
    let (right_joints, right_chain) = spawn_leg(
        &mut app,
        right,
        Vec2::new(0.6, -1.2),
        IkBend::CounterClockwise,
    );
    let (left_joints, left_chain) = spawn_leg(
        &mut app,
        left,
        Vec2::new(-0.6, -1.2),
        IkBend::CounterClockwise,
    );
    let local_knee = |app: &App, body: Entity, knee: Entity| {
        let body = app.world().get::<GlobalTransform>(body).unwrap().affine();
        body.inverse()
            .transform_point3(world_point(app, knee).extend(0.0))
            .truncate()
    };
    let check = |app: &mut App| {
        run_to_end(app, right_chain, &right_joints);
        run_to_end(app, left_chain, &left_joints);
        app.update();
        for (chain, joints) in [(right_chain, &right_joints), (left_chain, &left_joints)] {
            let s = status(app, chain);
            assert_eq!(s.state, IkState::Reached, "{s:?}");
            let IkTarget::Point(target) = app.world().get::<IkChain>(chain).unwrap().target else {
                unreachable!()
            };
            assert!(drawn_tip(app, chain).distance(target) < 1e-3);
            assert_within_limits(app, joints);
        }
        let (a, b) = (
            local_knee(app, right, right_joints[1]),
            local_knee(app, left, left_joints[1]),
        );
        assert!(
            a.distance(b) < 1e-3,
            "same knee in each body's frame: {a} vs {b}"
        );
    };
    check(&mut app);

    // Both bodies turn around mid-run, the targets mirrored with them.
    app.world_mut().get_mut::<Transform>(right).unwrap().scale.x = -1.0;
    app.world_mut().get_mut::<Transform>(left).unwrap().scale.x = 1.0;
    set_target(
        &mut app,
        right_chain,
        IkTarget::Point(Vec2::new(-0.6, -1.2)),
    );
    set_target(&mut app, left_chain, IkTarget::Point(Vec2::new(0.6, -1.2)));
    check(&mut app);

    // A pole mirrored with the body bends the knee to the mirrored side: the knees now free
    // both ways, a pole at (1, -1) in each body's frame (a point for one leg, an entity
    // there for the other) lies left of hip -> target, so each knee turns clockwise.
    for joints in [&right_joints, &left_joints] {
        app.world_mut().get_mut::<IkJoint>(joints[1]).unwrap().min = -2.6;
    }
    let pole = app
        .world_mut()
        .spawn(Transform::from_xyz(1.0, -0.5, 0.0))
        .id();
    put(
        &mut app,
        right_chain,
        IkBend::TowardPoint(Vec2::new(-1.0, -0.5)),
    );
    put(&mut app, left_chain, IkBend::TowardEntity(pole));
    check(&mut app);
    for joints in [&right_joints, &left_joints] {
        let knee = joint(&app, joints[1]).angle;
        assert!(knee < 0.0, "the knee towards the pole: {knee}");
    }
}

/// A two-bone limb with a zero-length link, a target on its hip, or a NaN target: a finite
/// pose and a status that says what happened, never a NaN angle.
#[test]
fn a_two_bone_limb_never_takes_a_nan_pose() {
    let mut app = create_app();
    let body = app.world_mut().spawn(Transform::default()).id();
    let (joints, chain) = spawn_leg(&mut app, body, Vec2::ZERO, IkBend::Clockwise);
    let s = run_to_end(&mut app, chain, &joints);
    assert!(matches!(s.state, IkState::BestEffort { .. }), "{s:?}");
    for target in [Vec2::new(f32::NAN, 0.0), Vec2::new(0.0, f32::INFINITY)] {
        set_target(&mut app, chain, IkTarget::Point(target));
        app.update();
        let s = status(&app, chain);
        assert!(
            matches!(s.invalid(), Some(IkInvalid::TargetNotFinite { .. })),
            "{s:?}"
        );
    }
    // The knee moved onto the hip: the shin alone reaches.
    app.world_mut()
        .get_mut::<Transform>(joints[1])
        .unwrap()
        .translation = Vec3::ZERO;
    set_target(&mut app, chain, IkTarget::Point(Vec2::new(0.5, -0.5)));
    let s = run_to_end(&mut app, chain, &joints);
    for &e in &joints {
        assert!(joint(&app, e).angle.is_finite());
    }
    assert!(s.best_distance.is_finite(), "{s:?}");
}

/// The world angle (counter-clockwise from +x) of the chain's last link, from its last
/// joint to the end effector, as Bevy draws it.
fn last_link_angle(app: &App, last_joint: Entity, chain: Entity) -> f32 {
    let d = drawn_tip(app, chain) - world_point(app, last_joint);
    d.y.atan2(d.x)
}

/// A goal the three-joint skeleton can meet: where its end effector is and which way its
/// last link points with the joints at `angles`, as Bevy propagates them; the joints are
/// put back at rest.
fn pose_goal(app: &mut App, joints: &[Entity], chain: Entity, angles: &[f32]) -> (Vec2, f32) {
    let at = tip_at(app, joints, chain, angles);
    let angle = last_link_angle(app, joints[2], chain);
    tip_at(app, joints, chain, &[0.0, 0.0, 0.0]);
    (at, angle)
}

fn angle_between(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(std::f32::consts::TAU);
    d.min(std::f32::consts::TAU - d)
}

/// A hand that follows a moving, turning target entity, aimed along its rotation: at
/// every tick (each pose along the path one the joints can take within their limits) the
/// end effector is on the target and the last link along the target's +x axis, within both
/// thresholds and the limits, and the status says so.
#[test]
fn a_hand_meets_its_aim_and_its_position_at_every_tick() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    lift_speed_limit(&mut app, chain);
    app.update();
    // The path: the end effector and last-link angle of a smooth path of in-limit poses.
    let path: Vec<(Vec2, f32)> = (0..40)
        .map(|i| {
            let t = i as f32 * 0.08;
            let angles = [0.4 * t.sin(), -0.9 + 0.5 * t.cos(), 0.5 * (1.3 * t).sin()];
            let tip = tip_at(&mut app, &joints, chain, &angles);
            (tip, last_link_angle(&app, joints[2], chain))
        })
        .collect();
    let target = app
        .world_mut()
        .spawn(Transform::from_translation(path[0].0.extend(0.0)))
        .id();
    set_target(&mut app, chain, IkTarget::Entity(target));
    put(&mut app, chain, IkAim::rotation_of(target));
    for &(at, angle) in &path {
        *app.world_mut().get_mut::<Transform>(target).unwrap() =
            Transform::from_translation(at.extend(0.0)).with_rotation(Quat::from_rotation_z(angle));
        app.update();
        assert_within_limits(&app, &joints);
        let s = status(&app, chain);
        assert_eq!(s.state, IkState::Reached, "{s:?}");
        assert!(s.angle_error.unwrap() <= IkAim::DEFAULT_THRESHOLD, "{s:?}");
        let solver = app.world().get::<IkChainSolver>(chain).unwrap();
        assert!(solver.tip_world().distance(at) < 2e-3, "{s:?}");
    }
    // Drawn a tick later (the display blends from the tick before): as asked.
    app.update();
    let &(at, angle) = path.last().unwrap();
    assert!(drawn_tip(&app, chain).distance(at) < 2e-3);
    let drawn = last_link_angle(&app, joints[2], chain);
    assert!(angle_between(drawn, angle) < 2e-2, "{drawn} vs {angle}");
}

/// Where both goals cannot be met the position comes first: a target out of reach gives up
/// the position (and says so), a reachable one whose angle the limits forbid is reached in
/// position and gives up the angle; an aim along an entity that has no `Transform` is no
/// aim.
#[test]
fn the_status_says_which_goal_was_given_up() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    let (reachable, angle) = pose_goal(&mut app, &joints, chain, &[0.3, -1.0, 0.4]);
    let ended = Arc::new(Mutex::new(Vec::new()));
    let seen = ended.clone();
    app.add_observer(move |e: On<IkRunEnded>| seen.lock().unwrap().push(*e.event()));

    // The reachable point, the last link asked to point the opposite way.
    set_target(&mut app, chain, IkTarget::Point(reachable));
    put(&mut app, chain, IkAim::angle(angle + std::f32::consts::PI));
    let s = run_to_end(&mut app, chain, &joints);
    assert!(matches!(s.state, IkState::BestEffort { .. }), "{s:?}");
    assert_eq!(s.state.given_up(), Some(IkGoal::Angle), "{s:?}");
    assert!(s.best_distance <= 1e-3, "position first: {s:?}");
    assert!(s.angle_error.unwrap() > 0.5, "{s:?}");
    let event = *ended.lock().unwrap().last().expect("an end event");
    assert_eq!(event.state.given_up(), Some(IkGoal::Angle));
    assert_eq!(event.angle_error, s.angle_error);

    set_target(&mut app, chain, IkTarget::Point(Vec2::new(40.0, 0.0)));
    let s = run_to_end(&mut app, chain, &joints);
    assert_eq!(s.state.given_up(), Some(IkGoal::Position), "{s:?}");

    let nowhere = app.world_mut().spawn_empty().id();
    put(&mut app, chain, IkAim::rotation_of(nowhere));
    set_target(&mut app, chain, IkTarget::Point(reachable));
    let s = run_to_end(&mut app, chain, &joints);
    assert_eq!(s.state, IkState::Reached, "the position alone: {s:?}");
    assert_eq!(s.angle_error, None, "{s:?}");
}

/// A goal removed from a chain at rest wakes it, and its next run goes without the goal:
/// an aim it could not meet removed, the chain reaches its target in position alone; its
/// speed limit removed, it arrives in the tick it starts.
#[test]
fn a_goal_removed_wakes_the_chain_and_is_gone() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    let (reachable, angle) = pose_goal(&mut app, &joints, chain, &[0.3, -1.0, 0.4]);
    set_target(&mut app, chain, IkTarget::Point(reachable));
    put(&mut app, chain, IkAim::angle(angle + std::f32::consts::PI));
    let s = run_to_end(&mut app, chain, &joints);
    assert_eq!(s.state.given_up(), Some(IkGoal::Angle), "{s:?}");
    for _ in 0..5 {
        app.update();
    }
    let asleep = status(&app, chain);
    app.world_mut().entity_mut(chain).remove::<IkAim>();
    let s = run_to_end(&mut app, chain, &joints);
    assert!(s.runs > asleep.runs, "woken: {s:?}");
    assert_eq!(s.state, IkState::Reached, "{s:?}");
    assert_eq!(s.angle_error, None, "{s:?}");

    // Far from where it sleeps, with the speed limit gone: there at the first tick.
    let far = tip_at(&mut app, &joints, chain, &[-0.4, -1.6, 0.9]);
    tip_at(&mut app, &joints, chain, &[0.3, -1.0, 0.4]);
    for _ in 0..5 {
        app.update();
    }
    lift_speed_limit(&mut app, chain);
    set_target(&mut app, chain, IkTarget::Point(far));
    app.update();
    let s = status(&app, chain);
    assert_eq!(s.state, IkState::Reached, "{s:?}");
    assert!(!s.speed_limited, "{s:?}");
}

/// A sword hand on a body that turns around (`scale.x = -1`) mid-run: the last link points
/// at the world angle asked on either facing, the tip on its target.
#[test]
fn a_mirrored_body_points_its_hand_where_asked() {
    let mut app = create_app();
    let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
    app.update();
    let body = app.world().get::<ChildOf>(joints[0]).unwrap().parent();
    for flip in [1.0, -1.0, 1.0] {
        app.world_mut().get_mut::<Transform>(body).unwrap().scale.x = 1.5 * flip;
        app.update();
        app.update();
        // A goal the flipped body can meet: the pose of some in-limit angles, read back.
        let (at, angle) = pose_goal(&mut app, &joints, chain, &[0.2, -0.7, -0.3]);
        set_target(&mut app, chain, IkTarget::Point(at));
        put(&mut app, chain, IkAim::angle(angle));
        let s = run_to_end(&mut app, chain, &joints);
        app.update();
        assert_eq!(s.state, IkState::Reached, "facing {flip}: {s:?}");
        assert!(drawn_tip(&app, chain).distance(at) < 2e-3);
        let drawn = last_link_angle(&app, joints[2], chain);
        assert!(
            angle_between(drawn, angle) < 2e-2,
            "facing {flip}: {drawn} vs {angle}"
        );
        app.world_mut().entity_mut(chain).remove::<IkAim>();
    }
}

/// A five-joint tail along +y, each joint 0.5 long, free within ±1.2 rad.
fn spawn_tail(app: &mut App, x: f32, posture: f32) -> (Vec<Entity>, Entity) {
    let mut parent = app.world_mut().spawn(Transform::from_xyz(x, 0.0, 0.0)).id();
    let mut joints = Vec::new();
    for i in 0..5 {
        let at = if i == 0 { 0.0 } else { 0.5 };
        parent = app
            .world_mut()
            .spawn((
                IkJoint::new().with_limits(-1.2, 1.2),
                Transform::from_xyz(0.0, at, 0.0),
                ChildOf(parent),
            ))
            .id();
        joints.push(parent);
    }
    let mut end = app.world_mut().entity_mut(parent);
    end.insert(IkChain::to_point(Vec2::new(x, 2.5)).with_offset(Vec2::new(0.0, 0.5)));
    if posture > 0.0 {
        end.insert(IkPosture::new(posture));
    }
    (joints, parent)
}

/// Two tails tracking the same targets in turn, one keeping a posture (the rest pose): both
/// reach every target, and the one with the posture stays nearer its rest pose; a stiff
/// joint among loose ones stays nearer its preferred angle still.
#[test]
fn a_posture_keeps_a_tail_natural_and_reaches_what_it_reached() {
    let mut app = create_app();
    let (free, free_chain) = spawn_tail(&mut app, -3.0, 0.0);
    let (kept, kept_chain) = spawn_tail(&mut app, 3.0, 0.6);
    let away = |app: &App, joints: &[Entity]| -> f32 {
        joints
            .iter()
            .map(|&e| {
                let j = joint(app, e);
                (j.angle - j.preferred).powi(2)
            })
            .sum::<f32>()
            .sqrt()
    };
    let offsets = [
        (1.2, 1.2),
        (-1.0, 1.5),
        (0.8, 0.6),
        (-1.3, 0.9),
        (0.2, 1.9),
        (1.4, 0.4),
    ];
    let (mut free_away, mut kept_away) = (0.0, 0.0);
    for &(dx, y) in &offsets {
        set_target(
            &mut app,
            free_chain,
            IkTarget::Point(Vec2::new(-3.0 + dx, y)),
        );
        set_target(
            &mut app,
            kept_chain,
            IkTarget::Point(Vec2::new(3.0 + dx, y)),
        );
        let a = run_to_end(&mut app, free_chain, &free);
        let b = run_to_end(&mut app, kept_chain, &kept);
        assert_eq!(a.state, IkState::Reached, "{a:?}");
        assert_eq!(b.state, IkState::Reached, "{b:?}");
        free_away += away(&app, &free);
        kept_away += away(&app, &kept);
    }
    assert!(kept_away < free_away, "{kept_away} vs {free_away}");

    // The middle joint stiff, the others loose, preferring a bend of 0.5 rad there.
    for (i, &e) in kept.iter().enumerate() {
        let stiffness = if i == 2 { 8.0 } else { 0.2 };
        let mut j = app.world_mut().get_mut::<IkJoint>(e).unwrap();
        j.stiffness = stiffness;
        j.preferred = if i == 2 { 0.5 } else { 0.0 };
    }
    set_target(&mut app, kept_chain, IkTarget::Point(Vec2::new(3.6, 1.8)));
    let s = run_to_end(&mut app, kept_chain, &kept);
    assert_eq!(s.state, IkState::Reached, "{s:?}");
    let middle = joint(&app, kept[2]);
    let others: f32 = [0, 1, 3, 4]
        .iter()
        .map(|&i| joint(&app, kept[i]).angle.abs())
        .fold(0.0, f32::max);
    assert!(
        (middle.angle - 0.5).abs() < 0.1 && others > 0.1,
        "the stiff joint holds {} near 0.5, the loose ones move ({others})",
        middle.angle
    );
}

/// Odd values in the goals: a NaN or negative aim weight or threshold, an infinite aim
/// angle, a NaN pole, a posture weight above 1 or NaN, NaN and negative stiffnesses and
/// preferred angles. Each case, on a fresh chain, gives a finite pose within the limits and
/// a status that says where the run stands (a bad weight or threshold refused for the
/// default, a NaN pole or a non-finite aim angle refused with its cause), never a NaN
/// angle, and no case starts a run at every tick.
#[test]
fn odd_goal_values_give_a_finite_pose_or_a_clear_status() {
    type Edit = fn(&mut World, Entity, &[Entity]);
    let cases: [(&str, Edit, Option<IkInvalid>); 6] = [
        (
            "a NaN aim weight",
            |w, chain, _| {
                w.entity_mut(chain)
                    .insert(IkAim::angle(0.5).with_weight(f32::NAN));
            },
            None,
        ),
        (
            "a negative aim weight and a NaN threshold",
            |w, chain, _| {
                w.entity_mut(chain)
                    .insert(IkAim::angle(0.5).with_weight(-3.0).with_threshold(f32::NAN));
            },
            None,
        ),
        (
            "a negative threshold and a NaN pole",
            |w, chain, _| {
                w.entity_mut(chain).insert((
                    IkAim::angle(0.5).with_threshold(-1.0),
                    IkBend::TowardPoint(Vec2::new(f32::NAN, 1.0)),
                ));
            },
            Some(IkInvalid::PoleNotFinite),
        ),
        (
            "a posture of 7 over odd stiffnesses and preferred angles",
            |w, chain, joints| {
                w.entity_mut(chain)
                    .insert((IkPosture::new(7.0), IkBend::Clockwise));
                for (i, &e) in joints.iter().enumerate() {
                    let mut j = w.get_mut::<IkJoint>(e).unwrap();
                    j.stiffness = [f32::NAN, -2.0, f32::INFINITY][i];
                    j.preferred = [f32::NAN, 9.0, -0.3][i];
                }
            },
            None,
        ),
        (
            "a NaN posture",
            |w, chain, _| {
                w.entity_mut(chain).insert(IkPosture::new(f32::NAN));
            },
            None,
        ),
        (
            "an infinite aim angle",
            |w, chain, _| {
                w.entity_mut(chain).insert(IkAim::angle(f32::INFINITY));
            },
            Some(IkInvalid::AimNotFinite),
        ),
    ];
    for (what, edit, refused) in cases {
        let mut app = create_app();
        let (joints, chain) = spawn_skeleton(&mut app, IkTarget::None);
        app.update();
        let target = tip_at(&mut app, &joints, chain, &[0.3, -0.8, 0.2]);
        set_target(&mut app, chain, IkTarget::Point(target));
        let runs_before = status(&app, chain).runs;
        edit(app.world_mut(), chain, &joints);
        for _ in 0..40 {
            app.update();
            for &e in &joints {
                let j = joint(&app, e);
                assert!(j.angle.is_finite(), "{what}: {j:?}");
            }
            assert_within_limits(&app, &joints);
        }
        let s = status(&app, chain);
        match refused {
            Some(cause) => {
                assert_eq!(s.invalid(), Some(cause), "{what}: {s:?}");
                assert!(
                    s.runs <= runs_before + 1,
                    "{what}: refused, not restarted each tick: {s:?}"
                );
            }
            None => {
                assert!(s.state.is_finished(), "{what}: {s:?}");
                assert!(
                    s.distance.is_finite() && s.angle_error.is_none_or(f32::is_finite),
                    "{what}: {s:?}"
                );
            }
        }
    }
}

/// The latest measurement of each of `IkDiagnosticsPlugin`'s paths, by path.
fn stage_times(app: &App) -> Vec<(String, f64)> {
    let store = app.world().resource::<bevy::diagnostic::DiagnosticsStore>();
    IkDiagnosticsPlugin::paths()
        .map(|path| {
            let ms = store
                .get_measurement(&path)
                .unwrap_or_else(|| panic!("{path} measured"))
                .value;
            (path.to_string(), ms)
        })
        .collect()
}

#[test]
fn the_diagnostics_time_each_stage_while_chains_move_and_nothing_while_they_rest() {
    // Added before the IK's plugin or after it.
    for first in [true, false] {
        let mut app = App::new();
        app.add_plugins((MinimalPlugins, TransformPlugin));
        if first {
            app.add_plugins((IkDiagnosticsPlugin, IkPlugin::default()));
        } else {
            app.add_plugins((IkPlugin::default(), IkDiagnosticsPlugin));
        }
        let step = app.world().resource::<Time<Fixed>>().timestep();
        app.insert_resource(bevy::time::TimeUpdateStrategy::ManualDuration(step));
        app.update();
        let arm = crate::harness::Arm::new(&[1.0, 1.0, 1.0], 0.5)
            .spawn(app.world_mut(), IkTarget::Point(Vec2::new(1.5, 1.5)));
        // A target that moves each tick: each stage has work.
        for i in 0..20 {
            let a = i as f32 * 0.2;
            set_target(
                &mut app,
                arm.chain,
                IkTarget::Point(Vec2::new(1.5, 1.5) + 0.3 * Vec2::from_angle(a)),
            );
            app.update();
        }
        for (path, ms) in stage_times(&app) {
            // A frame reads again only what moved since the tick: nothing here.
            if path.starts_with("ik/frame/gather")
                || path.starts_with("ik/frame/start")
                || path.starts_with("ik/frame/iterate")
            {
                continue;
            }
            assert!(ms > 0.0 && ms < 1e3, "{path}: {ms} ms while tracking");
        }
        // At rest: no run starts, iterates or follows.
        for _ in 0..200 {
            app.update();
        }
        assert_eq!(status(&app, arm.chain).state, IkState::Reached);
        for (path, ms) in stage_times(&app) {
            if path.ends_with("start") || path.ends_with("iterate") || path.ends_with("follow") {
                assert_eq!(ms, 0.0, "{path} at rest");
            }
        }
        // A target moved in `Update` is read, started and solved again in the frame.
        app.add_systems(Update, move |mut chains: Query<&mut IkChain>| {
            if let Ok(mut chain) = chains.get_mut(arm.chain) {
                chain.target = IkTarget::Point(Vec2::new(-1.0, 1.8));
            }
        });
        app.update();
        let times: std::collections::HashMap<_, _> = stage_times(&app).into_iter().collect();
        for path in ["ik/frame/gather", "ik/frame/start", "ik/frame/iterate"] {
            assert!(
                times[path] > 0.0,
                "{path}: {} ms after a move in Update",
                times[path]
            );
        }
    }
}
