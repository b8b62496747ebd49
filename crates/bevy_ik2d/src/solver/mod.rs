//! The inverse-kinematics math of a planar chain, free of Bevy types.
//!
//! Everything the playground, the plugin, the tests and the command line solve goes through
//! this module: the ECS layer only copies joint angles and limits in and out of it.
//!
//! - [`chain`](Chain): points, links, limits, forward kinematics, the analytic Jacobian;
//! - settings: [`SolverSettings`] and each [`Method`]'s preset;
//! - methods: the step rules, one file a method, each one iteration over a `Step`;
//! - run: a [`Run`]'s lifecycle (best pose, threshold, cap, stall rules, restarts);
//!   solve: the [`Solve`] trait it and a [`ChainRun`] share; status: how a run stands;
//! - goals: the bend, aim and posture beside the position;
//! - paced: a [`ChainRun`], a run as a game paces it (an animated run's full-step search
//!   and glide);
//! - motion: how a shown pose follows the solved one under speed limits, and the soft reach;
//! - angle: the angle helpers they share;
//! - restart: the poses a stalled run restarts from, and [`SplitMix64`];
//! - body: a tree of joints many goals share ([`Body`]), solved together with priorities;
//! - [`lanes`]: crowds of chains of one shape, iterated in SIMD lanes across chains;
//! - [`reach`]: the reachability map.
//!
//! Conventions (Bevy's, as `Rot2` and `Quat::from_rotation_z`): a joint angle is relative to
//! its parent link, in radians, **counter-clockwise positive**, and 0 means "straight along
//! the parent"; the first link's parent direction is world +y, so the rest pose (all zeros)
//! is the straight arm pointing up. (The report counts clockwise in degrees; arm files keep
//! its convention, converted in `arm_file` alone.)

mod angle;
mod body;
mod chain;
pub mod figure;
mod goals;
mod interface;
pub mod lanes;
mod methods;
mod motion;
mod paced;
pub mod reach;
mod restart;
mod run;
mod settings;
mod status;

#[cfg(test)]
mod proptests;

pub use angle::{direction, heading, nearest_turn, turned, wrap_angle};
pub use body::{
    Body, BodyError, BodyFollower, BodyGoal, BodyJoint, BodyPose, BodyRun, BodySettings,
    GoalOutcome, GoalTarget, JointKind,
};
pub use chain::{Chain, Limits, Link, MAX_COORDINATE, Point, manipulability};
pub use goals::{Aim, Bend, POLE_HYSTERESIS, Posture};
pub use interface::Solve;
pub use methods::damped_right_inverse;
pub use motion::{
    DEFAULT_MAX_SPEED, follow, follow_line, pose_to_follow, resume_from_best, soften,
};
pub use paced::ChainRun;
pub use restart::{SplitMix64, random_pose};
pub use run::{POSTURE_SETTLED, Run, out_of_reach};
pub use settings::{ANIMATED_STALL_SHARE, Method, STALL_IMPROVEMENT, STILL_MOTION, SolverSettings};
pub use status::{BadTarget, EndReason, RunStatus};

/// Joints a run's per-joint buffers hold inline, without a heap allocation of their own:
/// a crowd's chains then keep each run's state together in memory.
pub(crate) const INLINE_JOINTS: usize = 6;

/// A run's per-joint buffer: inline up to [`INLINE_JOINTS`] joints, on the heap beyond.
pub(crate) type PerJoint<T> = smallvec::SmallVec<[T; INLINE_JOINTS]>;
