//! A body's model: its joints, goals and settings, and what a run checks of them.

use super::super::chain::{Limits, MAX_COORDINATE, Point};

/// How a body joint moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointKind {
    /// It turns about its origin: the value is an angle from its rest rotation, radians,
    /// counter-clockwise positive.
    Turn,
    /// It slides along `axis` (in its parent's frame; its length is the distance one unit of
    /// the value moves the joint): the value is a distance from its rest position.
    Slide {
        /// The direction one unit of slide moves the joint, in its parent's frame.
        axis: Point,
    },
}

/// One joint of a body's tree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyJoint {
    /// The joint it hangs from (an earlier index), or `None` for the body's frame.
    pub parent: Option<usize>,
    /// Its origin in its parent's frame, at the parent's value and its own rest.
    pub offset: Point,
    /// Its rest rotation relative to its parent's frame, radians.
    pub rest: f64,
    /// Whether it turns or slides.
    pub kind: JointKind,
    /// The range of its value (radians for a turn, the slide's units for a slide).
    pub limits: Limits,
    /// How much it resists taking part in the step, ≥ 0: its share of the step is weighted
    /// by 1 / (1 + stiffness), and the posture pulls it to `preferred` by as much.
    pub stiffness: f64,
    /// The value the posture pulls it to.
    pub preferred: f64,
}

impl BodyJoint {
    /// A free turning joint at `offset` in its parent's frame.
    pub fn turn(parent: Option<usize>, offset: Point) -> Self {
        Self {
            parent,
            offset,
            rest: 0.0,
            kind: JointKind::Turn,
            limits: Limits::FREE,
            stiffness: 0.0,
            preferred: 0.0,
        }
    }

    /// A free joint at `offset` that slides along `axis`.
    pub fn slide(parent: Option<usize>, offset: Point, axis: Point) -> Self {
        Self {
            kind: JointKind::Slide { axis },
            ..Self::turn(parent, offset)
        }
    }

    /// The same joint within `limits`.
    pub fn with_limits(self, limits: Limits) -> Self {
        Self { limits, ..self }
    }

    /// The same joint with `stiffness`.
    pub fn with_stiffness(self, stiffness: f64) -> Self {
        Self { stiffness, ..self }
    }
}

/// A tree of joints in a frame of its own: joints in order, each after its parent.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Body {
    /// The joints, each after its parent.
    pub joints: Vec<BodyJoint>,
}

/// What a goal reaches for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GoalTarget {
    /// A point of the body's frame.
    Fixed(Point),
    /// A point in the frame of one of the body's joints: it moves with the body (an off
    /// hand's grip on what the main hand holds).
    On {
        /// The joint whose frame holds the point.
        joint: usize,
        /// The point, in that joint's frame.
        point: Point,
    },
}

/// One goal of a body: an effector point that reaches a target, at a priority level.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyGoal {
    /// The joint whose frame carries the effector.
    pub joint: usize,
    /// The effector, in that joint's frame.
    pub point: Point,
    /// Where it should be.
    pub target: GoalTarget,
    /// The priority level: 0 first; a higher number is solved in the null space of every
    /// lower number.
    pub level: u8,
    /// Its weight among the goals of its level, > 0.
    pub weight: f64,
    /// The distance within which it counts as met, body units, > 0.
    pub threshold: f64,
    /// How many joints up from its own it may turn (its chain's joints); `u32::MAX`: all.
    pub joints: u32,
    /// The heading its joint's frame should have in the body's frame, radians (`None`: any).
    pub aim: Option<f64>,
    /// The angle within which the aim counts as met, radians.
    pub aim_threshold: f64,
}

impl BodyGoal {
    /// A goal of level 0 and weight 1 for the origin of `joint`'s frame plus `point`,
    /// reaching `target` within `threshold`, with every joint above it.
    pub fn new(joint: usize, point: Point, target: GoalTarget, threshold: f64) -> Self {
        Self {
            joint,
            point,
            target,
            level: 0,
            weight: 1.0,
            threshold,
            joints: u32::MAX,
            aim: None,
            aim_threshold: 1e-3,
        }
    }

    /// The same goal at priority `level`.
    pub fn at_level(self, level: u8) -> Self {
        Self { level, ..self }
    }
}

/// How one goal of a run stands.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GoalOutcome {
    /// Distance from the effector to its target at the last evaluation, body units.
    pub distance: f64,
    /// The angle between its joint's heading and its aim, radians (0 without an aim).
    pub angle_error: f64,
    /// Whether it is within its thresholds.
    pub met: bool,
    /// A goal of a higher level whose effector kept this one from its target (the index of
    /// that goal), when one did.
    pub held_by: Option<usize>,
}

/// A body's run settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodySettings {
    /// Iterations a run may take.
    pub max_iterations: u32,
    /// The largest turn an iteration gives a joint, radians (a slide moves at most this
    /// share of the body's size).
    pub max_step: f64,
    /// Iterations without a better best pose after which a run ends.
    pub stall_iterations: u32,
    /// The share of the way to its preferred value the posture asks of a joint an
    /// iteration, in the null space of every goal, weighted by its stiffness (0: no
    /// posture). A run whose goals are met goes on until the posture settles, for at most
    /// `settle_iterations`.
    pub posture: f64,
    /// Iterations a run whose goals are all met may go on for its posture (a game's next
    /// tick goes on from there).
    pub settle_iterations: u32,
    /// Whether the posture pulls every joint, not only those some goal turns (a joint no
    /// goal turns otherwise stays where it is).
    pub posture_everywhere: bool,
    /// How many times a stalled run starts again from another pose within the limits
    /// (drawn from the targets, so the same goals give the same run).
    pub restarts: u32,
    /// Whether the joints keep their limits.
    pub constraints: bool,
}

impl Default for BodySettings {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            max_step: 0.35,
            stall_iterations: 12,
            posture: 0.5,
            settle_iterations: 4,
            posture_everywhere: false,
            restarts: 8,
            constraints: true,
        }
    }
}

/// A body that cannot be solved as given.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum BodyError {
    /// A joint's parent is not an earlier joint.
    #[error("joint {0}'s parent is not an earlier joint")]
    Order(usize),
    /// A goal names a joint the body does not have.
    #[error("goal {0} names a joint the body does not have")]
    NoSuchJoint(usize),
    /// A goal's target, point, weight or threshold is not finite or out of range.
    #[error("goal {0}'s target, point, weight or threshold is not finite or out of range")]
    BadGoal(usize),
    /// A joint's offset, axis or value is not finite.
    #[error("joint {0}'s offset, axis or value is not finite")]
    BadJoint(usize),
}

impl Body {
    /// The body's size: the longest path from its frame's origin down its joints, body
    /// units (at least 1e-9): the scale of its steps and dampings.
    pub fn size(&self) -> f64 {
        let mut depth = vec![0.0; self.joints.len()];
        let mut most: f64 = 0.0;
        for (i, joint) in self.joints.iter().enumerate() {
            let above = joint.parent.map_or(0.0, |p| depth[p]);
            let slide = match joint.kind {
                JointKind::Slide { axis } => {
                    let range = joint.limits.max.abs().max(joint.limits.min.abs());
                    if range.is_finite() {
                        axis.length() * range
                    } else {
                        0.0
                    }
                }
                JointKind::Turn => 0.0,
            };
            depth[i] = above + joint.offset.length() + slide;
            most = most.max(depth[i]);
        }
        most.max(1e-9)
    }

    /// `joint` and the joints above it, at most `up` of them: a goal's chain.
    pub fn chain_of(&self, joint: usize, up: u32) -> impl Iterator<Item = usize> + '_ {
        let mut at = Some(joint);
        let mut left = up;
        std::iter::from_fn(move || {
            let j = at.filter(|_| left > 0)?;
            at = self.joints[j].parent;
            left -= 1;
            Some(j)
        })
    }

    /// Whether `ancestor` is `joint` or above it.
    pub fn is_above(&self, ancestor: usize, joint: usize) -> bool {
        let mut at = Some(joint);
        while let Some(j) = at {
            if j == ancestor {
                return true;
            }
            at = self.joints[j].parent;
        }
        false
    }

    /// Checks the body and its goals.
    pub fn check(&self, goals: &[BodyGoal], values: &[f64]) -> Result<(), BodyError> {
        for (i, joint) in self.joints.iter().enumerate() {
            if joint.parent.is_some_and(|p| p >= i) {
                return Err(BodyError::Order(i));
            }
            let axis_ok = match joint.kind {
                JointKind::Slide { axis } => axis.is_finite(),
                JointKind::Turn => true,
            };
            let value_ok = values.get(i).is_some_and(|v| v.is_finite());
            if !joint.offset.is_finite() || !axis_ok || !value_ok || !joint.rest.is_finite() {
                return Err(BodyError::BadJoint(i));
            }
        }
        let n = self.joints.len();
        for (i, goal) in goals.iter().enumerate() {
            let holder = match goal.target {
                GoalTarget::On { joint, .. } => Some(joint),
                GoalTarget::Fixed(_) => None,
            };
            if goal.joint >= n || holder.is_some_and(|h| h >= n) {
                return Err(BodyError::NoSuchJoint(i));
            }
            let target_ok = match goal.target {
                GoalTarget::Fixed(p) | GoalTarget::On { point: p, .. } => {
                    p.is_finite() && p.x.abs() <= MAX_COORDINATE && p.y.abs() <= MAX_COORDINATE
                }
            };
            let ok = target_ok
                && goal.point.is_finite()
                && goal.weight.is_finite()
                && goal.weight > 0.0
                && goal.threshold.is_finite()
                && goal.threshold > 0.0
                && goal.aim.is_none_or(f64::is_finite)
                && goal.aim_threshold.is_finite()
                && goal.aim_threshold > 0.0;
            if !ok {
                return Err(BodyError::BadGoal(i));
            }
        }
        Ok(())
    }
}
