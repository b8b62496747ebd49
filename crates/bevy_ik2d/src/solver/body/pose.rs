//! A body's pose: every joint's frame at a set of values, the goals' ends and errors there,
//! and the Jacobian's columns.

use super::super::angle::wrap_angle;
use super::super::chain::Point;
use super::model::{Body, BodyGoal, GoalTarget, JointKind};

/// Where a joint's frame is, at a pose.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Frame {
    /// The joint's origin.
    pub(super) at: Point,
    /// Its heading, radians, and its sine and cosine.
    pub(super) heading: f64,
    pub(super) sin: f64,
    pub(super) cos: f64,
    /// For a slide: its axis in the body's frame.
    pub(super) axis: Point,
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
    pub(super) fn turn(&self, v: Point) -> Point {
        Point::new(
            v.x * self.cos - v.y * self.sin,
            v.x * self.sin + v.y * self.cos,
        )
    }
}

impl Body {
    /// The frame of every joint at `values` (each after its parent's).
    pub(super) fn frames(&self, values: &[f64], frames: &mut [Frame]) {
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
        let mut pose = BodyPose::default();
        pose.set(self, values);
        pose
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
#[derive(Clone, Debug, Default)]
pub struct BodyPose {
    frames: Vec<Frame>,
}

impl BodyPose {
    /// The frames of `body` at `values`, in place (no allocation once it has held a body of
    /// as many joints).
    pub fn set(&mut self, body: &Body, values: &[f64]) {
        self.frames.clear();
        self.frames.resize(body.joints.len(), Frame::default());
        body.frames(values, &mut self.frames);
    }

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
pub(super) fn world(frames: &[Frame], joint: usize, point: Point) -> Point {
    frames[joint].at + frames[joint].turn(point)
}

/// How far `goal`'s effector is from its target (target − effector) and its aim's error,
/// radians, at `frames`.
pub(super) fn residual(frames: &[Frame], goal: &BodyGoal) -> (Point, f64) {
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
pub(super) fn shortfall(frames: &[Frame], goal: &BodyGoal, size: f64) -> f64 {
    let (d, angle) = residual(frames, goal);
    let over = (d.length() - goal.threshold).max(0.0) / size;
    let turn = (angle.abs() - goal.aim_threshold).max(0.0);
    goal.weight * (over * over + turn * turn)
}

/// Adds `sign` × d`p`/d(value) of every joint from `joint` up (at most `up` of them) to
/// the two rows, x and y.
pub(super) fn add_columns(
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
