//! Legs that step by themselves. Each tick a leg's probe looks for the ground where its rest
//! spot is carried by the body's velocity (or, mid-step, under the foot); a planted foot's
//! target stays where it was put down, so that the frame step draws it exactly there; a foot
//! that strays more than a stride from the ground under its rest spot, that its chain
//! cannot hold, or that has lost the ground steps along an arc to the ground found ahead,
//! when its gait group may lift; a planted foot lies along the ground's surface.

use std::f32::consts::PI;

use bevy::platform::collections::{HashMap, HashSet};
use bevy::prelude::*;

use super::ground::{IkGroundContact, IkGroundHit, IkGroundProbe};
use crate::plugin::body::IkChainOf;
use crate::plugin::components::{IkChain, IkJoint, IkState, IkStatus, IkTarget};
use crate::plugin::goals::{IkAim, IkAimDirection};
use crate::plugin::state::walk_up;

/// A leg that steps by itself: on the [`IkChain`] of a foot of an
/// [`IkBody`](crate::plugin::IkBody) (the creature's root, which the game moves). The chain's
/// target is the leg's from then on: the ground under the foot.
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// # let mut world = World::new();
/// # let knee = world.spawn(IkJoint::new()).id();
/// // A foot resting 12 right of the body's origin, stepping in the second gait group.
/// world.spawn((
///     IkChain::new(IkTarget::None),
///     IkLeg { rest: Vec2::new(12.0, 0.0), group: 1, ..IkLeg::default() },
///     ChildOf(knee),
/// ));
/// ```
#[derive(Component, Clone, Copy, Debug, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq, Default)]
#[require(IkGroundProbe, IkGroundHit, IkStep, LegTrack)]
pub struct IkLeg {
    /// Where the foot rests under the body, in the body root's space; the probe looks for
    /// the ground along the root's −y through it. Default: the root's origin.
    pub rest: Vec2,
    /// How far, world units, a planted foot may stray from the ground under its rest spot
    /// before it steps, > 0. Default: 40.
    pub stride: f32,
    /// How high, world units, a step's arc rises above the line from lift-off to landing.
    /// Default: 15.
    pub step_height: f32,
    /// Seconds a step takes, > 0: at most this, and as the body goes faster less, so that
    /// two steps' time carries it a stride (down to a quarter of this). Default: 0.25.
    pub step_time: f32,
    /// The gait group: legs of one body in different groups are never in the air together
    /// (alternating for two legs: groups 0 and 1; diagonals for four; tripods for six).
    /// Default: 0.
    pub group: u8,
    /// How far, world units, the probe starts above the rest spot and reaches below it.
    /// Default: 120.
    pub probe: f32,
    /// A planted foot's last link along the ground: its angle, radians counter-clockwise,
    /// from the surface's direction (the ground's normal turned a quarter clockwise, the
    /// body's forward; on a mirrored body both turn over with it), kept by an [`IkAim`] the
    /// leg writes; `None` leaves the foot's angle free. Default: `None`.
    pub flat: Option<f32>,
}

impl Default for IkLeg {
    fn default() -> Self {
        Self {
            rest: Vec2::ZERO,
            stride: 40.0,
            step_height: 15.0,
            step_time: 0.25,
            group: 0,
            probe: 120.0,
            flat: None,
        }
    }
}

/// Where a leg's foot stands (read-only: the leg writes it).
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq, Default)]
pub enum IkStep {
    /// Not on the ground yet, nor stepping: no ground found under the rest spot so far.
    #[default]
    Lifted,
    /// Planted at `at` (world units) on ground of normal `normal`: the foot's target, fixed
    /// in the world until it steps.
    Planted {
        /// Where the foot stands.
        at: Vec2,
        /// The ground's normal there.
        normal: Vec2,
    },
    /// In the air, `progress` (0 to 1) of the way along an arc from `from` to `to`.
    Stepping {
        /// Where it lifted off.
        from: Vec2,
        /// Where it lands, on the ground.
        to: Vec2,
        /// The ground's normal there.
        normal: Vec2,
        /// The share of the step done.
        progress: f32,
    },
}

impl IkStep {
    /// Whether the foot is in the air (stepping).
    pub fn in_the_air(&self) -> bool {
        matches!(self, Self::Stepping { .. })
    }
}

/// What a leg keeps between ticks: its rest spot's last place in the world (for the body's
/// velocity), the body's up this tick, and where its search for ground is.
#[derive(Component, Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct LegTrack {
    rest_at: Option<Vec2>,
    velocity: Vec2,
    up: Vec2,
    /// Whether the body is mirrored (its world x turned over): a flat foot points the
    /// other way along the ground.
    mirrored: bool,
    search: u8,
    /// The plant a frame's pose did not hold (where, the ground's normal): the foot's target
    /// still, and its plant again once its chain holds it there.
    lost: Option<(Vec2, Vec2)>,
    /// The share of a step a step at its end has waited for its chain to land it.
    waited: f32,
}

/// The most of a step's time a step at its end waits for its chain's run on the landing
/// spot to end (a body whose other goals keep moving, or that the game moves every frame,
/// keeps its runs going): then it lands where the chain holds the foot, or the foot is off
/// the ground and steps again, from where it is.
const LANDING_WAIT: f32 = 0.5;

/// Where the search for ground goes when the spot ahead has none, strides along the body's
/// x: the spot itself, then nearer and further.
const SEARCH: [f32; 5] = [0.0, -0.25, 0.25, -0.5, 0.5];

/// Local transforms and parents, to place a leg's body and foot as they stand this tick.
type Places<'w, 's> = Query<'w, 's, (&'static Transform, Option<&'static ChildOf>, Has<IkJoint>)>;

/// The world affine of `e` as the `Transform`s stand now (not last frame's propagation).
fn world_of(places: &Places, e: Entity) -> Option<bevy::math::Affine3A> {
    walk_up(e, None, |at| {
        let (transform, parent, _) = places.get(at).ok()?;
        Some((transform.compute_affine(), parent.map(ChildOf::parent)))
    })
}

/// A leg's body frame this tick: its rest spot in the world, the body's up, and whether it
/// is mirrored.
fn rest_in_world(places: &Places, body: Entity, leg: &IkLeg) -> Option<(Vec2, Vec2, bool)> {
    let root = world_of(places, body)?;
    let mirrored = root
        .matrix3
        .x_axis
        .truncate()
        .perp_dot(root.matrix3.y_axis.truncate())
        < 0.0;
    let rest = root.transform_point3(leg.rest.extend(0.0)).truncate();
    let up = root
        .transform_vector3(Vec3::Y)
        .truncate()
        .normalize_or_zero();
    (rest.is_finite() && up != Vec2::ZERO).then_some((rest, up, mirrored))
}

/// Each leg's probe for this tick: under its foot mid-step; else ahead of its rest spot by
/// the body's velocity over a step's time, shifted by the search where the last probe found
/// no ground.
pub(super) fn plan_probes(
    time: Res<Time>,
    places: Places,
    mut legs: Query<(
        &IkLeg,
        &IkChainOf,
        &IkStep,
        &mut IkGroundProbe,
        &mut LegTrack,
    )>,
) {
    let dt = time.delta_secs();
    for (leg, of, step, mut probe, mut track) in &mut legs {
        let Some((rest, up, mirrored)) = rest_in_world(&places, of.0, leg) else {
            track.up = Vec2::ZERO;
            continue;
        };
        if let Some(was) = track.rest_at
            && dt > 0.0
        {
            track.velocity = (rest - was) / dt;
        }
        track.rest_at = Some(rest);
        track.up = up;
        track.mirrored = mirrored;
        let side = Vec2::new(up.y, -up.x);
        let at = match *step {
            IkStep::Stepping {
                from, to, progress, ..
            } => arc_point(leg, (from, to), progress.min(1.0), up),
            _ => {
                let offset = SEARCH[usize::from(track.search) % SEARCH.len()] * leg.stride;
                rest + track.velocity * step_time(leg, track.velocity) + side * offset
            }
        };
        let reach = leg.probe.max(0.0);
        let next = IkGroundProbe {
            from: at + up * reach,
            to: at - up * reach,
        };
        probe.set_if_neq(next);
    }
}

/// What [`step_legs`] decides a tick from: per body the group in the air, each leg's
/// [`Want`], and per body the group it lets lift and how far that group's foot strayed.
#[derive(Default)]
pub(super) struct Gait {
    in_air: HashMap<Entity, u8>,
    wants: HashMap<Entity, Want>,
    lifting: HashMap<Entity, (u8, f32)>,
    /// Per body, the group that lifted last (kept from tick to tick, for the bodies that
    /// still have legs): another group that wants to lift goes before it.
    last: HashMap<Entity, u8>,
    /// The bodies with legs this tick.
    seen: HashSet<Entity>,
}

/// What a leg asks for this tick: a step to the ground it found, and how far it strayed.
struct Want {
    body: Entity,
    group: u8,
    stray: f32,
}

/// A leg's item in [`step_legs`].
type LegItem = (
    Entity,
    &'static IkLeg,
    &'static IkChainOf,
    &'static IkGroundHit,
    &'static IkStatus,
    &'static mut IkStep,
    &'static mut LegTrack,
    &'static mut IkChain,
    Option<&'static mut IkAim>,
);

/// Each leg's step taken on, planted feet held, and new steps started where the gait lets
/// them: per body, no foot lifts while one is in the air; with none in the air, the feet
/// that want to of one group: another than the one that lifted last, then the group whose
/// foot strayed furthest (a foot its chain does not hold first), then the lowest, so that
/// the order legs were spawned in decides nothing.
pub(super) fn step_legs(
    mut commands: Commands,
    time: Res<Time>,
    places: Places,
    mut legs: Query<LegItem>,
    mut gait: Local<Gait>,
) {
    let dt = time.delta_secs();
    gait.ask(&legs, &places);
    gait.choose();
    for (entity, leg, of, hit, status, mut step, mut track, mut chain, aim) in &mut legs {
        let hit = foothold(hit, track.up);
        let may_lift = gait.may_lift(entity, of.0, leg.group);
        // Where the foot is, for a step from where it stands (a foot not on the ground).
        let foot = matches!(*step, IkStep::Lifted)
            .then(|| foot_in_world(&places, entity, &chain))
            .flatten();
        let took = dt / step_time(leg, track.velocity);
        let landed = match *step {
            // Its chain reached for the arc's end last tick: landed once its run there ended,
            // or it holds the foot there, or it has waited long enough.
            IkStep::Stepping { progress, .. } if progress >= 1.0 => {
                track.waited += took;
                run_ended(status) || holds(status, &chain) || track.waited >= LANDING_WAIT
            }
            _ => {
                if track.waited != 0.0 {
                    track.waited = 0.0;
                }
                false
            }
        };
        let next = next_step(
            *step,
            hit,
            (may_lift, foot),
            (took, landed, holds(status, &chain)),
        );
        if hit.is_none() && !next.in_the_air() {
            track.search = track.search.wrapping_add(1);
        } else if hit.is_some() {
            track.search = 0;
        }
        step.set_if_neq(next);
        if !matches!(next, IkStep::Lifted) {
            track.lost = None;
        }
        let reach = next
            .in_the_air()
            .then(|| reach_of(&places, (entity, &chain), status.joints))
            .flatten();
        if let Some(target) = reach_for(leg, &next, hit, (track.up, reach))
            && chain.target != IkTarget::Point(target)
        {
            chain.target = IkTarget::Point(target);
        }
        let wanted = flat_aim(leg, &next, track.mirrored);
        match (wanted, aim) {
            (Some(wanted), Some(mut aim)) if aim.direction != wanted => aim.direction = wanted,
            (Some(IkAimDirection::Angle(along)), None) => {
                commands.entity(entity).insert(IkAim::angle(along));
            }
            _ => {}
        }
    }
}

impl Gait {
    /// Each leg's [`Want`] this tick, the group each body has in the air, and the bodies
    /// seen.
    fn ask(&mut self, legs: &Query<LegItem>, places: &Places) {
        self.seen.clear();
        self.in_air.clear();
        self.wants.clear();
        for (entity, leg, of, hit, status, step, track, chain, _) in legs {
            let hit = foothold(hit, track.up);
            self.seen.insert(of.0);
            if step.in_the_air() {
                self.in_air.insert(of.0, leg.group);
            }
            // Out of reach (within a share of it) before another step could land, at the
            // body's speed.
            let margin = track.velocity.length() * step_time(leg, track.velocity);
            let stretched = match *step {
                IkStep::Planted { at, .. } => reach_of(places, (entity, chain), status.joints)
                    .is_some_and(|(top, length)| top.distance(at) > STRETCHED * length - margin),
                _ => false,
            };
            let held = holds(status, chain) && !stretched;
            if let Some(stray) = wants_to_step(leg, hit, held, step) {
                self.wants.insert(
                    entity,
                    Want {
                        body: of.0,
                        group: leg.group,
                        stray,
                    },
                );
            }
        }
    }

    /// The group each body lets lift: none while a foot is in the air (a group lifts
    /// together, and the other has its turn when it is down); else another than the one
    /// that lifted last, then the furthest strayed, then the lowest.
    fn choose(&mut self) {
        let Self {
            in_air,
            wants,
            lifting,
            last,
            seen,
        } = self;
        lifting.clear();
        for want in wants.values() {
            if in_air.contains_key(&want.body) {
                continue;
            }
            let again = |group| last.get(&want.body) == Some(&group);
            let best = lifting.entry(want.body).or_insert((want.group, want.stray));
            let key = |(group, stray): (u8, f32)| (again(group), -stray, group);
            if key((want.group, want.stray)) < key(*best) {
                *best = (want.group, want.stray);
            }
        }
        last.retain(|body, _| seen.contains(body));
        for (&body, &(group, _)) in lifting.iter() {
            last.insert(body, group);
        }
    }

    /// Whether the leg on `entity`, of `body` and gait `group`, may lift this tick.
    fn may_lift(&self, entity: Entity, body: Entity, group: u8) -> bool {
        self.wants.contains_key(&entity)
            && self.lifting.get(&body).is_some_and(|&(g, _)| g == group)
    }
}

/// Where the foot's chain reaches this tick (`up`: the body's, none yet the world's); in
/// the air within its `reach`, so that the feet on the ground keep the body's solve.
fn reach_for(
    leg: &IkLeg,
    step: &IkStep,
    hit: Option<IkGroundContact>,
    (up, reach): (Vec2, Option<(Vec2, f32)>),
) -> Option<Vec2> {
    let up = if up == Vec2::ZERO { Vec2::Y } else { up };
    let target = target_of(leg, step, hit, up)?;
    Some(match step {
        IkStep::Stepping { .. } => within_reach(target, reach),
        _ => target,
    })
}

/// The aim a flat foot keeps: planted, along the ground; landing (the last quarter of its
/// step), along the ground it lands on; else none.
fn flat_aim(leg: &IkLeg, step: &IkStep, mirrored: bool) -> Option<IkAimDirection> {
    let normal = match *step {
        IkStep::Planted { normal, .. } => normal,
        IkStep::Stepping {
            normal, progress, ..
        } if progress >= 0.75 => normal,
        _ => return None,
    };
    Some(IkAimDirection::Angle(flat_angle(
        normal, leg.flat?, mirrored,
    )))
}

/// The world angle a flat foot's last link points along: `angle` from the surface's
/// direction (the normal turned a quarter clockwise; mirrored, the other way and the angle
/// too).
fn flat_angle(normal: Vec2, angle: f32, mirrored: bool) -> f32 {
    let surface = Vec2::new(normal.y, -normal.x);
    if mirrored {
        (-surface).to_angle() - angle
    } else {
        surface.to_angle() + angle
    }
}

/// How far a planted foot strayed, if it is to step: beyond a stride from the ground found
/// ahead, not `held` by its chain (or near the end of its reach), or with no
/// ground found; a foot not yet on the ground as soon as there is ground.
fn wants_to_step(
    leg: &IkLeg,
    hit: Option<IkGroundContact>,
    held: bool,
    step: &IkStep,
) -> Option<f32> {
    match *step {
        IkStep::Stepping { .. } => None,
        IkStep::Lifted => hit.map(|_| f32::INFINITY),
        IkStep::Planted { at, .. } => {
            match hit {
                // A foot its chain does not hold goes first.
                Some(ground) => {
                    let stray = at.distance(ground.point);
                    if !held {
                        Some(stray + 2.0 * leg.stride.max(0.0))
                    } else {
                        (stray > leg.stride.max(0.0)).then_some(stray)
                    }
                }
                None => Some(leg.stride),
            }
        }
    }
}

/// The share of its reach a stretched leg's plant is beyond, from its top joint, and the
/// most of it a foot in the air reaches for.
const STRETCHED: f32 = 0.97;

/// `point`, brought in towards the top joint to [`STRETCHED`] of the chain's reach where it
/// lies beyond.
fn within_reach(point: Vec2, reach: Option<(Vec2, f32)>) -> Vec2 {
    match reach {
        Some((top, length)) if top.distance(point) > STRETCHED * length => {
            top + (point - top).normalize_or_zero() * STRETCHED * length
        }
        _ => point,
    }
}

/// Where the top joint of the chain on `entity` (of `joints` joints) stands, and how far
/// its links reach from there, as the chain's entities stand now.
fn reach_of(
    places: &Places,
    (entity, chain): (Entity, &IkChain),
    joints: u32,
) -> Option<(Vec2, f32)> {
    let mut below = foot_in_world(places, entity, chain)?;
    let (mut length, mut counted, mut here) = (0.0, 0, Some(entity));
    while let Some(e) = here
        && counted < joints
    {
        let point = world_of(places, e)?.translation.truncate();
        length += below.distance(point);
        below = point;
        let (_, parent, joint) = places.get(e).ok()?;
        counted += u32::from(joint);
        here = parent.map(ChildOf::parent);
    }
    (counted == joints && joints > 0).then_some((below, length))
}

/// Where the foot's chain ends now, in the world (its offset on its entity).
fn foot_in_world(places: &Places, entity: Entity, chain: &IkChain) -> Option<Vec2> {
    let world = world_of(places, entity)?;
    Some(world.transform_point3(chain.offset.extend(0.0)).truncate())
}

/// How long a step of `leg` takes with its body going at `velocity`: its `step_time`, or
/// less, so that two steps carry the body a stride, down to a quarter of it.
fn step_time(leg: &IkLeg, velocity: Vec2) -> f32 {
    let most = leg.step_time.max(1e-3);
    let speed = velocity.length();
    if speed * most * 2.0 <= leg.stride || !speed.is_finite() {
        most
    } else {
        (leg.stride.max(0.0) / (2.0 * speed)).max(most / 4.0)
    }
}

/// The steepest ground a foot lands on: a hit of a steeper normal (a wall, a step's riser)
/// is no foothold, and the search for ground goes on.
const MAX_SLOPE: f32 = 0.9;

/// The probe's hit, where a foot may stand on it (no steeper than [`MAX_SLOPE`] for the
/// body's `up`, the world's before the body is placed).
fn foothold(hit: &IkGroundHit, up: Vec2) -> Option<IkGroundContact> {
    let up = if up == Vec2::ZERO { Vec2::Y } else { up };
    hit.0.filter(|g| g.normal.dot(up) >= MAX_SLOPE.cos())
}

/// Whether a chain's last run (or the frame's pose) holds its end effector on its target:
/// within twice its threshold of it (or not run yet).
fn holds(status: &IkStatus, chain: &IkChain) -> bool {
    matches!(status.state, IkState::Idle) || status.distance <= 2.0 * chain.settings.threshold
}

/// After each frame's step: a plant its chain did not hold in the pose shown is no plant
/// (the foot is off the ground, and steps as soon as its group may), so that no drawn
/// frame calls a foot planted away from its plant; a foot that reached its lost plant again
/// is planted there.
pub(super) fn settle_plants(
    mut legs: Query<(&mut IkStep, &mut LegTrack, &IkStatus, &IkChain), With<IkLeg>>,
) {
    for (mut step, mut track, status, chain) in &mut legs {
        let held = holds(status, chain);
        match *step {
            IkStep::Planted { at, normal } if !held => {
                *step = IkStep::Lifted;
                track.lost = Some((at, normal));
            }
            IkStep::Lifted if held => {
                if let Some((at, normal)) = track.lost
                    && chain.target == IkTarget::Point(at)
                {
                    *step = IkStep::Planted { at, normal };
                    track.lost = None;
                }
            }
            _ => {}
        }
    }
}

/// Whether a chain's last run ended: on its goal, or holding the best pose it found (a
/// foot that lands short of its spot is not held, and steps again).
fn run_ended(status: &IkStatus) -> bool {
    matches!(
        status.state,
        IkState::Reached | IkState::BestEffort { .. } | IkState::Invalid(_)
    )
}

/// A leg's step after this tick (`took`: the share of a step this tick takes; a step at its
/// end lands once its chain has `landed`, its last run on the landing spot ended, where it
/// `held` the foot there; a plant it no longer holds is lifted): a step goes on (landing once done); a planted foot lifts
/// where it `may_lift` and there is ground to land on; a foot not on the ground yet steps
/// from where it is (`foot`).
fn next_step(
    step: IkStep,
    hit: Option<IkGroundContact>,
    (may_lift, foot): (bool, Option<Vec2>),
    (took, landed, held): (f32, bool, bool),
) -> IkStep {
    match step {
        IkStep::Stepping {
            from,
            to,
            normal,
            progress,
        } => {
            let progress = (progress + took).min(1.0);
            if progress >= 1.0 && landed {
                // Down where the chain holds it; short of the ground, not on it.
                if held {
                    IkStep::Planted { at: to, normal }
                } else {
                    IkStep::Lifted
                }
            } else {
                IkStep::Stepping {
                    from,
                    to,
                    normal,
                    progress,
                }
            }
        }
        // A plant its chain no longer holds (the body carried it out of reach): the foot
        // is off the ground, and steps as soon as its group may.
        IkStep::Planted { .. } if !held => IkStep::Lifted,
        _ if !may_lift => step,
        IkStep::Planted { at, .. } => hit.map_or(step, |ground| IkStep::Stepping {
            from: at,
            to: ground.point,
            normal: ground.normal,
            progress: 0.0,
        }),
        IkStep::Lifted => match (hit, foot) {
            (Some(ground), Some(foot)) => IkStep::Stepping {
                from: foot,
                to: ground.point,
                normal: ground.normal,
                progress: 0.0,
            },
            _ => step,
        },
    }
}

/// The point `progress` of the way along a step's arc from `from` to `to`: across (along
/// the body's side) slow out and slow in; up, `step_height` over the line between them and
/// the climb early on a step up, the drop late on a step down, so that the foot clears the
/// edge of a step it goes over.
fn arc_point(leg: &IkLeg, (from, to): (Vec2, Vec2), progress: f32, up: Vec2) -> Vec2 {
    let p = progress.clamp(0.0, 1.0);
    let side = Vec2::new(up.y, -up.x);
    let across = p * p * (3.0 - 2.0 * p);
    let (a, b) = (from.dot(up), to.dot(up));
    let climb = if b > a {
        (0.5 * PI * p).sin()
    } else {
        1.0 - (0.5 * PI * p).cos()
    };
    let height = a + (b - a) * climb + leg.step_height * (PI * p).sin();
    side * (from.dot(side) + (to - from).dot(side) * across) + up * height
}

/// Where the foot's chain reaches this tick: its plant, or the point of its arc (never below
/// the ground the probe found under it); none while it has not found the ground.
fn target_of(leg: &IkLeg, step: &IkStep, hit: Option<IkGroundContact>, up: Vec2) -> Option<Vec2> {
    match *step {
        // Where it reached for last (a lost plant, which it is planted on again once its
        // chain holds it there).
        IkStep::Lifted => None,
        IkStep::Planted { at, .. } => Some(at),
        IkStep::Stepping {
            from, to, progress, ..
        } => {
            let arc = arc_point(leg, (from, to), progress, up);
            // Above the ground under it (a hill between lift-off and landing, a step's
            // edge), by a share of the step's height mid-swing.
            let clear = 0.5 * leg.step_height * (PI * progress.clamp(0.0, 1.0)).sin();
            Some(match hit {
                Some(ground) if (ground.point - arc).dot(up) + clear > 0.0 => {
                    arc + up * ((ground.point - arc).dot(up) + clear)
                }
                _ => arc,
            })
        }
    }
}
