//! Inverse kinematics for planar chains in Bevy, and an interactive playground built on it:
//! the 5-link right arm of the arm-ik report, solved by an iterative damped pseudo-inverse
//! under joint limits.
//!
//! - [`ik`]: the solver, plain Rust over slices, shared by every front end (no Bevy);
//! - [`arm_file`]: the RON arm definition and its validation, [`targets`]: target points
//!   as typed (no Bevy);
//! - [`plugin`] (feature `bevy`): [`plugin::IkPlugin`] and the components a game puts on
//!   its own hierarchy; [`prelude`] has what a game needs;
//! - the playground (feature `playground`, on by default): [`scene`] (the ECS arm, the
//!   `FixedUpdate` solver systems, arm files in the running scene, the comparison arm),
//!   [`input`], [`controls`] (the one table of keys, mouse and inspector sections),
//!   [`view`] and [`ui`] (what is drawn and the egui inspector),
//!   [`automation`] (screenshots, exit and frame-time figures for scripts and CI) and
//!   [`cli`] (`solve`, `reach`).
//!
//! `ArmIkPlugin` is the playground's headless core that tests add to `MinimalPlugins`;
//! `ArmIkViewPlugin` adds rendering and the inspector on top of `DefaultPlugins`.

pub mod arm_file;
pub mod ik;
pub mod targets;

#[cfg(feature = "bevy")]
pub mod plugin;

/// What a game needs to put IK on its own hierarchy: the plugin, its components, sets and
/// event, and the solver settings they carry.
#[cfg(feature = "bevy")]
pub mod prelude {
    pub use crate::ik::{Method, SolverSettings};
    pub use crate::plugin::{
        IkAim, IkBend, IkChain, IkChainJoints, IkChainSolver, IkEndReason, IkGoal, IkJoint,
        IkJointOf, IkPlugin, IkRunEnded, IkState, IkStatus, IkSystems, IkTarget,
    };
    #[cfg(feature = "gizmos")]
    pub use crate::plugin::{IkGizmos, IkGizmosPlugin};
}

#[cfg(feature = "playground")]
pub mod automation;
#[cfg(feature = "playground")]
pub mod cli;
#[cfg(feature = "playground")]
pub mod controls;
#[cfg(feature = "playground")]
pub mod input;
#[cfg(feature = "playground")]
mod playground;
#[cfg(feature = "playground")]
pub mod scene;
#[cfg(feature = "playground")]
pub mod ui;
#[cfg(feature = "playground")]
pub mod view;

/// The README's code sample, compiled and run as a doc test.
#[cfg(all(doctest, feature = "playground"))]
#[doc = include_str!("../README.md")]
struct ReadmeSample;

#[cfg(feature = "playground")]
pub use playground::{ArmIkPlugin, ArmIkViewPlugin, scene_app, task_pools};
#[cfg(feature = "playground")]
pub use scene::SceneSystems;
