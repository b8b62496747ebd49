//! The components a game puts on its own entities, and the event a chain sends when a run
//! ends.

use std::num::NonZeroU32;

use bevy::prelude::*;

use super::goals::IkSpeedLimit;
use super::settings::IkSettings;
use crate::solver::{self, EndReason, RunStatus};

/// A revolute joint at this entity's origin, turning it about its parent's z axis.
///
/// The pose the hierarchy has when its chain is first solved is the joint's rest pose
/// (angle 0); `angle` and the limits are measured from it. Angles are in radians,
/// **counter-clockwise positive**, as Bevy's `Rot2`, `Quat::from_rotation_z` and
/// `Transform::rotate_z` count them: `max` is how far the joint may turn counter-clockwise
/// and `min` (usually negative) how far clockwise.
///
/// The plugin writes `angle` in each drawn frame whose pose moved (by the end of
/// [`IkSystems::Display`](super::IkSystems::Display)): the angle that frame shows. A game may write it, or the limits, at any time and the
/// chain picks the edit up at its next tick (starting a new run from there).
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// # let mut world = World::new();
/// # let shoulder = world.spawn(IkJoint::new()).id();
/// // An elbow 100 units up its upper arm that bends one way only, and slowly.
/// world.spawn((
///     Transform::from_xyz(0.0, 100.0, 0.0),
///     IkJoint::new().with_limits_deg(-150.0, 0.0).with_max_speed(3.0),
///     ChildOf(shoulder),
/// ));
/// ```
#[derive(Component, Debug, Clone, Copy, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq)]
#[require(Transform)]
pub struct IkJoint {
    /// Angle from the rest pose, radians, counter-clockwise positive. Default: 0.
    pub angle: f32,
    /// Lower limit (the furthest clockwise), radians, counter-clockwise positive
    /// (`-f32::INFINITY` for none). Default: `-f32::INFINITY`.
    pub min: f32,
    /// Upper limit (the furthest counter-clockwise), radians, counter-clockwise positive
    /// (`f32::INFINITY` for none); `min <= max`. Default: `f32::INFINITY`.
    pub max: f32,
    /// The angle this joint's chain pulls it towards with its [`IkPosture`](super::IkPosture),
    /// radians from the rest pose, counter-clockwise positive (0: the rest pose). Default: 0.
    pub preferred: f32,
    /// How strongly the posture holds this joint at `preferred`, ≥ 0 (1 the usual; 0 not
    /// at all; a stiff joint strays less, and the chain's other joints move more).
    /// Default: 1.
    pub stiffness: f32,
    /// This joint's own speed limit, radians per second of the plugin's schedule time
    /// (infinite, the default: only its chain's [`IkSpeedLimit`]); the lower of the
    /// two holds. NaN is none; below 0 is 0 (the joint holds still). Default:
    /// `f32::INFINITY`.
    pub max_speed: f32,
}

impl Default for IkJoint {
    fn default() -> Self {
        Self::new()
    }
}

impl IkJoint {
    /// A joint without limits, at its rest pose.
    pub const fn new() -> Self {
        Self {
            angle: 0.0,
            min: f32::NEG_INFINITY,
            max: f32::INFINITY,
            preferred: 0.0,
            stiffness: 1.0,
            max_speed: f32::INFINITY,
        }
    }

    /// This joint turning no faster than `radians_per_second` (its chain's limit still
    /// holds where it is lower).
    pub const fn with_max_speed(self, radians_per_second: f32) -> Self {
        Self {
            max_speed: radians_per_second,
            ..self
        }
    }

    /// The angle as the plugin takes it, radians from the rest pose: a NaN or infinite one
    /// is the rest pose. The one place a joint's angle is mended, for lone chains and bodies.
    pub(super) fn mended_angle(&self) -> f32 {
        if self.angle.is_finite() {
            self.angle
        } else {
            0.0
        }
    }

    /// The preferred angle as the plugin takes it: a NaN or infinite one is the rest pose.
    pub(super) fn mended_preferred(&self) -> f64 {
        if self.preferred.is_finite() {
            f64::from(self.preferred)
        } else {
            0.0
        }
    }

    /// The stiffness as the plugin takes it: below 0, NaN or infinite is 0 (not held).
    pub(super) fn mended_stiffness(&self) -> f64 {
        if self.stiffness.is_finite() {
            f64::from(self.stiffness.max(0.0))
        } else {
            0.0
        }
    }

    /// This joint's speed limit as the plugin takes it: NaN none, below 0 is 0.
    pub(super) fn speed_limit(&self) -> f64 {
        if self.max_speed.is_nan() {
            f64::INFINITY
        } else {
            f64::from(self.max_speed).max(0.0)
        }
    }

    /// This joint preferring `angle` radians from its rest pose, held there as `stiffness`
    /// says, when its chain keeps a posture ([`IkPosture`](super::IkPosture)).
    pub const fn with_preferred(self, angle: f32, stiffness: f32) -> Self {
        Self {
            preferred: angle,
            stiffness,
            ..self
        }
    }

    /// This joint limited to `[min, max]`, radians from the rest pose, counter-clockwise
    /// positive.
    pub const fn with_limits(self, min: f32, max: f32) -> Self {
        Self { min, max, ..self }
    }

    /// This joint limited to `[min, max]`, in degrees, counter-clockwise positive.
    pub fn with_limits_deg(self, min: f32, max: f32) -> Self {
        self.with_limits(min.to_radians(), max.to_radians())
    }

    /// This joint starting at `angle` radians from its rest pose (counter-clockwise
    /// positive).
    pub const fn with_angle(self, angle: f32) -> Self {
        Self { angle, ..self }
    }

    /// The limits as the solver takes them, in radians from the rest pose: a swapped pair
    /// is put in order and a NaN bound means no bound, so no value can break a run.
    pub fn limits(&self) -> solver::Limits {
        mended_limits(self.min, self.max)
    }
}

/// What a chain reaches for.
#[derive(Debug, Clone, Copy, PartialEq, Reflect)]
pub enum IkTarget {
    /// Nothing: the chain holds its pose.
    None,
    /// A fixed point in the world, world units.
    Point(Vec2),
    /// Another entity's origin, followed as it moves (read from its `Transform` and its
    /// ancestors'; an entity that is gone holds the chain where it is).
    Entity(Entity),
}

/// A goal a run gave up on: see [`IkState::BestEffort`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Reflect)]
pub enum IkGoal {
    /// The end effector ended beyond the threshold from the target.
    Position,
    /// The position was met, the last link's angle not (beyond the aim's threshold).
    Angle,
}

/// The end of a chain of [`IkJoint`]s: this entity's origin plus `offset` (in its own
/// frame) is the end effector, and it reaches for `target`.
///
/// The chain's joints are the [`IkJoint`]s among this entity and its ancestors, nearest
/// first, up to `max_joints` of them, never one that already belongs to another chain and
/// none from another chain's end up: a chain on another chain's hand (a finger on an arm)
/// takes the joints below the hand, and the hand is its frame, which moves it with the arm.
/// The plugin finds them when the chain is added and links them to it with the
/// [`IkJointOf`] relationship; link lengths and rest directions are read from the
/// hierarchy's `Transform`s then, so any skeleton works. A change to that shape (a joint
/// moved along its parent, a joint added or removed, a new parent anywhere from this
/// entity up to the root joint, a new `offset` or `max_joints`) is measured again by
/// itself; removing the component frees the joints.
///
/// What every chain has is here; the goals beside the position are components of their
/// own on the same entity, each off while absent: [`IkBend`](super::IkBend),
/// [`IkAim`](super::IkAim), [`IkPosture`](super::IkPosture),
/// [`IkSoftReach`](super::IkSoftReach), [`IkWeight`](super::IkWeight), and
/// [`IkSpeedLimit`], which a chain has (10 rad/s) until it is removed.
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// # let mut world = World::new();
/// # let ball = world.spawn(Transform::default()).id();
/// // A hand 30 units up its wrist joint following a ball, with the elbow and shoulder
/// // above it: three joints, whatever the hierarchy holds above them.
/// world.spawn((
///     IkChain::following(ball)
///         .with_offset(Vec2::new(0.0, 30.0))
///         .with_max_joints(3),
///     IkJoint::new().with_limits_deg(-60.0, 60.0),
/// ));
/// ```
#[derive(Component, Debug, Clone, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq)]
#[require(IkStatus, Transform, IkSpeedLimit)]
pub struct IkChain {
    /// What the end effector reaches for. Default: [`IkTarget::None`].
    pub target: IkTarget,
    /// The end effector in this entity's frame, local units (e.g. the length of a hand
    /// whose entity is the wrist joint). Default: 0.
    pub offset: Vec2,
    /// How many joints up the hierarchy belong to the chain, at most. Default: `None`:
    /// every joint up to the root.
    pub max_joints: Option<NonZeroU32>,
    /// The solver's settings: method, damping, step fraction, threshold (world units),
    /// iteration cap, stall window, restarts, constraints on or off. Default
    /// [`IkSettings::default`] (`limit-aware` at full steps; `two-bone`, exact, for a
    /// chain of two joints).
    pub settings: IkSettings,
    /// Solver iterations this chain may run per tick of the plugin's schedule, ≥ 1 (0 is
    /// refused with a warning, the chain keeping its budget); a run that needs more goes on
    /// over later ticks. Default: [`IkChain::DEFAULT_ITERATIONS_PER_TICK`], 64.
    pub iterations_per_tick: u32,
}

impl Default for IkChain {
    fn default() -> Self {
        Self::new(IkTarget::None)
    }
}

impl IkChain {
    /// Iterations per tick unless set otherwise: a typical full-step solve (about ten
    /// iterations) ends within its first tick, a hard one within a few.
    pub const DEFAULT_ITERATIONS_PER_TICK: u32 = 64;

    /// A chain reaching for `target` with the default solver (`limit-aware` at full steps;
    /// `two-bone`, exact, for a chain of two joints).
    pub fn new(target: IkTarget) -> Self {
        Self {
            target,
            offset: Vec2::ZERO,
            max_joints: None,
            settings: IkSettings::default(),
            iterations_per_tick: Self::DEFAULT_ITERATIONS_PER_TICK,
        }
    }

    /// A chain reaching for a fixed world point.
    pub fn to_point(point: Vec2) -> Self {
        Self::new(IkTarget::Point(point))
    }

    /// A chain following another entity.
    pub fn following(entity: Entity) -> Self {
        Self::new(IkTarget::Entity(entity))
    }

    /// This chain with its end effector at `offset` in this entity's frame.
    pub fn with_offset(self, offset: Vec2) -> Self {
        Self { offset, ..self }
    }

    /// This chain with at most `joints` joints, ≥ 1. Every joint up to the root is
    /// `max_joints: None`, the default; 0 is refused with a warning, the chain keeping the
    /// joints it had.
    pub fn with_max_joints(self, joints: u32) -> Self {
        match NonZeroU32::new(joints) {
            Some(joints) => Self {
                max_joints: Some(joints),
                ..self
            },
            None => {
                warn!(
                    "IkChain::with_max_joints(0): a chain has at least one joint (every joint \
                     up to the root is `max_joints: None`); keeping {:?}",
                    self.max_joints
                );
                self
            }
        }
    }

    /// This chain with other solver settings (an [`IkSettings`], or the solver's own
    /// [`SolverSettings`](crate::solver::SolverSettings)).
    pub fn with_settings(self, settings: impl Into<IkSettings>) -> Self {
        Self {
            settings: settings.into(),
            ..self
        }
    }

    /// This chain with another iteration budget per tick, ≥ 1 (0 is refused where the chain
    /// is read, with a warning).
    pub fn with_iterations_per_tick(self, iterations: u32) -> Self {
        Self {
            iterations_per_tick: iterations,
            ..self
        }
    }
}

/// A member joint of a chain: which chain entity it belongs to. Inserted by the plugin;
/// Bevy keeps the chain's [`IkChainJoints`] in step with it.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Component, Debug, PartialEq)]
#[relationship(relationship_target = IkChainJoints, allow_self_referential)]
#[component(storage = "SparseSet")]
pub struct IkJointOf(#[entities] pub Entity);

/// The joints of a chain (on the chain's entity), in no particular order: the solver
/// orders them by the hierarchy, root first.
#[derive(Component, Debug, Default, PartialEq, Eq, Reflect)]
#[reflect(Component, Debug)]
#[relationship_target(relationship = IkJointOf)]
#[component(storage = "SparseSet")]
pub struct IkChainJoints(Vec<Entity>);

/// Where a chain's current run stands.
#[derive(Debug, Clone, Copy, Default, PartialEq, Reflect)]
pub enum IkState {
    /// No run yet: no target, or the chain has not been solved yet.
    #[default]
    Idle,
    /// Iterating towards the target.
    Moving,
    /// The end effector is within the threshold of the target.
    Reached,
    /// The run ended short of the target, holding the best pose it found.
    BestEffort {
        /// Why the run ended short.
        reason: EndReason,
        /// The goal its best pose missed: the position, or (the position met) the aim.
        given_up: IkGoal,
    },
    /// The chain cannot be solved as it stands: it holds its pose until the cause is
    /// mended, which wakes it.
    Invalid(IkInvalid),
}

/// Why a chain is [`IkState::Invalid`]. Each cause is warned about once, with its entity;
/// its `Display` text says what to do.
#[derive(Debug, Clone, Copy, PartialEq, Reflect, thiserror::Error)]
pub enum IkInvalid {
    /// No [`IkJoint`] on the chain's entity or above it.
    #[error("no IkJoint on this entity or above it: nothing to turn")]
    NoJoints,
    /// The nearest joint above the chain already turns for another chain (a joint is in one
    /// chain).
    #[error(
        "the nearest IkJoint, on {joint}, already turns for {} (a joint is in one chain): put an \
         IkBody above both to solve them together, give this chain joints of its own, or set \
         that chain's max_joints so that it stops below this one",
        owner.map_or_else(|| "another chain".to_string(), |o| format!("chain {o}"))
    )]
    JointsTaken {
        /// The joint the walk up from the chain stopped at.
        joint: Entity,
        /// The chain that has it, when it is measured already.
        owner: Option<Entity>,
    },
    /// An entity between the chain's joints lost its `Transform` or parent mid-measure.
    #[error("the hierarchy between the chain's joints is broken")]
    HierarchyBroken,
    /// Every link has length 0.
    #[error("every link has length 0: the end effector sits on the root joint")]
    ZeroLength,
    /// A joint's `Transform` is NaN or infinite.
    #[error("a joint's Transform is not finite")]
    JointNotFinite,
    /// [`IkChain::offset`] is NaN or infinite.
    #[error("the chain's offset (IkChain::offset) is not a finite vector")]
    OffsetNotFinite,
    /// The `Transform` of the root joint's parent, or of an entity above it, is NaN or
    /// infinite.
    #[error(
        "the Transform of the chain's root joint's parent, or of an entity above it, is not \
         finite (NaN or infinite): the chain holds its pose"
    )]
    FrameNotFinite,
    /// The root joint's parent has a zero or non-finite scale.
    #[error("the chain's parent has a zero or non-finite scale: the chain holds its pose")]
    FrameScale,
    /// The [`IkTarget::Entity`] has no `Transform` (despawned, or never had one).
    #[error("the target entity has no Transform (despawned?): the chain holds its pose")]
    TargetGone,
    /// The target point, in the chain's frame, is not finite or beyond ±1e12 world units.
    #[error("target ({x}, {y}) is not a finite point within ±1e12 world units")]
    TargetNotFinite {
        /// The target's x in the chain's frame.
        x: f32,
        /// The target's y in the chain's frame.
        y: f32,
    },
    /// The pole of an [`IkBend`](super::IkBend) is not finite.
    #[error("the pole (IkBend) is not a finite point")]
    PoleNotFinite,
    /// The aim's direction is not finite (a NaN angle, or a rotation that is not).
    #[error("the aim's angle is not a finite number")]
    AimNotFinite,
}

impl IkState {
    /// Whether a run has ended (reached or best effort).
    pub fn is_finished(self) -> bool {
        matches!(self, Self::Reached | Self::BestEffort { .. })
    }

    /// The run's status, when a run stands (not `Idle` or `Invalid`).
    pub fn run_status(self) -> Option<RunStatus> {
        match self {
            Self::Moving => Some(RunStatus::Moving),
            Self::Reached => Some(RunStatus::Reached),
            Self::BestEffort { reason, .. } => Some(RunStatus::BestEffort(reason)),
            Self::Idle | Self::Invalid(_) => None,
        }
    }

    /// The goal a best effort gave up on (`None` in every other state).
    pub fn given_up(self) -> Option<IkGoal> {
        match self {
            Self::BestEffort { given_up, .. } => Some(given_up),
            _ => None,
        }
    }
}

/// `idle`, `invalid: ` and its cause, or the run's status in words ([`RunStatus`]'s).
impl std::fmt::Display for IkState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.run_status() {
            Some(status) => status.fmt(f),
            None => match self {
                Self::Invalid(cause) => write!(f, "invalid: {cause}"),
                _ => f.write_str("idle"),
            },
        }
    }
}

/// How a chain's current run is doing, for game code to read. Written by the plugin.
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// fn report(chains: Query<(Entity, &IkStatus), Changed<IkStatus>>) {
///     for (chain, status) in &chains {
///         match status.state {
///             IkState::Reached => info!("{chain} is there"),
///             IkState::BestEffort { given_up, .. } => {
///                 info!("{chain} gave up its {given_up:?}, {} away", status.distance)
///             }
///             IkState::Invalid(cause) => warn!("{chain}: {cause}"),
///             IkState::Idle | IkState::Moving => {}
///         }
///     }
/// }
/// # App::new().add_systems(Update, report);
/// ```
#[derive(Component, Debug, Clone, Default, PartialEq, Reflect)]
#[reflect(Component, Debug, Default, PartialEq)]
pub struct IkStatus {
    /// Where the run stands.
    pub state: IkState,
    /// Iterations the current run has done (over all its restarts). In an
    /// [`IkBody`](super::IkBody): the body's run's, which serves every chain of it.
    pub iterations: u32,
    /// How many times the current run restarted from another pose (in a body: the body's
    /// run).
    pub restarts: u32,
    /// Distance from the end effector, in the pose the latest frame shows, to the target,
    /// world units. Written in each drawn frame ([`IkSystems::Frame`](super::IkSystems::Frame)) while the chain is
    /// awake; a sleeping chain keeps the value it fell asleep with.
    pub distance: f32,
    /// Smallest distance the current run has seen, world units. In a body: the distance at
    /// the best pose of the body's run, which ranks poses by every goal, level by level (a
    /// lower level's chain may have been nearer its target in a pose the run did not keep).
    pub best_distance: f32,
    /// With an [`IkAim`](super::IkAim): the angle between the last link, in the pose the latest frame
    /// shows, and the aim, radians, ≥ 0; `None` without an aim.
    pub angle_error: Option<f32>,
    /// The speed limit held the chain back in the latest frame: the solver's pose is further
    /// on than the one shown, which follows it at the [`IkSpeedLimit`]. The run counts as
    /// ended (reached or best effort) only once the shown pose has caught up; `distance` is
    /// the shown pose's.
    pub speed_limited: bool,
    /// Runs this chain has started (a run starts at each new target or edit).
    pub runs: u64,
    /// Number of joints in the chain.
    pub joints: u32,
    /// In an [`IkBody`](super::IkBody): the chain of a higher [`IkPriority`](super::IkPriority)
    /// whose goal kept this one from its own (`None` outside a body, or when none did).
    pub held_by: Option<Entity>,
}

impl IkStatus {
    /// Why the chain cannot be solved, when it is [`IkState::Invalid`].
    pub fn invalid(&self) -> Option<IkInvalid> {
        match self.state {
            IkState::Invalid(cause) => Some(cause),
            _ => None,
        }
    }
}

/// Sent to a chain's entity when one of its runs ends, reached or best effort (a run that
/// starts already within the threshold sends none, nor one that ends within its first tick
/// in the state the chain was already in: a chain keeping up with a moving target). Observe
/// it on the entity (`commands.entity(chain).observe(..)`) or globally
/// (`app.add_observer(..)`).
#[derive(EntityEvent, Debug, Clone, Copy, PartialEq)]
pub struct IkRunEnded {
    /// The chain's entity.
    pub entity: Entity,
    /// How the run ended: [`IkState::Reached`] or [`IkState::BestEffort`].
    pub state: IkState,
    /// Iterations the run took.
    pub iterations: u32,
    /// Final distance to the target, world units.
    pub distance: f32,
    /// Final angle between the last link and the aim, radians; `None` without an aim.
    pub angle_error: Option<f32>,
}

impl IkRunEnded {
    /// The event of `entity`'s run as `status` tells it.
    pub(super) fn of(entity: Entity, status: &IkStatus) -> Self {
        Self {
            entity,
            state: status.state,
            iterations: status.iterations,
            distance: status.distance,
            angle_error: status.angle_error,
        }
    }
}

/// Limits from a component's two numbers as the solver takes them: a NaN is no limit, swapped
/// ones are put in order.
pub(super) fn mended_limits(min: f32, max: f32) -> solver::Limits {
    let min = if min.is_nan() {
        f64::NEG_INFINITY
    } else {
        f64::from(min)
    };
    let max = if max.is_nan() {
        f64::INFINITY
    } else {
        f64::from(max)
    };
    solver::Limits {
        min: min.min(max),
        max: max.max(min),
    }
}
