//! The IK as a Bevy plugin for any 2D hierarchy: put an [`IkJoint`] on each joint entity
//! of a parent/child hierarchy (sprites, meshes, plain `Transform`s), an [`IkChain`] on the
//! entity whose origin (plus an offset) should reach, and add [`IkPlugin`].
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy_ik2d::prelude::*;
//!
//! fn spawn(mut commands: Commands) {
//!     // Upper arm, forearm, hand: each joint at its parent's far end.
//!     let shoulder = commands.spawn((Transform::default(), IkJoint::new())).id();
//!     let elbow = commands
//!         .spawn((
//!             Transform::from_xyz(0.0, 100.0, 0.0),
//!             IkJoint::new().with_limits_deg(-150.0, 0.0),
//!             ChildOf(shoulder),
//!         ))
//!         .id();
//!     commands.spawn((
//!         Transform::from_xyz(0.0, 80.0, 0.0),
//!         IkJoint::new().with_limits_deg(-60.0, 60.0),
//!         IkChain::to_point(Vec2::new(90.0, 60.0)).with_offset(Vec2::new(0.0, 30.0)),
//!         ChildOf(elbow),
//!     ));
//! }
//!
//! App::new()
//!     .add_plugins((DefaultPlugins, IkPlugin::default()))
//!     .add_systems(Startup, spawn)
//!     .run();
//! ```
//!
//! Each tick of the plugin's schedule (`FixedUpdate` unless [`IkPlugin::new`] says
//! otherwise), in [`IkSystems`] order: chains whose shape changed (a joint moved along its
//! parent, added or removed, a new parent from the chain's end to its root) are measured
//! again, new chains measured from the hierarchy and their joints linked to them
//! ([`IkJointOf`] / [`IkChainJoints`]) and edited joints taken; then, chains in parallel,
//! each chain's target and any edited joint or setting are read, starting a new run from
//! the current pose, and the chain runs up to [`IkChain::iterations_per_tick`] iterations.
//!
//! Ticks solve; frames show. In every frame, in `PostUpdate` after Bevy's animation
//! (`AnimationSystems`), [`IkSystems::Frame`] reads again each chain whose target, frame or
//! goals moved since (in `Update`, or in the schedule after the IK), solves a full-step run
//! on from where the tick left it, and moves the pose shown towards the solver's no faster
//! than its [`IkSpeedLimit`] allows in the frame's time, and [`IkStatus`] is updated from
//! the pose shown. Then, in [`IkSystems::Display`] before transform propagation, each
//! joint's angle is written to its [`IkJoint`] and its `Transform` turned to it over the
//! animated pose by [`IkWeight`], and [`IkRunEnded`] is sent for runs that ended. A paced run (a step fraction
//! below 1) iterates only at ticks and is shown between its last two ticks' poses
//! ([`IkDisplay`]).
//!
//! A chain is read only when something its last read depended on changed (its target or
//! pole entity or their ancestors, its root joint's ancestors, its `IkChain`, its joints);
//! one whose run has ended and whose shown pose has arrived sleeps, and costs nothing until
//! then. [`IkRunEnded`] is not sent for a run that ends within its first tick in the state
//! the chain was already in (a chain keeping up with a moving target).
//!
//! Chains that share joints (two arms on one spine, two legs on one pelvis) go below an
//! [`IkBody`]: its chains are solved together, in one run over their joints, by
//! [`IkPriority`]; a joint may slide ([`IkSlider`]). See [`IkBody`].
//!
//! The plugin spawns nothing, reads no input and draws nothing; `IkGizmosPlugin` (feature
//! `gizmos`) draws every chain on Bevy's gizmos for debugging.

use bevy::app::AnimationSystems;
use bevy::ecs::intern::Interned;
use bevy::ecs::schedule::ScheduleLabel;
use bevy::prelude::*;

mod body;
mod components;
mod diagnostics;
mod display;
mod frame;
#[cfg(feature = "gizmos")]
mod gizmos;
mod goals;
mod prepare;
mod resources;
mod sets;
mod settings;
mod sleep;
mod solve;
mod state;
mod walk;

pub use body::{IkBody, IkBodyChains, IkBodySolver, IkChainOf, IkPriority, IkSlider};
pub use components::{
    IkChain, IkChainJoints, IkGoal, IkInvalid, IkJoint, IkJointOf, IkRunEnded, IkState, IkStatus,
    IkTarget,
};
pub use diagnostics::IkDiagnosticsPlugin;
#[cfg(feature = "gizmos")]
pub use gizmos::{IkGizmos, IkGizmosPlugin, status_color};
pub use goals::{IkAim, IkAimDirection, IkBend, IkPosture, IkSoftReach, IkSpeedLimit, IkWeight};
pub use resources::{IkControl, IkDisplay, IkLaneMode, IkLanes};
pub use sets::IkSystems;
pub use settings::IkSettings;
pub use state::{IkChainSolver, SolverView};
#[cfg(feature = "avian")]
pub use walk::IkAvianGround;
pub use walk::{
    IkGround, IkGroundContact, IkGroundHit, IkGroundProbe, IkLeg, IkRide, IkStep, IkWalkSystems,
};

/// Solves every [`IkChain`] in the world each tick of `schedule`.
pub struct IkPlugin {
    schedule: Interned<dyn ScheduleLabel>,
}

impl Default for IkPlugin {
    /// Solving in `FixedUpdate`; each frame shows its chains on their goals as they stand.
    fn default() -> Self {
        Self::new(FixedUpdate)
    }
}

impl IkPlugin {
    /// The plugin solving in `schedule` (`FixedUpdate`, `Update`, or one of your own).
    pub fn new(schedule: impl ScheduleLabel) -> Self {
        Self {
            schedule: schedule.intern(),
        }
    }
}

impl Plugin for IkPlugin {
    fn build(&self, app: &mut App) {
        let fixed = self.schedule == FixedUpdate.intern();
        // Registered by hand as well as by Bevy's automatic registration, which a game's
        // build may leave out: the inspector edits what the registry knows.
        app.register_type::<IkJoint>()
            .register_type::<IkChain>()
            .register_type::<IkStatus>()
            .register_type::<IkJointOf>()
            .register_type::<IkChainJoints>()
            .register_type::<IkChainSolver>()
            .register_type::<IkControl>()
            .register_type::<IkDisplay>()
            .register_type::<IkLanes>()
            .register_type::<IkLaneMode>()
            .register_type::<IkBend>()
            .register_type::<IkAim>()
            .register_type::<IkPosture>()
            .register_type::<IkSpeedLimit>()
            .register_type::<IkSoftReach>()
            .register_type::<IkWeight>();
        app.insert_resource(IkDisplay { interpolate: fixed })
            .init_resource::<IkControl>()
            .init_resource::<IkLanes>()
            .init_resource::<state::IkWritten>()
            .configure_sets(
                self.schedule,
                (IkSystems::Prepare, IkSystems::Solve).chain(),
            )
            .configure_sets(
                PostUpdate,
                (IkSystems::Frame, IkSystems::Display)
                    .chain()
                    .after(AnimationSystems)
                    .before(TransformSystems::Propagate),
            );
        // A stage or concept a plugin, each adding its systems, observers and resources.
        prepare::plugin(app, self.schedule);
        solve::plugin(app, self.schedule);
        solve::lanes::plugin(app);
        sleep::plugin(app);
        frame::plugin(app);
        display::plugin(app);
        diagnostics::plugin(app, self.schedule);
        body::plugin(app, self.schedule);
        walk::plugin(app, self.schedule);
    }
}
