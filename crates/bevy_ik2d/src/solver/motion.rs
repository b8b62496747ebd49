//! How a chain moves, beside what it solves: the shown pose follows the solved one no faster
//! than the joints' speed limits allow, and a soft reach slows the end as the chain nears full
//! extension. The plugin and the tracking benchmark both move chains with these.

use super::angle::wrap_angle;
use super::chain::{Chain, Point};
use super::interface::Solve;

/// The speed limit of every joint unless a game sets another, radians per second: at 64 ticks
/// a second no joint turns more than 10 / 64 ≈ 0.16 rad in one tick.
pub const DEFAULT_MAX_SPEED: f64 = 10.0;

/// Below this, radians, a shown angle is where its solved angle is.
const ARRIVED: f64 = 1e-12;

/// Moves `shown` towards `solved` along the straight line between them in joint space (every
/// joint arriving at once), joint `i` by no more than `max_turn(i)` radians. A joint without
/// limits (or every joint, when `constraints` is off) goes the shorter way round, so that a
/// solved angle a turn away moves nothing.
///
/// Returns the share of the way this step took, 1 when `shown` arrived; below 1 the speed
/// limit held the chain back (0 with a limit of 0, which holds it still).
pub fn follow(
    chain: &Chain,
    constraints: bool,
    shown: &mut [f64],
    solved: &[f64],
    max_turn: impl Fn(usize) -> f64,
) -> f64 {
    let wraps = |i: usize| {
        let limits = chain.links[i].limits;
        !constraints || !(limits.min.is_finite() || limits.max.is_finite())
    };
    let n = shown.len().min(solved.len()).min(chain.len());
    follow_line(&mut shown[..n], &solved[..n], max_turn, wraps)
}

/// The one step along a straight line in joint space, for a chain's shown pose and a
/// body's: `shown` moved towards `to` (every joint arriving at once), joint `i` by no more
/// than `max_turn(i)`, going the shorter way round where `wraps(i)`. Returns the share of
/// the way taken, as [`follow`] does.
pub fn follow_line(
    shown: &mut [f64],
    to: &[f64],
    max_turn: impl Fn(usize) -> f64,
    wraps: impl Fn(usize) -> bool,
) -> f64 {
    let delta = |i: usize, shown: f64| {
        let d = to[i] - shown;
        if wraps(i) { wrap_angle(d) } else { d }
    };
    let n = shown.len().min(to.len());
    let mut share: f64 = 1.0;
    for (i, &at) in shown[..n].iter().enumerate() {
        let d = delta(i, at).abs();
        if d > ARRIVED {
            let limit = max_turn(i);
            // A NaN limit is none; a turn within rounding of the limit arrives.
            if limit < d - ARRIVED {
                share = share.min(limit.max(0.0) / d);
            }
        }
    }
    if share >= 1.0 {
        shown[..n].copy_from_slice(&to[..n]);
        return 1.0;
    }
    for (i, at) in shown[..n].iter_mut().enumerate() {
        *at += delta(i, *at) * share;
    }
    share
}

/// The pose a chain's shown pose heads for: the best `run` has found so far while it runs
/// (so that an attempt from a restart pose shows only once it beats what was shown), the
/// solver's `solved` pose once the run has ended (its best).
pub fn pose_to_follow<'a>(run: &'a impl Solve, solved: &'a [f64]) -> &'a [f64] {
    let best = run.best_angles();
    if run.status().is_finished() || best.len() != solved.len() {
        solved
    } else {
        best
    }
}

/// Before a new run starts on a run that has not ended (a target that moves every tick):
/// `solved` set to the best pose that run found, so that the new run goes on from it
/// rather than from wherever an attempt stood.
pub fn resume_from_best(run: &impl Solve, solved: &mut [f64]) {
    let best = run.best_angles();
    if !run.status().is_finished() && best.len() == solved.len() {
        solved.copy_from_slice(best);
    }
}

/// Where a chain with a soft reach aims instead of `target`: beyond `reach − softness` from
/// `base` the distance is eased so that the end arrives at the full reach only when the target
/// is `softness` beyond it, the end's speed falling smoothly to 0 there (the distance and its
/// slope continuous). `softness` ≤ 0 (or NaN) is off.
pub fn soften(base: Point, target: Point, reach: f64, softness: f64) -> Point {
    // NaN fails the comparison too: off.
    if softness.is_nan() || softness <= 0.0 {
        return target;
    }
    let softness = softness.min(reach);
    let offset = target - base;
    let distance = offset.length();
    let over = distance - (reach - softness);
    if !(over > 0.0 && distance > 0.0) {
        return target;
    }
    // Quadratic ease over [0, 2·softness]: slope 1 at its start, 0 at its end.
    let u = (over / (2.0 * softness)).min(1.0);
    let eased = reach - softness + softness * (1.0 - (1.0 - u) * (1.0 - u));
    base + offset * (eased / distance)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::{Limits, Link};

    fn chain(limits: Limits) -> Chain {
        Chain {
            base: Point::ZERO,
            links: vec![
                Link {
                    length: 1.0,
                    limits,
                };
                3
            ],
        }
    }

    #[test]
    fn the_shown_pose_moves_along_a_line_no_joint_beyond_its_limit() {
        let c = chain(Limits {
            min: -3.0,
            max: 3.0,
        });
        let mut shown = vec![0.0, 0.0, 0.0];
        let solved = [1.0, -0.5, 0.25];
        let share = follow(&c, true, &mut shown, &solved, |i| {
            if i == 1 { 0.1 } else { 0.3 }
        });
        // Joint 1 is the slowest: 0.1 of its 0.5, so a fifth of the way for every joint.
        assert!((share - 0.2).abs() < 1e-12, "{share}");
        assert!((shown[0] - 0.2).abs() < 1e-12 && (shown[1] + 0.1).abs() < 1e-12);
        assert!((shown[2] - 0.05).abs() < 1e-12);
        // Joint 0 has 0.8 to go at 0.1 a step: seven steps short of it, the eighth there.
        for _ in 0..7 {
            assert!(follow(&c, true, &mut shown, &solved, |_| 0.1) < 1.0);
        }
        let share = follow(&c, true, &mut shown, &solved, |_| 0.1);
        assert_eq!(share, 1.0);
        assert_eq!(shown, solved);
    }

    #[test]
    fn an_unlimited_joint_goes_the_short_way_round_and_a_zero_limit_holds_still() {
        let c = chain(Limits::FREE);
        let mut shown = vec![3.0, 0.0, 0.0];
        let solved = [-3.0, 0.0, 0.0];
        // 6 rad apart as numbers, 0.28 the short way.
        follow(&c, true, &mut shown, &solved, |_| 0.1);
        assert!((shown[0] - 3.1).abs() < 1e-12, "{shown:?}");
        assert_eq!(follow(&c, true, &mut shown, &solved, |_| 0.0), 0.0);
        assert!((shown[0] - 3.1).abs() < 1e-12);
        assert_eq!(follow(&c, true, &mut shown, &solved, |_| f64::NAN), 1.0);
    }

    #[test]
    fn a_soft_reach_eases_the_distance_smoothly_and_leaves_the_inside_alone() {
        let (base, reach, soft) = (Point::new(1.0, 2.0), 4.0, 0.5);
        let at = |d: f64| soften(base, base + Point::new(0.0, d), reach, soft).y - base.y;
        assert_eq!(at(3.0), 3.0);
        assert_eq!(at(3.5), 3.5);
        assert!((at(4.5) - 4.0).abs() < 1e-12 && (at(9.0) - 4.0).abs() < 1e-12);
        // Continuous, increasing, never beyond the reach, the slope falling from 1 to 0.
        let mut last = at(3.5);
        let mut last_slope = 1.0 + 1e-9;
        for k in 1..=100 {
            let d = 3.5 + f64::from(k) * 0.01;
            let now = at(d);
            let slope = (now - last) / 0.01;
            assert!(
                now >= last && now <= reach && slope <= last_slope + 1e-9,
                "{d}"
            );
            last = now;
            last_slope = slope;
        }
        assert_eq!(soften(base, base, reach, soft), base);
        assert_eq!(
            soften(base, Point::new(9.0, 9.0), reach, f64::NAN),
            Point::new(9.0, 9.0)
        );
    }
}
