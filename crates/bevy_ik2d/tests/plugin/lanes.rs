//! Crowds in SIMD lanes, as a game meets them, through the prelude only: a crowd with
//! [`IkLanes`] on, or chosen shape by shape ([`IkLaneMode::Auto`]), draws the frames it
//! draws with them off, and chains despawned, spawned, retuned or given goals the lanes do
//! not run keep solving correctly.

use bevy::prelude::*;
use bevy_ik2d::prelude::*;

use crate::harness::{Arm, Lcg, app_framed};

/// Chains in each crowd: 260 of each shape, more than a shard of lanes holds.
const ARMS: usize = 780;

/// A target that goes round a circle of `radius` about `centre`, moved each fixed tick
/// before the IK.
#[derive(Component)]
struct Orbit {
    centre: Vec2,
    radius: f32,
    speed: f32,
}

fn orbit(time: Res<Time>, mut targets: Query<(&Orbit, &mut Transform)>) {
    let t = time.elapsed_secs();
    for (orbit, mut transform) in &mut targets {
        let p = orbit.centre + orbit.radius * Vec2::from_angle(t * orbit.speed);
        transform.translation = p.extend(0.0);
    }
}

/// An arm of `joints` joints at `at` (under `body`, if any), pointing up at rest, links of
/// 60 and a hand of 40, each joint limited to `±limit`; returns its chain (the last joint).
fn spawn_arm(
    world: &mut World,
    body: Option<Entity>,
    at: Vec2,
    joints: usize,
    limit: f32,
    target: IkTarget,
) -> Entity {
    Arm::new(&vec![60.0; joints - 1], 40.0)
        .at(at)
        .under(body)
        .limit(limit)
        .spawn(world, target)
        .chain
}

/// The end of an arm of `joints` joints at `at` (as [`spawn_arm`] makes it) turned to a
/// random pose within 90 % of its limits: a point it reaches.
fn reachable_point(at: Vec2, joints: usize, limit: f32, rng: &mut Lcg) -> Vec2 {
    let (mut p, mut heading) = (at, 0.0);
    for i in 0..joints {
        heading += rng.range(-0.9 * limit, 0.9 * limit);
        let length = if i + 1 == joints { 40.0 } else { 60.0 };
        p += length * Vec2::new(-f32::sin(heading), f32::cos(heading));
    }
    p
}

/// Where arm `k` of the grid stands, its joints, and its reach.
fn arm_at(k: usize) -> (Vec2, usize, f32) {
    let joints = 3 + k % 3;
    let at = Vec2::new(600.0 * (k % 12) as f32, 600.0 * (k / 12) as f32);
    (at, joints, 60.0 * (joints - 1) as f32 + 40.0)
}

/// The joint limit of every arm of the grid, as [`crowd`] gives them.
fn limit_of(k: usize) -> f32 {
    0.6 + 2.2 * ((k * 37 % 97) as f32 / 96.0)
}

/// `ARMS` arms of 3, 4 and 5 joints in a grid: a third after an orbiting target, the rest
/// after fixed points within reach, beyond it, and where their limits make the first
/// attempt fall short (a search); a third under bodies of their own, turned, half of those
/// mirrored; a few with a bend, which the lanes do not run.
fn crowd(lanes: IkLanes) -> (App, Vec<Entity>) {
    // Frames at 60 a second over the 64 Hz fixed clock.
    let mut app = app_framed(IkPlugin::default(), 60.0);
    app.insert_resource(lanes);
    app.add_systems(FixedUpdate, orbit.before(IkSystems::Prepare));
    let mut rng = Lcg(7);
    let world = app.world_mut();
    let chains = (0..ARMS)
        .map(|k| {
            let (at, joints, reach) = arm_at(k);
            let limit = limit_of(k);
            let angle = rng.range(-3.1, 3.1);
            let direction = Vec2::from_angle(angle);
            let target = match k % 6 {
                0 | 3 => {
                    let ball = world
                        .spawn((
                            Orbit {
                                centre: at + direction * reach * 0.4,
                                radius: reach * 0.3,
                                speed: rng.range(0.5, 2.0),
                            },
                            Transform::from_translation((at + direction * reach).extend(0.0)),
                        ))
                        .id();
                    IkTarget::Entity(ball)
                }
                1 => IkTarget::Point(reachable_point(at, joints, limit, &mut rng)),
                2 => IkTarget::Point(at + direction * reach * rng.range(1.05, 1.6)),
                // Down and behind: tight limits leave the first attempt short.
                _ => IkTarget::Point(at + Vec2::new(rng.range(-0.5, 0.5), -0.6) * reach),
            };
            // Some under a body of their own, turned, and every other one of those mirrored.
            let body = (k % 6 == 0 || k % 6 == 4).then(|| {
                let turn = Quat::from_rotation_z(0.3 + 0.01 * k as f32);
                let scale = if k % 12 < 6 {
                    Vec3::new(-1.0, 1.0, 1.0)
                } else {
                    Vec3::ONE
                };
                world
                    .spawn(
                        Transform::from_translation(at.extend(0.0))
                            .with_rotation(turn)
                            .with_scale(scale),
                    )
                    .id()
            });
            let base = if body.is_some() { Vec2::ZERO } else { at };
            let chain = spawn_arm(world, body, base, joints, limit, target);
            if k % 16 == 5 {
                world.entity_mut(chain).insert(IkBend::Clockwise);
            }
            chain
        })
        .collect();
    (app, chains)
}

/// What a frame drew of a chain: its end effector's `GlobalTransform`, and its status.
#[derive(Debug, Clone, PartialEq)]
struct Drawn {
    tip: Vec3,
    state: IkState,
    iterations: u32,
    restarts: u32,
    distance: f32,
}

fn drawn(app: &App, chain: Entity) -> Drawn {
    let world = app.world();
    let offset = world.get::<IkChain>(chain).unwrap().offset;
    let tip = world
        .get::<GlobalTransform>(chain)
        .unwrap()
        .transform_point(offset.extend(0.0));
    let status = world.get::<IkStatus>(chain).unwrap();
    Drawn {
        tip,
        state: status.state,
        iterations: status.iterations,
        restarts: status.restarts,
        distance: status.distance,
    }
}

fn in_lanes(app: &App, chains: &[Entity]) -> usize {
    chains
        .iter()
        .filter(|&&c| {
            app.world()
                .get::<IkChainSolver>(c)
                .is_some_and(IkChainSolver::in_lanes)
        })
        .count()
}

/// Lanes run the single-chain solver's iterations bit for bit, and hand a run that would
/// restart from other poses over to it where it would restart, so a crowd draws the same
/// frames with them as without: every chain's drawn end effector and status, in every
/// frame, are the same, bit for bit. So it does with the lanes chosen shape by shape: at a
/// crowd the orbiting shape's runs reach at every tick (they go in lanes), and at one they
/// never reach (each chain's first run goes in lanes, the rest on their own while their
/// lanes may still be moving).
#[test]
fn a_crowd_in_lanes_draws_the_frames_it_draws_one_chain_at_a_time() {
    let auto = |crowd| IkLanes {
        mode: IkLaneMode::Auto,
        crowd,
    };
    for lanes in [IkLanes::ON, auto(100), auto(ARMS as u32)] {
        let (mut laned, chains) = crowd(lanes);
        let (mut alone, same) = crowd(IkLanes::OFF);
        assert_eq!(chains, same);
        // The orbiting third (a shape of its own, but for the bent ones), which starts a run
        // at every tick.
        let orbiting: Vec<Entity> = (0..ARMS)
            .filter(|&k| k % 3 == 0 && k % 16 != 5)
            .map(|k| chains[k])
            .collect();
        let mut most_in_lanes = 0;
        let mut least_in_lanes = ARMS;
        let mut restarted = vec![false; ARMS];
        for frame in 0..240 {
            laned.update();
            alone.update();
            most_in_lanes = most_in_lanes.max(in_lanes(&laned, &chains));
            if frame >= 60 {
                least_in_lanes = least_in_lanes.min(in_lanes(&laned, &orbiting));
            }
            assert_eq!(
                in_lanes(&alone, &chains),
                0,
                "lanes off, yet a run in lanes"
            );
            for (k, &chain) in chains.iter().enumerate() {
                let (a, b) = (drawn(&laned, chain), drawn(&alone, chain));
                assert_eq!(a, b, "{lanes:?}: arm {k}, frame {frame}: in lanes vs alone");
                restarted[k] |= a.restarts > 0;
            }
        }
        // Not a vacuous match: most chains ran in lanes, and some were handed over.
        assert!(
            most_in_lanes * 2 > ARMS,
            "{lanes:?}: at most {most_in_lanes} of {ARMS} chains in lanes"
        );
        let searched = restarted.iter().filter(|&&r| r).count();
        assert!(
            searched >= 20,
            "{searched} restarted: the hand-over is untested"
        );
        // The orbiting chains run in lanes while their shape's crowd is reached, on their
        // own where it never is.
        if lanes.mode == IkLaneMode::Auto && lanes.crowd as usize > orbiting.len() {
            assert_eq!(
                least_in_lanes, 0,
                "{lanes:?}: orbiting chains left in lanes"
            );
        } else {
            // All but the runs handed over to a search of their own.
            assert!(
                least_in_lanes * 2 >= orbiting.len(),
                "{lanes:?}: {least_in_lanes} of {} orbiting chains in lanes at the least",
                orbiting.len()
            );
        }
        for (k, &chain) in chains.iter().enumerate() {
            let fixed = k % 6 != 0 && k % 6 != 3;
            if fixed {
                let end = drawn(&laned, chain);
                assert!(end.state.is_finished(), "arm {k}: {end:?}");
            }
        }
    }
}

/// A crowd in lanes through what a game does to it: chains despawned mid-run and new ones
/// spawned in their slots, a chain's budget and method changed mid-run, a bend added
/// (which takes it out of the lanes), lanes switched off and on. Every chain after a
/// reachable fixed target ends `Reached`, its drawn end effector on the target.
#[test]
fn a_crowd_in_lanes_keeps_solving_through_despawns_edits_and_switches() {
    let (mut app, mut chains) = crowd(IkLanes::ON);
    let mut rng = Lcg(11);
    let reachable = |k: usize| k % 6 == 1;
    let target_of =
        |app: &App, chain: Entity| match app.world().get::<IkChain>(chain).unwrap().target {
            IkTarget::Point(p) => p,
            _ => unreachable!(),
        };
    for frame in 0..360 {
        match frame {
            // Mid-run: despawn an arm of each shape; spawn new ones, which take free slots.
            3 => {
                for k in [7, 13, 19] {
                    app.world_mut().entity_mut(chains[k]).despawn();
                }
            }
            4 => {
                for k in [7, 13, 19] {
                    let (at, joints, _) = arm_at(k);
                    let target = reachable_point(at, joints, limit_of(k), &mut rng);
                    let target = IkTarget::Point(target);
                    chains[k] = spawn_arm(app.world_mut(), None, at, joints, limit_of(k), target);
                }
            }
            // Mid-run: a new budget, another method, a bend.
            5 => {
                let world = app.world_mut();
                world
                    .get_mut::<IkChain>(chains[25])
                    .unwrap()
                    .iterations_per_tick = 1;
                world
                    .get_mut::<IkChain>(chains[31])
                    .unwrap()
                    .settings
                    .method = Method::Ccd;
                world
                    .entity_mut(chains[37])
                    .insert(IkBend::CounterClockwise);
            }
            60 => app.world_mut().resource_mut::<IkLanes>().mode = IkLaneMode::Off,
            // Each arm after a fixed point gets a new one, so that runs start again.
            61 | 120 => {
                for k in (0..ARMS).filter(|&k| reachable(k)) {
                    let (at, joints, _) = arm_at(k);
                    let target = reachable_point(at, joints, limit_of(k), &mut rng);
                    app.world_mut()
                        .get_mut::<IkChain>(chains[k])
                        .unwrap()
                        .target = IkTarget::Point(target);
                }
            }
            100 => app.world_mut().resource_mut::<IkLanes>().mode = IkLaneMode::On,
            _ => {}
        }
        app.update();
    }
    let mut checked = 0;
    // Arms 31 (now `ccd`) and 37 (now bent one way) may find no pose on their targets: they
    // are checked below for what they say instead.
    let checked_arms =
        (0..ARMS).filter(|&k| (reachable(k) && k != 31 && k != 37) || [7, 13, 19].contains(&k));
    for k in checked_arms {
        let chain = chains[k];
        let status = app.world().get::<IkStatus>(chain).unwrap().clone();
        assert_eq!(status.state, IkState::Reached, "arm {k}: {status:?}");
        let tip = drawn(&app, chain).tip.truncate();
        let error = tip.distance(target_of(&app, chain));
        // The chain's threshold (1 px by default) and f32 rounding through the hierarchy.
        assert!(
            error <= 1.0 + 1e-2,
            "arm {k}: drawn {error} px off its target"
        );
        checked += 1;
    }
    assert!(checked >= 16, "{checked} checked");
    // The edited chains solve on: each has a status that is not invalid, and the bent one
    // and the one under another method are out of the lanes.
    for k in [25, 31, 37] {
        let status = app.world().get::<IkStatus>(chains[k]).unwrap();
        assert!(status.invalid().is_none(), "arm {k}: {status:?}");
    }
    for k in [31, 37] {
        let solver = app.world().get::<IkChainSolver>(chains[k]).unwrap();
        assert!(!solver.in_lanes(), "arm {k} in lanes");
    }
    assert!(
        in_lanes(&app, &chains) > 0,
        "no chain in lanes after switching them on"
    );
}

/// The arms of [`jumping_and_drifting`] and where their targets go.
#[derive(Resource)]
struct Jumping {
    arms: Vec<(Vec2, Entity)>,
    rng: Lcg,
    tick: usize,
}

/// Each arm's target a little further, or (every 40th time) jumped to a new reachable
/// point.
fn jump_and_drift(mut jumping: ResMut<Jumping>, mut chains: Query<&mut IkChain>) {
    let Jumping { arms, rng, tick } = &mut *jumping;
    for (k, &(at, chain)) in arms.iter().enumerate() {
        let mut chain = chains.get_mut(chain).expect("an arm's chain");
        let IkTarget::Point(p) = chain.target else {
            unreachable!("the arms go after points")
        };
        chain.target = IkTarget::Point(if *tick % 40 == 39 {
            reachable_point(at, 4, 2.0, rng)
        } else {
            p + 0.7 * Vec2::from_angle(0.05 * *tick as f32 + k as f32)
        });
    }
    *tick += 1;
}

/// Every joint's angle of `n` arms of one shape (four joints, ±2 rad), one fixed tick an
/// update, after targets that jump to a new reachable point every 40 ticks and drift a
/// little every tick between, moved in `FixedUpdate` before the IK or (`in_update`) in
/// `Update`, after the tick and before the frame; with the lanes on or off: the angles'
/// bits, update by update.
fn jumping_and_drifting(
    n: usize,
    (lanes, in_update): (IkLanes, bool),
    ticks: usize,
) -> Vec<Vec<u32>> {
    let mut app = crate::harness::create_app();
    app.insert_resource(lanes);
    let mut rng = Lcg(0x5eed + n as u64);
    let arms: Vec<_> = (0..n)
        .map(|k| {
            let at = Vec2::new(400.0 * (k % 10) as f32, 400.0 * (k / 10) as f32);
            let target = reachable_point(at, 4, 2.0, &mut rng);
            let parts = Arm::new(&[60.0; 3], 40.0)
                .at(at)
                .limit(2.0)
                .spawn(app.world_mut(), IkTarget::Point(target));
            (at, parts)
        })
        .collect();
    app.insert_resource(Jumping {
        arms: arms.iter().map(|(at, parts)| (*at, parts.chain)).collect(),
        rng,
        tick: 0,
    });
    if in_update {
        app.add_systems(Update, jump_and_drift);
    } else {
        app.add_systems(FixedUpdate, jump_and_drift.before(IkSystems::Prepare));
    }
    (0..ticks)
        .map(|_| {
            app.update();
            arms.iter()
                .flat_map(|(_, parts)| crate::harness::angles(&app, &parts.joints))
                .map(f32::to_bits)
                .collect()
        })
        .collect()
}

/// The same game with the lanes on and off gives the same angles, bit for bit, update by
/// update, whatever block of lanes each chain falls in (1 to 100 arms of one shape: a
/// partial block, one full, one and one more, several), with the targets moved before the
/// tick or between the tick and the frame.
#[test]
fn the_same_game_gives_the_same_angles_bit_for_bit_with_the_lanes_on_and_off() {
    for in_update in [false, true] {
        for n in [1, 2, 3, 4, 5, 8, 9, 16, 17, 33, 100] {
            let ticks = if n > 20 { 120 } else { 200 };
            let off = jumping_and_drifting(n, (IkLanes::OFF, in_update), ticks);
            // Always in lanes; chosen at a crowd that every tick's starts reach, and at one
            // that they never reach (every arm's first run in lanes, the rest alone).
            let auto = |crowd| IkLanes {
                mode: IkLaneMode::Auto,
                crowd,
            };
            for lanes in [IkLanes::ON, auto(n as u32), auto(n as u32 + 1)] {
                let on = jumping_and_drifting(n, (lanes, in_update), ticks);
                for (tick, (a, b)) in on.iter().zip(&off).enumerate() {
                    if let Some(i) = (0..a.len()).find(|&i| a[i] != b[i]) {
                        panic!(
                            "{n} arms (moved in Update: {in_update}, {lanes:?}), update {tick}: \
                             arm {}, joint {}: {} with the lanes, {} without",
                            i / 4,
                            i % 4,
                            f32::from_bits(a[i]),
                            f32::from_bits(b[i])
                        );
                    }
                }
            }
        }
    }
}
