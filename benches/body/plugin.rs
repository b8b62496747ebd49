//! The body bench's plugin rows: whole `app.update()`s of 1 to 1,000 figures tracking, as a
//! game runs them, against the floor: the same world without the IK, its joints turned a
//! little each tick by a plain system.
//!
//! Each figure is the bench's 13 degrees of freedom (`solver::figure::figure`), spawned as
//! the bodies' tests spawn it (`tests/plugin/harness/figure.rs`), elbows and knees straight
//! on their one-way limits: its feet planted where they stand, its hands after goals going
//! round circles of 15 at 15 units a second (one fixed tick of 1/64 s an update). After two
//! seconds to settle, 200 updates each, the two worlds alternating in blocks of 50; medians.

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_ik2d::prelude::*;

use crate::harness::figure;
use crate::updates::{side_by_side, turn_joints};

/// The circle each hand's goal goes round: its centre in the figure's frame (left, right).
const CENTRES: [Vec2; 2] = [Vec2::new(-25.0, 110.0), Vec2::new(25.0, 110.0)];
const RADIUS: f32 = 15.0;
/// Units a second along the circle.
const SPEED: f32 = 15.0;

/// A figure's hand chain and the circle its goal goes round.
#[derive(Component, Clone, Copy)]
struct Hand {
    centre: Vec2,
    phase: f32,
}

/// One figure at `at` (the harness's, as the bodies' tests spawn it: every limb straight),
/// its hands after their circles, its feet planted where they stand.
fn spawn_figure(world: &mut World, at: Vec2, phase: f32) {
    let figure = figure::spawn_figure(world, at, Vec3::ONE, [0, 1, 2, 3]);
    let target = |world: &mut World, chain: Entity, p: Vec2| {
        world.get_mut::<IkChain>(chain).expect("a chain").target = IkTarget::Point(p);
    };
    for (side, (&hand, centre)) in figure.hands.iter().zip(CENTRES).enumerate() {
        world.entity_mut(hand).insert(Hand {
            centre: at + centre,
            phase: phase + side as f32,
        });
        target(world, hand, at + centre);
    }
    for (&foot, x) in figure.feet.iter().zip([-12.0, 12.0]) {
        target(world, foot, at + Vec2::new(x, 0.0));
    }
}

/// The game's part of a tick: each hand's goal a step further round its circle.
fn move_goals(time: Res<Time>, mut hands: Query<(&Hand, &mut IkChain)>) {
    let t = time.elapsed_secs();
    for (hand, mut chain) in &mut hands {
        let a = hand.phase + SPEED / RADIUS * t;
        chain.target = IkTarget::Point(hand.centre + RADIUS * Vec2::from_angle(a));
    }
}

/// An app of `figures` figures, with the IK or (`ik` false) the floor's plain system.
fn app(figures: usize, ik: bool) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin));
    if ik {
        app.add_plugins(IkPlugin::default());
    } else {
        app.add_systems(FixedUpdate, turn_joints);
    }
    app.add_systems(FixedUpdate, move_goals.before(IkSystems::Prepare));
    let step = app.world().resource::<Time<Fixed>>().timestep();
    app.insert_resource(TimeUpdateStrategy::ManualDuration(step));
    for i in 0..figures {
        let at = Vec2::new(300.0 * (i % 40) as f32, 300.0 * (i / 40) as f32);
        spawn_figure(app.world_mut(), at, 0.37 * i as f32);
    }
    app
}

/// The plugin rows, for each count of `figures`.
pub fn rows(figures: &[usize]) {
    println!(
        "plugin: whole updates of figures tracking (hands 15 u/s, feet planted), one fixed tick an update; medians of 200"
    );
    println!(
        "  {:>8} {:>10} {:>10} {:>11} {:>10} {:>12}",
        "figures", "IK ms", "floor ms", "beyond ms", "µs a body", "on target"
    );
    for &n in figures {
        let (mut with, mut floor) = (app(n, true), app(n, false));
        // Two seconds to settle, then side by side.
        let (ik, bare) = side_by_side(&mut with, &mut floor, 128);
        let mut statuses = with.world_mut().query::<&IkStatus>();
        let chains = statuses.iter(with.world()).count();
        let reached = statuses
            .iter(with.world())
            .filter(|s| s.state == IkState::Reached)
            .count();
        println!(
            "  {n:>8} {ik:>10.3} {bare:>10.3} {:>11.3} {:>10.1} {:>7}/{:<5}",
            ik - bare,
            (ik - bare) * 1e3 / n as f64,
            reached,
            chains
        );
    }
}
