//! A body: a tree of joints that several goals share, solved together.
//!
//! Where a chain is one line of joints and one goal, a body is a tree (both arms on one
//! spine, both legs on one pelvis) and many goals, each an effector point on one of its
//! joints reaching a point in the body's frame, or a point on another of its joints (an off
//! hand on a sword the main hand holds). Every iteration takes one step that serves them
//! all, with strict priorities between levels and weights within one (task priority:
//! Siciliano and Slotine 1991, Baerlocher and Boulic 2004):
//!
//! - the goals of level 0 take a damped least-squares step over every joint;
//! - each lower level takes its step in the null space of all the levels above it, so that,
//!   to first order, it cannot move their effectors; what it cannot do there it gives up;
//! - each joint's preferred angle pulls in the null space of every goal (the posture);
//! - limits are kept exactly, level by level: a joint that a level's step would push past
//!   a limit goes to the limit and is held there for that level and every lower one, the
//!   rest of the step solved again without it (so that no lower goal takes a joint from a
//!   higher one);
//! - a joint's stiffness weights its share of the step (the weighted pseudo-inverse), so a
//!   stiff spine leans only when the arm alone cannot reach.
//!
//! Joints turn (an angle, radians, counter-clockwise positive) or slide (a distance along an
//! axis of their parent's frame, in its units). A run keeps its best pose, ordered level by
//! level (a pose that meets a higher goal beats every pose that does not, whatever the lower
//! ones do), and ends when every goal is met, when the best stops improving, or at its cap.

mod follower;
mod model;
mod pose;
mod priority;
mod run;
#[cfg(test)]
mod tests;
mod unbend;

pub use follower::BodyFollower;
pub use model::{
    Body, BodyError, BodyGoal, BodyJoint, BodySettings, GoalOutcome, GoalTarget, JointKind,
};
pub use pose::BodyPose;
pub use run::BodyRun;
