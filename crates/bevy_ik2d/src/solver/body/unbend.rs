//! Out of the straight pose. A limb whose joints stand in one straight line (an elbow or a
//! knee spawned straight, resting on its one-way limit) is a singular pose: every joint of
//! the line moves the end across the line, none along it, so a goal nearer than the limb's
//! length gives no first-order reason to bend, and a run stands there stalled. Where a goal
//! is short of its target that way, the straight joints are bent a little off the line, to
//! the side their limits leave the most room on (the side an `IkBend` gives, which the
//! limits then hold to), and the run's steps take them on from there: cold and while
//! tracking, with no restart.

use super::model::{Body, BodyGoal, JointKind};
use super::pose::{Frame, residual, world};
use super::run::BodyRun;

/// Below this sine of the angle between a joint's two links, they are one straight line.
const STRAIGHT: f64 = 1e-6;

/// How far a straight joint is bent off the line, radians (less where its limit is nearer).
/// The run's next step, which now sees the way to bend, takes it the rest of the way.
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

/// The straight run of `goal`'s chain up from its effector: the joints (`knees`) whose two
/// links go on along one line, the joint above them that turns the whole line (`top`), and
/// how much room the knees' limits leave on each side.
struct StraightRun {
    knees: u32,
    top: usize,
    /// Room to turn counter-clockwise and clockwise, summed over the knees, radians.
    room: (f64, f64),
}

/// `goal`'s straight run at `frames`, if its chain ends in one.
fn straight_run(
    body: &Body,
    frames: &[Frame],
    goal: &BodyGoal,
    values: &[f64],
) -> Option<StraightRun> {
    let mut chain = body.chain_of(goal.joint, goal.joints);
    let mut joint = chain.next()?;
    if !matches!(body.joints[joint].kind, JointKind::Turn) {
        return None;
    }
    let mut below = world(frames, goal.joint, goal.point);
    let mut run = StraightRun {
        knees: 0,
        top: joint,
        room: (0.0, 0.0),
    };
    for parent in chain {
        if !matches!(body.joints[parent].kind, JointKind::Turn) {
            break;
        }
        let at = frames[joint].at;
        let (inward, outward) = (at - frames[parent].at, below - at);
        let lengths = inward.length() * outward.length();
        // A joint at its parent's origin has no link in: the line ends there.
        if !(lengths > 0.0)
            || (inward.cross(outward) / lengths).abs() >= STRAIGHT
            || inward.dot(outward) <= 0.0
        {
            break;
        }
        let limits = body.joints[joint].limits;
        let v = values[joint];
        let room = |r: f64| r.clamp(0.0, std::f64::consts::PI);
        run.room.0 += room(limits.max - v);
        run.room.1 += room(v - limits.min);
        run.knees += 1;
        run.top = parent;
        below = at;
        joint = parent;
    }
    (run.knees > 0).then_some(run)
}

/// Bends `goal`'s limb off its straight line where the goal's target is nearer its top
/// joint than the effector is (the limb must shorten), each knee by up to [`KICK`] towards
/// the side with the most room; returns whether it bent it.
fn unbend_limb(body: &Body, frames: &[Frame], goal: &BodyGoal, values: &mut [f64]) -> bool {
    let Some(run) = straight_run(body, frames, goal, values) else {
        return false;
    };
    let (d, _) = residual(frames, goal);
    let effector = world(frames, goal.joint, goal.point);
    let top = frames[run.top].at;
    let reach = effector.distance(top);
    if (effector + d).distance(top) >= reach - goal.threshold {
        return false;
    }
    let sign = if run.room.0 >= run.room.1 { 1.0 } else { -1.0 };
    if run.room.0.max(run.room.1) <= 0.0 {
        return false;
    }
    let mut bent = false;
    for j in body.chain_of(goal.joint, run.knees) {
        let limits = body.joints[j].limits;
        let room = if sign > 0.0 {
            limits.max - values[j]
        } else {
            values[j] - limits.min
        };
        let turn = KICK.min(room * 0.5);
        if turn > 0.0 {
            values[j] += sign * turn;
            bent = true;
        }
    }
    bent
}
