//! The inverse-kinematics math of a planar chain, free of Bevy types.
//!
//! Everything the playground, the plugin, the tests and the command line solve goes through
//! this module: the ECS layer only copies joint angles and limits in and out of it.
//!
//! - [`chain`](Chain): points, links, limits, forward kinematics, the analytic Jacobian;
//! - settings: [`SolverSettings`] and each [`Method`]'s preset;
//! - step: the step rules (the damped right inverse, clamping, the limit-aware active set);
//! - classic: the classic rules (CCD, FABRIK, Jacobian transpose, SDLS);
//! - run: a [`Run`]'s lifecycle and its stall rules;
//! - restart: the poses a stalled run restarts from, and [`SplitMix64`];
//! - [`reach`]: the reachability map.
//!
//! Conventions (the report's): a joint angle is relative to its parent link, in radians,
//! **clockwise positive**, and 0 means "straight along the parent"; the first link's parent
//! direction is world +y, so the rest pose (all zeros) is the straight arm pointing up.

mod chain;
mod classic;
pub mod reach;
mod restart;
mod run;
mod settings;
mod step;

#[cfg(test)]
mod proptests;

pub use chain::{Chain, Limits, Link, MAX_COORDINATE, Point, manipulability};
pub use restart::SplitMix64;
pub use run::{BadTarget, EndReason, Run, RunStatus, out_of_reach};
pub use settings::{ANIMATED_STALL_SHARE, Method, STALL_IMPROVEMENT, STILL_MOTION, SolverSettings};
pub use step::damped_right_inverse;
