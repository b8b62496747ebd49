//! The bodies the benchmark, the tests and the examples share: a torso with two arms, and
//! a whole figure standing on two legs.

use std::f64::consts::PI;

use super::body::{Body, BodyGoal, BodyJoint, GoalTarget, JointKind};
use super::chain::{Limits, Point};
use super::restart::SplitMix64;

/// A body and where its limbs are in it.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// The joints.
    pub body: Body,
    /// The two hands' joints (the wrists), left then right; each hand's effector is
    /// [`HAND`] up its frame.
    pub hands: [usize; 2],
    /// The two feet's joints (the knees), when the figure has legs; each foot is [`SHIN`] up
    /// its frame.
    pub feet: Option<[usize; 2]>,
    /// How many joints each limb's chain has from its end to the root: arms, then legs.
    pub arm_joints: u32,
    /// The same for a leg.
    pub leg_joints: u32,
}

/// A hand's length: its effector up the wrist's frame.
pub const HAND: f64 = 10.0;
/// A shin's length: the foot up the knee's frame.
pub const SHIN: f64 = 45.0;

/// Two spine joints (±0.5 rad, stiffness 1) carrying two three-joint arms (shoulder, elbow,
/// wrist), based at the body's origin: the body of 8 joints two hands share.
pub fn torso() -> Figure {
    let mut joints = vec![
        BodyJoint::turn(None, Point::ZERO)
            .with_limits(Limits {
                min: -0.5,
                max: 0.5,
            })
            .with_stiffness(1.0),
        BodyJoint::turn(Some(0), Point::new(0.0, 30.0))
            .with_limits(Limits {
                min: -0.5,
                max: 0.5,
            })
            .with_stiffness(1.0),
    ];
    let hands = [arm(&mut joints, 1), arm(&mut joints, 1)];
    Figure {
        body: Body { joints },
        hands,
        feet: None,
        arm_joints: 5,
        leg_joints: 0,
    }
}

/// A pelvis that slides up and down (−60 to +5 units, stiffness 2) 90 units above the
/// ground, two spine joints, two three-joint arms, and two two-joint legs (hip, knee): the
/// 13 degrees of freedom of the benchmark's body. The feet stand at (∓12, 0) at rest.
pub fn figure() -> Figure {
    let mut joints = vec![
        BodyJoint::slide(None, Point::new(0.0, 90.0), Point::new(0.0, 1.0))
            .with_limits(Limits {
                min: -60.0,
                max: 5.0,
            })
            .with_stiffness(2.0),
        BodyJoint::turn(Some(0), Point::ZERO)
            .with_limits(Limits {
                min: -0.5,
                max: 0.5,
            })
            .with_stiffness(1.0),
        BodyJoint::turn(Some(1), Point::new(0.0, 30.0))
            .with_limits(Limits {
                min: -0.5,
                max: 0.5,
            })
            .with_stiffness(1.0),
    ];
    let hands = [arm(&mut joints, 2), arm(&mut joints, 2)];
    let feet = [leg(&mut joints, -12.0), leg(&mut joints, 12.0)];
    Figure {
        body: Body { joints },
        hands,
        feet: Some(feet),
        arm_joints: 6,
        leg_joints: 3,
    }
}

/// An arm hanging from `from` 30 units up it: shoulder, elbow (bends one way), wrist.
fn arm(joints: &mut Vec<BodyJoint>, from: usize) -> usize {
    let shoulder = joints.len();
    joints.push(BodyJoint {
        rest: PI,
        ..BodyJoint::turn(Some(from), Point::new(0.0, 30.0)).with_limits(Limits {
            min: -2.6,
            max: 2.6,
        })
    });
    joints.push(
        BodyJoint::turn(Some(shoulder), Point::new(0.0, 30.0))
            .with_limits(Limits { min: 0.0, max: 2.6 }),
    );
    joints.push(
        BodyJoint::turn(Some(shoulder + 1), Point::new(0.0, 28.0)).with_limits(Limits {
            min: -0.8,
            max: 0.8,
        }),
    );
    shoulder + 2
}

/// A leg hanging from the pelvis at `x`: hip, knee (bends back).
fn leg(joints: &mut Vec<BodyJoint>, x: f64) -> usize {
    let hip = joints.len();
    joints.push(BodyJoint {
        rest: PI,
        ..BodyJoint::turn(Some(0), Point::new(x, 0.0)).with_limits(Limits {
            min: -1.4,
            max: 1.4,
        })
    });
    joints.push(
        BodyJoint::turn(Some(hip), Point::new(0.0, SHIN)).with_limits(Limits {
            min: -2.4,
            max: 0.0,
        }),
    );
    hip + 1
}

impl Figure {
    /// A pose within every limit, drawn from `rng`.
    pub fn random_pose(&self, rng: &mut SplitMix64) -> Vec<f64> {
        self.body
            .joints
            .iter()
            .map(|joint| {
                let (lo, hi) = (joint.limits.min.max(-PI), joint.limits.max.min(PI));
                lo + (hi - lo) * rng.next_f64()
            })
            .collect()
    }

    /// The rest pose (every value 0, held in its limits): every limb straight, each elbow
    /// and knee on its one-way limit.
    pub fn rest_pose(&self) -> Vec<f64> {
        self.body
            .joints
            .iter()
            .map(|joint| joint.limits.clamp(0.0))
            .collect()
    }

    /// The rest pose with its limbs bent: every elbow by 0.8 rad and every knee by −0.8,
    /// each on the side its limits open (the pose of a figure spawned with bent limbs).
    pub fn bent_pose(&self) -> Vec<f64> {
        let mut values = self.rest_pose();
        for &hand in &self.hands {
            let elbow = hand - 1;
            values[elbow] = self.body.joints[elbow].limits.clamp(0.8);
        }
        for &knee in self.feet.iter().flatten() {
            values[knee] = self.body.joints[knee].limits.clamp(-0.8);
        }
        values
    }

    /// Where each hand's effector is at `values`.
    pub fn hands_at(&self, values: &[f64]) -> [Point; 2] {
        self.hands
            .map(|h| self.body.point(values, h, Point::new(0.0, HAND)))
    }

    /// Where each foot is at `values` (none without legs).
    pub fn feet_at(&self, values: &[f64]) -> Vec<Point> {
        self.feet.map_or_else(Vec::new, |feet| {
            feet.iter()
                .map(|&f| self.body.point(values, f, Point::new(0.0, SHIN)))
                .collect()
        })
    }

    /// The goals that put each limb's end where it is at `values`: feet at level 0, hands
    /// at `hand_level`; within `threshold`.
    pub fn goals_of(&self, values: &[f64], hand_level: u8, threshold: f64) -> Vec<BodyGoal> {
        let mut goals = Vec::new();
        if let Some(feet) = self.feet {
            for (&f, p) in feet.iter().zip(self.feet_at(values)) {
                goals.push(BodyGoal {
                    joints: self.leg_joints,
                    ..BodyGoal::new(f, Point::new(0.0, SHIN), GoalTarget::Fixed(p), threshold)
                });
            }
        }
        for (&h, p) in self.hands.iter().zip(self.hands_at(values)) {
            goals.push(BodyGoal {
                joints: self.arm_joints,
                ..BodyGoal::new(h, Point::new(0.0, HAND), GoalTarget::Fixed(p), threshold)
                    .at_level(hand_level)
            });
        }
        goals
    }

    /// Whether joint `j` slides.
    pub fn slides(&self, j: usize) -> bool {
        matches!(self.body.joints[j].kind, JointKind::Slide { .. })
    }
}
