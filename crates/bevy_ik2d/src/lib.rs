#![doc = include_str!("../README.md")]
#![cfg_attr(docsrs, feature(doc_cfg))]
//!
//! # Modules
//!
//! - [`solver`]: the math, plain Rust over slices with no Bevy types: chains, the methods,
//!   a run's lifecycle, the goals beside the position, the speed-limited follow, the
//!   reachability map. The plugin, a command line, a benchmark and property tests all drive
//!   the same solver.
//! - [`plugin`] (feature `bevy`, on by default): [`plugin::IkPlugin`] and the components a
//!   game puts on its own hierarchy; [`prelude`] has what a game needs.

pub mod solver;

#[cfg(feature = "bevy")]
pub mod plugin;

/// What a game needs to put IK on its own hierarchy: the plugin, its components, resources,
/// sets and event, and the solver settings they carry.
#[cfg(feature = "bevy")]
pub mod prelude {
    #[cfg(feature = "avian")]
    pub use crate::plugin::IkAvianGround;
    pub use crate::plugin::{
        IkAim, IkAimDirection, IkBend, IkBody, IkBodyChains, IkBodySolver, IkChain, IkChainJoints,
        IkChainOf, IkChainSolver, IkControl, IkDiagnosticsPlugin, IkDisplay, IkGoal, IkGround,
        IkGroundContact, IkGroundHit, IkGroundProbe, IkInvalid, IkJoint, IkJointOf, IkLaneMode,
        IkLanes, IkLeg, IkPlugin, IkPosture, IkPriority, IkRide, IkRunEnded, IkSettings, IkSlider,
        IkSoftReach, IkSpeedLimit, IkState, IkStatus, IkStep, IkSystems, IkTarget, IkWalkSystems,
        IkWeight,
    };
    #[cfg(feature = "gizmos")]
    pub use crate::plugin::{IkGizmos, IkGizmosPlugin};
    pub use crate::solver::{EndReason, Method};
}
