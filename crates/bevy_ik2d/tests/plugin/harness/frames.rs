//! The drawn-frame scenes the test ([`crate::drawn`]) and the benchmarks (`benches/drawn.rs`,
//! and the workspace's `benches/crowd.rs`) share: a game moving things the way games do, with frames of its
//! own rate over the default 64 Hz fixed clock, through the prelude only. Lengths are
//! pixels (world units).

use std::time::Instant;

use bevy::prelude::*;
use bevy_ik2d::prelude::*;

use super::{Arm, app_framed, drawn_tip, world_point};

pub const FRAME_RATES: [f64; 3] = [30.0, 60.0, 144.0];
pub const WARM_UP_S: f64 = 0.5;
pub const MEASURED_S: f64 = 3.0;
const CURSOR_SPEED: f32 = 120.0;
const WALK_SPEED: f32 = 90.0;
pub const THRESHOLD: f32 = 0.001;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Case {
    Cursor,
    Fixed,
    FixedAfter,
    Walking,
    Sword,
    Update,
}

impl Case {
    pub const ALL: [Self; 6] = [
        Self::Cursor,
        Self::Fixed,
        Self::FixedAfter,
        Self::Walking,
        Self::Sword,
        Self::Update,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::Cursor => "cursor",
            Self::Fixed => "fixed",
            Self::FixedAfter => "fixed after",
            Self::Walking => "walking",
            Self::Sword => "sword",
            Self::Update => "update",
        }
    }
}

/// The ball a hand follows, moved round a circle at [`CURSOR_SPEED`].
#[derive(Component)]
pub struct Ball {
    centre: Vec2,
    radius: f32,
}

/// The walking body, and its planted foot's chain.
#[derive(Component)]
struct Body;

#[derive(Component)]
struct Foot;

/// What a case measures: this chain's drawn end effector against this entity or point.
#[derive(Resource)]
pub struct Measured {
    pub chain: Entity,
    target: Option<Entity>,
}

pub fn move_ball(time: Res<Time>, mut balls: Query<(&Ball, &mut Transform)>) {
    let t = time.elapsed_secs();
    for (ball, mut transform) in &mut balls {
        let angle = t * CURSOR_SPEED / ball.radius;
        let p = ball.centre + ball.radius * Vec2::from_angle(angle);
        transform.translation = p.extend(0.0);
    }
}

fn walk(time: Res<Time>, mut bodies: Query<&mut Transform, With<Body>>) {
    for mut body in &mut bodies {
        body.translation.x = time.elapsed_secs() * WALK_SPEED;
    }
}

/// A stride ahead once the planted foot falls 60 px behind the hip.
fn plant(bodies: Query<&Transform, With<Body>>, mut feet: Query<&mut IkChain, With<Foot>>) {
    let Ok(body) = bodies.single() else {
        return;
    };
    for mut chain in &mut feet {
        if let IkTarget::Point(p) = chain.target
            && body.translation.x - p.x > 60.0
        {
            chain.target = IkTarget::Point(Vec2::new(body.translation.x + 60.0, p.y));
        }
    }
}

/// A ball on a circle of 60 px round `at + (40, 120)`, within reach of an arm at `at`.
pub fn spawn_ball(world: &mut World, at: Vec2) -> Entity {
    let centre = at + Vec2::new(40.0, 120.0);
    world
        .spawn((
            Ball {
                centre,
                radius: 60.0,
            },
            Transform::from_translation((centre + Vec2::new(60.0, 0.0)).extend(0.0)),
        ))
        .id()
}

/// A three-joint arm under `parent` at `at`, links 100 and 80 and a hand of 50 (reach 230),
/// pointing up at rest, each joint within ±2.8 rad; returns its chain (the wrist).
pub fn spawn_arm(world: &mut World, parent: Option<Entity>, at: Vec2, target: IkTarget) -> Entity {
    Arm::new(&[100.0, 80.0], 50.0)
        .at(at)
        .under(parent)
        .limit(2.8)
        .spawn(world, target)
        .chain
}

pub fn app_for(case: Case, fps: f64) -> App {
    let ik = if case == Case::Update {
        IkPlugin::new(Update)
    } else {
        IkPlugin::default()
    };
    let mut app = app_framed(ik, fps);
    let world = app.world_mut();
    let measured = match case {
        Case::Cursor | Case::Fixed | Case::FixedAfter | Case::Update => {
            let ball = spawn_ball(world, Vec2::ZERO);
            let chain = spawn_arm(world, None, Vec2::ZERO, IkTarget::Entity(ball));
            Measured {
                chain,
                target: Some(ball),
            }
        }
        Case::Walking => {
            let body = world
                .spawn((Body, Transform::from_xyz(0.0, 200.0, 0.0)))
                .id();
            // The leg hangs from the hip: its rest pose points up, so it is turned down.
            let hip = world
                .spawn((
                    Transform::from_rotation(Quat::from_rotation_z(std::f32::consts::PI)),
                    ChildOf(body),
                ))
                .id();
            let chain = spawn_arm(
                world,
                Some(hip),
                Vec2::ZERO,
                IkTarget::Point(Vec2::new(30.0, 0.0)),
            );
            world.entity_mut(chain).insert(Foot);
            Measured {
                chain,
                target: None,
            }
        }
        Case::Sword => {
            let ball = spawn_ball(world, Vec2::ZERO);
            let main = spawn_arm(world, None, Vec2::ZERO, IkTarget::Entity(ball));
            let sword = world
                .spawn((Transform::from_xyz(0.0, 50.0, 0.0), ChildOf(main)))
                .id();
            let grip = world
                .spawn((Transform::from_xyz(0.0, -30.0, 0.0), ChildOf(sword)))
                .id();
            let off = spawn_arm(world, None, Vec2::new(60.0, 0.0), IkTarget::Entity(grip));
            Measured {
                chain: off,
                target: Some(grip),
            }
        }
    };
    app.insert_resource(measured);
    match case {
        Case::Cursor | Case::Sword | Case::Update => {
            app.add_systems(Update, move_ball);
        }
        Case::Fixed => {
            app.add_systems(FixedUpdate, move_ball.before(IkSystems::Prepare));
        }
        Case::FixedAfter => {
            app.add_systems(FixedUpdate, move_ball.after(IkSystems::Solve));
        }
        Case::Walking => {
            app.add_systems(Update, (walk, plant).chain());
        }
    }
    app
}

/// A crowd of `n` cursor-case arms side by side, each after its own ball moved in `Update`,
/// at `fps` frames a second over the 64 Hz fixed clock.
pub fn crowd_app(n: usize, fps: f64) -> App {
    let mut app = app_framed(IkPlugin::default(), fps);
    let world = app.world_mut();
    for k in 0..n {
        let at = Vec2::new(500.0 * (k % 100) as f32, 500.0 * (k / 100) as f32);
        let ball = spawn_ball(world, at);
        spawn_arm(world, None, at, IkTarget::Entity(ball));
    }
    app.add_systems(Update, move_ball);
    app
}

/// What a frame drew of the measured chain.
pub struct Frame {
    /// The drawn end effector's distance from its target as it stands in this frame.
    pub error: f32,
    /// The chain's status said `Reached`.
    pub reached: bool,
    /// The chain's status said its speed limit held it back.
    pub speed_limited: bool,
    /// Its joints' angles, root first.
    pub angles: Vec<f32>,
}

/// What the frame just drawn shows of the measured chain.
pub fn measure(app: &App) -> Frame {
    let measured = app.world().resource::<Measured>();
    let chain = app.world().get::<IkChain>(measured.chain).unwrap();
    let tip = drawn_tip(app, measured.chain);
    let target = match (measured.target, chain.target) {
        (Some(e), _) => world_point(app, e),
        (None, IkTarget::Point(p)) => p,
        _ => unreachable!("every case has a target"),
    };
    let status = app.world().get::<IkStatus>(measured.chain).unwrap();
    let solver = app.world().get::<IkChainSolver>(measured.chain).unwrap();
    let angles = solver
        .joints()
        .iter()
        .map(|&e| app.world().get::<IkJoint>(e).unwrap().angle)
        .collect();
    Frame {
        error: tip.distance(target),
        reached: status.state == IkState::Reached,
        speed_limited: status.speed_limited,
        angles,
    }
}

/// Instants at the plugin's set boundaries in the last frame: before Prepare, after
/// Solve, before Frame, after Display.
#[derive(Resource, Default)]
struct Stamps([Option<Instant>; 4]);

fn stamp<const K: usize>(mut stamps: ResMut<Stamps>) {
    stamps.0[K] = Some(Instant::now());
}

fn span(stamps: &Stamps, a: usize, b: usize) -> Option<f64> {
    Some(
        stamps.0[b]?
            .saturating_duration_since(stamps.0[a]?)
            .as_secs_f64()
            * 1e3,
    )
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The crowd's tick and frame times, ms, medians over `frames` frames; `still` stops the
/// balls after the warm-up, so that every chain comes to rest.
pub fn crowd_costs(n: usize, fps: f64, frames: usize, still: bool) -> (f64, f64) {
    let mut app = crowd_app(n, fps);
    app.init_resource::<Stamps>();
    app.add_systems(
        FixedUpdate,
        (
            stamp::<0>.before(IkSystems::Prepare),
            stamp::<1>.after(IkSystems::Solve),
        ),
    )
    .add_systems(
        PostUpdate,
        (
            stamp::<2>.before(IkSystems::Frame),
            stamp::<3>
                .after(IkSystems::Display)
                .before(TransformSystems::Propagate),
        ),
    );
    for _ in 0..(fps as usize) {
        app.update();
    }
    if still {
        let world = app.world_mut();
        let mut balls = world.query_filtered::<Entity, With<Ball>>();
        let balls: Vec<Entity> = balls.iter(world).collect();
        for ball in balls {
            world.entity_mut(ball).remove::<Ball>();
        }
        for _ in 0..(fps as usize) {
            app.update();
        }
    }
    let (mut ticks, mut shown) = (Vec::new(), Vec::new());
    for _ in 0..frames {
        app.world_mut().resource_mut::<Stamps>().0 = [None; 4];
        app.update();
        let stamps = app.world().resource::<Stamps>();
        if let Some(t) = span(stamps, 0, 1) {
            ticks.push(t);
        }
        if let Some(f) = span(stamps, 2, 3) {
            shown.push(f);
        }
    }
    (median(ticks), median(shown))
}

/// Prints the frame step's cost for each count of arms at 60 fps over 64 Hz, tracking and
/// sleeping.
pub fn print_frame_costs(counts: &[usize]) {
    println!(
        "the frame step: three-joint arms after their own balls (moved in Update) at 60 fps over 64 Hz, ms (medians of 120 frames; {} logical CPUs)",
        std::thread::available_parallelism().map_or(1, |p| p.get())
    );
    println!(
        "  {:<10} {:>8} {:>12} {:>18}",
        "case", "arms", "a tick", "a frame's step"
    );
    for &n in counts {
        for (name, still) in [("tracking", false), ("sleeping", true)] {
            let (tick, frame) = crowd_costs(n, 60.0, 120, still);
            println!("  {name:<10} {n:>8} {tick:>12.3} {frame:>18.3}");
        }
    }
}
