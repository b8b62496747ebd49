//! What the player sees is exact: at 30, 60 and 144 frames a second over the 64 Hz fixed
//! clock, in every drawn frame, a chain whose target is reachable and whose speed limit
//! does not hold it back has its end effector (from its `GlobalTransform`, after Bevy's
//! propagation) on its target as the target stands in that frame, and a `Reached` status
//! is true of that frame. No joint turns faster than its speed limit in the frame's own
//! time. Through the prelude only; the scenes are [`crate::harness::frames`]'s.

use bevy::prelude::*;
use bevy_ik2d::prelude::*;

use crate::harness::frames::{
    self, Case, FRAME_RATES, MEASURED_S, THRESHOLD, WARM_UP_S, app_for, measure,
};
use crate::harness::{app_framed, drawn_tip, world_point};

/// f32 rounding over a few hundred pixels of hierarchy, beyond the chain's threshold.
const ROUNDING: f32 = 1e-3;

/// Runs `case` at `fps` and checks every measured frame; returns how many frames the speed
/// limit held the chain back, and how many it did not.
fn every_frame_on_target(case: Case, fps: f64) -> (usize, usize) {
    let mut app = app_for(case, fps);
    for _ in 0..(WARM_UP_S * fps).round() as usize {
        app.update();
    }
    let mut last = measure(&app).angles;
    let (mut held, mut free) = (0, 0);
    let fastest = IkSpeedLimit::DEFAULT.0 / fps as f32;
    for frame in 0..(MEASURED_S * fps).round() as usize {
        app.update();
        let drawn = measure(&app);
        let what = format!("{} at {fps} fps, frame {frame}", case.name());
        if drawn.speed_limited {
            held += 1;
        } else {
            free += 1;
            assert!(
                drawn.error <= THRESHOLD + ROUNDING,
                "{what}: the drawn end effector is {} px off its target",
                drawn.error
            );
        }
        if drawn.reached {
            assert!(
                drawn.error <= THRESHOLD + ROUNDING,
                "{what}: Reached, but drawn {} px off",
                drawn.error
            );
        }
        for (a, b) in drawn.angles.iter().zip(&last) {
            assert!(
                (a - b).abs() <= fastest * 1.0001 + 1e-6,
                "{what}: a joint turned {} rad in a frame, the limit allows {fastest}",
                (a - b).abs()
            );
        }
        last = drawn.angles;
    }
    (held, free)
}

#[test]
fn a_hand_after_a_cursor_moved_in_update_is_on_it_in_every_frame() {
    for fps in FRAME_RATES {
        let (held, _) = every_frame_on_target(Case::Cursor, fps);
        assert_eq!(held, 0, "at {fps} fps the cursor never outruns the limit");
    }
}

#[test]
fn a_target_moved_in_fixed_update_before_the_ik_is_reached_in_every_frame() {
    for fps in FRAME_RATES {
        every_frame_on_target(Case::Fixed, fps);
    }
}

#[test]
fn a_target_moved_in_fixed_update_after_the_ik_is_reached_in_every_frame() {
    for fps in FRAME_RATES {
        every_frame_on_target(Case::FixedAfter, fps);
    }
}

/// The foot stays on its planted point while the body walks in `Update`; when it is
/// planted again a stride ahead, the speed limit carries it there (those frames are held
/// back, and say so), and it is on the new point from then on.
#[test]
fn a_planted_foot_stays_on_the_ground_under_a_walking_body() {
    for fps in FRAME_RATES {
        let (held, free) = every_frame_on_target(Case::Walking, fps);
        assert!(
            free > held,
            "at {fps} fps: {free} frames free, {held} held back"
        );
    }
}

#[test]
fn with_the_plugin_in_update_every_frame_is_on_target() {
    for fps in FRAME_RATES {
        every_frame_on_target(Case::Update, fps);
    }
}

/// An off hand gripping a sword that the main hand (following the cursor) holds as its
/// child: the grip hangs below the main hand's joints, which the frame moves first.
#[test]
fn an_off_hand_stays_on_the_grip_of_a_sword_the_main_hand_holds() {
    for fps in FRAME_RATES {
        let (held, _) = every_frame_on_target(Case::Sword, fps);
        assert_eq!(held, 0, "at {fps} fps the grip never outruns the limit");
    }
}

/// With an aim the chain cannot always meet (the hand to point along +x while it follows
/// the cursor), the status's angle error is the drawn last link's, frame by frame.
#[test]
fn the_angle_error_is_the_drawn_last_links() {
    for fps in FRAME_RATES {
        let mut app = app_for(Case::Cursor, fps);
        let chain = app.world().resource::<frames::Measured>().chain;
        app.world_mut().entity_mut(chain).insert(IkAim::angle(0.0));
        for frame in 0..(2.0 * fps) as usize {
            app.update();
            let offset = app.world().get::<IkChain>(chain).unwrap().offset;
            let global = app.world().get::<GlobalTransform>(chain).unwrap();
            let link = global
                .affine()
                .transform_vector3(offset.extend(0.0))
                .truncate();
            let drawn = Vec2::X.angle_to(link).abs();
            let status = app.world().get::<IkStatus>(chain).unwrap();
            if status.state == IkState::Idle {
                continue;
            }
            assert!(
                (status.angle_error.unwrap() - drawn).abs() < 1e-3,
                "{fps} fps, frame {frame}: the status says {:?} rad off the aim, the drawn link is {drawn}",
                status.angle_error
            );
        }
    }
}

/// The goals keep their meaning per frame: an arm under a speed limit, a soft reach, an aim,
/// a bend side and a posture, retargeted at the same moment, moves through the same poses at
/// 30 and at 144 frames a second over the 64 Hz clock (sampled at the moments both draw,
/// every sixth of a second) and ends in the same pose.
#[test]
fn every_goal_moves_alike_at_30_and_144_frames_a_second() {
    let poses = |fps: f64| -> Vec<Vec<f32>> {
        let mut app = app_framed(IkPlugin::default(), fps);
        let chain = frames::spawn_arm(app.world_mut(), None, Vec2::ZERO, IkTarget::None);
        app.world_mut().entity_mut(chain).insert((
            IkSpeedLimit(2.0),
            IkSoftReach(20.0),
            IkAim::angle(0.6),
            IkBend::Clockwise,
            IkPosture { weight: 0.3 },
        ));
        // A whole second at rest, so that both rates retarget at the same moment.
        for _ in 0..fps as usize {
            app.update();
        }
        app.world_mut().get_mut::<IkChain>(chain).unwrap().target =
            IkTarget::Point(Vec2::new(150.0, 160.0));
        let joints = app
            .world()
            .get::<IkChainSolver>(chain)
            .unwrap()
            .joints()
            .to_vec();
        let mut samples = Vec::new();
        let per_sample = (fps / 6.0).round() as usize;
        for frame in 1..=(3.0 * fps) as usize {
            app.update();
            if frame % per_sample == 0 {
                samples.push(
                    joints
                        .iter()
                        .map(|&e| app.world().get::<IkJoint>(e).unwrap().angle)
                        .collect(),
                );
            }
        }
        let status = app.world().get::<IkStatus>(chain).unwrap();
        assert!(status.state.is_finished(), "{fps} fps: {status:?}");
        samples
    };
    let (slow, fast) = (poses(30.0), poses(144.0));
    assert_eq!(slow.len(), fast.len());
    for (k, (a, b)) in slow.iter().zip(&fast).enumerate() {
        for (x, y) in a.iter().zip(b) {
            assert!(
                (x - y).abs() < 1e-4,
                "at {:.3} s: {a:?} at 30 fps, {b:?} at 144 fps",
                (k + 1) as f32 / 6.0
            );
        }
    }
}

/// Three chains, each reaching for a point the one before holds: a main hand after the
/// cursor, an off hand on a grip of the main hand's sword, a third arm on a ring the off hand
/// holds. Each is on its target in every frame: the frame shows them in the hierarchy's
/// order.
#[test]
fn chains_that_hold_each_others_targets_are_shown_in_the_hierarchys_order() {
    for fps in FRAME_RATES {
        let mut app = app_framed(IkPlugin::default(), fps);
        app.add_systems(Update, frames::move_ball);
        let world = app.world_mut();
        let ball = frames::spawn_ball(world, Vec2::ZERO);
        let main = frames::spawn_arm(world, None, Vec2::ZERO, IkTarget::Entity(ball));
        let grip = world
            .spawn((Transform::from_xyz(0.0, 20.0, 0.0), ChildOf(main)))
            .id();
        let off = frames::spawn_arm(world, None, Vec2::new(60.0, 0.0), IkTarget::Entity(grip));
        let ring = world
            .spawn((Transform::from_xyz(20.0, 30.0, 0.0), ChildOf(off)))
            .id();
        let third = frames::spawn_arm(world, None, Vec2::new(120.0, 0.0), IkTarget::Entity(ring));
        for _ in 0..(WARM_UP_S * fps) as usize {
            app.update();
        }
        for frame in 0..(2.0 * fps) as usize {
            app.update();
            for (chain, target) in [(main, ball), (off, grip), (third, ring)] {
                let (tip, at) = (drawn_tip(&app, chain), world_point(&app, target));
                let status = app.world().get::<IkStatus>(chain).unwrap();
                assert!(
                    status.speed_limited || tip.distance(at) <= THRESHOLD + ROUNDING,
                    "{fps} fps, frame {frame}: a chain is drawn {} px off its target ({status:?})",
                    tip.distance(at)
                );
            }
        }
    }
}

/// Fixed ticks run so far.
#[derive(Resource, Default)]
struct Ticks(usize);

fn count_tick(mut ticks: ResMut<Ticks>) {
    ticks.0 += 1;
}

#[test]
fn a_tracking_chain_starts_one_run_for_each_move_of_its_target() {
    // A target moved at every tick starts its run at the tick, and the frames between ticks
    // see it where the tick did (no second run); one moved in every frame starts its run in
    // the frame, and the ticks between frames see it where the frame did.
    for (case, per) in [(Case::Fixed, "tick"), (Case::Cursor, "frame")] {
        for fps in FRAME_RATES {
            let mut app = app_for(case, fps);
            app.init_resource::<Ticks>()
                .add_systems(FixedUpdate, count_tick);
            for _ in 0..(WARM_UP_S * fps).round() as usize {
                app.update();
            }
            let chain = app.world().resource::<frames::Measured>().chain;
            let runs = |app: &App| app.world().get::<IkStatus>(chain).unwrap().runs;
            let ticks = |app: &App| app.world().resource::<Ticks>().0;
            let (runs0, ticks0) = (runs(&app), ticks(&app));
            let frames = (MEASURED_S * fps).round() as usize;
            for _ in 0..frames {
                app.update();
            }
            let moves = match case {
                Case::Fixed => ticks(&app) - ticks0,
                _ => frames,
            };
            assert_eq!(
                (runs(&app) - runs0) as usize,
                moves,
                "{} at {fps} fps: the runs started against the target's moves (one a {per}; {} ticks in {frames} frames)",
                case.name(),
                ticks(&app) - ticks0,
            );
        }
    }
}
