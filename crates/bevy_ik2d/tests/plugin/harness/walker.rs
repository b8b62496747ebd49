//! Creatures that walk, as the walking tests and `cargo bench --bench walk` spawn them: a
//! spider of eight legs, a centipede of twelve two-legged segments and a biped with flat
//! feet, every leg straight at spawn; courses of polyline ground (seeded hills, and one of a
//! 45° slope, steps and a gap); the game's part (the roots carried along at a speed, then
//! stopped); and what a person would look at in each drawn frame, measured from the
//! `GlobalTransform`s Bevy propagated.

use std::f32::consts::PI;

use bevy::prelude::*;
use bevy_ik2d::prelude::*;

use super::{Lcg, drawn_tip, world_point};

/// Ground of polylines: each an [`IkGround`] (a gap between two).
#[derive(Clone, Debug)]
pub struct Course {
    pub pieces: Vec<Vec<Vec2>>,
}

impl Course {
    /// Hills from `seed`: three waves of seeded lengths and phases, up to about 30° steep,
    /// sampled every 10 from `from` to `to`.
    pub fn hills(seed: u64, (from, to): (f32, f32)) -> Self {
        let mut rng = Lcg(seed);
        let waves: Vec<(f32, f32, f32)> = [(30.0, 200.0), (12.0, 80.0), (4.0, 30.0)]
            .iter()
            .map(|&(height, length)| {
                let length = length * rng.range(0.8, 1.25);
                (height, length, rng.range(0.0, 2.0 * PI))
            })
            .collect();
        let y = |x: f32| {
            waves
                .iter()
                .map(|&(h, l, p)| h * (x / l + p).sin())
                .sum::<f32>()
        };
        let n = ((to - from) / 10.0).ceil() as usize;
        let points = (0..=n)
            .map(|k| {
                let x = from + 10.0 * k as f32;
                Vec2::new(x, y(x))
            })
            .collect();
        Self {
            pieces: vec![points],
        }
    }

    /// Flat to 0, a 45° slope up 60, a plateau, a step up of `step` at 200, another
    /// plateau, a step down of 2 × `step` at 320, and a gap `gap` wide at 420, flat beyond
    /// to 900.
    pub fn obstacles(step: f32, gap: f32) -> Self {
        let up = 60.0 + step;
        let down = up - 2.0 * step;
        let first = vec![
            Vec2::new(-200.0, 0.0),
            Vec2::new(0.0, 0.0),
            Vec2::new(60.0, 60.0),
            Vec2::new(200.0, 60.0),
            Vec2::new(200.0, up),
            Vec2::new(320.0, up),
            Vec2::new(320.0, down),
            Vec2::new(420.0, down),
        ];
        let second = vec![Vec2::new(420.0 + gap, down), Vec2::new(900.0, down)];
        Self {
            pieces: vec![first, second],
        }
    }

    /// Each piece as an [`IkGround`].
    pub fn spawn(&self, world: &mut World) {
        for piece in &self.pieces {
            world.spawn(IkGround::new(piece.iter().copied()));
        }
    }

    /// The top of the ground at `x`: the highest segment over it (a step's riser counts
    /// as its top); none over a gap.
    pub fn height(&self, x: f32) -> Option<f32> {
        self.pieces
            .iter()
            .flat_map(|piece| piece.windows(2))
            .filter(|w| w[0].x.min(w[1].x) <= x && x <= w[0].x.max(w[1].x))
            .map(|w| {
                let (a, b) = (w[0], w[1]);
                if b.x == a.x {
                    a.y.max(b.y)
                } else {
                    a.y + (b.y - a.y) * (x - a.x) / (b.x - a.x)
                }
            })
            .reduce(f32::max)
    }

    /// How far `p` lies below the ground's top (negative above it; none over a gap).
    pub fn depth(&self, p: Vec2) -> Option<f32> {
        self.height(p.x).map(|y| y - p.y)
    }
}

/// One leg: its hip on the body, its two links, and its foot, spawned straight along the
/// hip's +y (turned `turn` from the body's +y).
#[derive(Clone, Copy, Debug)]
pub struct LegShape {
    pub hip: Vec2,
    pub turn: f32,
    pub hip_limits: (f32, f32),
    pub links: [f32; 2],
    pub knee_limits: (f32, f32),
    /// A foot that long at the end of the shin, pointing forward (+x), kept flat.
    pub foot: Option<f32>,
    pub leg: IkLeg,
}

impl LegShape {
    /// A human leg from a hip at `hip` in its body's frame: hanging down, a thigh and a shin
    /// of 90 that bend forward, a foot `foot` long kept flat, stepping as `leg` says.
    pub fn human(hip: Vec2, foot: f32, leg: IkLeg) -> Self {
        Self {
            hip,
            turn: PI,
            hip_limits: (-1.4, 1.4),
            links: [90.0, 90.0],
            knee_limits: (-2.4, 0.0),
            foot: Some(foot),
            leg,
        }
    }
}

/// A leg of `shape` on `body`; its foot's chain.
pub fn spawn_leg(world: &mut World, body: Entity, shape: LegShape) -> Entity {
    let hip = world
        .spawn((
            Transform::from_translation(shape.hip.extend(0.0))
                .with_rotation(Quat::from_rotation_z(shape.turn)),
            IkJoint::new().with_limits(shape.hip_limits.0, shape.hip_limits.1),
            ChildOf(body),
        ))
        .id();
    let knee = world
        .spawn((
            Transform::from_xyz(0.0, shape.links[0], 0.0),
            IkJoint::new().with_limits(shape.knee_limits.0, shape.knee_limits.1),
            ChildOf(hip),
        ))
        .id();
    let shin = Vec3::new(0.0, shape.links[1], 0.0);
    let (end, at, flat) = match shape.foot {
        None => (knee, shin, None),
        Some(length) => {
            // The ankle turns the foot forward, a quarter turn from the shin (hanging down)
            // at rest.
            let ankle = world
                .spawn((
                    Transform::from_translation(shin)
                        .with_rotation(Quat::from_rotation_z(PI / 2.0)),
                    IkJoint::new().with_limits(-1.0, 1.0),
                    ChildOf(knee),
                ))
                .id();
            (ankle, Vec3::new(0.0, length, 0.0), Some(0.0))
        }
    };
    world
        .spawn((
            Transform::from_translation(at),
            IkChain::new(IkTarget::None).with_settings(IkSettings {
                threshold: 0.005,
                ..IkSettings::default()
            }),
            IkSpeedLimit(f32::INFINITY),
            IkLeg {
                flat: flat.or(shape.leg.flat),
                ..shape.leg
            },
            ChildOf(end),
        ))
        .id()
}

/// A creature's bodies (each an [`IkBody`] that rides on its legs, carried by the game
/// along x), each body's feet, and the ride's height.
#[derive(Clone, Debug)]
pub struct Creature {
    pub name: &'static str,
    /// The walking speed the creature is made for, units a second.
    pub speed: f32,
    pub bodies: Vec<Entity>,
    pub feet: Vec<Vec<Entity>>,
    pub ride: f32,
}

impl Creature {
    /// Every foot, with the index of its body.
    pub fn all_feet(&self) -> impl Iterator<Item = (usize, Entity)> + '_ {
        self.feet
            .iter()
            .enumerate()
            .flat_map(|(b, feet)| feet.iter().map(move |&f| (b, f)))
    }
}

/// A riding body at `at`: carried along x by [`carry`], its y and tilt the ride's.
pub fn spawn_body(world: &mut World, at: Vec2, ride: IkRide) -> Entity {
    world
        .spawn((
            Transform::from_translation(at.extend(0.0)),
            IkBody::default(),
            ride,
            Carried,
        ))
        .id()
}

/// The spider of the `spider` example: eight legs (thighs 80, shins 110) from hips along a
/// body 90 over the ground, the feet spread 43 apart, neighbours in the other gait group.
pub fn spider(world: &mut World, x: f32, ground: f32) -> Creature {
    let ride = 90.0;
    let body = spawn_body(
        world,
        Vec2::new(x, ground + ride),
        IkRide {
            height: ride,
            tilt: 0.6,
            ..IkRide::default()
        },
    );
    let feet = (0..8)
        .map(|i| {
            let hip = Vec2::new(-42.0 + 12.0 * i as f32, -4.0);
            let foot = -150.0 + 300.0 / 7.0 * i as f32;
            let sign = if foot > hip.x { 1.0 } else { -1.0 };
            spawn_leg(
                world,
                body,
                LegShape {
                    hip,
                    turn: -sign * PI / 4.0,
                    hip_limits: (-1.8, 1.8),
                    links: [80.0, 110.0],
                    knee_limits: if sign > 0.0 { (-2.8, 0.0) } else { (0.0, 2.8) },
                    foot: None,
                    leg: IkLeg {
                        rest: Vec2::new(foot, -ride),
                        stride: 50.0,
                        step_height: 26.0,
                        step_time: 0.2,
                        group: (i % 2) as u8,
                        probe: 200.0,
                        ..IkLeg::default()
                    },
                },
            )
        })
        .collect();
    Creature {
        name: "spider",
        speed: 140.0,
        bodies: vec![body],
        feet: vec![feet],
        ride,
    }
}

/// A centipede of twelve segments 30 apart, each a body 36 over the ground with a leg
/// before and behind (thighs 28, shins 34) in alternating gait groups, the next segment's
/// the other way round: 24 legs. The game carries every segment along x at one speed.
pub fn centipede(world: &mut World, x: f32, ground: f32) -> Creature {
    let ride = 36.0;
    let (mut bodies, mut feet) = (Vec::new(), Vec::new());
    for s in 0..12 {
        let body = spawn_body(
            world,
            Vec2::new(x - 30.0 * s as f32, ground + ride),
            IkRide {
                height: ride,
                tilt: 0.7,
                ..IkRide::default()
            },
        );
        let legs = [-1.0f32, 1.0]
            .into_iter()
            .enumerate()
            .map(|(k, sign)| {
                spawn_leg(
                    world,
                    body,
                    LegShape {
                        hip: Vec2::new(6.0 * sign, -3.0),
                        turn: -sign * PI / 4.0,
                        hip_limits: (-1.6, 1.6),
                        links: [28.0, 34.0],
                        knee_limits: if sign > 0.0 { (-2.8, 0.0) } else { (0.0, 2.8) },
                        foot: None,
                        leg: IkLeg {
                            rest: Vec2::new(14.0 * sign, -ride),
                            stride: 16.0,
                            step_height: 8.0,
                            step_time: 0.15,
                            group: ((k + s) % 2) as u8,
                            probe: 90.0,
                            ..IkLeg::default()
                        },
                    },
                )
            })
            .collect();
        bodies.push(body);
        feet.push(legs);
    }
    Creature {
        name: "centipede",
        speed: 60.0,
        bodies,
        feet,
        ride,
    }
}

/// A biped: a pelvis 150 over the ground, two legs (thighs and shins 90) bending forward,
/// each with an ankle and a foot 24 long kept flat, alternating.
pub fn biped(world: &mut World, x: f32, ground: f32) -> Creature {
    let ride = 150.0;
    let body = spawn_body(
        world,
        Vec2::new(x, ground + ride),
        IkRide {
            height: ride,
            tilt: 0.0,
            ..IkRide::default()
        },
    );
    let feet = human_legs(
        world,
        body,
        ([-10.0, 10.0], 0.0),
        24.0,
        Vec2::new(12.0, -ride),
        IkLeg {
            stride: 45.0,
            step_height: 18.0,
            step_time: 0.3,
            probe: 240.0,
            ..IkLeg::default()
        },
    );
    Creature {
        name: "biped",
        speed: 90.0,
        bodies: vec![body],
        feet: vec![feet],
        ride,
    }
}

/// A biped's two legs below `body` ([`LegShape::human`]): hips at `hips` (their x, then
/// their y), each foot `foot` long and at rest `rest` from below its hip's x, in gait groups 0
/// and 1, the rest of each leg as `leg`.
pub fn human_legs(
    world: &mut World,
    body: Entity,
    hips: ([f32; 2], f32),
    foot: f32,
    rest: Vec2,
    leg: IkLeg,
) -> Vec<Entity> {
    let (sides, hip) = hips;
    sides
        .into_iter()
        .enumerate()
        .map(|(k, side)| {
            let leg = IkLeg {
                rest: Vec2::new(side, 0.0) + rest,
                group: k as u8,
                ..leg
            };
            spawn_leg(
                world,
                body,
                LegShape::human(Vec2::new(side, hip), foot, leg),
            )
        })
        .collect()
}

/// A body the game carries along x.
#[derive(Component)]
pub struct Carried;

/// How fast the game carries every [`Carried`] body, until `stop` seconds.
#[derive(Resource, Clone, Copy)]
pub struct Carry {
    pub speed: f32,
    pub stop: f32,
}

/// The game's part of a tick: every carried body a step along x (in `FixedUpdate`, before
/// the legs plan).
pub fn carry(time: Res<Time>, carry: Res<Carry>, mut bodies: Query<&mut Transform, With<Carried>>) {
    if time.elapsed_secs() < carry.stop {
        for mut transform in &mut bodies {
            transform.translation.x += carry.speed * time.delta_secs();
        }
    }
}

/// Seconds the legs take to find the ground from straight at spawn: the first steps, one
/// gait group after the other, before which the measures of depth and gait start.
pub const WARM_UP: f32 = 1.0;

/// What the walking tests and the bench measure over a walk, frame by frame, of what Bevy
/// drew.
#[derive(Clone, Debug, Default)]
pub struct Walked {
    pub frames: usize,
    /// The furthest a planted foot was drawn from its plant.
    pub slide: f32,
    /// The deepest a foot was drawn below the ground's top (after the first half second,
    /// which the legs take to reach the ground from straight).
    pub penetration: f32,
    /// Feet planted, and how many of them off the ground (further than 0.01 from its top).
    pub touchdowns: usize,
    pub off_ground: usize,
    /// The furthest a touch-down was from the ground's top.
    pub touchdown_off: f32,
    /// Frames in which a body had feet of two gait groups off the ground (stepping, or after
    /// the [`WARM_UP`] not reaching it).
    pub violations: usize,
    /// Frames in which every body had its gait's least of feet planted (all but its
    /// largest group).
    pub gait_held: usize,
    /// The most a body's height over the ground's top under it strayed from its ride
    /// height after the [`WARM_UP`], and the sum of those (for the mean).
    pub height_error: f32,
    pub height_error_sum: f32,
    /// The deepest a body's origin was below the ground's top (negative: above it).
    pub body_depth: f32,
    /// The worst angle, degrees, of a planted flat foot to the ground's surface.
    pub flat: f32,
    /// When a foot was last in the air, seconds.
    pub last_in_air: f32,
    /// Each foot's x in the last frame, and whether it was planted.
    pub last_plants: Vec<(f32, bool)>,
    last: Vec<Option<Vec2>>,
}

impl Walked {
    /// A new watch, with no frame seen.
    pub fn new() -> Self {
        Self {
            body_depth: f32::NEG_INFINITY,
            ..Self::default()
        }
    }

    /// The frame just drawn at `t` seconds, measured.
    pub fn frame(&mut self, app: &App, creature: &Creature, course: &Course, t: f32) {
        let world = app.world();
        self.frames += 1;
        let feet: Vec<(usize, Entity)> = creature.all_feet().collect();
        self.last.resize(feet.len(), None);
        let mut up = vec![[false; 256]; creature.bodies.len()];
        let mut planted = vec![0usize; creature.bodies.len()];
        for (i, &(b, foot)) in feet.iter().enumerate() {
            let step = *world.get::<IkStep>(foot).expect("a leg's step");
            let leg = *world.get::<IkLeg>(foot).expect("a leg");
            let tip = drawn_tip(app, foot);
            if t > WARM_UP {
                let depth = course.depth(tip).unwrap_or(f32::NEG_INFINITY);
                self.penetration = self.penetration.max(depth);
            }
            match step {
                IkStep::Planted { at, normal } => {
                    planted[b] += 1;
                    self.slide = self.slide.max(tip.distance(at));
                    if self.last[i] != Some(at) {
                        self.touchdowns += 1;
                        let off = course.depth(at).map_or(f32::INFINITY, f32::abs);
                        self.touchdown_off = self.touchdown_off.max(off);
                        self.off_ground += usize::from(off > 0.01);
                    }
                    self.last[i] = Some(at);
                    if leg.flat.is_some() {
                        let ankle = world.get::<ChildOf>(foot).expect("a parent").parent();
                        let along = tip - world_point(app, ankle);
                        let surface = Vec2::new(normal.y, -normal.x);
                        let off = along
                            .angle_to(surface)
                            .abs()
                            .min(along.angle_to(-surface).abs());
                        self.flat = self.flat.max(off.to_degrees());
                    }
                }
                IkStep::Stepping { .. } => {
                    up[b][usize::from(leg.group)] = true;
                    self.last[i] = None;
                    self.last_in_air = t;
                }
                // Off the ground (not reaching it): in the air for the gait.
                IkStep::Lifted => {
                    if t > WARM_UP {
                        up[b][usize::from(leg.group)] = true;
                    }
                    self.last[i] = None;
                }
            }
        }
        self.last_plants = feet
            .iter()
            .map(|&(_, foot)| {
                let planted = matches!(world.get::<IkStep>(foot), Some(IkStep::Planted { .. }));
                (drawn_tip(app, foot).x, planted)
            })
            .collect();
        let mut held = true;
        for (b, &body) in creature.bodies.iter().enumerate() {
            self.violations += usize::from(up[b].iter().filter(|&&u| u).count() > 1);
            let groups = groups_of(app, &creature.feet[b]);
            let least = creature.feet[b].len() - groups.iter().max().copied().unwrap_or(0);
            held &= planted[b] >= least;
            let at = world_point(app, body);
            if let Some(ground) = course.height(at.x) {
                self.body_depth = self.body_depth.max(ground - at.y);
            }
            if let Some(ground) = course.height(at.x).filter(|_| t > WARM_UP) {
                let error = (at.y - ground - creature.ride).abs();
                self.height_error = self.height_error.max(error);
                self.height_error_sum += error;
            }
        }
        self.gait_held += usize::from(held);
    }

    /// The mean height error over the frames.
    pub fn mean_height_error(&self, bodies: usize) -> f32 {
        self.height_error_sum / (self.frames * bodies).max(1) as f32
    }
}

/// How many of `feet` each gait group holds.
fn groups_of(app: &App, feet: &[Entity]) -> Vec<usize> {
    let mut counts = vec![0usize; 256];
    for &foot in feet {
        counts[usize::from(app.world().get::<IkLeg>(foot).expect("a leg").group)] += 1;
    }
    counts
}

/// A creature made by `make` at x 0 on `course`, carried at `speed` for `go` seconds and
/// then stopped, drawn at `fps` over the 64 Hz tick for `seconds`: what was measured.
pub fn walk(
    make: fn(&mut World, f32, f32) -> Creature,
    course: &Course,
    (fps, speed): (f64, f32),
    (go, seconds): (f32, f32),
) -> (Walked, Creature) {
    let mut app = super::app_drawing(fps, ());
    course.spawn(app.world_mut());
    let ground = course.height(0.0).expect("ground at 0");
    let creature = make(app.world_mut(), 0.0, ground);
    app.insert_resource(Carry { speed, stop: go });
    app.add_systems(FixedUpdate, carry.before(IkWalkSystems::Plan));
    let mut walked = Walked::new();
    for frame in 0..(f64::from(seconds) * fps) as usize {
        app.update();
        walked.frame(&app, &creature, course, ((frame + 1) as f64 / fps) as f32);
    }
    (walked, creature)
}
