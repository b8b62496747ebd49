//! Legs that step by themselves. Each tick a leg's probe looks for the ground where its rest
//! spot is carried by the body's velocity (or, mid-step, under the foot); a planted foot's
//! target stays where it was put down, so that the frame step draws it exactly there; a foot
//! that strays more than a stride from the ground under its rest spot, that its chain
//! cannot hold, or that has lost the ground steps along an arc to the ground found ahead,
//! when its gait group may lift; a planted foot lies along the ground's surface.

use std::f32::consts::PI;

use bevy::platform::collections::HashMap;
use bevy::prelude::*;

use super::ground::{IkGroundContact, IkGroundHit, IkGroundProbe};
use crate::plugin::body::IkChainOf;
use crate::plugin::components::{IkChain, IkState, IkStatus, IkTarget};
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
    /// Seconds a step takes, > 0. Default: 0.25.
    pub step_time: f32,
    /// The gait group: legs of one body in different groups are never in the air together
    /// (alternating for two legs: groups 0 and 1; diagonals for four; tripods for six).
    /// Default: 0.
    pub group: u8,
    /// How far, world units, the probe starts above the rest spot and reaches below it.
    /// Default: 120.
    pub probe: f32,
    /// A planted foot's last link along the ground: its angle, radians counter-clockwise,
    /// from the surface's direction (the ground's normal turned a quarter clockwise), kept
    /// by an [`IkAim`] the leg writes; `None` leaves the foot's angle free. Default:
    /// `None`.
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
    search: u8,
}

/// Where the search for ground goes when the spot ahead has none, strides along the body's
/// x: the spot itself, then nearer and further.
const SEARCH: [f32; 5] = [0.0, -0.25, 0.25, -0.5, 0.5];

/// Local transforms and parents, to place a leg's body and foot as they stand this tick.
type Places<'w, 's> = Query<'w, 's, (&'static Transform, Option<&'static ChildOf>)>;

/// The world affine of `e` as the `Transform`s stand now (not last frame's propagation).
fn world_of(places: &Places, e: Entity) -> Option<bevy::math::Affine3A> {
    walk_up(e, None, |at| {
        let (transform, parent) = places.get(at).ok()?;
        Some((transform.compute_affine(), parent.map(ChildOf::parent)))
    })
}

/// A leg's body frame this tick: its rest spot in the world and the body's up.
fn rest_in_world(places: &Places, body: Entity, leg: &IkLeg) -> Option<(Vec2, Vec2)> {
    let root = world_of(places, body)?;
    let rest = root.transform_point3(leg.rest.extend(0.0)).truncate();
    let up = root
        .transform_vector3(Vec3::Y)
        .truncate()
        .normalize_or_zero();
    (rest.is_finite() && up != Vec2::ZERO).then_some((rest, up))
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
        let Some((rest, up)) = rest_in_world(&places, of.0, leg) else {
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
        let side = Vec2::new(up.y, -up.x);
        let at = match *step {
            IkStep::Stepping {
                from, to, progress, ..
            } => from.lerp(to, progress.min(1.0)),
            _ => {
                let offset = SEARCH[usize::from(track.search) % SEARCH.len()] * leg.stride;
                rest + track.velocity * leg.step_time + side * offset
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
/// them: per body, only the group already in the air may lift more feet; with none in the
/// air, the group whose foot strayed furthest (the lowest group among equals), so that the
/// order legs were spawned in decides nothing.
pub(super) fn step_legs(
    mut commands: Commands,
    time: Res<Time>,
    places: Places,
    mut legs: Query<LegItem>,
    mut kept: Local<Gait>,
) {
    let dt = time.delta_secs();
    // The groups in the air, per body, and the steps asked for; then the group each body
    // lets lift (kept between ticks, so that no tick allocates them).
    let Gait {
        in_air,
        wants,
        lifting,
    } = &mut *kept;
    in_air.clear();
    wants.clear();
    lifting.clear();
    for (entity, leg, of, hit, status, step, ..) in &legs {
        if step.in_the_air() {
            in_air.insert(of.0, leg.group);
        }
        if let Some(stray) = wants_to_step(leg, hit, status, step) {
            wants.insert(
                entity,
                Want {
                    body: of.0,
                    group: leg.group,
                    stray,
                },
            );
        }
    }
    // The group each body lets lift: the one in the air, else the furthest strayed.
    for want in wants.values() {
        if let Some(&group) = in_air.get(&want.body) {
            lifting.insert(want.body, (group, f32::INFINITY));
            continue;
        }
        let best = lifting.entry(want.body).or_insert((want.group, want.stray));
        if want.stray > best.1 || (want.stray == best.1 && want.group < best.0) {
            *best = (want.group, want.stray);
        }
    }
    for (entity, leg, of, hit, _, mut step, mut track, mut chain, aim) in &mut legs {
        let may_lift = wants.contains_key(&entity)
            && lifting
                .get(&of.0)
                .is_some_and(|&(group, _)| group == leg.group);
        // The body's up as the probe's planning found it (none yet: the world's).
        let up = if track.up == Vec2::ZERO {
            Vec2::Y
        } else {
            track.up
        };
        let foot = foot_in_world(&places, entity, &chain);
        let next = next_step(leg, *step, hit.0, (may_lift, foot, dt));
        if hit.0.is_none() && !next.in_the_air() {
            track.search = track.search.wrapping_add(1);
        } else if hit.0.is_some() {
            track.search = 0;
        }
        step.set_if_neq(next);
        let target = target_of(leg, &next, hit.0, up);
        if let Some(target) = target
            && chain.target != IkTarget::Point(target)
        {
            chain.target = IkTarget::Point(target);
        }
        // A planted foot along the ground.
        if let (Some(angle), IkStep::Planted { normal, .. }) = (leg.flat, next) {
            let along = Vec2::new(normal.y, -normal.x).to_angle() + angle;
            let wanted = IkAimDirection::Angle(along);
            match aim {
                Some(mut aim) if aim.direction != wanted => aim.direction = wanted,
                Some(_) => {}
                None => {
                    commands.entity(entity).insert(IkAim::angle(along));
                }
            }
        }
    }
}

/// How far a planted foot strayed, if it is to step: beyond a stride from the ground found
/// ahead, not held by its chain, or with no ground found; a foot not yet on the ground as
/// soon as there is ground.
fn wants_to_step(leg: &IkLeg, hit: &IkGroundHit, status: &IkStatus, step: &IkStep) -> Option<f32> {
    match *step {
        IkStep::Stepping { .. } => None,
        IkStep::Lifted => hit.0.map(|_| f32::INFINITY),
        IkStep::Planted { at, .. } => {
            let held = !matches!(status.state, IkState::BestEffort { .. });
            match hit.0 {
                Some(ground) => {
                    let stray = at.distance(ground.point);
                    (stray > leg.stride.max(0.0) || !held).then_some(stray)
                }
                None => Some(leg.stride),
            }
        }
    }
}

/// Where the foot's chain ends now, in the world (its offset on its entity).
fn foot_in_world(places: &Places, entity: Entity, chain: &IkChain) -> Option<Vec2> {
    let world = world_of(places, entity)?;
    Some(world.transform_point3(chain.offset.extend(0.0)).truncate())
}

/// A leg's step after this tick: a step goes on (landing once done); a planted foot lifts
/// where it `may_lift` and there is ground to land on; a foot not on the ground yet steps
/// from where it is (`foot`).
fn next_step(
    leg: &IkLeg,
    step: IkStep,
    hit: Option<IkGroundContact>,
    (may_lift, foot, dt): (bool, Option<Vec2>, f32),
) -> IkStep {
    match step {
        IkStep::Stepping {
            from,
            to,
            normal,
            progress,
        } => {
            let progress = progress + dt / leg.step_time.max(1e-3);
            if progress >= 1.0 {
                IkStep::Planted { at: to, normal }
            } else {
                IkStep::Stepping {
                    from,
                    to,
                    normal,
                    progress,
                }
            }
        }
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

/// Where the foot's chain reaches this tick: its plant, or the point of its arc (never below
/// the ground the probe found under it); none while it has not found the ground.
fn target_of(leg: &IkLeg, step: &IkStep, hit: Option<IkGroundContact>, up: Vec2) -> Option<Vec2> {
    match *step {
        IkStep::Lifted => None,
        IkStep::Planted { at, .. } => Some(at),
        IkStep::Stepping {
            from, to, progress, ..
        } => {
            let arc = from.lerp(to, progress) + up * (leg.step_height * (PI * progress).sin());
            // Above the ground under it (a hill between lift-off and landing).
            Some(match hit {
                Some(ground) if (ground.point - arc).dot(up) > 0.0 => {
                    arc + up * (ground.point - arc).dot(up)
                }
                _ => arc,
            })
        }
    }
}
