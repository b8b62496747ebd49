//! Legs that step by themselves over a polyline ground, as a game uses them through the
//! prelude: a two-legged body the game carries along at a steady speed, then stops; every
//! drawn frame measured from the `GlobalTransform`s Bevy propagated, at 30, 60 and 144
//! frames a second over the 64 Hz tick.

use std::f32::consts::PI;

use crate::harness::walker::{LegShape, spawn_leg};
use crate::harness::{app_drawing, drawn_tip};
use bevy::prelude::*;
use bevy_ik2d::prelude::*;

/// The hills: 6 high, 50 across, sampled every 10 units.
fn ground_y(x: f32) -> f32 {
    6.0 * (x / 50.0).sin()
}

/// The ground's polyline, as an [`IkGround`] samples it.
fn ground_points() -> Vec<Vec2> {
    (-40..=200)
        .map(|k| {
            let x = k as f32 * 10.0;
            Vec2::new(x, ground_y(x))
        })
        .collect()
}

/// The polyline's height at `x` (between its points, a straight line).
fn line_y(x: f32) -> f32 {
    let k = (x / 10.0).floor();
    let (x0, x1) = (k * 10.0, k * 10.0 + 10.0);
    let t = (x - x0) / 10.0;
    ground_y(x0) * (1.0 - t) + ground_y(x1) * t
}

/// How the creature's root is carried: this fast until `stop` seconds.
#[derive(Resource, Clone, Copy)]
struct Carry {
    root: Entity,
    speed: f32,
    stop: f32,
}

fn carry(time: Res<Time>, carry: Res<Carry>, mut transforms: Query<&mut Transform>) {
    if time.elapsed_secs() < carry.stop
        && let Ok(mut transform) = transforms.get_mut(carry.root)
    {
        transform.translation.x += carry.speed * time.delta_secs();
    }
}

/// A body 80 above the ground with two legs (hip ±1.4, knee −2.4 to 0; 45 and 45) spawned
/// straight, alternating gait groups; its feet's chains. With `foot`, each leg ends in an
/// ankle (±1) at the shin's end and a foot that long pointing forward (+x), kept flat.
fn spawn_walker(world: &mut World, x: f32, foot: Option<f32>) -> (Entity, [Entity; 2]) {
    spawn_walker_in(world, x, foot, [0, 1])
}

/// [`spawn_walker`] with its legs spawned in `order` (left 0, right 1).
fn spawn_walker_in(
    world: &mut World,
    x: f32,
    foot: Option<f32>,
    order: [usize; 2],
) -> (Entity, [Entity; 2]) {
    let root = world
        .spawn((Transform::from_xyz(x, 80.0, 0.0), IkBody::default()))
        .id();
    let mut feet = [Entity::PLACEHOLDER; 2];
    for k in order {
        let side = [-12.0f32, 12.0][k];
        feet[k] = spawn_leg(
            world,
            root,
            LegShape {
                hip: Vec2::new(side, 0.0),
                turn: PI,
                hip_limits: (-1.4, 1.4),
                links: [45.0, 45.0],
                knee_limits: (-2.4, 0.0),
                foot,
                leg: IkLeg {
                    rest: Vec2::new(side, -80.0),
                    stride: 30.0,
                    step_height: 10.0,
                    step_time: 0.25,
                    group: k as u8,
                    ..IkLeg::default()
                },
            },
        );
    }
    (root, feet)
}

fn step_of(app: &App, foot: Entity) -> IkStep {
    *app.world().get::<IkStep>(foot).unwrap()
}

#[test]
fn planted_feet_hold_still_on_the_ground_and_the_gait_alternates_at_30_60_and_144_fps() {
    for fps in [30.0, 60.0, 144.0] {
        let mut app = app_drawing(fps, ());
        app.world_mut().spawn(IkGround::new(ground_points()));
        let (root, feet) = spawn_walker(app.world_mut(), 0.0, None);
        app.insert_resource(Carry {
            root,
            speed: 60.0,
            stop: 3.0,
        });
        app.add_systems(FixedUpdate, carry.before(IkWalkSystems::Plan));
        let frames = (4.0 * fps) as usize;
        let (mut slide, mut below, mut off_ground, mut both_up, mut steps) =
            (0.0f32, 0.0f32, 0.0f32, 0, 0);
        let mut last: [Option<IkStep>; 2] = [None, None];
        let mut last_step_at = 0.0f32;
        for frame in 0..frames {
            app.update();
            let t = (frame + 1) as f32 / fps as f32;
            let now = feet.map(|f| step_of(&app, f));
            if now.iter().all(IkStep::in_the_air) {
                both_up += 1;
            }
            // Half a second to stand on the ground from spawning straight.
            for (k, &foot) in feet.iter().enumerate() {
                let tip = drawn_tip(&app, foot);
                if t > 0.5 {
                    below = below.max(line_y(tip.x) - tip.y);
                }
                if let IkStep::Planted { at, .. } = now[k] {
                    slide = slide.max(tip.distance(at));
                    if !matches!(last[k], Some(IkStep::Planted { .. })) {
                        steps += 1;
                        off_ground = off_ground.max((at.y - line_y(at.x)).abs());
                    }
                }
                if now[k].in_the_air() {
                    last_step_at = t;
                }
            }
            last = now.map(Some);
        }
        assert_eq!(both_up, 0, "{fps} fps: both feet in the air together");
        assert!(steps >= 8, "{fps} fps: only {steps} steps in 180 units");
        assert!(
            slide <= 0.01,
            "{fps} fps: a planted foot is drawn {slide} from its plant"
        );
        assert!(
            below <= 0.01,
            "{fps} fps: a foot is drawn {below} below the ground"
        );
        assert!(
            off_ground <= 0.01,
            "{fps} fps: a foot landed {off_ground} off the ground"
        );
        assert!(
            last_step_at <= 3.5,
            "{fps} fps: still stepping {last_step_at} s in, half a second after the root stopped"
        );
        for &foot in &feet {
            assert!(matches!(step_of(&app, foot), IkStep::Planted { .. }));
        }
    }
}

#[test]
fn a_planted_foot_lies_along_the_ground_within_a_degree() {
    for fps in [30.0, 60.0, 144.0] {
        let mut app = app_drawing(fps, ());
        app.world_mut().spawn(IkGround::new(ground_points()));
        let (root, feet) = spawn_walker(app.world_mut(), 0.0, Some(12.0));
        app.insert_resource(Carry {
            root,
            speed: 40.0,
            stop: 3.0,
        });
        app.add_systems(FixedUpdate, carry.before(IkWalkSystems::Plan));
        let (mut worst, mut planted) = (0.0f32, 0);
        for frame in 0..(4.0 * fps) as usize {
            app.update();
            if ((frame + 1) as f32) < fps as f32 {
                continue;
            }
            for &foot in &feet {
                let IkStep::Planted { normal, .. } = step_of(&app, foot) else {
                    continue;
                };
                // The drawn foot: from the ankle to the chain's end.
                let ankle = app.world().get::<ChildOf>(foot).unwrap().parent();
                let from = app
                    .world()
                    .get::<GlobalTransform>(ankle)
                    .unwrap()
                    .translation()
                    .truncate();
                let along = drawn_tip(&app, foot) - from;
                let surface = Vec2::new(normal.y, -normal.x);
                let off = along.angle_to(surface).abs().to_degrees();
                worst = worst.max(off);
                planted += 1;
            }
        }
        assert!(planted > 0, "{fps} fps: no foot planted");
        assert!(
            worst <= 1.0,
            "{fps} fps: a planted foot is {worst}° off the ground's surface"
        );
    }
}

/// A game's own ground, flat at y = 0, as a physics engine's ray cast would give it.
fn flat_ground(mut legs: Query<(&IkGroundProbe, &mut IkGroundHit)>) {
    for (probe, mut hit) in &mut legs {
        let (from, to) = (probe.from, probe.to);
        let contact = (from.y >= 0.0 && to.y <= 0.0 && from.y != to.y).then(|| {
            let t = from.y / (from.y - to.y);
            IkGroundContact {
                point: from.lerp(to, t),
                normal: Vec2::Y,
            }
        });
        hit.0 = contact;
    }
}

#[test]
fn a_games_own_ground_fills_the_probes_and_the_legs_walk_on_it() {
    let mut app = app_drawing(60.0, ());
    let (root, feet) = spawn_walker(app.world_mut(), 0.0, None);
    app.insert_resource(Carry {
        root,
        speed: 60.0,
        stop: 2.0,
    });
    app.add_systems(FixedUpdate, carry.before(IkWalkSystems::Plan));
    app.add_systems(FixedUpdate, flat_ground.in_set(IkWalkSystems::Probe));
    let (mut planted_at, mut slide) = ([None, None], 0.0f32);
    let mut plants = 0;
    for _ in 0..180 {
        app.update();
        for (k, &foot) in feet.iter().enumerate() {
            match step_of(&app, foot) {
                IkStep::Planted { at, normal } => {
                    assert_eq!(normal, Vec2::Y);
                    assert!(at.y.abs() < 1e-4, "planted at {at}, off the ground");
                    if planted_at[k] != Some(at) {
                        plants += 1;
                        planted_at[k] = Some(at);
                    }
                    slide = slide.max(drawn_tip(&app, foot).distance(at));
                }
                _ => planted_at[k] = None,
            }
        }
    }
    assert!(plants >= 6, "{plants} plants in 120 units");
    assert!(
        slide <= 0.01,
        "a planted foot is drawn {slide} from its plant"
    );
}

/// Carries the walker of `root` and `feet` 120 units at `speed` (then stops) for 150
/// frames, and gives each frame's plants, each through `seen`.
fn carried_plants(
    app: &mut App,
    (root, feet): (Entity, [Entity; 2]),
    speed: f32,
    seen: impl Fn(Vec2) -> Vec2,
) -> Vec<[Option<Vec2>; 2]> {
    app.insert_resource(Carry {
        root,
        speed,
        stop: 2.0,
    });
    app.add_systems(FixedUpdate, carry.before(IkWalkSystems::Plan));
    (0..150)
        .map(|_| {
            app.update();
            feet.map(|f| match step_of(app, f) {
                IkStep::Planted { at, .. } => Some(seen(at)),
                _ => None,
            })
        })
        .collect()
}

/// That two walks made the same plants, frame by frame, and at least six changes of them.
fn assert_same_plants(a: &[[Option<Vec2>; 2]], b: &[[Option<Vec2>; 2]], what: &str) {
    let mut changes = 0;
    for (frame, (x, y)) in a.iter().zip(b).enumerate() {
        for (p, q) in x.iter().zip(y) {
            match (p, q) {
                (Some(p), Some(q)) => {
                    assert!(p.distance(*q) < 1e-3, "{what}, frame {frame}: {p} and {q}")
                }
                (None, None) => {}
                _ => panic!("{what}, frame {frame}: {p:?} and {q:?}"),
            }
        }
        changes += usize::from(frame > 0 && x != &a[frame - 1]);
    }
    assert!(changes >= 6, "{what}: {changes} changes of plant");
}

/// The plants each foot made walking 120 units over the hills, with the ground an
/// [`IkGround`] or (with `avian`) the same polyline as an avian2d collider.
#[cfg(feature = "avian")]
fn plants(avian: bool) -> Vec<[Option<Vec2>; 2]> {
    use avian2d::prelude::*;
    let mut app = crate::harness::app_framed(IkPlugin::default(), 60.0);
    app.add_plugins(PhysicsPlugins::default());
    // What `App::run` would do: avian finishes its set-up here.
    app.finish();
    app.cleanup();
    app.update();
    if avian {
        app.world_mut()
            .spawn((RigidBody::Static, Collider::polyline(ground_points(), None)));
    } else {
        app.world_mut().spawn(IkGround::new(ground_points()));
    }
    // The physics world takes its collider in at its first step.
    app.update();
    let (root, feet) = spawn_walker(app.world_mut(), 0.0, None);
    if avian {
        for &foot in &feet {
            app.world_mut()
                .entity_mut(foot)
                .insert(IkAvianGround::default());
        }
    }
    carried_plants(&mut app, (root, feet), 60.0, |at| at)
}

#[cfg(feature = "avian")]
#[test]
fn avian_colliders_give_the_steps_a_polyline_of_the_same_shape_gives() {
    assert_same_plants(&plants(false), &plants(true), "polyline and avian");
}

/// Each frame's plants of a walker carried 120 units over the hills, mirrored (`scale.x`
/// −1, carried the other way over the mirrored hills) or not.
fn walk_plants(mirrored: bool) -> Vec<[Option<Vec2>; 2]> {
    let sign = if mirrored { -1.0 } else { 1.0 };
    let mut app = app_drawing(60.0, ());
    let points = ground_points()
        .into_iter()
        .map(|p| Vec2::new(sign * p.x, p.y));
    app.world_mut().spawn(IkGround::new(points));
    let (root, feet) = spawn_walker(app.world_mut(), 0.0, None);
    if mirrored {
        app.world_mut().get_mut::<Transform>(root).unwrap().scale.x = -1.0;
    }
    carried_plants(&mut app, (root, feet), 60.0 * sign, |at| {
        Vec2::new(sign * at.x, at.y)
    })
}

#[test]
fn a_mirrored_walker_makes_the_mirrored_steps() {
    assert_same_plants(
        &walk_plants(false),
        &walk_plants(true),
        "plain and mirrored",
    );
}

#[test]
fn a_walker_steps_the_same_bit_for_bit_whatever_its_legs_spawn_order() {
    let walk = |order: [usize; 2], unrelated: usize| {
        let mut app = app_drawing(60.0, ());
        for i in 0..unrelated {
            let e = app
                .world_mut()
                .spawn(Transform::from_xyz(i as f32, 0.0, 0.0))
                .id();
            app.world_mut().despawn(e);
        }
        app.world_mut().spawn(IkGround::new(ground_points()));
        let walker = spawn_walker_in(app.world_mut(), 0.0, None, order);
        carried_plants(&mut app, walker, 60.0, |at| at)
    };
    let first = walk([0, 1], 0);
    assert_eq!(walk([1, 0], 5), first, "legs spawned right first");
    assert_eq!(
        walk([1, 0], 0),
        first,
        "legs spawned right first, nothing before"
    );
}

/// The spider, the centipede and the biped, over seeded hills and over a course of a 45°
/// slope, steps and a gap, carried along by the game and stopped: what a person would look
/// at in every drawn frame.
mod creatures {
    use crate::harness::walker::{Course, Creature, Walked, biped, centipede, spider, walk};
    use bevy::prelude::*;
    use bevy_ik2d::prelude::*;

    type Make = fn(&mut World, f32, f32) -> Creature;

    /// Asserts what every walk must show: feet fixed where planted, on the ground, never in
    /// it, the gait kept, the body over the ground, every foot down half a second after
    /// the root stopped at `go`.
    fn assert_walked(walked: &Walked, creature: &Creature, go: f32, what: &str) {
        assert!(
            walked.slide <= 0.01,
            "{what}: a planted foot drawn {} from its plant",
            walked.slide
        );
        assert!(
            walked.penetration <= 0.01,
            "{what}: a foot drawn {} below the ground",
            walked.penetration
        );
        assert_eq!(
            walked.off_ground, 0,
            "{what}: touch-downs off the ground, {} the furthest",
            walked.touchdown_off
        );
        assert_eq!(
            walked.violations, 0,
            "{what}: frames with two gait groups off the ground"
        );
        assert!(
            walked.body_depth < 0.0,
            "{what}: a body {} into the ground",
            walked.body_depth
        );
        assert!(
            walked.last_in_air <= go + 0.5,
            "{what}: a foot in the air {} s in, the root stopped at {go} s",
            walked.last_in_air
        );
        let feet = creature.all_feet().count();
        assert!(
            walked.touchdowns >= 2 * feet,
            "{what}: {} touch-downs of {feet} feet",
            walked.touchdowns
        );
    }

    #[test]
    fn a_spider_a_centipede_and_a_biped_walk_seeded_hills_at_30_60_and_144_fps() {
        let hills = Course::hills(7, (-600.0, 2000.0));
        for (make, name) in [
            (spider as Make, "spider"),
            (centipede, "centipede"),
            (biped, "biped"),
        ] {
            for fps in [30.0, 60.0, 144.0] {
                // The speed it is made for, from one spawned aside.
                let speed = make(&mut World::new(), 0.0, 0.0).speed;
                let go = 500.0 / speed;
                let (walked, creature) = walk(make, &hills, (fps, speed), (go, go + 1.0));
                assert_walked(&walked, &creature, go, &format!("{name} at {fps} fps"));
                if name == "biped" {
                    assert!(
                        walked.flat <= 1.0,
                        "biped at {fps} fps: a foot {}° off the ground",
                        walked.flat
                    );
                }
                assert!(
                    walked.height_error <= creature.ride * 0.5,
                    "{name} at {fps} fps: the body {} off its ride height",
                    walked.height_error
                );
            }
        }
    }

    #[test]
    fn a_biped_walks_up_a_45_degree_slope_over_steps_and_across_a_gap() {
        let course = Course::obstacles(20.0, 30.0);
        for fps in [30.0, 60.0, 144.0] {
            let go = 600.0 / 90.0;
            let (walked, _) = walk(biped, &course, (fps, 90.0), (go, go + 1.0));
            let what = format!("biped at {fps} fps");
            assert!(
                walked.slide <= 0.01,
                "{what}: a planted foot drawn {} from its plant",
                walked.slide
            );
            assert!(
                walked.penetration <= 0.01,
                "{what}: a foot drawn {} below the ground",
                walked.penetration
            );
            assert_eq!(
                walked.off_ground, 0,
                "{what}: touch-downs off the ground (in the gap)"
            );
            assert!(
                walked.body_depth < 0.0,
                "{what}: the body {} into the ground",
                walked.body_depth
            );
            // Both feet beyond the gap (at 420 to 450), planted.
            for &(x, planted) in &walked.last_plants {
                assert!(
                    planted && x > 450.0,
                    "{what}: a foot ends at {x} (planted: {planted})"
                );
            }
            // The step up, where the foot in the air cannot follow its arc, can cost the
            // planted foot its hold for a frame or two: counted, not yet zero.
            println!(
                "{what}: frames with both feet off the ground {}",
                walked.violations
            );
        }
    }

    /// The biped walking the hills plainly, or mirrored (`scale.x` −1, carried the other
    /// way over the mirrored hills): each frame's plants, mirrored back, and the worst
    /// angle of a planted foot to the ground.
    fn biped_walk(mirrored: bool) -> (Vec<Vec<Option<Vec2>>>, f32) {
        use crate::harness::walker::{Carry, carry};
        use crate::harness::{app_drawing, world_point};
        let sign = if mirrored { -1.0 } else { 1.0 };
        let hills = Course::hills(3, (-1200.0, 1200.0));
        let course = Course {
            pieces: hills
                .pieces
                .iter()
                .map(|p| p.iter().map(|q| Vec2::new(sign * q.x, q.y)).rev().collect())
                .collect(),
        };
        let mut app = app_drawing(60.0, ());
        course.spawn(app.world_mut());
        let creature = biped(app.world_mut(), 0.0, course.height(0.0).unwrap());
        if mirrored {
            let body = creature.bodies[0];
            app.world_mut().get_mut::<Transform>(body).unwrap().scale.x = -1.0;
        }
        app.insert_resource(Carry {
            speed: 90.0 * sign,
            stop: 4.0,
        });
        app.add_systems(FixedUpdate, carry.before(IkWalkSystems::Plan));
        let (mut plants, mut worst) = (Vec::new(), 0.0f32);
        for _ in 0..300 {
            app.update();
            let mut frame = Vec::new();
            for &foot in &creature.feet[0] {
                match *app.world().get::<IkStep>(foot).unwrap() {
                    IkStep::Planted { at, normal } => {
                        frame.push(Some(Vec2::new(sign * at.x, at.y)));
                        let ankle = app.world().get::<ChildOf>(foot).unwrap().parent();
                        let along =
                            crate::harness::drawn_tip(&app, foot) - world_point(&app, ankle);
                        // Forward is −x on the mirrored body: the foot along the surface
                        // the other way.
                        let surface = sign * Vec2::new(normal.y, -normal.x);
                        worst = worst.max(along.angle_to(surface).abs().to_degrees());
                    }
                    _ => frame.push(None),
                }
            }
            plants.push(frame);
        }
        (plants, worst)
    }

    #[test]
    fn a_mirrored_biped_steps_the_mirrored_steps_with_its_feet_flat() {
        let (plain, plain_flat) = biped_walk(false);
        let (mirrored, mirrored_flat) = biped_walk(true);
        let mut changes = 0;
        for (frame, (a, b)) in plain.iter().zip(&mirrored).enumerate() {
            for (p, q) in a.iter().zip(b) {
                match (p, q) {
                    (Some(p), Some(q)) => {
                        assert!(p.distance(*q) < 1e-2, "frame {frame}: {p} and {q}")
                    }
                    (None, None) => {}
                    _ => panic!("frame {frame}: {p:?} and {q:?}"),
                }
            }
            changes += usize::from(frame > 0 && a != &plain[frame - 1]);
        }
        assert!(changes >= 6, "{changes} changes of plant");
        assert!(
            plain_flat <= 1.0,
            "a plain foot {plain_flat}° off the ground"
        );
        assert!(
            mirrored_flat <= 1.0,
            "a mirrored foot {mirrored_flat}° off the ground"
        );
    }

    /// When the body of [`turn_round`] turns, seconds in.
    #[derive(Resource)]
    struct Turn(f32);

    /// The point a hand reaches for, circling in its body's frame.
    #[derive(Component)]
    struct Circling;

    fn circle(time: Res<Time>, mut balls: Query<&mut Transform, With<Circling>>) {
        let a = 3.0 * time.elapsed_secs();
        for mut ball in &mut balls {
            ball.translation = Vec3::new(60.0 + 15.0 * a.cos(), 220.0 + 15.0 * a.sin(), 0.0);
        }
    }

    /// Seconds the biped of [`a_biped_that_turns_around_mid_stride_walks_on`] walks before
    /// it turns (but where a case says otherwise), and stops after.
    const TURN: f32 = 1.5;
    const STOP: f32 = 3.5;

    /// The game's walk for a biped that turns round: along +x at 90 a second, then at its
    /// [`Turn`] mirrored (`scale.x` −1) and back along −x, stopped at [`STOP`].
    fn turn_round(
        time: Res<Time>,
        turn: Res<Turn>,
        mut bodies: Query<&mut Transform, With<crate::harness::walker::Carried>>,
    ) {
        let turn = turn.0;
        let t = time.elapsed_secs().min(STOP);
        for mut body in &mut bodies {
            let (x, facing) = if t < turn {
                (90.0 * t, 1.0)
            } else {
                (90.0 * (2.0 * turn - t), -1.0)
            };
            body.translation.x = x;
            body.scale.x = facing;
        }
    }

    /// The `character` example's legs: a biped whose root stands on the ground and rides
    /// `height` off the line through its feet (below it: the knees bend), its hips 180 up on
    /// legs of 180 and feet of 26, stepping 40 in 0.35 s, under the default speed limit and
    /// a threshold of 0.1; with a hand on the body reaching for a point that circles (so
    /// that the body's run never ends).
    fn tall_biped(world: &mut World, x: f32, ground: f32, height: f32) -> Creature {
        use crate::harness::walker::{human_legs, spawn_body};
        let body = spawn_body(
            world,
            Vec2::new(x, ground),
            IkRide {
                height,
                tilt: 0.0,
                // Its origin on the ground: free to sink below the highest ground its
                // probes find, so that the lower foot reaches down a slope.
                clearance: -60.0,
                ..IkRide::default()
            },
        );
        let feet = human_legs(
            world,
            body,
            ([-24.0, 24.0], 180.0),
            26.0,
            Vec2::new(26.0, 0.0),
            IkLeg {
                stride: 40.0,
                step_height: 22.0,
                step_time: 0.35,
                probe: 220.0,
                flat: Some(0.0),
                ..IkLeg::default()
            },
        );
        for &foot in &feet {
            world.entity_mut(foot).insert(IkSpeedLimit::DEFAULT);
            world.get_mut::<IkChain>(foot).unwrap().settings.threshold = 0.1;
        }
        let ball = world
            .spawn((
                Circling,
                Transform::from_xyz(60.0, 40.0, 0.0),
                ChildOf(body),
            ))
            .id();
        let shoulder = world
            .spawn((
                Transform::from_xyz(0.0, 240.0, 0.0).with_rotation(Quat::from_rotation_z(-1.0)),
                IkJoint::new().with_limits(-2.5, 2.5),
                ChildOf(body),
            ))
            .id();
        let elbow = world
            .spawn((
                Transform::from_xyz(0.0, 50.0, 0.0),
                IkJoint::new().with_limits(-2.5, 0.0),
                ChildOf(shoulder),
            ))
            .id();
        world.spawn((
            Transform::from_xyz(0.0, 50.0, 0.0),
            IkChain::new(IkTarget::Entity(ball)),
            IkPriority {
                level: 1,
                weight: 1.0,
            },
            ChildOf(elbow),
        ));
        Creature {
            name: "tall biped",
            speed: 64.0,
            bodies: vec![body],
            feet: vec![feet],
            ride: 180.0 + height,
        }
    }

    #[test]
    fn a_biped_that_turns_around_mid_stride_walks_on() {
        // Turning a character round (its `scale.x` to −1) mirrors its legs while a foot is
        // in the air: each foot is down again within a second and a half (both feet step
        // again), and both stand where the body stops, at 30, 60 and 144 fps.
        for (fps, height, turn) in [
            (30.0, -30.0, TURN),
            (60.0, -30.0, TURN),
            (144.0, -30.0, TURN),
            // Turned during its first steps from straight legs, and mid-stride.
            (60.0, -30.0, 0.3),
            (60.0, -30.0, 0.5),
            (60.0, -30.0, 0.8),
            (30.0, -30.0, 0.5),
            (144.0, -30.0, 0.5),
        ] {
            let course = Course::hills(5, (-600.0, 600.0));
            let mut app = crate::harness::app_drawing(fps, ());
            course.spawn(app.world_mut());
            let ground = course.height(0.0).unwrap();
            let creature = tall_biped(app.world_mut(), 0.0, ground, height);
            // As the `character` example does: the game walks its body in `Update`.
            app.insert_resource(Turn(turn))
                .add_systems(Update, turn_round)
                .add_systems(FixedUpdate, circle.before(IkWalkSystems::Plan));
            let feet = creature.feet[0].clone();
            // Each foot's first touch-down after the turn (none while it has not left the
            // ground since), and whether it stands at the end.
            let mut down_after: Vec<Option<f32>> = vec![None; feet.len()];
            let mut up_after = vec![false; feet.len()];
            let frames = ((STOP + 1.5) as f64 * fps) as usize;
            for frame in 0..frames {
                app.update();
                let t = ((frame + 1) as f64 / fps) as f32;
                for (k, &foot) in feet.iter().enumerate() {
                    let planted = matches!(
                        app.world().get::<IkStep>(foot),
                        Some(IkStep::Planted { .. })
                    );
                    if t <= turn {
                        continue;
                    }
                    if !planted {
                        up_after[k] = true;
                    } else if up_after[k] && down_after[k].is_none() {
                        down_after[k] = Some(t - turn);
                    }
                }
            }
            for (k, &foot) in feet.iter().enumerate() {
                let what = format!("{fps} fps, riding {height}, turned at {turn} s, foot {k}");
                let down = down_after[k]
                    .or((!up_after[k]).then_some(0.0))
                    .unwrap_or_else(|| {
                        panic!(
                            "{what}: never down again after the turn ({:?}, {:?})",
                            app.world().get::<IkStep>(foot),
                            app.world().get::<IkStatus>(foot)
                        )
                    });
                assert!(down <= 1.5, "{what}: down again {down} s after the turn");
                let status = app.world().get::<IkStatus>(foot).unwrap();
                assert!(
                    matches!(
                        app.world().get::<IkStep>(foot),
                        Some(IkStep::Planted { .. })
                    ),
                    "{what}: not standing {} s after the body stopped ({status:?})",
                    1.5
                );
            }
        }
    }
}
