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

// The matrix loops index several arrays by the same row and column: iterators over one of
// them would hide that.
#![allow(clippy::needless_range_loop)]

use super::angle::wrap_angle;
use super::chain::{Limits, MAX_COORDINATE, Point};
use super::restart::{SplitMix64, draw_range};
use super::run::POSTURE_SETTLED;
use super::status::{EndReason, RunStatus};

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

/// Where a joint's frame is, at a pose.
#[derive(Clone, Copy, Debug, Default)]
struct Frame {
    /// The joint's origin.
    at: Point,
    /// Its heading, radians, and its sine and cosine.
    heading: f64,
    sin: f64,
    cos: f64,
    /// For a slide: its axis in the body's frame.
    axis: Point,
}

impl Frame {
    /// The body's own frame.
    const BASE: Self = Self {
        at: Point::ZERO,
        heading: 0.0,
        sin: 0.0,
        cos: 1.0,
        axis: Point::ZERO,
    };

    /// `v` of this frame, turned into the body's frame.
    #[inline]
    fn turn(&self, v: Point) -> Point {
        Point::new(
            v.x * self.cos - v.y * self.sin,
            v.x * self.sin + v.y * self.cos,
        )
    }
}

/// Up to three rows of one goal: x, y, and the aim.
const ROWS: usize = 3;

/// A body's run: the buffers its iterations use (sized at the start: no iteration
/// allocates), its best pose and how each goal stands.
#[derive(Clone, Debug, Default)]
pub struct BodyRun {
    frames: Vec<Frame>,
    /// The goals' indices, level by level; and where each level starts in it.
    order: Vec<usize>,
    levels: Vec<usize>,
    /// This level's Jacobian over the joints' values (rows × n), and its errors.
    jq: Vec<f64>,
    e: Vec<f64>,
    /// The same rows projected into the null space of the levels above (rows × n).
    a: Vec<f64>,
    /// A Aᵀ and its eigenvectors (rows × rows).
    g: Vec<f64>,
    v: Vec<f64>,
    /// The null-space projector of the levels so far (n × n), in the weighted values, and
    /// whether it is still the identity.
    p: Vec<f64>,
    identity: bool,
    /// The step in the weighted values, and in the values.
    dz: Vec<f64>,
    dq: Vec<f64>,
    /// Each joint's weight factor.
    c: Vec<f64>,
    /// A level's multipliers, the inverse eigenvalues of its projector, and one row of it.
    y: Vec<f64>,
    /// A level's step, before it is bounded; and what one unit of each weighted value
    /// counts as change (1 for a turn, the axis' share of the body's size for a slide).
    level: Vec<f64>,
    unit: Vec<f64>,
    /// `dz` as each level left it, level by level; a trial pose and its frames.
    after: Vec<f64>,
    trial: Vec<f64>,
    trial_frames: Vec<Frame>,
    inverse: Vec<f64>,
    b: Vec<f64>,
    best: Vec<f64>,
    best_score: Vec<f64>,
    score: Vec<f64>,
    /// The scores at the last progress (see `since_best`).
    mark: Vec<f64>,
    /// Whether each joint keeps its value at a restart.
    keep: Vec<bool>,
    /// Whether some goal turns each joint: the posture moves no other.
    used: Vec<bool>,
    outcomes: Vec<GoalOutcome>,
    size: f64,
    iterations: u32,
    since_best: u32,
    /// Iterations since the best pose first met every goal.
    met_for: u32,
    restarts: u32,
    /// The largest change of the last step (radians, or the body's size for a slide).
    motion: f64,
    status: Option<RunStatus>,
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

    /// The frame of every joint at `values` (each after its parent's).
    fn frames(&self, values: &[f64], frames: &mut [Frame]) {
        for (i, joint) in self.joints.iter().enumerate() {
            let parent = joint.parent.map_or(Frame::BASE, |p| frames[p]);
            let mut frame = Frame {
                at: parent.at + parent.turn(joint.offset),
                heading: parent.heading + joint.rest,
                ..Frame::BASE
            };
            match joint.kind {
                JointKind::Turn => frame.heading += values[i],
                JointKind::Slide { axis } => {
                    frame.axis = parent.turn(axis);
                    frame.at += frame.axis * values[i];
                }
            }
            (frame.sin, frame.cos) = frame.heading.sin_cos();
            frames[i] = frame;
        }
    }

    /// Every joint's frame at `values`, for asking of it several points and headings.
    pub fn pose(&self, values: &[f64]) -> BodyPose {
        let mut frames = vec![Frame::default(); self.joints.len()];
        self.frames(values, &mut frames);
        BodyPose { frames }
    }

    /// Where each joint's origin is at `values`, in the body's frame.
    pub fn origins(&self, values: &[f64]) -> Vec<Point> {
        self.pose(values).origins().collect()
    }

    /// Where `point` of `joint`'s frame is at `values`, in the body's frame.
    pub fn point(&self, values: &[f64], joint: usize, point: Point) -> Point {
        self.pose(values).point(joint, point)
    }

    /// The heading of `joint`'s frame at `values`, radians.
    pub fn heading(&self, values: &[f64], joint: usize) -> f64 {
        self.pose(values).heading(joint)
    }
}

/// A body's joints' frames at one pose ([`Body::pose`]).
#[derive(Clone, Debug)]
pub struct BodyPose {
    frames: Vec<Frame>,
}

impl BodyPose {
    /// Where `point` of `joint`'s frame is, in the body's frame.
    pub fn point(&self, joint: usize, point: Point) -> Point {
        world(&self.frames, joint, point)
    }

    /// The heading of `joint`'s frame, radians.
    pub fn heading(&self, joint: usize) -> f64 {
        self.frames[joint].heading
    }

    /// Where `goal`'s effector and its target are, in the body's frame.
    pub fn goal_ends(&self, goal: &BodyGoal) -> (Point, Point) {
        let target = match goal.target {
            GoalTarget::Fixed(p) => p,
            GoalTarget::On { joint, point } => self.point(joint, point),
        };
        (self.point(goal.joint, goal.point), target)
    }

    /// Each joint's origin, in the body's frame.
    pub fn origins(&self) -> impl ExactSizeIterator<Item = Point> + '_ {
        self.frames.iter().map(|f| f.at)
    }
}

/// Where `point` of `joint`'s frame lies.
fn world(frames: &[Frame], joint: usize, point: Point) -> Point {
    frames[joint].at + frames[joint].turn(point)
}

/// Whether the scores `now` beat `than`, level by level: the first level that differs by
/// more than `margin` of itself decides.
fn beats(now: &[f64], than: &[f64], margin: f64) -> bool {
    for (&now, &than) in now.iter().zip(than) {
        if than.is_infinite() {
            return true;
        }
        let by = margin * than + 1e-18;
        if now < than - by {
            return true;
        }
        if now > than + by {
            return false;
        }
    }
    false
}

/// How far `goal`'s effector is from its target (target − effector) and its aim's error,
/// radians, at `frames`.
fn residual(frames: &[Frame], goal: &BodyGoal) -> (Point, f64) {
    let effector = world(frames, goal.joint, goal.point);
    let target = match goal.target {
        GoalTarget::Fixed(p) => p,
        GoalTarget::On { joint, point } => world(frames, joint, point),
    };
    let angle = goal
        .aim
        .map_or(0.0, |aim| wrap_angle(aim - frames[goal.joint].heading));
    (target - effector, angle)
}

/// What is left of `goal` beyond its thresholds at `frames`, weighted, in the body's size:
/// the part of a level's score it gives.
fn shortfall(frames: &[Frame], goal: &BodyGoal, size: f64) -> f64 {
    let (d, angle) = residual(frames, goal);
    let over = (d.length() - goal.threshold).max(0.0) / size;
    let turn = (angle.abs() - goal.aim_threshold).max(0.0);
    goal.weight * (over * over + turn * turn)
}

/// Adds `sign` × d`p`/d(value) of every joint from `joint` up (at most `up` of them) to
/// the two rows, x and y.
fn add_columns(
    body: &Body,
    frames: &[Frame],
    joint: usize,
    p: Point,
    up: u32,
    sign: f64,
    [x, y]: [&mut [f64]; 2],
) {
    let mut at = Some(joint);
    let mut left = up;
    while let Some(j) = at
        && left > 0
    {
        let column = match body.joints[j].kind {
            JointKind::Turn => {
                let r = p - frames[j].at;
                Point::new(-r.y, r.x)
            }
            JointKind::Slide { .. } => frames[j].axis,
        };
        x[j] += sign * column.x;
        y[j] += sign * column.y;
        at = body.joints[j].parent;
        left -= 1;
    }
}

impl BodyRun {
    /// Starts a run from `values` towards `goals`. Buffers are sized here.
    pub fn start(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &[f64],
    ) -> Result<(), BodyError> {
        body.check(goals, values)?;
        let n = body.joints.len();
        self.frames.clear();
        self.frames.resize(n, Frame::default());
        self.order.clear();
        self.order.extend(0..goals.len());
        // Stable: the goals of one level keep their given order.
        self.order.sort_by_key(|&g| goals[g].level);
        self.levels.clear();
        for (k, &g) in self.order.iter().enumerate() {
            if k == 0 || goals[self.order[k - 1]].level != goals[g].level {
                self.levels.push(k);
            }
        }
        let most = self
            .levels
            .iter()
            .enumerate()
            .map(|(l, &s)| self.levels.get(l + 1).unwrap_or(&goals.len()) - s)
            .max()
            .unwrap_or(0)
            * ROWS;
        let sized = |v: &mut Vec<f64>, len: usize| {
            v.clear();
            v.resize(len, 0.0);
        };
        sized(&mut self.jq, most * n);
        sized(&mut self.a, most * n);
        sized(&mut self.e, most);
        sized(&mut self.g, most * most);
        sized(&mut self.v, most * most);
        sized(&mut self.p, n * n);
        sized(&mut self.dz, n);
        sized(&mut self.dq, n);
        sized(&mut self.c, n);
        sized(&mut self.y, most);
        sized(&mut self.inverse, most);
        sized(&mut self.b, n);
        sized(&mut self.level, n);
        sized(&mut self.after, n * self.levels.len());
        sized(&mut self.trial, n);
        self.trial_frames.clear();
        self.trial_frames.resize(n, Frame::default());
        self.unit.clear();
        let size = body.size();
        self.unit
            .extend(body.joints.iter().map(|joint| match joint.kind {
                JointKind::Turn => 1.0,
                JointKind::Slide { axis } => axis.length() / size,
            }));
        self.best.clear();
        self.best.extend_from_slice(values);
        // One score a level, and the posture's last.
        self.best_score.clear();
        self.best_score.resize(self.levels.len() + 1, f64::INFINITY);
        self.score.clear();
        self.score.resize(self.levels.len() + 1, 0.0);
        self.mark.clear();
        self.mark.resize(self.levels.len() + 1, f64::INFINITY);
        self.keep.clear();
        self.keep.resize(n, false);
        self.used.clear();
        self.used.resize(n, false);
        for goal in goals {
            for j in body.chain_of(goal.joint, goal.joints) {
                self.used[j] = true;
            }
        }
        // Without goals, the posture has the whole body.
        if goals.is_empty() {
            self.used.fill(true);
        }
        self.outcomes.clear();
        self.outcomes.resize(goals.len(), GoalOutcome::default());
        self.size = body.size();
        self.iterations = 0;
        self.since_best = 0;
        self.met_for = 0;
        self.restarts = 0;
        self.motion = f64::INFINITY;
        self.status = Some(RunStatus::Moving);
        Ok(())
    }

    /// One iteration: the pose evaluated, the run ended if it should (at its best pose),
    /// else `values` updated by one step.
    pub fn iterate(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &mut [f64],
        settings: &BodySettings,
    ) -> RunStatus {
        let Some(status) = self.status else {
            return RunStatus::BestEffort(EndReason::Stalled);
        };
        if status.is_finished() {
            return status;
        }
        self.evaluate(body, goals, values, settings);
        // Progress is a pose nearer its goals by a hundredth than the one the count started
        // from (the posture counted only once every goal is met): a run creeping along a
        // limit, or only settling its posture while a goal is stuck, stalls as one that
        // stands still does.
        let counted = self.levels.len() + usize::from(self.best_met());
        if beats(&self.score[..counted], &self.mark[..counted], 1e-2) {
            self.mark.copy_from_slice(&self.score);
            self.since_best = 0;
        } else {
            self.since_best += 1;
        }
        if beats(&self.score, &self.best_score, 1e-6) {
            self.best.copy_from_slice(values);
            std::mem::swap(&mut self.best_score, &mut self.score);
        }
        let stalled = self.since_best >= settings.stall_iterations.max(1);
        let restart = stalled && !self.best_met() && self.restarts < settings.restarts;
        if restart {
            self.restart(body, goals, values, settings);
        }
        if self.best_met() {
            self.met_for += 1;
        }
        let settled = settings.posture <= 0.0
            || self.motion <= POSTURE_SETTLED
            || self.met_for > settings.settle_iterations
            || stalled;
        let capped = self.iterations >= settings.max_iterations;
        let end = if self.best_met() && (settled || capped) {
            Some(RunStatus::Reached)
        } else if stalled && !restart {
            Some(RunStatus::BestEffort(EndReason::Stalled))
        } else if capped {
            Some(RunStatus::BestEffort(EndReason::IterationCap))
        } else {
            None
        };
        if let Some(end) = end {
            values.copy_from_slice(&self.best);
            self.evaluate(body, goals, values, settings);
            self.blame(body, goals);
            self.status = Some(end);
            return end;
        }
        self.step(body, goals, values, settings);
        self.iterations += 1;
        RunStatus::Moving
    }

    /// Runs at most `budget` iterations; returns how many were done.
    pub fn advance(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &mut [f64],
        settings: &BodySettings,
        budget: u32,
    ) -> u32 {
        let before = self.iterations;
        for _ in 0..budget {
            if self.iterate(body, goals, values, settings).is_finished() {
                break;
            }
        }
        self.iterations - before
    }

    /// Runs to the end.
    pub fn finish(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &mut [f64],
        settings: &BodySettings,
    ) -> RunStatus {
        loop {
            let status = self.iterate(body, goals, values, settings);
            if status.is_finished() {
                return status;
            }
        }
    }

    /// Where the run stands (`None` before a start).
    pub fn status(&self) -> Option<RunStatus> {
        self.status
    }

    /// Iterations done so far.
    pub fn iterations(&self) -> u32 {
        self.iterations
    }

    /// How each goal stands at the last evaluation, in the order given.
    pub fn outcomes(&self) -> &[GoalOutcome] {
        &self.outcomes
    }

    /// The values of the best pose seen.
    pub fn best(&self) -> &[f64] {
        &self.best
    }

    /// Whether the best pose meets every goal (its scores are all 0 but the posture's).
    fn best_met(&self) -> bool {
        self.best_score[..self.levels.len()]
            .iter()
            .all(|&s| s == 0.0)
    }

    /// Starts again from another pose within the limits, drawn from the targets and the
    /// restart's number (a slide without limits keeps its value, as does a joint no goal
    /// turns). Odd restarts start from
    /// the best pose and draw only the joints no goal it meets turns for (the hands tried
    /// again with the feet kept where they stand); even ones draw every joint.
    fn restart(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &mut [f64],
        settings: &BodySettings,
    ) {
        self.restarts += 1;
        let mut seed = u64::from(self.restarts) << 48;
        for goal in goals {
            let p = match goal.target {
                GoalTarget::Fixed(p) | GoalTarget::On { point: p, .. } => p,
            };
            seed = seed.rotate_left(7) ^ p.x.to_bits() ^ p.y.to_bits().rotate_left(29);
        }
        self.keep.fill(false);
        if self.restarts % 2 == 1 {
            values.copy_from_slice(&self.best);
            self.evaluate(body, goals, values, settings);
            for (goal, outcome) in goals.iter().zip(&self.outcomes) {
                if !outcome.met {
                    continue;
                }
                for j in body.chain_of(goal.joint, goal.joints) {
                    self.keep[j] = true;
                }
            }
        }
        let mut rng = SplitMix64::new(seed);
        for (((value, joint), &keep), &used) in values
            .iter_mut()
            .zip(&body.joints)
            .zip(&self.keep)
            .zip(&self.used)
        {
            let unit = rng.next_f64();
            let bounded = joint.limits.min.is_finite() && joint.limits.max.is_finite();
            // A joint no goal turns stays where it is, as the steps leave it.
            if used && !keep && (matches!(joint.kind, JointKind::Turn) || bounded) {
                let (lo, hi) = draw_range(joint.limits);
                *value = joint.limits.clamp(lo + (hi - lo) * unit);
            }
        }
        self.mark.fill(f64::INFINITY);
        self.since_best = 0;
    }

    /// Each goal's distance and angle error at `values` into `outcomes`, and each level's
    /// score (what is left of its goals beyond their thresholds) into `score`, the
    /// posture's (each joint's stiffness times its square distance from its preferred
    /// value) last; whether every goal is met.
    fn evaluate(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &[f64],
        settings: &BodySettings,
    ) -> bool {
        body.frames(values, &mut self.frames);
        let mut all = true;
        self.score.iter_mut().for_each(|s| *s = 0.0);
        if settings.posture > 0.0 {
            let posture = self.score.last_mut().expect("a posture score");
            for (joint, &v) in body.joints.iter().zip(values) {
                let off = match joint.kind {
                    JointKind::Turn => v - joint.preferred,
                    JointKind::Slide { .. } => (v - joint.preferred) / self.size,
                };
                *posture += joint.stiffness.max(0.0) * off * off;
            }
        }
        for (l, &start) in self.levels.iter().enumerate() {
            let end = *self.levels.get(l + 1).unwrap_or(&self.order.len());
            for &g in &self.order[start..end] {
                let goal = &goals[g];
                let (d, angle) = residual(&self.frames, goal);
                let met = d.length() <= goal.threshold && angle.abs() <= goal.aim_threshold;
                all &= met;
                self.score[l] += shortfall(&self.frames, goal, self.size);
                self.outcomes[g] = GoalOutcome {
                    distance: d.length(),
                    angle_error: angle.abs(),
                    met,
                    held_by: None,
                };
            }
        }
        all
    }

    /// The rows of the goals `order[start..end]` at the frames evaluated, into `jq` and `e`
    /// (each scaled by the square root of its weight); returns how many.
    fn rows(&mut self, body: &Body, goals: &[BodyGoal], start: usize, end: usize) -> usize {
        let n = body.joints.len();
        let mut m = 0;
        for k in start..end {
            let goal = &goals[self.order[k]];
            let (mut d, angle) = residual(&self.frames, goal);
            // The step is first-order: a far target is approached a bounded way at a time.
            let far = 0.25 * self.size;
            if d.length() > far {
                d = d * (far / d.length());
            }
            let w = goal.weight.sqrt();
            let effector = world(&self.frames, goal.joint, goal.point);
            let (x, rest) = self.jq[m * n..].split_at_mut(n);
            let y = &mut rest[..n];
            x.fill(0.0);
            y.fill(0.0);
            add_columns(
                body,
                &self.frames,
                goal.joint,
                effector,
                goal.joints,
                1.0,
                [x, y],
            );
            if let GoalTarget::On { joint, point } = goal.target {
                let target = world(&self.frames, joint, point);
                add_columns(body, &self.frames, joint, target, u32::MAX, -1.0, [x, y]);
            }
            x.iter_mut().chain(y.iter_mut()).for_each(|v| *v *= w);
            self.e[m] = w * d.x;
            self.e[m + 1] = w * d.y;
            m += 2;
            if goal.aim.is_some() {
                let row = &mut self.jq[m * n..(m + 1) * n];
                row.fill(0.0);
                for j in body.chain_of(goal.joint, goal.joints) {
                    if body.joints[j].kind == JointKind::Turn {
                        row[j] = w * self.size;
                    }
                }
                self.e[m] = w * self.size * angle.clamp(-0.5, 0.5);
                m += 1;
            }
        }
        m
    }

    /// Each joint's weight factor: the square root of its share, 1 / (1 + stiffness), in
    /// the units that make a slide's column a length as a turn's is.
    fn weigh(&mut self, body: &Body) {
        for (j, joint) in body.joints.iter().enumerate() {
            let unit = match joint.kind {
                JointKind::Turn => 1.0,
                JointKind::Slide { .. } => self.size,
            };
            self.c[j] = (1.0 / (1.0 + joint.stiffness.max(0.0))).sqrt() * unit;
        }
    }

    /// The projector onto every weighted value: the null space of no goal.
    fn reset_projector(&mut self, n: usize) {
        self.dz.fill(0.0);
        self.p.fill(0.0);
        for j in 0..n {
            self.p[j * n + j] = 1.0;
        }
        self.identity = true;
    }

    /// The step: each level's in turn, in the null space of those before it, and the
    /// posture's last; then the values moved by it.
    ///
    /// Limits are kept level by level (the saturation of Flacco, De Luca and Khatib 2012):
    /// where a level's step would carry a joint past a limit, the step goes as far as that
    /// limit allows, the joint is held there for this level and every lower one (its
    /// direction taken out of the projector), and the rest of the level's step is solved
    /// again without it. A lower level can thus never take a joint from a higher one, and
    /// a held joint lands on its limit exactly.
    fn step(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &mut [f64],
        settings: &BodySettings,
    ) {
        let n = body.joints.len();
        self.weigh(body);
        self.reset_projector(n);
        for l in 0..self.levels.len() {
            let start = self.levels[l];
            let end = *self.levels.get(l + 1).unwrap_or(&self.order.len());
            let mut m = 0;
            let mut fresh = false;
            for _ in 0..=n {
                m = self.rows(body, goals, start, end);
                self.level_step(n, m, settings.max_step);
                if !self.saturate(body, values, settings) {
                    fresh = true;
                    break;
                }
            }
            if !fresh {
                // The last pass held a joint: the rows again, projected anew.
                m = self.rows(body, goals, start, end);
            }
            self.narrow(n, m, fresh);
            self.after[l * n..(l + 1) * n].copy_from_slice(&self.dz);
        }
        if settings.posture > 0.0 {
            // As a level's: as far as the limits allow, a joint that stops held, the rest
            // of the pull taken again without it.
            for _ in 0..=n {
                self.posture_step(body, values, settings);
                if !self.saturate(body, values, settings) {
                    break;
                }
            }
        }
        self.guard(body, goals, values);
        let mut motion: f64 = 0.0;
        for j in 0..n {
            let before = values[j];
            let next = values[j] + self.c[j] * self.dz[j];
            values[j] = if settings.constraints {
                body.joints[j].limits.clamp(next)
            } else {
                next
            };
            motion = motion.max((values[j] - before).abs() * self.unit[j]);
        }
        self.motion = motion;
    }

    /// Keeps the lower levels' steps from undoing the higher ones' beyond first order: where
    /// the whole step leaves a level further from its goals (beyond their thresholds) than
    /// the step up to that level alone does, what the levels below it add is halved, up
    /// to four times, then dropped.
    fn guard(&mut self, body: &Body, goals: &[BodyGoal], values: &[f64]) {
        let n = body.joints.len();
        for l in 0..self.levels.len().saturating_sub(1) {
            // What the levels below add moves level l's effectors by its square (times the
            // body's size) at most: below a thousandth of a radian, a millionth of the size.
            let below = (0..n)
                .map(|j| (self.c[j] * (self.dz[j] - self.after[l * n + j])).abs() * self.unit[j])
                .fold(0.0, f64::max);
            if below < 1e-3 {
                continue;
            }
            let own = self.level_shortfall(body, goals, values, l, Some(l));
            let mut tries = 0;
            while self.level_shortfall(body, goals, values, l, None) > own * (1.0 + 1e-9) + 1e-15 {
                tries += 1;
                let keep = if tries > 4 { 0.0 } else { 0.5 };
                for j in 0..n {
                    let base = self.after[l * n + j];
                    self.dz[j] = base + keep * (self.dz[j] - base);
                }
                if tries > 4 {
                    break;
                }
            }
        }
    }

    /// Level `l`'s score at `values` moved by the step as level `upto` left it (`None`:
    /// the whole step).
    fn level_shortfall(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &[f64],
        l: usize,
        upto: Option<usize>,
    ) -> f64 {
        let n = body.joints.len();
        for j in 0..n {
            let dz = upto.map_or(self.dz[j], |u| self.after[u * n + j]);
            self.trial[j] = values[j] + self.c[j] * dz;
        }
        body.frames(&self.trial, &mut self.trial_frames);
        let end = *self.levels.get(l + 1).unwrap_or(&self.order.len());
        self.order[self.levels[l]..end]
            .iter()
            .map(|&g| shortfall(&self.trial_frames, &goals[g], self.size))
            .sum()
    }

    /// The posture's step, in the null space of every goal: each joint pulled towards its
    /// preferred value by its stiffness' share, into `level`.
    fn posture_step(&mut self, body: &Body, values: &[f64], settings: &BodySettings) {
        let n = body.joints.len();
        self.b.fill(0.0);
        for (j, joint) in body.joints.iter().enumerate() {
            if !(self.used[j] || settings.posture_everywhere) {
                continue;
            }
            let stiffness = joint.stiffness.max(0.0);
            // From where the step so far leaves the joint.
            let at = values[j] + self.c[j] * self.dz[j];
            let pull = settings.posture * (joint.preferred - at) * stiffness / (1.0 + stiffness);
            self.b[j] = pull / self.c[j];
        }
        for i in 0..n {
            let mut s = 0.0;
            for j in 0..n {
                s += self.p[i * n + j] * self.b[j];
            }
            self.level[i] = s;
        }
    }

    /// Adds as much of `level` to `dz` as the limits allow; where a joint stops it, holds
    /// that joint (its direction out of the projector) and returns true, the rest of the
    /// step to be solved again.
    fn saturate(&mut self, body: &Body, values: &[f64], settings: &BodySettings) -> bool {
        let n = body.joints.len();
        let mut share = 1.0;
        let mut stop = None;
        if settings.constraints {
            for j in 0..n {
                let move_j = self.c[j] * self.level[j];
                if move_j == 0.0 || self.p[j * n + j] <= 1e-12 {
                    continue;
                }
                let limits = body.joints[j].limits;
                let at = values[j] + self.c[j] * self.dz[j];
                let room = if move_j > 0.0 {
                    limits.max - at
                } else {
                    limits.min - at
                };
                let allowed = (room / move_j).max(0.0);
                if allowed < share {
                    share = allowed;
                    stop = Some(j);
                }
            }
        }
        for j in 0..n {
            self.dz[j] += share * self.level[j];
        }
        let Some(j) = stop else {
            return false;
        };
        // P ← P − P eⱼ eⱼᵀ P / Pⱼⱼ: the joint held for this level and below.
        let pjj = self.p[j * n + j];
        for k in 0..n {
            self.b[k] = self.p[k * n + j];
        }
        for r in 0..n {
            let br = self.b[r] / pjj;
            if br == 0.0 {
                continue;
            }
            for k in 0..n {
                self.p[r * n + k] -= br * self.b[k];
            }
        }
        self.identity = false;
        true
    }

    /// One level's step (its rows in `jq` and `e`), in the null space of the levels before
    /// it, into `level`: A = J C P, Δz = Aᵀ (A Aᵀ + λ²)⁻¹ (e − J C dz), bounded to
    /// `max_step`. Leaves A in `a` and A Aᵀ in `g`.
    fn level_step(&mut self, n: usize, m: usize, max_step: f64) {
        self.level.fill(0.0);
        if m == 0 {
            return;
        }
        self.project_rows(n, m);
        let largest = (0..m).map(|i| self.g[i * m + i]).fold(0.0, f64::max);
        let e2: f64 = self.e[..m].iter().map(|e| e * e).sum();
        // Damping that fades as the level closes on its goals (Levenberg–Marquardt).
        let lambda2 = 0.05 * e2 + 1e-12 * self.size * self.size + 1e-14 * largest;
        self.v[..m * m].copy_from_slice(&self.g[..m * m]);
        cholesky(&mut self.v[..m * m], m, lambda2);
        self.y[..m].copy_from_slice(&self.e[..m]);
        cholesky_solve(&self.v[..m * m], m, &mut self.y[..m]);
        let mut most: f64 = 0.0;
        for j in 0..n {
            let mut step = 0.0;
            for r in 0..m {
                step += self.a[r * n + j] * self.y[r];
            }
            self.level[j] = step;
            most = most.max((self.c[j] * step).abs() * self.unit[j]);
        }
        // Each level's step bounded on its own, so that a lower level's large one (in the
        // null space above) never slows the levels above it.
        if most > max_step {
            let scale = max_step / most;
            self.level.iter_mut().for_each(|v| *v *= scale);
        }
    }

    /// The rows less what `dz` already moves them (e ← e − J C dz), projected
    /// (A = J C P, or J C while P is the identity), and G = A Aᵀ.
    fn project_rows(&mut self, n: usize, m: usize) {
        for r in 0..m {
            let row = &self.jq[r * n..(r + 1) * n];
            let mut moved = 0.0;
            for j in 0..n {
                moved += row[j] * self.c[j] * self.dz[j];
            }
            self.e[r] -= moved;
            if self.identity {
                for j in 0..n {
                    self.a[r * n + j] = row[j] * self.c[j];
                }
            } else {
                for j in 0..n {
                    let mut s = 0.0;
                    for k in 0..n {
                        s += row[k] * self.c[k] * self.p[k * n + j];
                    }
                    self.a[r * n + j] = s;
                }
            }
        }
        for r in 0..m {
            for s in 0..=r {
                let mut sum = 0.0;
                for j in 0..n {
                    sum += self.a[r * n + j] * self.a[s * n + j];
                }
                self.g[r * m + s] = sum;
                self.g[s * m + r] = sum;
            }
        }
    }

    /// Narrows the projector by a level's rows once its step is taken (`fresh`: A and G
    /// still stand from the level's last step): P ← P − Aᵀ (A Aᵀ)⁺ A, so that a lower
    /// level moves this one's effectors not at all to first order. The pseudo-inverse is
    /// the Cholesky inverse of G with a shift of 1e-10 of its largest entry, which drops
    /// the directions a singular pose has lost.
    fn narrow(&mut self, n: usize, m: usize, fresh: bool) {
        if m == 0 {
            return;
        }
        if !fresh {
            self.project_rows(n, m);
        }
        let largest = (0..m).map(|i| self.g[i * m + i]).fold(0.0, f64::max);
        self.v[..m * m].copy_from_slice(&self.g[..m * m]);
        cholesky(&mut self.v[..m * m], m, largest * 1e-10 + 1e-300);
        // W = G⁻¹ A, column by column, into `jq` (the rows are spent).
        for j in 0..n {
            for r in 0..m {
                self.y[r] = self.a[r * n + j];
            }
            cholesky_solve(&self.v[..m * m], m, &mut self.y[..m]);
            for r in 0..m {
                self.jq[r * n + j] = self.y[r];
            }
        }
        for j in 0..n {
            for k in j..n {
                let mut s = 0.0;
                for r in 0..m {
                    s += self.a[r * n + j] * self.jq[r * n + k];
                }
                self.p[j * n + k] -= s;
                if k != j {
                    self.p[k * n + j] -= s;
                }
            }
        }
        self.identity = false;
    }

    /// For each goal left short, the goal of a higher level that held it: its first-order
    /// way to its target is closed in the null space of the levels above, and opens when
    /// that goal alone is left out. (Run at a run's end: it allocates.)
    fn blame(&mut self, body: &Body, goals: &[BodyGoal]) {
        let order = self.order.clone();
        for l in 1..self.levels.len() {
            let above = &order[..self.levels[l]];
            let end = *self.levels.get(l + 1).unwrap_or(&order.len());
            for &g in &order[self.levels[l]..end] {
                if self.outcomes[g].met {
                    continue;
                }
                // Openings in units of the goal's miss times the body's size: about 1 where
                // the goal's own joints can move its effector along the miss, about 0 where
                // nothing can.
                let scale = self.outcomes[g].distance.max(1e-12) * self.size;
                let free = self.opening(body, goals, g, &[]) / scale;
                let now = self.opening(body, goals, g, above) / scale;
                if free < 0.05 || now > 0.05 || now > 0.5 * free {
                    continue;
                }
                let held_by = above.iter().copied().find(|&h| {
                    let others: Vec<usize> = above.iter().copied().filter(|&o| o != h).collect();
                    self.opening(body, goals, g, &others) / scale > 0.5 * free
                });
                self.outcomes[g].held_by = held_by.or_else(|| above.first().copied());
            }
        }
        self.order = order;
    }

    /// How far goal `g`'s first-order way to its target (|P Cᵀ Jᵀ e|) is open in the null
    /// space of the goals `above`, each its own level (limits aside).
    fn opening(&mut self, body: &Body, goals: &[BodyGoal], g: usize, above: &[usize]) -> f64 {
        let n = body.joints.len();
        self.weigh(body);
        self.reset_projector(n);
        for &h in above {
            self.order.clear();
            self.order.push(h);
            let m = self.rows(body, goals, 0, 1);
            self.narrow(n, m, false);
        }
        self.order.clear();
        self.order.push(g);
        let m = self.rows(body, goals, 0, 1);
        let mut total = 0.0;
        for j in 0..n {
            let mut s = 0.0;
            for r in 0..m {
                let mut a = 0.0;
                for k in 0..n {
                    a += self.jq[r * n + k] * self.c[k] * self.p[k * n + j];
                }
                s += a * self.e[r];
            }
            total += s * s;
        }
        total.sqrt()
    }
}

/// A body's shown pose brought towards its goals and the best pose its run has found no
/// faster than its joints may move. Where every joint can get to the best pose this frame it
/// is there. Else a few iterations from the pose shown, each joint boxed within what its speed
/// allows this frame (and its limits), go for every goal by its priority, the posture pulling
/// towards the best pose; where those make no headway (a limb that must swing round to the
/// best pose's side), the pose moves along the straight line to the best one, and a few boxed
/// iterations put back every goal met at both ends of the way. A planted foot stays planted
/// while a hand is held back by its speed.
#[derive(Clone, Debug, Default)]
pub struct BodyFollower {
    boxed: Body,
    run: BodyRun,
    kept: Vec<BodyGoal>,
    /// Whether each goal is met at the best pose.
    at_best: Vec<bool>,
}

impl BodyFollower {
    /// Moves `shown` towards `best`, joint `j` by at most `moves[j]`. Returns whether a speed
    /// held a joint back (`shown` is then short of `best`).
    pub fn follow(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        shown: &mut [f64],
        best: &[f64],
        moves: &[f64],
    ) -> bool {
        let n = body.joints.len();
        if shown.len() != n || best.len() != n || moves.len() != n {
            return false;
        }
        if (0..n).all(|j| (best[j] - shown[j]).abs() <= moves[j].max(0.0)) {
            shown.copy_from_slice(best);
            return false;
        }
        if self.run.start(body, goals, shown).is_err() {
            return true;
        }
        let plain = BodySettings::default();
        self.run.evaluate(body, goals, best, &plain);
        self.at_best.clear();
        self.at_best.extend(self.run.outcomes.iter().map(|o| o.met));
        self.run.evaluate(body, goals, shown, &plain);
        // Kept on the way: the goals met at both ends, above every goal that is not (a goal
        // still to be met moves, and no lower goal may hold it back).
        let moving = goals
            .iter()
            .zip(&self.run.outcomes)
            .zip(&self.at_best)
            .filter(|((_, o), there)| !(o.met && **there))
            .map(|((g, _), _)| g.level)
            .min();
        self.kept.clear();
        self.kept.extend(
            goals
                .iter()
                .zip(&self.run.outcomes)
                .zip(&self.at_best)
                .filter(|((g, o), there)| {
                    o.met && **there && moving.is_none_or(|level| g.level < level)
                })
                .map(|((g, _), _)| *g),
        );
        // In the null space of the kept goals, pulled towards the best pose, each joint
        // boxed within its speed.
        self.box_around(body, moves, best, shown);
        let settings = BodySettings {
            max_iterations: 12,
            restarts: 0,
            stall_iterations: 4,
            settle_iterations: 12,
            posture: 1.0,
            posture_everywhere: true,
            ..BodySettings::default()
        };
        if self.run.start(&self.boxed, &self.kept, shown).is_ok() {
            self.run.finish(&self.boxed, &self.kept, shown, &settings);
        }
        true
    }

    /// The body with each joint boxed within `moves` of `from` (and its limits), preferring
    /// `best` (every joint pulled, a stiff one as much as the rest).
    fn box_around(&mut self, body: &Body, moves: &[f64], best: &[f64], from: &[f64]) {
        self.boxed.joints.clear();
        self.boxed
            .joints
            .extend(body.joints.iter().enumerate().map(|(j, joint)| {
                let step = moves[j].max(0.0);
                BodyJoint {
                    limits: Limits {
                        min: joint.limits.min.max(from[j] - step).min(from[j]),
                        max: joint.limits.max.min(from[j] + step).max(from[j]),
                    },
                    preferred: best[j],
                    stiffness: joint.stiffness.max(0.0) + 1.0,
                    ..*joint
                }
            }));
    }
}

/// The Cholesky factor L of the symmetric `m`×`m` `g` + `shift` I, in place (lower
/// triangle, row-major). A pivot that is not positive (a direction the rows do not span)
/// leaves its column 0, so that [`cholesky_solve`] gives 0 along it.
fn cholesky(g: &mut [f64], m: usize, shift: f64) {
    for i in 0..m {
        g[i * m + i] += shift;
    }
    for j in 0..m {
        let mut d = g[j * m + j];
        for k in 0..j {
            d -= g[j * m + k] * g[j * m + k];
        }
        let pivot = if d > shift * 1e-3 { d.sqrt() } else { 0.0 };
        g[j * m + j] = pivot;
        for i in (j + 1)..m {
            let mut s = g[i * m + j];
            for k in 0..j {
                s -= g[i * m + k] * g[j * m + k];
            }
            g[i * m + j] = if pivot > 0.0 { s / pivot } else { 0.0 };
        }
    }
}

/// Solves L Lᵀ x = b in place with the factor [`cholesky`] left (0 along a dropped pivot).
fn cholesky_solve(l: &[f64], m: usize, b: &mut [f64]) {
    for i in 0..m {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * m + k] * b[k];
        }
        b[i] = if l[i * m + i] > 0.0 {
            s / l[i * m + i]
        } else {
            0.0
        };
    }
    for i in (0..m).rev() {
        let mut s = b[i];
        for k in (i + 1)..m {
            s -= l[k * m + i] * b[k];
        }
        b[i] = if l[i * m + i] > 0.0 {
            s / l[i * m + i]
        } else {
            0.0
        };
    }
}

#[cfg(test)]
mod tests;
