//! `TwoBone`: the exact answer for a two-joint chain, by the law of cosines. The elbow
//! angle is ±acos((d² − l₁² − l₂²) / (2 l₁ l₂)) for a target at distance d from the root, its
//! sign the bend's (or, with none, the current pose's), and the first joint turns the tip
//! onto the line to the target. Beyond the reach the chain lies straight towards the target;
//! inside the inner ring it folds; with one link of length 0 the other points at the target.
//!
//! With three joints and an aim, the first two bring the wrist (the target less the last
//! link along the wanted heading) there exactly and the third lays the link along it.
//!
//! The exact pose is taken whole at full steps (below them, that fraction of the way). Where
//! it breaks a joint limit, where an aimed wrist is out of the first two links' reach, or
//! on other chains, the iteration is `LimitAware`'s instead, which keeps every limit.

use std::f64::consts::TAU;

use super::super::angle::{heading, nearest_turn};
use super::super::chain::{Limits, Link, Point};
use super::Step;
use super::aim::wrist_goal;

/// Sets `angles` towards the exact pose; returns the largest change, or `None` (angles
/// unchanged) where there is no exact pose within the limits.
pub(super) fn step(step: &Step, angles: &mut [f64]) -> Option<f64> {
    let constraints = step.settings.constraints;
    let (base, links) = (step.chain.base, step.chain.links.as_slice());
    let mut pose = [0.0; 3];
    let joints = match (links, step.aim) {
        // Three joints and an aim: the first two bring the wrist to the target less the last
        // link along the wanted heading, and the third lays the link along it.
        ([first, second, last], Some(_)) => {
            // Where the wrist cannot be reached (beyond the first two links, which
            // `wrist_goal` checks, or inside their inner ring) the position would be given
            // up for the angle: the iterations, position first, instead.
            let (wrist, heading) = wrist_goal(step, angles)?;
            if base.distance(wrist) < (first.length - second.length).abs() {
                return None;
            }
            let [a0, a1] = exact_pose(base, &links[..2], wrist, step.side, angles, constraints)?;
            let a2 = fit_turn(heading - a0 - a1, angles[2], last.limits, constraints)?;
            pose = [a0, a1, a2];
            3
        }
        _ => {
            let [a0, a1] = exact_pose(base, links, step.target, step.side, angles, constraints)?;
            pose[..2].copy_from_slice(&[a0, a1]);
            2
        }
    };
    let fraction = step.settings.step_fraction;
    let mut motion: f64 = 0.0;
    for (a, &p) in angles.iter_mut().zip(&pose[..joints]) {
        // Both ends lie within the joint's range, an interval: so does every point between.
        let next = if fraction >= 1.0 {
            p
        } else {
            *a + (p - *a) * fraction
        };
        motion = motion.max((next - *a).abs());
        *a = next;
    }
    Some(motion)
}

/// The two joint angles that bring the tip of two `links` from `base` onto `target`, or as
/// near as a pose gets, bending to `side` (+1 counter-clockwise, −1 clockwise, 0 as `near`
/// bends, or whichever side the limits allow), each the turn nearest `near` that lies in its
/// limits when `constraints` is on. `None` if there are other than two links, or no such
/// pose lies within the limits.
fn exact_pose(
    base: Point,
    links: &[Link],
    target: Point,
    side: f64,
    near: &[f64],
    constraints: bool,
) -> Option<[f64; 2]> {
    let ([first, second], [n0, n1, ..]) = (links, near) else {
        return None;
    };
    let (l1, l2) = (first.length, second.length);
    let to = target - base;
    let d = to.length();
    // Pointing at a target on the root itself is any heading: 0 keeps the pose finite.
    let toward = if d > 0.0 { heading(to) } else { 0.0 };
    let pose_for = |sign: f64| -> [f64; 2] {
        if l1 == 0.0 {
            return [*n0, toward - *n0];
        }
        if l2 == 0.0 {
            return [toward, *n1];
        }
        let cos = ((d * d - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
        let elbow = sign * cos.acos();
        let (s, c) = elbow.sin_cos();
        // The tip seen along the first link: l₁ ahead, then l₂ turned by the elbow.
        let offset = heading(Point::new(-l2 * s, l1 + l2 * c));
        [toward - offset, elbow]
    };
    let fit = |pose: [f64; 2]| -> Option<[f64; 2]> {
        let a0 = fit_turn(pose[0], *n0, first.limits, constraints)?;
        let a1 = fit_turn(pose[1], *n1, second.limits, constraints)?;
        (a0.is_finite() && a1.is_finite()).then_some([a0, a1])
    };
    if side != 0.0 {
        return fit(pose_for(side.signum()));
    }
    let current = if *n1 < 0.0 { -1.0 } else { 1.0 };
    fit(pose_for(current)).or_else(|| fit(pose_for(-current)))
}

/// `angle` by the turn nearest `near`, or by another turn that lies in `limits`; `None` if
/// none does (with `constraints` off, the nearest turn).
fn fit_turn(angle: f64, near: f64, limits: Limits, constraints: bool) -> Option<f64> {
    let nearest = nearest_turn(angle, near);
    if !constraints || limits.contains(nearest) {
        return Some(nearest);
    }
    let centre = if limits.min.is_finite() && limits.max.is_finite() {
        0.5 * (limits.min + limits.max)
    } else if limits.min.is_finite() {
        limits.min + 0.5 * TAU
    } else {
        limits.max - 0.5 * TAU
    };
    let other = nearest_turn(angle, centre);
    limits.contains(other).then_some(other)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::Chain;

    fn limb(l1: f64, l2: f64) -> Chain {
        Chain {
            base: Point::new(0.3, -0.2),
            links: vec![
                Link {
                    length: l1,
                    limits: Limits::FREE,
                },
                Link {
                    length: l2,
                    limits: Limits::FREE,
                },
            ],
        }
    }

    #[test]
    fn the_exact_pose_reaches_with_the_bend_asked_for() {
        let chain = limb(1.2, 0.9);
        for (x, y) in [(1.0, 1.0), (-0.7, 0.4), (0.3, 1.8), (1.5, -1.0)] {
            let target = Point::new(x, y);
            for side in [1.0, -1.0] {
                let pose =
                    exact_pose(chain.base, &chain.links, target, side, &[0.0, 0.0], false).unwrap();
                assert!(
                    chain.tip(&pose).distance(target) < 1e-12,
                    "{target:?} {side}"
                );
                assert_eq!(pose[1].signum(), side, "{pose:?}");
            }
        }
    }

    #[test]
    fn out_of_reach_lies_straight_and_odd_chains_stay_finite() {
        let chain = limb(1.0, 0.5);
        let far = Point::new(3.0, 2.3);
        let pose = exact_pose(chain.base, &chain.links, far, 1.0, &[0.0, 0.0], false).unwrap();
        assert!(pose[1].abs() < 1e-9, "{pose:?}");
        let gap = chain.tip(&pose).distance(far);
        assert!((gap - (chain.base.distance(far) - 1.5)).abs() < 1e-12);
        // The target on the root, a zero-length link, a NaN start: finite poses.
        for (chain, target) in [
            (limb(1.0, 0.5), chain.base),
            (limb(0.0, 0.5), Point::new(1.0, 1.0)),
            (limb(0.8, 0.0), Point::new(1.0, 1.0)),
        ] {
            let pose =
                exact_pose(chain.base, &chain.links, target, -1.0, &[0.2, -0.1], false).unwrap();
            assert!(pose.iter().all(|a| a.is_finite()), "{pose:?}");
        }
    }

    #[test]
    fn limits_pick_the_side_they_allow_or_refuse() {
        let mut chain = limb(1.0, 1.0);
        chain.links[1].limits = Limits { min: 0.0, max: 2.5 };
        let target = Point::new(1.0, 0.8);
        let free = exact_pose(chain.base, &chain.links, target, 0.0, &[0.0, -0.3], true).unwrap();
        assert!(free[1] > 0.0, "the side the limits allow: {free:?}");
        assert!(exact_pose(chain.base, &chain.links, target, -1.0, &[0.0, 0.0], true).is_none());
    }

    #[test]
    fn three_joints_with_an_aim_are_posed_exactly_in_one_iteration() {
        use crate::solver::{Aim, Method, Run, RunStatus, Solve, SolverSettings, wrap_angle};
        let mut chain = limb(1.2, 0.9);
        chain.links.push(Link {
            length: 0.4,
            limits: Limits::FREE,
        });
        let settings = SolverSettings::for_method(Method::TwoBone);
        for (x, y, heading) in [(0.9, 1.1, -0.6), (-0.8, 0.7, 1.9), (1.5, -0.3, -2.2)] {
            let target = Point::new(x, y);
            let mut run = Run::default();
            run.set_aim(Some(Aim {
                heading,
                weight: 1.0,
                threshold: 1e-6,
            }));
            let mut angles = vec![0.1, 0.3, 0.0];
            run.start(&chain, &angles, target, &settings).unwrap();
            run.finish(&chain, &mut angles, &settings);
            assert_eq!(run.status(), RunStatus::Reached, "{target:?}");
            assert_eq!(run.iterations(), 1, "{target:?}");
            assert!(chain.tip(&angles).distance(target) < 1e-9);
            assert!(wrap_angle(heading - angles.iter().sum::<f64>()).abs() < 1e-9);
        }
    }
}
