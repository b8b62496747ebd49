//! The step rules: each one iteration's update of the joint angles, given the pose's tip,
//! pivots and Jacobian. One file a method; [`step`] maps a [`Method`] to its rule.
//!
//! A rule sees the run through a [`Step`] (what this iteration knows) and keeps what it
//! carries between iterations in [`Scratch`]; it returns the largest change of any angle,
//! radians, which the run's stall rule reads. Shared parts: the damped right inverse
//! ([`Normal`]), the bounded task step, clamping.

mod aim;
mod ccd;
mod dls;
mod fabrik;
mod limit_aware;
mod posture;
mod sdls;
mod transpose;
mod two_bone;

use super::PerJoint;
use super::chain::{Chain, Link, Normal, Point};
use super::goals::{Aim, Posture};
use super::settings::{MAX_JOINT_STEP, MAX_TASK_STEP, Method, SINGULAR_REGION, SolverSettings};

/// One iteration as a step rule sees it.
pub(super) struct Step<'a> {
    pub(super) chain: &'a Chain,
    pub(super) settings: &'a SolverSettings,
    pub(super) target: Point,
    /// The end effector at this pose.
    pub(super) tip: Point,
    /// The chain's reach, world units.
    pub(super) reach: f64,
    /// The Levenberg–Marquardt damping the run adds after a rejected step, world units².
    pub(super) boost: f64,
    /// Whether this is the run's first iteration.
    pub(super) first: bool,
    /// How far the target lies outside the ring the links can reach (0 inside).
    pub(super) out_of_reach: f64,
    /// Each joint's position at this pose.
    pub(super) pivots: &'a [Point],
    /// The Jacobian's columns at this pose.
    pub(super) columns: &'a [Point],
    /// The sign the chain's bend asks of its middle joint (+1, −1, or 0 for any).
    pub(super) side: f64,
    /// The orientation goal, if any.
    pub(super) aim: Option<Aim>,
    /// The preferred posture, if any.
    pub(super) posture: Option<&'a Posture>,
    /// With the pulls on (the goals met), the point a chain of three or more joints pulls
    /// its middle joint towards to bend the way its bend asks.
    pub(super) bend_point: Option<Point>,
}

impl Step<'_> {
    /// The task step ΔE of this iteration, bounded for the adaptive methods.
    fn task_step(&self, bounded: bool) -> Point {
        let e = (self.target - self.tip) * self.settings.step_fraction;
        let cap = MAX_TASK_STEP * self.reach;
        // Well inside the cap (the usual step) no square root is taken: it would be the
        // longest wait between the pose and its step.
        if !bounded || e.x * e.x + e.y * e.y <= 0.99 * (cap * cap) {
            return e;
        }
        let len = e.length();
        if len > cap { e * (cap / len) } else { e }
    }

    /// The adaptive λ² at a pose whose J Jᵀ is `normal` (see [`adaptive_damping2`]).
    /// With an aim the pose is pinned by both goals, and damping that keeps a free chain
    /// away from its singular poses would only slow it to a crawl there (the step is still
    /// bounded, and one that makes things worse backs off): only the back-off's boost.
    fn adaptive_damping2(&self, normal: Normal) -> f64 {
        if self.aim.is_some() {
            return self.boost;
        }
        adaptive_damping2(self.settings, self.reach, self.boost, normal)
    }
}

/// What the rules keep between iterations and their buffers, sized when a run starts so
/// that no iteration allocates.
#[derive(Clone, Debug, Default)]
pub(super) struct Scratch {
    /// `LimitAware`: the joints held at a limit.
    held: PerJoint<bool>,
    /// Per-joint changes or a pose being built.
    deltas: PerJoint<f64>,
    /// FABRIK's joint positions, the tip's included.
    points: PerJoint<Point>,
    /// λ² of the last iteration that used damping, world units².
    damping2: f64,
    /// The aim's turn: the joints held at a limit, and the pivots and Jacobian at the pose
    /// the rule's step left.
    aim_held: PerJoint<bool>,
    aim_pivots: PerJoint<Point>,
    aim_columns: PerJoint<Point>,
    /// The largest change the posture's pull made in the last iteration, radians.
    posture_motion: f64,
}

impl Scratch {
    /// Sized for `n` joints, nothing held.
    pub(super) fn start(&mut self, n: usize) {
        self.held.clear();
        self.held.resize(n, false);
        self.deltas.resize(n, 0.0);
        self.points.resize(n + 1, Point::ZERO);
        self.aim_held.resize(n, false);
        self.aim_pivots.resize(n, Point::ZERO);
        self.aim_columns.resize(n, Point::ZERO);
        // Unknown until the first pull: a run reached at once still lets it settle.
        self.posture_motion = f64::INFINITY;
        self.damping2 = 0.0;
    }

    /// A new attempt: nothing held.
    pub(super) fn release_holds(&mut self) {
        self.held.fill(false);
    }

    /// λ² of the last damped iteration, world units².
    pub(super) fn damping2(&self) -> f64 {
        self.damping2
    }

    /// The largest change the posture's pull made in the last iteration, radians.
    pub(super) fn posture_motion(&self) -> f64 {
        self.posture_motion
    }
}

/// One iteration of `rule`: updates `angles`, returns the largest change, radians. With an
/// aim, the Jacobian methods then turn the last link towards it in the position's null
/// space (CCD and FABRIK aim in their own passes), and with a posture pull the joints
/// towards it in what both leave free.
pub(super) fn step(rule: Method, step: &Step, scratch: &mut Scratch, angles: &mut [f64]) -> f64 {
    let motion = rule_step(rule, step, scratch, angles);
    if matches!(rule, Method::Ccd | Method::Fabrik) {
        if step.posture.is_some() || step.bend_point.is_some() {
            scratch.posture_motion = 0.0;
        }
        return motion;
    }
    let turn = aim::null_space_turn(step, scratch, angles);
    if step.posture.is_none() && step.bend_point.is_none() {
        return motion.max(turn);
    }
    scratch.posture_motion = posture::null_space_pull(step, scratch, angles);
    motion.max(turn).max(scratch.posture_motion)
}

fn rule_step(rule: Method, step: &Step, scratch: &mut Scratch, angles: &mut [f64]) -> f64 {
    match rule {
        Method::PseudoInverse => dls::clamped_step(step, scratch, angles, false),
        Method::Dls => dls::clamped_step(step, scratch, angles, true),
        Method::LimitAware => limit_aware::step(step, scratch, angles),
        Method::Ccd => ccd::step(step, angles),
        Method::Fabrik => fabrik::step(step, scratch, angles),
        Method::Transpose => transpose::step(step, angles),
        Method::Sdls => sdls::step(step, scratch, angles),
        Method::TwoBone => {
            two_bone::step(step, angles).unwrap_or_else(|| limit_aware::step(step, scratch, angles))
        }
    }
}

/// The adaptive λ² for a chain of `reach` at a pose whose J Jᵀ is `normal`: 0 away from
/// singular poses, growing to `settings.damping`² · reach² at a singular one; plus `boost`.
fn adaptive_damping2(settings: &SolverSettings, reach: f64, boost: f64, normal: Normal) -> f64 {
    let reach2 = reach * reach;
    let region2 = SINGULAR_REGION * SINGULAR_REGION * reach2;
    // Away from singular poses (the common case) no square root is taken.
    let share = match normal.smallest_eigenvalue_below(region2) {
        Some(smallest) => (1.0 - smallest / region2).max(0.0),
        None => 0.0,
    };
    settings.damping * settings.damping * reach2 * share + boost
}

/// y = (J Jᵀ + λ² I)⁻¹ e for the 2×n Jacobian whose columns are `columns`; Δθᵢ = Jᵢ · y.
pub fn damped_right_inverse(columns: &[Point], damping: f64, e: Point) -> Point {
    Normal::of(columns, None).solve(damping * damping, e)
}

/// Adds `delta(i)` to each angle, held in its link's limits when `constraints` is on;
/// returns the largest change. The last part of every step rule that clamps after its step.
#[inline]
fn add_clamped(
    angles: &mut [f64],
    links: &[Link],
    constraints: bool,
    delta: impl Fn(usize) -> f64,
) -> f64 {
    let mut motion: f64 = 0.0;
    for (i, (angle, link)) in angles.iter_mut().zip(links).enumerate() {
        let mut next = *angle + delta(i);
        if constraints {
            next = link.limits.clamp(next);
        }
        motion = motion.max((next - *angle).abs());
        *angle = next;
    }
    motion
}

/// The factor (≤ 1) that brings a step whose largest joint change is `largest` within
/// [`MAX_JOINT_STEP`].
fn step_scale(largest: f64) -> f64 {
    if largest > MAX_JOINT_STEP {
        MAX_JOINT_STEP / largest
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::super::{EndReason, Limits, Run, RunStatus, Solve, SplitMix64, out_of_reach};
    use super::*;

    fn report_arm() -> Chain {
        let mut chain = Chain::report_arm();
        for l in &mut chain.links {
            l.limits = crate::solver::Limits::FREE;
        }
        chain
    }

    #[test]
    fn right_inverse_is_an_inverse_at_a_regular_pose() {
        let chain = report_arm();
        let angles = [0.1, -0.7, -1.2, 0.4, -0.3];
        let mut pivots = [Point::ZERO; 5];
        let mut columns = [Point::ZERO; 5];
        chain.jacobian(&angles, &mut pivots, &mut columns);
        // J · J⁺ applied to each unit vector must give it back.
        for e in [Point::new(1.0, 0.0), Point::new(0.0, 1.0)] {
            let y = damped_right_inverse(&columns, 0.0, e);
            let mut back = Point::ZERO;
            for j in &columns {
                back += *j * j.dot(y);
            }
            assert!(back.distance(e) < 1e-9, "J J⁺ e = {back:?}, e = {e:?}");
        }
    }

    #[test]
    fn singular_pose_gives_a_finite_step() {
        let chain = report_arm();
        let mut pivots = [Point::ZERO; 5];
        let mut columns = [Point::ZERO; 5];
        chain.jacobian(&[0.0; 5], &mut pivots, &mut columns);
        let y = damped_right_inverse(&columns, 0.0, Point::new(0.3, -0.2));
        assert!(y.is_finite(), "{y:?}");
    }

    #[test]
    fn every_joint_held_without_damping_gives_a_finite_step() {
        // The limit-aware step with every joint held solves with J Jᵀ = 0 and no damping:
        // the step must stay finite and along e, so that each held joint's Jᵢ · y points
        // the way it pushes (a NaN here would be clamped into a jump to the rest pose).
        let e = Point::new(0.3, -0.2);
        let held = [true; 2];
        let y =
            Normal::of(&[Point::new(1.0, 0.0), Point::new(0.0, 1.0)], Some(&held)).solve(0.0, e);
        assert!(y.is_finite(), "{y:?}");
        assert!(y.dot(e) > 0.0, "{y:?}");
        assert!(
            (y.x * e.y - y.y * e.x).abs() <= 1e-12 * y.length() * e.length(),
            "{y:?}"
        );
    }

    const CLASSIC: [Method; 4] = [Method::Ccd, Method::Fabrik, Method::Transpose, Method::Sdls];

    fn free_arm() -> Chain {
        let mut chain = Chain::report_arm();
        for l in &mut chain.links {
            l.limits = Limits::FREE;
        }
        chain
    }

    fn solve(chain: &Chain, method: Method, start: &[f64], target: Point) -> (Run, Vec<f64>) {
        let settings = SolverSettings {
            constraints: false,
            ..SolverSettings::for_method(method)
        };
        let mut angles = start.to_vec();
        let mut run = Run::default();
        run.start(chain, &angles, target, &settings).unwrap();
        run.finish(chain, &mut angles, &settings);
        (run, angles)
    }

    #[test]
    fn each_classic_method_reaches_easy_targets_on_a_free_chain() {
        let chain = free_arm();
        let start = [0.1, -0.3, -0.4, 0.2, 0.1];
        let mut rng = SplitMix64::new(11);
        for _ in 0..20 {
            // Tips of random poses near the start: reachable, and not far.
            let pose: Vec<f64> = start.iter().map(|a| a + rng.range(-0.6, 0.6)).collect();
            let target = chain.tip(&pose);
            for method in CLASSIC {
                let (run, angles) = solve(&chain, method, &start, target);
                assert_eq!(
                    run.status(),
                    RunStatus::Reached,
                    "{method:?} towards {target:?}"
                );
                assert!(chain.tip(&angles).distance(target) <= 1e-3, "{method:?}");
            }
        }
    }

    #[test]
    fn ccd_and_fabrik_keep_every_angle_in_range_after_every_pass() {
        // The report's arm with its limits, targets all over the canvas.
        let chain = Chain::report_arm();
        let mut rng = SplitMix64::new(5);
        for method in [Method::Ccd, Method::Fabrik] {
            let settings = SolverSettings::for_method(method);
            for _ in 0..200 {
                let target = Point::new(rng.range(-3.0, 4.0), rng.range(-3.0, 4.0));
                let mut angles = chain.rest_pose(true);
                let mut run = Run::default();
                run.start(&chain, &angles, target, &settings).unwrap();
                while !run.iterate(&chain, &mut angles, &settings).is_finished() {
                    for (a, l) in angles.iter().zip(&chain.links) {
                        assert!(l.limits.contains(*a), "{method:?}: {a} outside {l:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn fabrik_moves_a_fraction_of_its_full_step_below_full_steps() {
        let chain = free_arm();
        let start = vec![0.2; 5];
        let target = Point::new(-1.0, 1.0);
        let full = SolverSettings {
            constraints: false,
            ..SolverSettings::for_method(Method::Fabrik)
        };
        let tenth = SolverSettings {
            step_fraction: 0.1,
            ..full
        };
        let (mut a, mut b) = (start.clone(), start.clone());
        let (mut ra, mut rb) = (Run::default(), Run::default());
        ra.start(&chain, &a, target, &full).unwrap();
        rb.start(&chain, &b, target, &tenth).unwrap();
        ra.iterate(&chain, &mut a, &full);
        rb.iterate(&chain, &mut b, &tenth);
        for i in 0..5 {
            let expected = start[i] + 0.1 * (a[i] - start[i]);
            assert!(
                (b[i] - expected).abs() < 1e-12,
                "{i}: {} vs {expected}",
                b[i]
            );
        }
    }

    #[test]
    fn a_target_beyond_the_reach_ends_out_of_reach_pointing_straight_at_it() {
        let chain = free_arm();
        let target = Point::new(5.0, 4.0);
        let bound = out_of_reach(&chain, target);
        assert!(bound > 0.0);
        for method in Method::ALL {
            if method == Method::PseudoInverse {
                continue; // undamped 1/100 steps take thousands of iterations to straighten
            }
            let (run, angles) = solve(&chain, method, &[0.1, -0.3, -0.4, 0.2, 0.1], target);
            let d = chain.tip(&angles).distance(target);
            // The others straighten slowly and end on the stall rule, a little bent.
            let slack = if method == Method::LimitAware {
                1e-9
            } else {
                1e-4
            };
            assert!(d - bound < slack, "{method:?}: {d} vs the bound {bound}");
            if method == Method::LimitAware {
                assert_eq!(run.status(), RunStatus::BestEffort(EndReason::OutOfReach));
                assert_eq!(run.restarts(), 0, "no restart can come nearer");
                assert!(run.iterations() < 100, "{} iterations", run.iterations());
            }
        }
    }
}
