//! The goals a chain may have beside its position, each a component of its own on the
//! chain's entity: absent means off (or, for the speed limit, lifted).

use bevy::prelude::*;

use crate::solver;

/// Which way a chain bends: the side of the line from its root joint to its target that its
/// middle joint takes (the elbow of an arm, the knee of a leg). Without it, a chain bends
/// whichever way its method takes it.
///
/// The two signs are counted in the frame of the root joint's parent, as joint angles are,
/// so they mirror with a body flipped by a negative scale; so does a pole, a point the
/// plugin takes into that frame. A pole near the root–target line keeps the side taken
/// last ([`POLE_HYSTERESIS`](crate::solver::POLE_HYSTERESIS)), so a target crossing it does
/// not flip the limb.
///
/// A two-joint chain is solved exactly with that bend (`two-bone`). A longer chain's
/// middle joint (the `n / 2`-th) is held to the side by the Jacobian methods: a run whose
/// start pose has it on the other side starts from that pose mirrored across the
/// root–target line (if the limits allow), and once the target is met the joints the
/// goals leave free pull it over, as the posture pulls.
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// # let mut world = World::new();
/// // A knee that bends forward, whichever way the target swings.
/// world.spawn((IkChain::to_point(Vec2::new(0.0, -90.0)), IkBend::Clockwise));
/// ```
#[derive(Component, Debug, Clone, Copy, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq)]
pub enum IkBend {
    /// The middle joint's angle positive: the limb bends counter-clockwise, its middle
    /// joint to the right of the line from the root to the target.
    CounterClockwise,
    /// The middle joint's angle negative: bent clockwise, the middle joint to the left.
    Clockwise,
    /// The middle joint on the side of this world point (a pole), world units.
    TowardPoint(Vec2),
    /// The middle joint on the side of this entity's origin (a pole that moves); an entity
    /// that is gone leaves the chain free.
    TowardEntity(Entity),
}

/// An orientation goal beside the position: the world direction the chain's last link
/// (from its last joint to the end effector) is to point in. Without it, the position
/// alone.
///
/// Taken into the frame of the root joint's parent as the target is, so a body flipped by
/// a negative scale mirrors it. The position comes first: where both cannot be met (reach,
/// limits), the chain reaches as near as it can and points as near as it then can, and
/// [`IkState::BestEffort`](super::IkState::BestEffort) says which goal was missed. A chain
/// needs a third joint for the angle to be free of the position.
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// # let mut world = World::new();
/// // A hand reaching for a point with its blade pointing up and to the right.
/// world.spawn((
///     IkChain::to_point(Vec2::new(120.0, 40.0)),
///     IkAim::angle(std::f32::consts::FRAC_PI_4).with_threshold(0.02),
/// ));
/// ```
#[derive(Component, Debug, Clone, Copy, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq)]
pub struct IkAim {
    /// Where the last link is to point. Default: none; an aim is made with [`IkAim::angle`]
    /// or [`IkAim::rotation_of`].
    pub direction: IkAimDirection,
    /// The share of the angle error each iteration asks for, 0 to 1. Default: 1.
    pub weight: f32,
    /// A run is reached only when the last link's angle is within this of the aim, radians,
    /// ≥ 0. Default: [`IkAim::DEFAULT_THRESHOLD`] (about half a degree).
    pub threshold: f32,
}

/// The direction of an [`IkAim`].
#[derive(Debug, Clone, Copy, PartialEq, Reflect)]
pub enum IkAimDirection {
    /// This world angle, radians counter-clockwise from +x (as
    /// `Rot2::radians(angle) * Vec2::X`).
    Angle(f32),
    /// Along this entity's own +x axis (its world rotation), followed as it turns: the
    /// target's, to take a hand-held thing's grip as it is held. An entity without a
    /// `Transform` leaves the chain without an aim.
    RotationOf(Entity),
}

impl IkAim {
    /// [`IkAim::threshold`] unless set otherwise, radians.
    pub const DEFAULT_THRESHOLD: f32 = 0.01;

    /// Pointing the last link at a world angle, radians counter-clockwise from +x.
    pub const fn angle(radians: f32) -> Self {
        Self::new(IkAimDirection::Angle(radians))
    }

    /// Pointing the last link along `entity`'s +x axis.
    pub const fn rotation_of(entity: Entity) -> Self {
        Self::new(IkAimDirection::RotationOf(entity))
    }

    /// Pointing the last link along `direction`, at the default weight and threshold.
    pub const fn new(direction: IkAimDirection) -> Self {
        Self {
            direction,
            weight: 1.0,
            threshold: Self::DEFAULT_THRESHOLD,
        }
    }

    /// This aim asking for `weight` (0 to 1) of the angle error each iteration.
    pub const fn with_weight(self, weight: f32) -> Self {
        Self { weight, ..self }
    }

    /// This aim met within `radians`.
    pub const fn with_threshold(self, radians: f32) -> Self {
        Self {
            threshold: radians,
            ..self
        }
    }
}

/// A natural pose: once a run has met its goals, the joints the goals leave free are pulled
/// towards each [`IkJoint`](super::IkJoint)'s `preferred` angle, as stiff as its
/// `stiffness` says, without moving the goals. The Jacobian methods pull (CCD, FABRIK and
/// two-bone do not). Without it, no pull.
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// # let mut world = World::new();
/// world.spawn((IkChain::to_point(Vec2::new(60.0, 90.0)), IkPosture::new(0.5)));
/// ```
#[derive(Component, Debug, Clone, Copy, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq)]
pub struct IkPosture {
    /// The pull, 0 to 1 (0: none). Default: none; [`IkPosture::new`] sets it.
    pub weight: f32,
}

impl IkPosture {
    /// A pull of `weight` (0 to 1).
    pub const fn new(weight: f32) -> Self {
        Self { weight }
    }
}

/// The fastest any joint of the chain turns, radians per second of the plugin's schedule
/// time (its `Time`: the fixed clock in `FixedUpdate`), so that motion is the same at any
/// tick rate: the shown pose follows the solver's along a straight line in joint space,
/// every joint arriving at once, none faster than this or its own
/// [`IkJoint::max_speed`](super::IkJoint::max_speed).
/// [`IkStatus::speed_limited`](super::IkStatus::speed_limited) says when this holds the
/// chain back.
///
/// Every [`IkChain`](super::IkChain) has one (a required component) of
/// [`IkSpeedLimit::DEFAULT`], 10 rad/s; remove it to lift the limit (each joint's own
/// still holds), or write `f32::INFINITY`. 0 holds the chain still.
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// # let mut world = World::new();
/// // A slow, heavy arm.
/// world.spawn((IkChain::to_point(Vec2::new(60.0, 90.0)), IkSpeedLimit(2.0)));
/// ```
#[derive(Component, Debug, Clone, Copy, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq, Default)]
pub struct IkSpeedLimit(
    /// Radians per second, ≥ 0. Default: [`IkSpeedLimit::DEFAULT`], 10.
    pub f32,
);

impl IkSpeedLimit {
    /// The limit a chain starts with, radians per second: no joint turns more than
    /// 10 / 64 ≈ 0.16 rad in a tick at 64 ticks a second.
    pub const DEFAULT: Self = Self(solver::DEFAULT_MAX_SPEED as f32);
}

impl Default for IkSpeedLimit {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// A soft reach, world units: as the target goes beyond `reach − distance` from the root
/// joint, the end follows it less and less, arriving at full extension only when the
/// target is `distance` beyond it, so that the chain does not snap straight. Without it,
/// off. Finite and ≥ 0; above the reach is the reach.
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// # let mut world = World::new();
/// world.spawn((IkChain::to_point(Vec2::new(60.0, 90.0)), IkSoftReach(20.0)));
/// ```
#[derive(Component, Debug, Clone, Copy, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq)]
pub struct IkSoftReach(
    /// World units, finite and ≥ 0. Default: none (without the component, off).
    pub f32,
);

/// How much of the IK pose is shown over the pose the hierarchy already has (Bevy's
/// `AnimationPlayer`'s, or a game's own `Transform` rotations), 0 to 1 (0: the animation
/// alone). Each joint's rotation is the shortest-arc blend of the two, set after
/// `AnimationSystems` and before transform propagation; the IK keeps solving at every
/// weight, so nothing is lost when the weight goes to 0 and back. Without it, 1: the IK
/// alone.
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// # let mut world = World::new();
/// // Half the walking clip, half the reach.
/// world.spawn((IkChain::to_point(Vec2::new(60.0, 90.0)), IkWeight(0.5)));
/// ```
#[derive(Component, Debug, Clone, Copy, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq)]
pub struct IkWeight(
    /// 0 to 1. Default: none (without the component, 1).
    pub f32,
);

/// A chain's goals beside its position, as one query item: each absent component is that
/// goal off.
#[derive(bevy::ecs::query::QueryData)]
pub(super) struct ChainGoals {
    pub(super) bend: Option<Ref<'static, IkBend>>,
    pub(super) aim: Option<Ref<'static, IkAim>>,
    pub(super) posture: Option<Ref<'static, IkPosture>>,
    pub(super) speed: Option<Ref<'static, IkSpeedLimit>>,
    pub(super) soft: Option<Ref<'static, IkSoftReach>>,
    pub(super) weight: Option<Ref<'static, IkWeight>>,
}

/// A value a game wrote, taken if `ok`; else refused: warned about where it was written
/// (`changed` since the plugin last looked), naming the chain and the field, and `kept`
/// (the chain's last good value) used instead.
fn take(chain: Entity, field: &str, value: f32, ok: bool, changed: bool, kept: f32) -> f32 {
    if ok {
        return value;
    }
    if changed {
        warn!("IK chain {chain}: {field} = {value} is out of range; keeping {kept}");
    }
    kept
}

impl ChainGoalsItem<'_, '_> {
    /// Whether a goal was added or edited since the system last ran.
    pub(super) fn is_changed(&self) -> bool {
        self.bend.as_ref().is_some_and(Ref::is_changed)
            || self.aim.as_ref().is_some_and(Ref::is_changed)
            || self.posture.as_ref().is_some_and(Ref::is_changed)
            || self.speed.as_ref().is_some_and(Ref::is_changed)
            || self.soft.as_ref().is_some_and(Ref::is_changed)
            || self.weight.as_ref().is_some_and(Ref::is_changed)
    }

    /// Whether a goal was added or edited after `tick` (as `this_run` sees it).
    pub(super) fn changed_after(
        &self,
        tick: bevy::ecs::change_detection::Tick,
        this_run: bevy::ecs::change_detection::Tick,
    ) -> bool {
        let after =
            |changed: bevy::ecs::change_detection::Tick| changed.is_newer_than(tick, this_run);
        self.bend.as_ref().is_some_and(|g| after(g.last_changed()))
            || self.aim.as_ref().is_some_and(|g| after(g.last_changed()))
            || self
                .posture
                .as_ref()
                .is_some_and(|g| after(g.last_changed()))
            || self.speed.as_ref().is_some_and(|g| after(g.last_changed()))
            || self.soft.as_ref().is_some_and(|g| after(g.last_changed()))
            || self
                .weight
                .as_ref()
                .is_some_and(|g| after(g.last_changed()))
    }

    /// The goals of `chain` as they stand, each value out of its range refused ([`take`]):
    /// the chain keeps the value `last` (its goals at the last tick) holds for it, or the
    /// default for a goal it did not have. A refused value is warned of only when `loud`
    /// (the tick's read: the frame's reads the same edits again).
    pub(super) fn read(&self, chain: Entity, last: &Goals, loud: bool) -> Goals {
        let unit = |v: f32| (0.0..=1.0).contains(&v);
        let aim = self.aim.as_ref().map(|aim| {
            let was = last.aim.unwrap_or(IkAim::new(aim.direction));
            let changed = loud && aim.is_changed();
            IkAim {
                direction: aim.direction,
                weight: take(
                    chain,
                    "IkAim::weight",
                    aim.weight,
                    unit(aim.weight),
                    changed,
                    was.weight,
                ),
                threshold: take(
                    chain,
                    "IkAim::threshold",
                    aim.threshold,
                    aim.threshold.is_finite() && aim.threshold >= 0.0,
                    changed,
                    was.threshold,
                ),
            }
        });
        let posture = self.posture.as_ref().map_or(0.0, |p| {
            take(
                chain,
                "IkPosture::weight",
                p.weight,
                unit(p.weight),
                loud && p.is_changed(),
                last.posture,
            )
        });
        let max_speed = self.speed.as_ref().map_or(f32::INFINITY, |s| {
            take(
                chain,
                "IkSpeedLimit",
                s.0,
                s.0 >= 0.0,
                loud && s.is_changed(),
                last.max_speed,
            )
        });
        let softness = self.soft.as_ref().map_or(0.0, |s| {
            let ok = s.0.is_finite() && s.0 >= 0.0;
            take(
                chain,
                "IkSoftReach",
                s.0,
                ok,
                loud && s.is_changed(),
                last.softness,
            )
        });
        let weight = self.weight.as_ref().map_or(1.0, |w| {
            take(
                chain,
                "IkWeight",
                w.0,
                unit(w.0),
                loud && w.is_changed(),
                last.weight,
            )
        });
        Goals {
            bend: self.bend.as_deref().copied(),
            aim,
            posture,
            max_speed,
            softness,
            weight,
        }
    }
}

/// A chain's goals beside its position, as the stages take them: every value in its range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Goals {
    pub(super) bend: Option<IkBend>,
    /// Its weight in [0, 1] and its threshold ≥ 0.
    pub(super) aim: Option<IkAim>,
    /// The posture's pull, 0 to 1 (0: none).
    pub(super) posture: f32,
    /// Radians per second (infinite: no limit).
    pub(super) max_speed: f32,
    /// World units (0: off).
    pub(super) softness: f32,
    /// 0 to 1.
    pub(super) weight: f32,
}

impl Default for Goals {
    /// A new chain's: no goal, but the speed limit every chain starts with.
    fn default() -> Self {
        Self {
            bend: None,
            aim: None,
            posture: 0.0,
            max_speed: IkSpeedLimit::DEFAULT.0,
            softness: 0.0,
            weight: 1.0,
        }
    }
}

/// Filters the chains one of whose goals was added or edited (the goals the wake-up
/// check's `ChainEdits` scans).
pub(super) type GoalChanged = Or<(
    Changed<IkBend>,
    Changed<IkAim>,
    Changed<IkPosture>,
    Changed<IkSpeedLimit>,
    Changed<IkSoftReach>,
    Changed<IkWeight>,
)>;
