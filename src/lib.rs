//! The interactive playground of `bevy_ik2d`: the 5-link right arm of the arm-ik report,
//! solved by an iterative damped pseudo-inverse under joint limits, in a Bevy scene with an
//! egui inspector. It uses the IK crate as any game would.
//!
//! - [`arm_file`]: the RON arm definition and its validation, [`targets`]: target points
//!   as typed (no Bevy: all there is without the default feature `app`);
//! - with `app`: [`scene`] (the ECS arm, the `FixedUpdate` solver systems, arm files in the running
//!   scene, the comparison arm), [`input`], [`controls`] (the one table of keys, mouse and
//!   inspector sections), [`view`] and [`ui`] (what is drawn and the egui inspector),
//!   [`automation`] (screenshots, exit and frame-time figures for scripts and CI) and
//!   [`cli`] (`solve`, `reach`).
//!
//! `ArmIkPlugin` is the playground's headless core that tests add to `MinimalPlugins`;
//! `ArmIkViewPlugin` adds rendering and the inspector on top of `DefaultPlugins`.

pub mod arm_file;
#[cfg(feature = "app")]
pub mod automation;
#[cfg(feature = "app")]
pub mod cli;
#[cfg(feature = "app")]
pub mod controls;
#[cfg(feature = "app")]
pub mod input;
#[cfg(feature = "app")]
mod playground;
#[cfg(feature = "app")]
pub mod scene;
pub mod targets;
#[cfg(feature = "app")]
pub mod ui;
#[cfg(feature = "app")]
pub mod view;

#[cfg(feature = "app")]
pub use playground::{ArmIkPlugin, ArmIkViewPlugin, scene_app, task_pools};
#[cfg(feature = "app")]
pub use scene::SceneSystems;
