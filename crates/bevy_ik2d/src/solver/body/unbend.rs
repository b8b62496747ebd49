//! Out of the straight pose. A limb whose joints stand in one straight line (an elbow or a
//! knee spawned straight, resting on its one-way limit) is a singular pose: every joint of
//! the line moves the end across the line, none along it, so a goal nearer than the limb's
//! length gives no first-order reason to bend, and a run stands there stalled. Where a goal
//! is short of its target that way, the limb's highest straight joint is bent off the line
//! as far as the target's distance asks (as a two-bone solve bends), to the side its limits
//! leave the most room on (the side an `IkBend` gives, which the limits then hold to), and
//! the run's steps take it on from there: cold and while tracking, with no restart.

use super::super::chain::{Limits, Point};
use super::model::{Body, BodyGoal, JointKind};
use super::pose::{Frame, residual, world};
use super::run::BodyRun;

/// Below this sine of the angle between a joint's two links, they are one straight line.
const STRAIGHT: f64 = 1e-6;

/// The least a straight joint is bent off the line, radians (less where its limit is
/// nearer): enough for the run's next step to see the way to bend.
pub(super) const KICK: f64 = 0.05;

impl BodyRun {
    /// Bends every limb that stands straight short of its goal's target (see the module's
    /// documentation), at the frames the last evaluation left of `values`. Returns whether it
    /// bent one (the frames no longer those of `values`).
    pub(super) fn unbend(&self, body: &Body, goals: &[BodyGoal], values: &mut [f64]) -> bool {
        let mut bent = false;
        for (goal, outcome) in goals.iter().zip(&self.outcomes) {
            if !outcome.met {
                bent |= unbend_limb(body, &self.frames, goal, values);
            }
        }
        bent
    }
}

/// Whether the links from `above` to `at` and from `at` to `below` go on along one line.
fn straight(above: Point, at: Point, below: Point) -> bool {
    let (inward, outward) = (at - above, below - at);
    let lengths = inward.length() * outward.length();
    // A joint at its parent's origin has no link in: no line to lie on.
    lengths > 0.0 && (inward.cross(outward) / lengths).abs() < STRAIGHT && inward.dot(outward) > 0.0
}

/// Bends the highest joint of `goal`'s chain that stands straight between its parent and
/// the next point down (its child in the chain, or the effector) where the goal's target is
/// nearer that parent than the effector is (the limb from there must shorten): by the bend
/// that makes the limb from the parent to the effector as long as the way from the parent
/// to the target (the law of cosines, as a two-bone solve bends), at least [`KICK`], towards
/// the side its limits leave the most room on. Returns whether it bent one.
fn unbend_limb(body: &Body, frames: &[Frame], goal: &BodyGoal, values: &mut [f64]) -> bool {
    let (d, _) = residual(frames, goal);
    let effector = world(frames, goal.joint, goal.point);
    let target = effector + d;
    let mut chain = body.chain_of(goal.joint, goal.joints);
    let Some(mut joint) = chain.next() else {
        return false;
    };
    let mut below = effector;
    let mut knee = None;
    for parent in chain {
        let (at, above) = (frames[joint].at, frames[parent].at);
        if matches!(body.joints[joint].kind, JointKind::Turn)
            && straight(above, at, below)
            && target.distance(above) < effector.distance(above) - goal.threshold
        {
            knee = Some((
                joint,
                at.distance(above),
                effector.distance(at),
                target.distance(above),
            ));
        }
        below = at;
        joint = parent;
    }
    let Some((joint, upper, lower, wanted)) = knee else {
        return false;
    };
    // wanted² = upper² + lower² + 2·upper·lower·cos(bend).
    let cos = (wanted * wanted - upper * upper - lower * lower) / (2.0 * upper * lower);
    let bend = cos.clamp(-1.0, 1.0).acos().max(KICK);
    bend_towards_room(body.joints[joint].limits, &mut values[joint], bend)
}

/// `value` moved by `bend` towards the side `limits` leave the most room on
/// (counter-clockwise where they leave as much), held within them; whether it moved.
fn bend_towards_room(limits: Limits, value: &mut f64, bend: f64) -> bool {
    let room = |r: f64| r.clamp(0.0, std::f64::consts::PI);
    let (up, down) = (room(limits.max - *value), room(*value - limits.min));
    let (sign, room) = if up >= down { (1.0, up) } else { (-1.0, down) };
    let turn = bend.min(room);
    if turn > 0.0 {
        *value += sign * turn;
    }
    turn > 0.0
}
