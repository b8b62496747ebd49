//! Bodies: chains that share joints, solved together.
//!
//! Put [`IkBody`] on the entity a character hangs from (not a joint: its `Transform` is the
//! body's frame, so mirror or move the whole body there). Every [`IkChain`] below it joins it
//! ([`IkChainOf`]): the joints from each chain's end up to the body (its `max_joints` of
//! them) form one tree, and each tick one run over that tree serves every chain's goal at
//! once (`solver::Body`), level by level of [`IkPriority`]: a lower level moves in the null
//! space of the higher ones, and gives up what it cannot do there, its status naming the
//! chain that held it ([`IkStatus::held_by`](super::IkStatus::held_by)). A joint may slide ([`IkSlider`]) instead of
//! turning. A chain whose target is an entity of the same body (a grip on a sword the main
//! hand holds) reaches for it as the body moves it, in the same run.
//!
//! The body's run has its own settings, on [`IkBody`]: iterations a tick, a run's iterations
//! and its restarts. What a chain of a body takes from its components: its target and
//! offset, `max_joints`, `settings.threshold` and `settings.constraints` (the others of its
//! [`IkSettings`](super::IkSettings), the method and its knobs, are the lone chain's: a chain
//! of a body that sets one is told once that it does not apply), [`IkPriority`], [`IkAim`](super::IkAim) (its angle and
//! threshold), [`IkSpeedLimit`](super::IkSpeedLimit), [`IkSoftReach`](super::IkSoftReach),
//! [`IkBend`](super::IkBend) (a side or a pole: the middle one of the joints the chain has
//! alone is held to that side of the line from the first of them to the target) and
//! [`IkWeight`](super::IkWeight) (a joint shares the largest weight of its chains), and each
//! joint's limits, stiffness, preferred angle and `max_speed`; [`IkControl`](super::IkControl)
//! pauses and steps a body as it does a lone chain. In each frame ([`IkSystems::Frame`](super::IkSystems::Frame)) the run goes on
//! towards the goals as they stand then, the shown pose follows it under the speed limits, the
//! joints' `Transform`s are written (over the animated pose by weight: a rotation someone else
//! set on a turning joint is the animation's, a new translation a new rest) and each chain's
//! [`IkStatus`](super::IkStatus) is measured on the IK's pose shown (the drawn one at weight 1);
//! [`IkRunEnded`](super::IkRunEnded) is sent as for a lone chain.

use bevy::prelude::*;

use super::components::{IkChain, IkInvalid};
use crate::solver::{self, BodyGoal, BodyRun};

pub(super) mod build;
mod solve;
mod watch;

/// The root of a body: every [`IkChain`] below this entity is solved with the others, in one
/// run over the joints they share.
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// # let mut world = World::new();
/// // A torso with two arms: both hands' chains reach up to the spine.
/// let body = world.spawn((Transform::default(), IkBody::default())).id();
/// let spine = world
///     .spawn((IkJoint::new().with_limits(-0.5, 0.5).with_preferred(0.0, 1.0), ChildOf(body)))
///     .id();
/// for (side, target) in [(-1.0, Vec2::new(-40.0, 30.0)), (1.0, Vec2::new(40.0, 30.0))] {
///     let shoulder = world
///         .spawn((Transform::from_xyz(0.0, 60.0, 0.0), IkJoint::new(), ChildOf(spine)))
///         .id();
///     let elbow = world
///         .spawn((Transform::from_xyz(side * 30.0, 0.0, 0.0), IkJoint::new(), ChildOf(shoulder)))
///         .id();
///     world.spawn((
///         Transform::from_xyz(side * 30.0, 0.0, 0.0),
///         IkChain::to_point(target),
///         IkPriority::level(1),
///         ChildOf(elbow),
///     ));
/// }
/// ```
#[derive(Component, Debug, Clone, Copy, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq)]
#[require(Transform)]
pub struct IkBody {
    /// Iterations the body's run may take each tick, and again each frame when its goals
    /// moved since, ≥ 1 (0 is refused with a warning). Default:
    /// [`IkBody::DEFAULT_ITERATIONS_PER_TICK`], 30.
    pub iterations_per_tick: u32,
    /// A run ends best effort after this many iterations, over its restarts, ≥ 1 (0 is
    /// refused with a warning). The body's run serves every chain of it: a chain's own
    /// [`IkSettings::max_iterations`](super::IkSettings::max_iterations) does not apply
    /// inside a body. Default: [`IkBody::DEFAULT_MAX_ITERATIONS`], 200.
    pub max_iterations: u32,
    /// How many more attempts a stalled run makes from other poses, when its goals jumped
    /// (a goal that moves a little each tick is tracked from the pose it has, without
    /// restarts: they would jump the pose away). A chain's own
    /// [`IkSettings::restarts`](super::IkSettings::restarts) does not apply inside a body.
    /// Default: [`IkBody::DEFAULT_RESTARTS`], 8.
    pub restarts: u32,
}

impl IkBody {
    /// Iterations a tick unless set otherwise.
    pub const DEFAULT_ITERATIONS_PER_TICK: u32 = 30;
    /// A run's iterations unless set otherwise.
    pub const DEFAULT_MAX_ITERATIONS: u32 = 200;
    /// A run's restarts unless set otherwise.
    pub const DEFAULT_RESTARTS: u32 = 8;
}

impl Default for IkBody {
    fn default() -> Self {
        Self {
            iterations_per_tick: Self::DEFAULT_ITERATIONS_PER_TICK,
            max_iterations: Self::DEFAULT_MAX_ITERATIONS,
            restarts: Self::DEFAULT_RESTARTS,
        }
    }
}

/// A chain's priority inside its [`IkBody`]: level 0 first (feet planted, say), then 1
/// (hands on their grips), 2 (aim and look)...; each level solved in the null space of the
/// levels before it. Goals of one level share what they cannot all have by `weight`.
/// Without it a chain is level 0, weight 1. (A chain outside a body ignores it.)
#[derive(Component, Debug, Clone, Copy, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq)]
pub struct IkPriority {
    /// The level, 0 first. Default: 0.
    pub level: u8,
    /// The goal's weight among the goals of its level, > 0. Default: 1.
    pub weight: f32,
}

impl Default for IkPriority {
    fn default() -> Self {
        Self::level(0)
    }
}

impl IkPriority {
    /// Level `level`, weight 1.
    pub const fn level(level: u8) -> Self {
        Self { level, weight: 1.0 }
    }

    /// The same level with `weight`.
    pub const fn with_weight(self, weight: f32) -> Self {
        Self { weight, ..self }
    }
}

/// A joint of a body that slides rather than turns: its `Transform::translation` moves along
/// `axis` (in its parent's space) from where it stands at rest, by `position`, within
/// `min..=max`. A pelvis that lowers, a body root allowed to move. (Only bodies move it.)
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// # let mut world = World::new();
/// # let body = world.spawn(IkBody::default()).id();
/// // Hips 90 units up that may drop 60 to help a hand reach the ground.
/// world.spawn((
///     Transform::from_xyz(0.0, 90.0, 0.0),
///     IkSlider::new(Vec2::Y).with_limits(-60.0, 5.0).with_stiffness(2.0),
///     ChildOf(body),
/// ));
/// ```
#[derive(Component, Debug, Clone, Copy, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq)]
#[require(Transform)]
pub struct IkSlider {
    /// The direction of the slide, in the parent's space (its length is the distance one
    /// unit of `position` moves). Default: none; [`IkSlider::new`] sets it.
    pub axis: Vec2,
    /// How far along `axis` the joint stands from its rest, units of `axis`. Default: 0.
    pub position: f32,
    /// The smallest `position` (`-f32::INFINITY` for none). Default: `-f32::INFINITY`.
    pub min: f32,
    /// The largest `position` (`f32::INFINITY` for none); `min <= max`. Default:
    /// `f32::INFINITY`.
    pub max: f32,
    /// How much it resists moving, ≥ 0 (0 free; 1 as much as the others together): its
    /// share of each step is 1 / (1 + stiffness), and the posture pulls it back to 0.
    /// Default: 0.
    pub stiffness: f32,
}

impl IkSlider {
    /// The position as the plugin takes it: a NaN or infinite one is the rest.
    pub(super) fn mended_position(&self) -> f32 {
        if self.position.is_finite() {
            self.position
        } else {
            0.0
        }
    }

    /// A free slide along `axis`, at rest.
    pub const fn new(axis: Vec2) -> Self {
        Self {
            axis,
            position: 0.0,
            min: f32::NEG_INFINITY,
            max: f32::INFINITY,
            stiffness: 0.0,
        }
    }

    /// The same slide within `min..=max`.
    pub const fn with_limits(self, min: f32, max: f32) -> Self {
        Self { min, max, ..self }
    }

    /// The same slide with `stiffness`.
    pub const fn with_stiffness(self, stiffness: f32) -> Self {
        Self { stiffness, ..self }
    }
}

/// The [`IkBody`] a chain belongs to (set by the plugin for every [`IkChain`] below a body).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq)]
#[relationship(relationship_target = IkBodyChains)]
pub struct IkChainOf(#[entities] pub Entity);

/// The chains of a body ([`IkChainOf`]'s other side, kept by Bevy).
#[derive(Component, Debug, Default, Clone, PartialEq, Eq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq)]
#[relationship_target(relationship = IkChainOf)]
pub struct IkBodyChains(Vec<Entity>);

/// What a body's joint stood at when the body took it: the rotation and translation its
/// value turns and slides from.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub(super) struct IkBodyRest {
    rotation: Quat,
    translation: Vec3,
    /// The `Transform` the body last wrote: another translation is a game's edit (a new
    /// rest), another rotation of a turning joint the animation's pose.
    written: Option<(Quat, Vec3)>,
    /// The animated pose's angle from rest that the IK was blended over last (radians).
    base: f32,
}

/// A body's solver state, on its [`IkBody`] entity.
#[derive(Component, Debug, Clone, Default)]
pub struct IkBodySolver {
    /// The body as last measured: joints, chains, the tree, each chain's goal.
    shape: build::BodyShape,
    /// Why each chain has no goal this frame, when it has none.
    invalid: Vec<Option<IkInvalid>>,
    /// The goals of the chains that have one, and the chain (index) of each.
    goals: Vec<BodyGoal>,
    goal_chain: Vec<usize>,
    /// Solved and shown values, and the values last written to the joints' components.
    solved: Vec<f64>,
    shown: Vec<f64>,
    written: Vec<f32>,
    run: BodyRun,
    settings: solver::BodySettings,
    /// The world's affine of the body's frame, and its scale (world units a body unit).
    frame: bevy::math::Affine3A,
    scale: f64,
    /// What moves the shown pose towards the solver's best, and how far each joint may move
    /// this frame.
    follower: solver::BodyFollower,
    moves: Vec<f64>,
    /// Joints the body had before its last measure and has no longer: given back their
    /// rest at the next write.
    dropped: Vec<Entity>,
    /// Whether a run started since its chains' statuses were last told, and in a frame,
    /// whether a speed held the shown pose back (the statuses are then measured on it).
    started: bool,
    held: Option<bool>,
    /// The poses a frame measures its statuses on (the one shown, the run's best), kept so
    /// that no frame allocates them.
    poses: [solver::BodyPose; 2],
    /// When the body was last measured (or found unchanged), and last wrote its joints.
    checked: bevy::ecs::change_detection::Tick,
    wrote: bevy::ecs::change_detection::Tick,
}

impl IkBodySolver {
    /// The joints, in the solver's order.
    pub fn joints(&self) -> &[Entity] {
        &self.shape.joints
    }

    /// The chains, in the order the solver takes their goals.
    pub fn chains(&self) -> &[Entity] {
        &self.shape.chains
    }

    /// Each joint's shown value: radians for a turn, units of its axis for a slide.
    pub fn shown(&self) -> impl ExactSizeIterator<Item = f32> + '_ {
        self.shown.iter().map(|&v| v as f32)
    }

    /// The world point of `point` in the body's frame.
    fn to_world(&self, point: solver::Point) -> Vec2 {
        self.frame
            .transform_point3(Vec3::new(point.x as f32, point.y as f32, 0.0))
            .truncate()
    }

    /// Each live goal's effector and target in the world, with its chain and level, at the
    /// shown pose: what the gizmos draw.
    pub fn goal_points(&self) -> Vec<(Entity, u8, Vec2, Vec2)> {
        let pose = self.shape.body.pose(&self.shown);
        self.goals
            .iter()
            .zip(&self.goal_chain)
            .map(|(goal, &c)| {
                let (effector, target) = pose.goal_ends(goal);
                (
                    self.shape.chains[c],
                    goal.level,
                    self.to_world(effector),
                    self.to_world(target),
                )
            })
            .collect()
    }

    /// The bones at the shown pose, in the world: from each joint's parent joint (or the
    /// body's origin) to the joint, and from each goal's joint to its effector.
    pub fn bones(&self) -> Vec<(Vec2, Vec2)> {
        let body = &self.shape.body;
        let pose = body.pose(&self.shown);
        let origins: Vec<solver::Point> = pose.origins().collect();
        let mut bones: Vec<(Vec2, Vec2)> = body
            .joints
            .iter()
            .zip(&origins)
            .map(|(joint, &at)| {
                let from = joint.parent.map_or(solver::Point::ZERO, |p| origins[p]);
                (self.to_world(from), self.to_world(at))
            })
            .collect();
        for goal in &self.goals {
            let effector = pose.point(goal.joint, goal.point);
            bones.push((self.to_world(origins[goal.joint]), self.to_world(effector)));
        }
        bones
    }

    /// The world position of each joint at the shown pose.
    pub fn joint_points(&self) -> Vec<Vec2> {
        self.shape
            .body
            .origins(&self.shown)
            .into_iter()
            .map(|p| self.to_world(p))
            .collect()
    }
}

/// The bodies' part of the plugin: their types and observers; which chains belong to which
/// body, before the lone chains are measured; their tick's solve, before the lone chains
/// spend the steps a pause allows; and their frame (their run on towards the goals as they
/// stand, the shown pose followed, joints and statuses written, ended runs told), before the
/// lone chains'.
pub(super) fn plugin(
    app: &mut App,
    schedule: bevy::ecs::intern::Interned<dyn bevy::ecs::schedule::ScheduleLabel>,
) {
    use super::sets::IkSystems;
    app.register_type::<IkBody>()
        .register_type::<IkPriority>()
        .register_type::<IkSlider>()
        .register_type::<IkChainOf>()
        .register_type::<IkBodyChains>()
        .init_resource::<build::IkBodyNews>()
        .add_observer(build::note::<Add, IkBody>)
        .add_observer(build::note::<Remove, IkBody>)
        .add_observer(build::note::<Add, IkChain>)
        .add_observer(build::note::<Insert, ChildOf>)
        .add_observer(build::note::<Remove, ChildOf>)
        .add_observer(build::give_back)
        .add_systems(
            schedule,
            (
                solve::warn_bad_bodies,
                solve::warn_ignored_settings,
                solve::solve_bodies,
            )
                .chain()
                .in_set(IkSystems::Solve)
                // A game without bodies pays nothing for them.
                .run_if(any_with_component::<IkBody>)
                // Before the lone chains spend the steps a pause allows.
                .before(crate::plugin::solve::solve_chains),
        )
        .add_systems(schedule, build::assign_chains.in_set(IkSystems::Prepare))
        .add_systems(
            PostUpdate,
            (
                solve::show_bodies,
                solve::write_bodies,
                solve::end_body_runs,
            )
                .chain()
                .in_set(IkSystems::Frame)
                .run_if(any_with_component::<IkBodySolver>)
                .before(crate::plugin::frame::show_chains),
        );
}
