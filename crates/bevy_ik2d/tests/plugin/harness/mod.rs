//! What the plugin's tests share: apps on manual time, arms of any size, and reading back
//! what Bevy drew. Through the prelude only, as a game would.

// Each test module, and the benchmarks that include this harness, use part of it.
#![allow(dead_code)]

pub mod figure;
pub mod frames;
pub mod walker;

use std::process::Command;
use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_ik2d::prelude::*;

/// `MinimalPlugins`, `TransformPlugin` and `IkPlugin`, one fixed tick per `app.update()`
/// (manual time of exactly one fixed step), past the first frame (whose time delta is
/// zero: no fixed tick yet).
pub fn create_app() -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, IkPlugin::default()));
    let step = app.world().resource::<Time<Fixed>>().timestep();
    app.insert_resource(TimeUpdateStrategy::ManualDuration(step));
    app.update();
    app
}

/// An app ticking `hz` times a second, one fixed tick per update.
pub fn app_at(hz: f64) -> App {
    app_with(hz, ())
}

/// An app ticking `hz` times a second with `plugins` besides.
pub fn app_with<M>(hz: f64, plugins: impl bevy::app::Plugins<M>) -> App {
    app_solving_in(IkPlugin::default(), hz, plugins)
}

/// An app with `ik`, one frame (and one fixed tick) of `1 / hz` seconds per update, past
/// the first frame.
pub fn app_solving_in<M>(ik: IkPlugin, hz: f64, plugins: impl bevy::app::Plugins<M>) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, ik));
    app.add_plugins(plugins);
    app.insert_resource(Time::<Fixed>::from_hz(hz));
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / hz,
    )));
    // The first frame's time delta is zero: no fixed tick yet.
    app.update();
    app
}

/// An app with `ik`, frames of `1 / fps` seconds over the default 64 Hz fixed clock (zero,
/// one or more ticks a frame); not updated yet.
pub fn app_framed(ik: IkPlugin, fps: f64) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, ik));
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / fps,
    )));
    app
}

/// [`app_framed`] with `IkPlugin::default()` and `plugins`, past the first frame.
pub fn app_drawing<M>(fps: f64, plugins: impl bevy::app::Plugins<M>) -> App {
    let mut app = app_framed(IkPlugin::default(), fps);
    app.add_plugins(plugins);
    app.update();
    app
}

/// `MinimalPlugins` (their task pools of the [`threads_asked`], one without), `TransformPlugin`
/// and `IkPlugin`, each `app.update()` `frame` long, past the first frame: an app whose
/// results a test compares across thread counts.
pub fn app_in_threads_asked(frame: Duration) -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins.set(TaskPoolPlugin {
            task_pool_options: TaskPoolOptions::with_num_threads(threads_asked().unwrap_or(1)),
        }),
        TransformPlugin,
        IkPlugin::default(),
    ));
    app.insert_resource(TimeUpdateStrategy::ManualDuration(frame));
    app.update();
    app
}

/// Runs `updates` updates.
pub fn tick(app: &mut App, updates: usize) {
    for _ in 0..updates {
        app.update();
    }
}

/// An arm pointing straight up at rest: its root joint at `at` (under `parent`, if any),
/// each link `links[i]` long, every joint within `±limit` rad, and a hand of length `hand`
/// past the last joint, which carries the chain ([`IkChain::offset`] up the last link).
#[derive(Clone, Debug)]
pub struct Arm {
    pub parent: Option<Entity>,
    pub at: Vec2,
    /// The links between the joints, world units: one fewer than the joints.
    pub links: Vec<f32>,
    /// The end effector's distance up the last joint, world units.
    pub hand: f32,
    /// Each joint's limit either way, radians.
    pub limit: f32,
}

/// An arm's entities.
#[derive(Clone, Debug)]
pub struct ArmParts {
    /// The joints, root first.
    pub joints: Vec<Entity>,
    /// The chain's entity: the last joint.
    pub chain: Entity,
}

impl Arm {
    /// An arm at the origin of the world with these links and hand, joints within ±2.5 rad.
    pub fn new(links: &[f32], hand: f32) -> Self {
        Self {
            parent: None,
            at: Vec2::ZERO,
            links: links.to_vec(),
            hand,
            limit: 2.5,
        }
    }

    pub fn at(self, at: Vec2) -> Self {
        Self { at, ..self }
    }

    pub fn under(self, parent: Option<Entity>) -> Self {
        Self { parent, ..self }
    }

    pub fn limit(self, limit: f32) -> Self {
        Self { limit, ..self }
    }

    /// Spawns the joints root first, then puts the chain on the last one.
    pub fn spawn(&self, world: &mut World, target: IkTarget) -> ArmParts {
        let mut joints = Vec::with_capacity(self.links.len() + 1);
        let places = std::iter::once(self.at.extend(0.0))
            .chain(self.links.iter().map(|&l| Vec3::new(0.0, l, 0.0)));
        for place in places {
            let mut joint = world.spawn((
                IkJoint::new().with_limits(-self.limit, self.limit),
                Transform::from_translation(place),
            ));
            if let Some(parent) = joints.last().copied().or(self.parent) {
                joint.insert(ChildOf(parent));
            }
            joints.push(joint.id());
        }
        let chain = *joints.last().expect("an arm has a joint");
        world
            .entity_mut(chain)
            .insert(IkChain::new(target).with_offset(Vec2::new(0.0, self.hand)));
        ArmParts { joints, chain }
    }
}

pub fn status(app: &App, chain: Entity) -> IkStatus {
    app.world()
        .get::<IkStatus>(chain)
        .expect("a status")
        .clone()
}

/// The joints' angles, radians, in the order given.
pub fn angles(app: &App, joints: &[Entity]) -> Vec<f32> {
    joints
        .iter()
        .map(|&e| app.world().get::<IkJoint>(e).expect("a joint").angle)
        .collect()
}

pub fn chain_mut(app: &mut App, chain: Entity) -> Mut<'_, IkChain> {
    app.world_mut().get_mut::<IkChain>(chain).expect("a chain")
}

pub fn set_target(app: &mut App, chain: Entity, target: IkTarget) {
    chain_mut(app, chain).target = target;
}

/// Puts goal components (`IkAim`, `IkBend`, `IkSpeedLimit`, `IkWeight`, ...) on a chain.
pub fn put(app: &mut App, chain: Entity, goals: impl Bundle) {
    app.world_mut().entity_mut(chain).insert(goals);
}

/// The end effector as Bevy draws it: the chain entity's propagated transform applied to
/// its offset.
pub fn drawn_tip(app: &App, chain: Entity) -> Vec2 {
    let offset = app.world().get::<IkChain>(chain).unwrap().offset;
    let global = app.world().get::<GlobalTransform>(chain).unwrap();
    global.transform_point(offset.extend(0.0)).truncate()
}

/// An entity's world position as Bevy propagated it.
pub fn world_point(app: &App, e: Entity) -> Vec2 {
    app.world()
        .get::<GlobalTransform>(e)
        .unwrap()
        .translation()
        .truncate()
}

/// A small deterministic generator: the same sequence from the same seed, on any machine.
pub struct Lcg(pub u64);

impl Lcg {
    /// The next value in [0, 1).
    pub fn next(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }

    /// The next value in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next()
    }
}

/// The variable that tells a test run by [`in_a_process_with_threads`] its thread count.
const THREADS: &str = "BEVY_IK2D_TEST_THREADS";

/// In a process [`in_a_process_with_threads`] started: the thread count its task pools are
/// to have.
pub fn threads_asked() -> Option<usize> {
    std::env::var(THREADS).ok().and_then(|v| v.parse().ok())
}

/// Runs the test `name` (its path in this binary) alone in a new process of this test
/// binary, told to make its task pools of `threads` threads, and returns what it printed
/// after `bits ` (the test harness may print the test's name before it, on the same line). Bevy's task pools are global, made once a process by the first app that
/// asks for them, so this is how a test compares thread counts.
pub fn in_a_process_with_threads(name: &str, threads: usize) -> String {
    let out = Command::new(std::env::current_exe().expect("the test binary"))
        .args([name, "--exact", "--nocapture", "--test-threads", "1"])
        .env(THREADS, threads.to_string())
        .output()
        .expect("the test binary runs again");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{name} with {threads} threads failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
        .lines()
        .find_map(|l| l.split_once("bits ").map(|(_, bits)| bits))
        .unwrap_or_else(|| panic!("{name} with {threads} threads printed no bits:\n{stdout}"))
        .to_owned()
}
