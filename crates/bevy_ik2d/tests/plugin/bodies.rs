//! Bodies as a game uses them, through the prelude: chains that share joints solved
//! together, priorities, limits on shared joints, a sliding pelvis, a mirrored body, goals
//! on what the body holds, and the same angles whatever the spawn order.
//!
//! The figure is the harness's ([`crate::harness::figure`]), spawned straight. Every
//! measure is of the `GlobalTransform`s Bevy propagated, as a renderer draws them.

use std::f32::consts::PI;

use crate::harness::figure::{
    FIGURE_THRESHOLD as THRESHOLD, Figure, spawn_figure, spawn_figure_on,
};
use crate::harness::{
    Lcg, app_drawing, app_in_threads_asked, create_app, drawn_tip, in_a_process_with_threads,
    status, threads_asked, tick, world_point,
};
use bevy::prelude::*;
use bevy_ik2d::prelude::*;

fn drawn(app: &App, e: Entity) -> Vec2 {
    world_point(app, e)
}

fn set_target(app: &mut App, chain: Entity, target: Vec2) {
    crate::harness::set_target(app, chain, IkTarget::Point(target));
}

/// A pose of the figure within its limits, by hand: the world points of its hands and feet
/// (the test's own forward kinematics, not the plugin's).
fn random_ends(rng: &mut Lcg, at: Vec2) -> ([Vec2; 2], [Vec2; 2]) {
    let mut next = |lo: f32, hi: f32| rng.range(lo, hi);
    let slide = next(-60.0, 5.0);
    let pelvis = at + Vec2::new(0.0, 90.0 + slide);
    let s1 = next(-0.5, 0.5);
    let s2 = next(-0.5, 0.5);
    let dir = |h: f32| Vec2::new(-h.sin(), h.cos());
    let top = pelvis + dir(s1) * 30.0 + dir(s1 + s2) * 30.0;
    let mut arm = || {
        let h0 = s1 + s2 + PI + next(-2.6, 2.6);
        let h1 = h0 + next(0.0, 2.6);
        let h2 = h1 + next(-0.8, 0.8);
        top + dir(h0) * 30.0 + dir(h1) * 28.0 + dir(h2) * 10.0
    };
    let hands = [arm(), arm()];
    let mut leg = |x: f32| {
        let h0 = PI + next(-1.4, 1.4);
        let h1 = h0 + next(-2.4, 0.0);
        pelvis + Vec2::new(x, 0.0) + dir(h0) * 45.0 + dir(h1) * 45.0
    };
    let feet = [leg(-12.0), leg(12.0)];
    (hands, feet)
}

/// Sets the hands' and feet's targets and runs up to two seconds at 64 ticks (speed limits
/// included) until every chain is `Reached`; whether they all were.
fn reach_ends(app: &mut App, figure: &Figure, (hands, feet): ([Vec2; 2], [Vec2; 2])) -> bool {
    let ends = figure
        .hands
        .iter()
        .zip(hands)
        .chain(figure.feet.iter().zip(feet));
    for (chain, target) in ends {
        set_target(app, *chain, target);
    }
    (0..128).any(|_| {
        app.update();
        figure
            .hands
            .iter()
            .chain(&figure.feet)
            .all(|&c| status(app, c).state == IkState::Reached)
    })
}

#[test]
fn attainable_goal_sets_are_met_by_both_hands_and_both_feet() {
    let mut app = create_app();
    let figure = spawn_figure(
        app.world_mut(),
        Vec2::new(100.0, -50.0),
        Vec3::ONE,
        [0, 1, 2, 3],
    );
    let mut rng = Lcg(7);
    let mut met = 0;
    let sets = 40;
    for set in 0..sets {
        let (hands, feet) = random_ends(&mut rng, Vec2::new(100.0, -50.0));
        if reach_ends(&mut app, &figure, (hands, feet)) {
            met += 1;
            for (chain, target) in figure
                .hands
                .iter()
                .zip(hands)
                .chain(figure.feet.iter().zip(feet))
            {
                let d = drawn(&app, *chain).distance(target);
                assert!(
                    d <= THRESHOLD + 1e-3,
                    "set {set}: Reached, but drawn {d} away"
                );
            }
        }
    }
    assert!(met >= sets - 1, "{met} of {sets} goal sets met");
}

#[test]
fn planted_feet_never_move_for_a_hand_that_cannot_reach() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    let planted = [Vec2::new(-20.0, 2.0), Vec2::new(20.0, 2.0)];
    for (&foot, p) in figure.feet.iter().zip(planted) {
        set_target(&mut app, foot, p);
    }
    set_target(&mut app, figure.hands[0], Vec2::new(-40.0, 100.0));
    set_target(&mut app, figure.hands[1], Vec2::new(40.0, 100.0));
    tick(&mut app, 120);
    for &foot in &figure.feet {
        assert_eq!(status(&app, foot).state, IkState::Reached);
    }
    // Now the right hand far beyond what the planted feet allow.
    let mut violations = 0;
    for frame in 0..200 {
        let t = frame as f32 / 60.0;
        set_target(
            &mut app,
            figure.hands[1],
            Vec2::new(150.0 + 20.0 * t.sin(), 300.0),
        );
        app.update();
        for (&foot, p) in figure.feet.iter().zip(planted) {
            if drawn(&app, foot).distance(p) > THRESHOLD + 1e-3 {
                violations += 1;
            }
        }
    }
    assert_eq!(violations, 0, "frames with a foot off its plant");
    let right = status(&app, figure.hands[1]);
    assert!(
        matches!(right.state, IkState::BestEffort { .. }),
        "{right:?}"
    );
    assert!(
        right.held_by.is_some_and(|h| figure.feet.contains(&h)),
        "held by {:?}",
        right.held_by
    );
    // The left hand, at its own level, still reaches what it can.
    assert!(status(&app, figure.hands[0]).held_by.is_none());
}

#[test]
fn goals_of_one_level_that_conflict_share_the_miss_and_name_no_holder() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    for &foot in &figure.feet {
        app.world_mut().entity_mut(foot).remove::<IkChain>();
    }
    set_target(&mut app, figure.hands[0], Vec2::new(-400.0, 150.0));
    set_target(&mut app, figure.hands[1], Vec2::new(400.0, 150.0));
    tick(&mut app, 200);
    for &hand in &figure.hands {
        let status = status(&app, hand);
        assert!(
            matches!(status.state, IkState::BestEffort { .. }),
            "{:?}",
            status.state
        );
        assert_eq!(status.held_by, None);
        assert!(status.distance > 200.0);
    }
}

#[test]
fn every_shared_joint_keeps_its_limits_in_every_frame() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    let mut rng = Lcg(99);
    for _ in 0..10 {
        let (hands, _) = random_ends(&mut rng, Vec2::ZERO);
        // Targets pushed beyond reach, so that the joints press on their limits.
        for (&hand, p) in figure.hands.iter().zip(hands) {
            set_target(&mut app, hand, p * 3.0);
        }
        for _ in 0..30 {
            app.update();
            for &j in &figure.joints {
                if let Some(joint) = app.world().get::<IkJoint>(j) {
                    assert!(
                        joint.min - 1e-5 <= joint.angle && joint.angle <= joint.max + 1e-5,
                        "{} outside {}..{}",
                        joint.angle,
                        joint.min,
                        joint.max
                    );
                }
                if let Some(slider) = app.world().get::<IkSlider>(j) {
                    assert!(
                        slider.min - 1e-4 <= slider.position
                            && slider.position <= slider.max + 1e-4
                    );
                }
            }
        }
    }
}

#[test]
fn the_hips_lower_to_help_a_hand_to_the_ground_and_the_feet_stay() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    let planted = [Vec2::new(-12.0, 0.0), Vec2::new(12.0, 0.0)];
    for (&foot, p) in figure.feet.iter().zip(planted) {
        set_target(&mut app, foot, p);
    }
    for &hand in &figure.hands {
        app.world_mut().entity_mut(hand).remove::<IkChain>();
    }
    app.world_mut().entity_mut(figure.hands[1]).insert((
        IkChain::to_point(Vec2::new(25.0, 50.0)),
        IkPriority::level(1),
    ));
    tick(&mut app, 200);
    assert_eq!(status(&app, figure.hands[1]).state, IkState::Reached);
    let slid = app.world().get::<IkSlider>(figure.pelvis).unwrap().position;
    assert!(slid < -5.0, "the pelvis slid {slid}");
    for (&foot, p) in figure.feet.iter().zip(planted) {
        assert!(drawn(&app, foot).distance(p) <= THRESHOLD + 1e-3);
    }
    // The pelvis entity moved down its axis in the drawn frame, too.
    assert!((drawn(&app, figure.pelvis).y - (90.0 + slid)).abs() < 1e-3);
}

#[test]
fn a_mirrored_body_reaches_the_mirrored_goals() {
    let ends = |app: &mut App, figure: &Figure, sign: f32| {
        let targets = [Vec2::new(-30.0, 60.0), Vec2::new(35.0, 90.0)];
        for (&hand, p) in figure.hands.iter().zip(targets) {
            set_target(app, hand, Vec2::new(p.x * sign, p.y));
        }
        for (&foot, x) in figure.feet.iter().zip([-15.0, 15.0]) {
            set_target(app, foot, Vec2::new(x * sign, 5.0));
        }
        tick(app, 150);
        let mut angles = Vec::new();
        for &j in &figure.joints {
            angles.push(app.world().get::<IkJoint>(j).map_or(0.0, |j| j.angle));
        }
        for (&hand, p) in figure.hands.iter().zip(targets) {
            let d = drawn(app, hand).distance(Vec2::new(p.x * sign, p.y));
            let status = status(app, hand);
            assert!(d <= THRESHOLD + 1e-3, "mirror {sign}: {d} away, {status:?}");
        }
        angles
    };
    let mut app = create_app();
    let plain = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    let a = ends(&mut app, &plain, 1.0);
    let mut app = create_app();
    let mirrored = spawn_figure(
        app.world_mut(),
        Vec2::ZERO,
        Vec3::new(-1.0, 1.0, 1.0),
        [0, 1, 2, 3],
    );
    let b = ends(&mut app, &mirrored, -1.0);
    // In its own (mirrored) frame the body solved the same problem: the same angles, bit
    // for bit.
    assert_eq!(
        a.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        b.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
}

/// Bevy's task pools are made once a process, by the first app that asks: the thread count
/// is set in a process of its own ([`in_a_process_with_threads`]), which prints its bits.
/// The figure's values, bits, named by role rather than by spawn order: the pelvis's
/// slide, then each limb's joints from its end up (hands, then feet).
fn bits_by_role(app: &App, figure: &Figure) -> Vec<u32> {
    let pelvis = app.world().get::<IkSlider>(figure.pelvis).unwrap();
    let mut out = vec![pelvis.position.to_bits()];
    for &end in figure.hands.iter().chain(&figure.feet) {
        let mut at = Some(end);
        while let Some(a) = at {
            if let Some(j) = app.world().get::<IkJoint>(a) {
                out.push(j.angle.to_bits());
            }
            at = app.world().get::<ChildOf>(a).map(ChildOf::parent);
        }
    }
    out
}

#[test]
fn the_same_angles_bit_for_bit_whatever_the_spawn_order_and_threads() {
    const NAME: &str = "bodies::the_same_angles_bit_for_bit_whatever_the_spawn_order_and_threads";
    let solve = |order: [usize; 4]| {
        // One fixed tick an update.
        let mut app = app_in_threads_asked(Time::<Fixed>::default().timestep());
        let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, order);
        let [lh, rh] = figure.hands;
        let [lf, rf] = figure.feet;
        set_target(&mut app, lh, Vec2::new(-45.0, 80.0));
        set_target(&mut app, rh, Vec2::new(50.0, 120.0));
        set_target(&mut app, lf, Vec2::new(-18.0, 4.0));
        set_target(&mut app, rf, Vec2::new(22.0, 0.0));
        tick(&mut app, 60);
        bits_by_role(&app, &figure)
    };
    let orders = [[0, 1, 2, 3], [3, 1, 0, 2], [1, 0, 3, 2]];
    let bits: Vec<Vec<u32>> = orders.iter().map(|&order| solve(order)).collect();
    if threads_asked().is_some() {
        // The child: its bits for the parent to compare.
        println!("bits {bits:?}");
        return;
    }
    for (order, b) in orders.iter().zip(&bits) {
        assert_eq!(b, &bits[0], "spawn order {order:?}");
    }
    let in_one = in_a_process_with_threads(NAME, 1);
    let in_four = in_a_process_with_threads(NAME, 4);
    assert_eq!(in_one, format!("{bits:?}"), "one thread");
    assert_eq!(in_four, in_one, "four threads");
}

/// The figure's main arm alone: the feet's and the off hand's chains removed.
fn main_arm_alone(app: &mut App, figure: &Figure) {
    for &chain in figure.feet.iter().chain(&figure.hands[..1]) {
        app.world_mut().entity_mut(chain).remove::<IkChain>();
    }
}

/// The figure's arms alone (its feet's chains removed) with a sword: its grip 15 past the
/// main hand along its wrist, the off hand on the grip at level 2. Returns the grip.
fn arms_with_a_sword(app: &mut App, figure: &Figure) -> Entity {
    for &foot in &figure.feet {
        app.world_mut().entity_mut(foot).remove::<IkChain>();
    }
    let grip = app
        .world_mut()
        .spawn((
            Transform::from_xyz(0.0, 25.0, 0.0),
            ChildOf(figure.wrists[1]),
        ))
        .id();
    app.world_mut()
        .entity_mut(figure.hands[0])
        .insert(IkChain::following(grip).with_settings(IkSettings {
            threshold: THRESHOLD,
            ..IkSettings::default()
        }))
        .insert(IkPriority::level(2));
    grip
}

#[test]
fn an_off_hand_holds_a_sword_the_main_hand_carries() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    let grip = arms_with_a_sword(&mut app, &figure);
    for frame in 0..300 {
        let t = frame as f32 / 60.0;
        set_target(
            &mut app,
            figure.hands[1],
            Vec2::new(40.0 + 15.0 * t.cos(), 110.0 + 15.0 * t.sin()),
        );
        app.update();
    }
    let main = status(&app, figure.hands[1]);
    assert_eq!(main.state, IkState::Reached, "{main:?}");
    let off = status(&app, figure.hands[0]);
    assert_eq!(off.state, IkState::Reached, "{off:?}");
    let d = drawn_tip(&app, figure.hands[0]).distance(drawn(&app, grip));
    assert!(
        d <= THRESHOLD + 1e-3,
        "the off hand is drawn {d} from the grip"
    );
}

#[test]
fn a_bad_target_on_one_chain_is_its_own_invalid_and_the_others_go_on() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    for &foot in &figure.feet {
        app.world_mut().entity_mut(foot).remove::<IkChain>();
    }
    set_target(&mut app, figure.hands[0], Vec2::new(f32::NAN, 3.0));
    set_target(&mut app, figure.hands[1], Vec2::new(40.0, 100.0));
    tick(&mut app, 100);
    assert!(matches!(
        status(&app, figure.hands[0]).state,
        IkState::Invalid(IkInvalid::TargetNotFinite { .. })
    ));
    assert_eq!(status(&app, figure.hands[1]).state, IkState::Reached);
    // A target entity despawned: gone, the other still on its own.
    let ball = app
        .world_mut()
        .spawn(Transform::from_xyz(-30.0, 110.0, 0.0))
        .id();
    app.world_mut()
        .get_mut::<IkChain>(figure.hands[0])
        .unwrap()
        .target = IkTarget::Entity(ball);
    tick(&mut app, 200);
    assert_eq!(status(&app, figure.hands[0]).state, IkState::Reached);
    app.world_mut().despawn(ball);
    tick(&mut app, 5);
    assert_eq!(
        status(&app, figure.hands[0]).state,
        IkState::Invalid(IkInvalid::TargetGone)
    );
    assert_eq!(status(&app, figure.hands[1]).state, IkState::Reached);
}

#[test]
fn a_chain_moved_out_of_the_body_is_a_chain_of_its_own_again() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    set_target(&mut app, figure.hands[0], Vec2::new(-30.0, 90.0));
    tick(&mut app, 60);
    assert!(app.world().get::<IkChainOf>(figure.hands[0]).is_some());
    // The whole left arm reparented to a stand of its own, outside the body.
    let stand = app
        .world_mut()
        .spawn(Transform::from_xyz(300.0, 0.0, 0.0))
        .id();
    let shoulder = {
        let mut at = figure.hands[0];
        for _ in 0..3 {
            at = app.world().get::<ChildOf>(at).unwrap().parent();
        }
        at
    };
    app.world_mut().entity_mut(shoulder).insert(ChildOf(stand));
    set_target(&mut app, figure.hands[0], Vec2::new(320.0, 40.0));
    tick(&mut app, 120);
    assert!(app.world().get::<IkChainOf>(figure.hands[0]).is_none());
    let status = status(&app, figure.hands[0]);
    assert_eq!(status.state, IkState::Reached, "{status:?}");
    assert_eq!(status.joints, 3);
    // Removing the body lets its chains go their own ways too.
    app.world_mut().entity_mut(figure.root).remove::<IkBody>();
    tick(&mut app, 5);
    assert!(app.world().get::<IkChainOf>(figure.hands[1]).is_none());
}

#[test]
fn drawn_hands_are_on_their_moving_targets_at_30_60_and_144_fps() {
    for fps in [30.0, 60.0, 144.0] {
        let mut app = app_drawing(fps, ());
        let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
        for (&foot, x) in figure.feet.iter().zip([-15.0, 15.0]) {
            set_target(&mut app, foot, Vec2::new(x, 2.0));
        }
        let target = |t: f32| Vec2::new(45.0 + 20.0 * t.cos(), 100.0 + 20.0 * t.sin());
        let frames = (4.0 * fps) as usize;
        let mut worst: f32 = 0.0;
        let mut off_but_reached = 0;
        for frame in 0..frames {
            let t = frame as f32 / fps as f32;
            set_target(&mut app, figure.hands[1], target(t));
            app.update();
            if t < 1.0 {
                continue;
            }
            let d = drawn(&app, figure.hands[1]).distance(target(t));
            worst = worst.max(d);
            if status(&app, figure.hands[1]).state == IkState::Reached && d > THRESHOLD + 1e-3 {
                off_but_reached += 1;
            }
        }
        assert_eq!(off_but_reached, 0, "{fps} fps");
        assert!(
            worst <= THRESHOLD + 1e-3,
            "{fps} fps: the drawn hand is {worst} off"
        );
    }
}

#[test]
fn a_goal_on_the_sliding_pelvis_crouches_the_body_with_its_feet_planted() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    let planted = [Vec2::new(-14.0, 0.0), Vec2::new(14.0, 0.0)];
    for (&foot, p) in figure.feet.iter().zip(planted) {
        set_target(&mut app, foot, p);
    }
    set_target(&mut app, figure.hands[1], Vec2::new(40.0, 110.0));
    tick(&mut app, 60);
    app.world_mut().entity_mut(figure.pelvis).insert((
        IkChain::to_point(Vec2::new(0.0, 50.0)).with_max_joints(1),
        IkPriority::level(1),
    ));
    for frame in 0..200 {
        app.update();
        for (&foot, p) in figure.feet.iter().zip(planted) {
            let d = drawn(&app, foot).distance(p);
            assert!(
                d <= THRESHOLD + 1e-3,
                "frame {frame}: a foot {d} off its plant"
            );
        }
    }
    let hips = status(&app, figure.pelvis);
    assert_eq!(hips.state, IkState::Reached, "{hips:?}");
    assert!((drawn(&app, figure.pelvis).y - 50.0).abs() <= THRESHOLD + 1e-3);
}

#[test]
fn a_limbs_bend_side_holds_inside_a_body() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    for &hand in &figure.hands {
        app.world_mut().entity_mut(hand).remove::<IkChain>();
    }
    // The front knee free both ways, so that only the bend chooses its side.
    let knee = app.world().get::<ChildOf>(figure.feet[1]).unwrap().parent();
    app.world_mut().get_mut::<IkJoint>(knee).unwrap().min = -2.4;
    app.world_mut().get_mut::<IkJoint>(knee).unwrap().max = 2.4;
    set_target(&mut app, figure.feet[0], Vec2::new(-14.0, 0.0));
    set_target(&mut app, figure.feet[1], Vec2::new(30.0, 20.0));
    for (bend, sign) in [(IkBend::CounterClockwise, 1.0), (IkBend::Clockwise, -1.0)] {
        app.world_mut().entity_mut(figure.feet[1]).insert(bend);
        tick(&mut app, 120);
        let angle = app.world().get::<IkJoint>(knee).unwrap().angle;
        assert!(angle * sign > 0.05, "{bend:?}: the knee at {angle}");
        let status = status(&app, figure.feet[1]);
        assert_eq!(status.state, IkState::Reached, "{bend:?}: {status:?}");
    }
}

#[test]
fn a_soft_reach_eases_a_hand_in_short_of_full_stretch_inside_a_body() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    main_arm_alone(&mut app, &figure);
    // The arm alone (its three joints): its shoulder stays at (0, 150), 68 from full stretch.
    let hand = figure.hands[1];
    app.world_mut().entity_mut(hand).insert(
        IkChain::to_point(Vec2::new(68.0, 150.0))
            .with_max_joints(3)
            .with_settings(IkSettings {
                threshold: THRESHOLD,
                ..IkSettings::default()
            }),
    );
    tick(&mut app, 120);
    let stretched = drawn(&app, hand).distance(Vec2::new(0.0, 150.0));
    assert!((stretched - 68.0).abs() < 0.01, "without: {stretched}");
    // Softness 20: a target at full stretch is reached a quarter of the softness short.
    app.world_mut().entity_mut(hand).insert(IkSoftReach(20.0));
    tick(&mut app, 120);
    let eased = drawn(&app, hand).distance(Vec2::new(0.0, 150.0));
    assert!((eased - 63.0).abs() < 0.05, "with: {eased}");
    assert_eq!(status(&app, hand).state, IkState::Reached);
}

/// The side of the line `from` → `to` that `p` lies on: + to the left, − to the right.
fn side(from: Vec2, to: Vec2, p: Vec2) -> f32 {
    (to - from).perp_dot(p - from).signum()
}

#[test]
fn a_pole_chooses_the_knees_side_inside_a_body_and_it_crosses_over_at_speed() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    for &hand in &figure.hands {
        app.world_mut().entity_mut(hand).remove::<IkChain>();
    }
    let foot = figure.feet[1];
    let knee = app.world().get::<ChildOf>(foot).unwrap().parent();
    let hip = app.world().get::<ChildOf>(knee).unwrap().parent();
    // Free both ways, so that only the pole chooses the side.
    app.world_mut().get_mut::<IkJoint>(knee).unwrap().min = -2.4;
    app.world_mut().get_mut::<IkJoint>(knee).unwrap().max = 2.4;
    set_target(&mut app, figure.feet[0], Vec2::new(-14.0, 0.0));
    set_target(&mut app, foot, Vec2::new(30.0, 20.0));
    let pole = app
        .world_mut()
        .spawn(Transform::from_xyz(100.0, 60.0, 0.0))
        .id();
    app.world_mut()
        .entity_mut(foot)
        .insert(IkBend::TowardEntity(pole));
    let dt = app
        .world()
        .resource::<Time<Fixed>>()
        .timestep()
        .as_secs_f32();
    for pole_at in [
        Vec2::new(100.0, 60.0),
        Vec2::new(-60.0, 60.0),
        Vec2::new(90.0, 40.0),
    ] {
        app.world_mut()
            .get_mut::<Transform>(pole)
            .unwrap()
            .translation = pole_at.extend(0.0);
        let mut was = app.world().get::<IkJoint>(knee).unwrap().angle;
        for frame in 0..150 {
            app.update();
            let angle = app.world().get::<IkJoint>(knee).unwrap().angle;
            assert!(
                (angle - was).abs() <= IkSpeedLimit::DEFAULT.0 * dt * 1.001 + 1e-5,
                "pole at {pole_at}, frame {frame}: the knee jumped from {was} to {angle}"
            );
            was = angle;
        }
        let (h, k, f) = (drawn(&app, hip), drawn(&app, knee), drawn(&app, foot));
        assert_eq!(
            side(h, f, k),
            side(h, f, pole_at),
            "pole at {pole_at}: the knee at {k} (hip {h}, foot {f})"
        );
        let status = status(&app, foot);
        assert_eq!(
            status.state,
            IkState::Reached,
            "pole at {pole_at}: {status:?}"
        );
        // A feet goal met, on the new side, within its threshold of the drawn frame.
        assert!(f.distance(Vec2::new(30.0, 20.0)) <= THRESHOLD + 1e-3);
    }
}

/// The shoulder's "animation": its local rotation set each `Update`, as an
/// `AnimationPlayer` sets it before the IK's frame.
#[derive(Resource)]
struct Animated {
    joint: Entity,
    rest: Quat,
    frame: u32,
}

fn animate(mut animated: ResMut<Animated>, mut transforms: Query<&mut Transform>) {
    animated.frame += 1;
    let angle = 0.3 + 0.1 * (animated.frame as f32 * 0.1).sin();
    if let Ok(mut t) = transforms.get_mut(animated.joint) {
        t.rotation = Quat::from_rotation_z(angle) * animated.rest;
    }
}

fn animated_angle(app: &App) -> f32 {
    let animated = app.world().resource::<Animated>();
    0.3 + 0.1 * (animated.frame as f32 * 0.1).sin()
}

/// The shoulder's local angle from its rest, as drawn.
fn shown_angle(app: &App, joint: Entity, rest: Quat) -> f32 {
    let r = app.world().get::<Transform>(joint).unwrap().rotation * rest.inverse();
    2.0 * r.z.atan2(r.w)
}

#[test]
fn an_ik_weight_blends_a_body_over_its_animated_pose_without_new_runs() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    main_arm_alone(&mut app, &figure);
    let hand = figure.hands[1];
    let target = Vec2::new(50.0, 170.0);
    set_target(&mut app, hand, target);
    let wrist = figure.wrists[1];
    let elbow = app.world().get::<ChildOf>(wrist).unwrap().parent();
    let shoulder = app.world().get::<ChildOf>(elbow).unwrap().parent();
    let rest = Quat::from_rotation_z(PI);
    app.insert_resource(Animated {
        joint: shoulder,
        rest,
        frame: 0,
    })
    .add_systems(Update, animate);
    tick(&mut app, 120);
    // Weight 1 (no component): the IK alone, the animation overridden.
    assert!(drawn(&app, hand).distance(target) <= THRESHOLD + 1e-3);
    assert_eq!(status(&app, hand).state, IkState::Reached);
    let runs = status(&app, hand).runs;
    for weight in [0.0, 0.5, 1.0] {
        app.world_mut().entity_mut(hand).insert(IkWeight(weight));
        tick(&mut app, 60);
        for frame in 0..30 {
            app.update();
            let ik = app.world().get::<IkJoint>(shoulder).unwrap().angle;
            let animation = animated_angle(&app);
            let shown = shown_angle(&app, shoulder, rest);
            let wanted = animation + weight * (ik - animation);
            assert!(
                (shown - wanted).abs() < 1e-4,
                "weight {weight}, frame {frame}: shown {shown}, animation {animation}, IK {ik}"
            );
        }
        if weight == 1.0 {
            assert!(drawn(&app, hand).distance(target) <= THRESHOLD + 1e-3);
        }
    }
    // The animated rotation is a pose blended over, never a new rest: the run went on.
    assert_eq!(status(&app, hand).runs, runs);
    assert_eq!(status(&app, hand).state, IkState::Reached);
}

#[test]
fn a_paused_body_holds_still_and_steps_when_asked() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    set_target(&mut app, figure.feet[0], Vec2::new(-14.0, 0.0));
    set_target(&mut app, figure.feet[1], Vec2::new(14.0, 0.0));
    set_target(&mut app, figure.hands[0], Vec2::new(-40.0, 150.0));
    set_target(&mut app, figure.hands[1], Vec2::new(40.0, 150.0));
    tick(&mut app, 120);
    let hand = figure.hands[1];
    assert_eq!(status(&app, hand).state, IkState::Reached);
    app.world_mut().resource_mut::<IkControl>().paused = true;
    let target = Vec2::new(60.0, 120.0);
    set_target(&mut app, hand, target);
    let held = drawn(&app, hand);
    tick(&mut app, 30);
    assert_eq!(drawn(&app, hand), held, "paused, yet the hand moved");
    assert_eq!(status(&app, hand).iterations, 0);
    assert_eq!(status(&app, hand).state, IkState::Moving);
    // One step: one iteration, spent at the next tick.
    app.world_mut().resource_mut::<IkControl>().steps = 1;
    tick(&mut app, 30);
    assert_eq!(status(&app, hand).iterations, 1);
    assert_eq!(app.world().resource::<IkControl>().steps, 0);
    app.world_mut().resource_mut::<IkControl>().paused = false;
    tick(&mut app, 120);
    assert!(drawn(&app, hand).distance(target) <= THRESHOLD + 1e-3);
    assert_eq!(status(&app, hand).state, IkState::Reached);
}

/// The joint above `e`.
fn parent(app: &App, e: Entity) -> Entity {
    app.world().get::<ChildOf>(e).unwrap().parent()
}

/// A joint's angle as the plugin wrote it.
fn angle(app: &App, joint: Entity) -> f32 {
    app.world().get::<IkJoint>(joint).unwrap().angle
}

#[test]
fn attainable_goal_sets_are_met_by_a_figure_spawned_with_straight_limbs() {
    // Each set from a new figure, spawned as games spawn one: elbows and knees straight,
    // on their one-way limits.
    let mut rng = Lcg(41);
    let sets = 60;
    let mut met = 0;
    for _ in 0..sets {
        let mut app = create_app();
        let at = Vec2::new(100.0, -50.0);
        let figure = spawn_figure(app.world_mut(), at, Vec3::ONE, [0, 1, 2, 3]);
        let (hands, feet) = random_ends(&mut rng, at);
        if reach_ends(&mut app, &figure, (hands, feet)) {
            met += 1;
            for (chain, target) in figure.hands.iter().zip(hands) {
                let d = drawn(&app, *chain).distance(target);
                assert!(d <= THRESHOLD + 1e-3, "Reached, but drawn {d} away");
            }
        }
    }
    // 59 of the 60 here; the body bench's 1,000 sets from the same straight rest meet 99.7 %.
    assert!(met >= sets - 1, "{met} of {sets} goal sets met");
}

#[test]
fn straight_arms_bend_to_track_a_cursor_and_a_grip_at_30_60_and_144_fps() {
    // The main hand after a cursor at 120 units a second round a circle whose every point
    // the arm meets bent (its elbow 0.85 to 2.2 rad), the off hand on the grip of the sword
    // the main hand holds; speed limits lifted; the figure spawned straight.
    for fps in [30.0, 60.0, 144.0] {
        let mut app = app_drawing(fps, ());
        let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
        let grip = arms_with_a_sword(&mut app, &figure);
        for &hand in &figure.hands {
            app.world_mut()
                .entity_mut(hand)
                .insert(IkSpeedLimit(f32::INFINITY));
        }
        let elbow = parent(&app, figure.wrists[1]);
        // To the arm's clockwise side, the way its elbow's limit does not bend.
        let (centre, radius, speed) = (Vec2::new(-25.0, 110.0), 15.0, 120.0);
        // The cursor starts on the straight arm's hand and goes to the circle at the same
        // speed: every run after the first is tracked (no restarts).
        let hand = drawn_tip(&app, figure.hands[1]);
        let start = centre + Vec2::new(radius, 0.0);
        let lead = hand.distance(start) / speed;
        let cursor = |t: f32| {
            if t < lead {
                return hand.lerp(start, t / lead);
            }
            let a = speed / radius * (t - lead);
            centre + radius * Vec2::new(a.cos(), a.sin())
        };
        let frames = (3.0 * fps) as usize;
        let (mut worst_main, mut worst_grip, mut least_bend) = (0.0f32, 0.0f32, f32::MAX);
        let mut settled = None;
        for frame in 0..frames {
            let t = frame as f32 / fps as f32;
            set_target(&mut app, figure.hands[1], cursor(t));
            app.update();
            let main = drawn(&app, figure.hands[1]).distance(cursor(t));
            let off = drawn(&app, figure.hands[0]).distance(drawn(&app, grip));
            // Every frame once both hands have first arrived (the off hand starts hanging
            // straight, 60 from the grip).
            if settled.is_none() && main.max(off) <= 0.05 {
                settled = Some(t);
            }
            if settled.is_none() {
                continue;
            }
            worst_main = worst_main.max(main);
            worst_grip = worst_grip.max(off);
            least_bend = least_bend.min(angle(&app, elbow));
        }
        let settled = settled.expect("both hands arrive");
        assert!(
            settled < 0.5,
            "{fps} fps: the hands arrive only after {settled} s"
        );
        assert!(
            least_bend > 0.3,
            "{fps} fps: the elbow stays near straight, {least_bend}"
        );
        assert!(
            worst_main <= 0.05,
            "{fps} fps: the main hand is drawn {worst_main} off the cursor"
        );
        assert!(
            worst_grip <= 0.05,
            "{fps} fps: the off hand is drawn {worst_grip} off the grip"
        );
    }
}

#[test]
fn a_leg_spawned_straight_crouches_when_the_hips_are_asked_down() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    // The feet where they stand, straight below the hips; the hips lowered by 30 over two
    // seconds, a little each tick (tracked: no restart draws the knees bent).
    for (&foot, x) in figure.feet.iter().zip([-12.0, 12.0]) {
        set_target(&mut app, foot, Vec2::new(x, 0.0));
    }
    let hips = app
        .world_mut()
        .spawn((
            Transform::from_xyz(0.0, 0.0, 0.0),
            IkChain::to_point(Vec2::new(0.0, 90.0)).with_settings(IkSettings {
                threshold: THRESHOLD,
                ..IkSettings::default()
            }),
            IkPriority::level(1),
            ChildOf(figure.pelvis),
        ))
        .id();
    for k in 0..=128 {
        set_target(
            &mut app,
            hips,
            Vec2::new(0.0, 90.0 - 30.0 * k as f32 / 128.0),
        );
        app.update();
    }
    tick(&mut app, 60);
    let hips_status = status(&app, hips);
    assert_eq!(hips_status.state, IkState::Reached, "{hips_status:?}");
    for &foot in &figure.feet {
        let knee = parent(&app, foot);
        assert!(
            angle(&app, knee) < -0.3,
            "the knee bends back: {}",
            angle(&app, knee)
        );
        assert_eq!(status(&app, foot).state, IkState::Reached);
    }
}

#[test]
fn a_bodys_own_iterations_and_restarts_count_and_its_statuses_show_them() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    main_arm_alone(&mut app, &figure);
    let hand = figure.hands[1];
    // One iteration a run: a goal the shoulder turns more than a step for ends at the cap.
    app.world_mut()
        .get_mut::<IkBody>(figure.root)
        .unwrap()
        .max_iterations = 1;
    set_target(&mut app, hand, Vec2::new(40.0, 120.0));
    tick(&mut app, 30);
    let capped = status(&app, hand);
    assert!(
        matches!(
            capped.state,
            IkState::BestEffort {
                reason: EndReason::IterationCap,
                ..
            }
        ),
        "{capped:?}"
    );
    assert!(capped.iterations <= 1, "{capped:?}");
    // The default cap: the same goal, set again as a new one, is met.
    app.world_mut()
        .get_mut::<IkBody>(figure.root)
        .unwrap()
        .max_iterations = IkBody::DEFAULT_MAX_ITERATIONS;
    set_target(&mut app, hand, Vec2::new(-40.0, 100.0));
    tick(&mut app, 30);
    set_target(&mut app, hand, Vec2::new(40.0, 120.0));
    tick(&mut app, 60);
    assert_eq!(status(&app, hand).state, IkState::Reached);
    // A goal beyond every pose stalls: the run makes the restarts the body allows, and
    // the status counts them; its best distance is the best pose's, the one shown.
    for restarts in [0, 3] {
        app.world_mut()
            .get_mut::<IkBody>(figure.root)
            .unwrap()
            .restarts = restarts;
        let side = if restarts == 0 { -1.0 } else { 1.0 };
        set_target(&mut app, hand, Vec2::new(300.0 * side, 400.0));
        tick(&mut app, 120);
        let s = status(&app, hand);
        assert!(s.state.is_finished(), "{s:?}");
        assert_eq!(s.restarts, restarts, "{s:?}");
        assert!((s.best_distance - s.distance).abs() < 1e-3, "{s:?}");
    }
}

#[test]
fn alike_limbs_without_targets_then_with_give_the_same_frames_in_any_spawn_order() {
    const NAME: &str =
        "bodies::alike_limbs_without_targets_then_with_give_the_same_frames_in_any_spawn_order";
    // Every drawn frame's joint values, by role, for the figure spawned in `order` after
    // `unrelated` entities spawned and despawned, its IkBody inserted last, five frames on.
    let frames = |order: [usize; 4], unrelated: usize| {
        let mut app = app_in_threads_asked(std::time::Duration::from_secs_f64(1.0 / 60.0));
        let junk: Vec<Entity> = (0..unrelated)
            .map(|i| {
                app.world_mut()
                    .spawn(Transform::from_xyz(i as f32, 0.0, 0.0))
                    .id()
            })
            .collect();
        for e in junk {
            app.world_mut().despawn(e);
        }
        let root = app.world_mut().spawn(Transform::default()).id();
        let figure = spawn_figure_on(app.world_mut(), root, order);
        let mut all = Vec::new();
        for frame in 0..90 {
            // The body made a body only after its limbs have been lone chains a while.
            if frame == 5 {
                app.world_mut().entity_mut(root).insert(IkBody::default());
            }
            // The feet planted from the first frame, the alike arms given targets at the 20th.
            if frame == 0 {
                set_target(&mut app, figure.feet[0], Vec2::new(-18.0, 4.0));
                set_target(&mut app, figure.feet[1], Vec2::new(22.0, 0.0));
            }
            if frame == 20 {
                set_target(&mut app, figure.hands[0], Vec2::new(-45.0, 80.0));
                set_target(&mut app, figure.hands[1], Vec2::new(50.0, 120.0));
            }
            app.update();
            all.push(bits_by_role(&app, &figure));
        }
        all
    };
    let runs = [
        ([0, 1, 2, 3], 0),
        ([1, 0, 3, 2], 7),
        ([3, 2, 1, 0], 3),
        ([2, 0, 1, 3], 1),
        ([1, 3, 0, 2], 12),
    ];
    let results: Vec<_> = runs
        .iter()
        .map(|&(order, junk)| frames(order, junk))
        .collect();
    if threads_asked().is_some() {
        println!("bits {results:?}");
        return;
    }
    for ((order, junk), r) in runs.iter().zip(&results) {
        let differ = r.iter().zip(&results[0]).filter(|(a, b)| a != b).count();
        assert_eq!(
            differ, 0,
            "spawn order {order:?} after {junk} unrelated: {differ} frames differ"
        );
    }
    let in_one = in_a_process_with_threads(NAME, 1);
    let in_four = in_a_process_with_threads(NAME, 4);
    assert_eq!(in_one, format!("{results:?}"), "one thread");
    assert_eq!(in_four, in_one, "four threads");
}

#[test]
fn a_tracking_body_takes_edits_to_its_limits_links_and_chains_at_once() {
    let mut app = create_app();
    let figure = spawn_figure(app.world_mut(), Vec2::ZERO, Vec3::ONE, [0, 1, 2, 3]);
    main_arm_alone(&mut app, &figure);
    let hand = figure.hands[1];
    let wrist = figure.wrists[1];
    let elbow = parent(&app, wrist);
    let goal = |k: usize| Vec2::new(30.0 + 5.0 * (k as f32 * 0.05).cos(), 110.0);
    let track = |app: &mut App, from: usize, ticks: usize| {
        for k in from..from + ticks {
            set_target(app, hand, goal(k));
            app.update();
        }
    };
    track(&mut app, 0, 60);
    assert!(drawn_tip(&app, hand).distance(goal(59)) <= THRESHOLD + 1e-3);
    // The elbow's limit narrowed mid-track: held at once, the hand tracking on.
    let bent = angle(&app, elbow);
    app.world_mut().get_mut::<IkJoint>(elbow).unwrap().max = bent - 0.3;
    track(&mut app, 60, 60);
    assert!(
        angle(&app, elbow) <= bent - 0.3 + 1e-5,
        "{} past {}",
        angle(&app, elbow),
        bent - 0.3
    );
    assert!(drawn_tip(&app, hand).distance(goal(119)) <= THRESHOLD + 1e-3);
    // The forearm made longer by the game: the body measures its new rest.
    app.world_mut()
        .get_mut::<Transform>(wrist)
        .unwrap()
        .translation
        .y = 34.0;
    track(&mut app, 120, 60);
    assert!(
        drawn_tip(&app, hand).distance(goal(179)) <= THRESHOLD + 1e-3,
        "the hand is drawn {} off with the longer forearm",
        drawn_tip(&app, hand).distance(goal(179))
    );
    // The chain's effector moved up its frame: reached with the new offset.
    app.world_mut().get_mut::<IkChain>(hand).unwrap().offset = Vec2::new(0.0, 6.0);
    track(&mut app, 180, 60);
    let d = drawn_tip(&app, hand).distance(goal(239));
    assert!(d <= THRESHOLD + 1e-3, "the new effector is drawn {d} off");
}
