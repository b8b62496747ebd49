//! The inverse-kinematics math of a planar chain, free of Bevy types.
//!
//! Everything the scene, the tests and the command line solve goes through this module:
//! the ECS layer only copies joint angles and limits in and out of it.
//!
//! Conventions (the report's): a joint angle is relative to its parent link, in radians,
//! **clockwise positive**, and 0 means "straight along the parent"; the first link's parent
//! direction is world +y, so the rest pose (all zeros) is the straight arm pointing up.

mod chain;
pub mod reach;
mod solver;

#[cfg(test)]
mod proptests;

pub use chain::{Chain, Limits, Link, MAX_COORDINATE, Point, manipulability};
pub use solver::{
    ANIMATED_STALL_SHARE, BadTarget, EndReason, Method, Run, RunStatus, STALL_IMPROVEMENT,
    STILL_MOTION, SolverSettings, damped_right_inverse,
};
