//! The classic step rules game engines and textbooks use, each one iteration of a
//! [`Run`] under the same best-pose, threshold, cap and stall rules as the Jacobian
//! methods:
//!
//! - **CCD** (cyclic coordinate descent): one sweep from the tip's joint to the base's, each
//!   joint turned to point the tip at the target, clamped into its range as it is set;
//! - **FABRIK** (forward and backward reaching, Aristidou & Lasenby 2011): one backward pass
//!   (tip on the target, each joint pulled towards the next) and one forward pass (base
//!   back in place), each joint's angle range enforced in both passes;
//! - **Jacobian transpose**: Δθ = α Jᵀe with Buss's step length α = ⟨e, JJᵀe⟩ / |JJᵀe|²,
//!   then clamped;
//! - **SDLS** (selectively damped least squares, Buss & Kim 2005): each singular direction
//!   of J damped on its own by how far its joint motion would move the tip, then clamped.
//!
//! Every rule moves the angles `step_fraction` of the way of its full step, so that all
//! methods animate alike in the scene; at 1 each is its published form.

use std::f64::consts::{FRAC_PI_4, PI, TAU};

use super::chain::{Chain, Limits, Point, manipulability};
use super::run::Run;
use super::settings::SolverSettings;
use super::step::add_clamped;

/// SDLS: the largest joint change of any one iteration, radians (Buss & Kim's γ_max).
const SDLS_MAX_CHANGE: f64 = FRAC_PI_4;

/// The angle of `v` clockwise from +y, radians in (−π, π]: a link's heading.
pub(super) fn heading(v: Point) -> f64 {
    v.x.atan2(v.y)
}

/// `angle` plus the whole turns that bring it nearest `near`.
pub(super) fn nearest_turn(angle: f64, near: f64) -> f64 {
    angle + ((near - angle) / TAU).round() * TAU
}

/// `v` turned clockwise by `angle`.
fn turned(v: Point, angle: f64) -> Point {
    let (s, c) = angle.sin_cos();
    Point::new(v.x * c + v.y * s, v.y * c - v.x * s)
}

/// The joint angle for a link whose heading relative to its parent is `relative`: the
/// representative (modulo a turn) nearest `near`, then held in `limits` if `constrained`.
fn joint_angle(relative: f64, near: f64, limits: Limits, constrained: bool) -> f64 {
    let angle = nearest_turn(relative, near);
    if constrained {
        limits.clamp(angle)
    } else {
        angle
    }
}

/// `a` moved `fraction` of the way to `b`, each angle within its limits still (they are
/// intervals, and both ends are inside): `b` itself at full steps, else a point between the
/// two (held there against rounding).
fn blend(angles: &mut [f64], towards: &[f64], fraction: f64) -> f64 {
    let mut motion: f64 = 0.0;
    for (a, &b) in angles.iter_mut().zip(towards) {
        let next = if fraction >= 1.0 {
            b
        } else {
            let (low, high) = if *a <= b { (*a, b) } else { (b, *a) };
            let v = *a + (b - *a) * fraction;
            if v < low {
                low
            } else if v > high {
                high
            } else {
                v
            }
        };
        motion = motion.max((next - *a).abs());
        *a = next;
    }
    motion
}

impl Run {
    /// CCD: one sweep, tip joint first. Each joint turns by the angle between the tip and
    /// the target seen from its pivot (a fraction of it, below full steps), clamped into its
    /// range; the tip is turned with it, so the sweep costs O(n) after one forward pass.
    pub(super) fn ccd_step(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        tip: Point,
    ) -> f64 {
        let mut tip = tip;
        let mut motion: f64 = 0.0;
        for i in (0..chain.len()).rev() {
            let pivot = self.pivots[i];
            let (r, t) = (tip - pivot, self.target - pivot);
            if r.length() == 0.0 || t.length() == 0.0 {
                continue;
            }
            // Clockwise from r to t.
            let turn = (r.x * t.y - r.y * t.x).atan2(r.dot(t)) * -settings.step_fraction;
            let mut next = angles[i] + turn;
            if settings.constraints {
                next = chain.links[i].limits.clamp(next);
            }
            let change = next - angles[i];
            angles[i] = next;
            motion = motion.max(change.abs());
            tip = pivot + turned(r, change);
        }
        motion
    }

    /// FABRIK: one backward and one forward pass over the joint positions, then the angles
    /// read off the forward pass (a fraction of the way, below full steps).
    ///
    /// Limits: in the backward pass a link's heading is held within its child joint's range
    /// from the child link's heading; in the forward pass each joint's angle from its
    /// parent's heading is clamped into its range before the next position is placed, so
    /// the pose a pass ends with is within limits exactly.
    pub(super) fn fabrik_step(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
    ) -> f64 {
        let n = chain.len();
        let constrained = settings.constraints;
        let points = &mut self.points[..=n];
        points[..n].copy_from_slice(&self.pivots[..n]);
        // The heading of the link placed last, which holds the next one in the backward pass.
        let mut child_heading = 0.0;
        // Backward: the tip on the target, each joint pulled back along its link.
        points[n] = self.target;
        for i in (0..n).rev() {
            let mut h = heading(points[i] - points[i + 1]) - PI;
            if constrained && i + 1 < n {
                // Joint i + 1's angle, child heading − this heading, must lie in its range.
                let limits = chain.links[i + 1].limits;
                let relative = joint_angle(child_heading - h, angles[i + 1], limits, true);
                h = child_heading - relative;
            }
            points[i] = points[i + 1] - Point::new(h.sin(), h.cos()) * chain.links[i].length;
            child_heading = h;
        }
        // Forward: the base back in place, each joint's angle from its parent's heading.
        points[0] = chain.base;
        let mut parent_heading = 0.0;
        let next = &mut self.deltas[..n];
        for i in 0..n {
            let h = heading(points[i + 1] - points[i]);
            let angle = joint_angle(
                h - parent_heading,
                angles[i],
                chain.links[i].limits,
                constrained,
            );
            next[i] = angle;
            parent_heading += angle;
            points[i + 1] = points[i]
                + Point::new(parent_heading.sin(), parent_heading.cos()) * chain.links[i].length;
        }
        blend(angles, next, settings.step_fraction)
    }

    /// Jacobian transpose: Δθ = α Jᵀe, α = ⟨e, JJᵀe⟩ / |JJᵀe|² (the α that minimises the
    /// linearised error along Jᵀe), then each angle clamped.
    pub(super) fn transpose_step(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        tip: Point,
    ) -> f64 {
        let e = (self.target - tip) * settings.step_fraction;
        // JJᵀe = Σ Jᵢ (Jᵢ · e).
        let mut jjte = Point::ZERO;
        for j in &self.columns {
            jjte += *j * j.dot(e);
        }
        let norm2 = jjte.dot(jjte);
        if norm2 == 0.0 || !norm2.is_finite() {
            return 0.0;
        }
        let alpha = e.dot(jjte) / norm2;
        let columns = &self.columns;
        add_clamped(angles, &chain.links, settings.constraints, |i| {
            alpha * columns[i].dot(e)
        })
    }

    /// SDLS: J = Σ σᵢ uᵢ vᵢᵀ (two singular values for a planar tip). Each term's step
    /// σᵢ⁻¹ (uᵢ · e) vᵢ is scaled so that no joint moves by more than
    /// γᵢ = min(1, 1 / Mᵢ) · γ_max, where Mᵢ = σᵢ⁻¹ Σⱼ |vⱼᵢ| |Jⱼ| is how far the tip would
    /// move per unit of task motion along uᵢ; the sum is bounded by γ_max again, then clamped.
    pub(super) fn sdls_step(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        tip: Point,
    ) -> f64 {
        let n = chain.len();
        let e = (self.target - tip) * settings.step_fraction;
        let columns = &self.columns[..n];
        // The singular values and the direction u₁ of the larger, as the manipulability
        // ellipse has them; u₂ is perpendicular.
        let (big, small, angle) = manipulability(columns);
        let first = Point::new(angle.cos(), angle.sin());
        let directions = [
            (big * big, first),
            (small * small, Point::new(-first.y, first.x)),
        ];
        let total = &mut self.deltas[..n];
        total.fill(0.0);
        let tiny = 1e-12 * (big * big + small * small);
        for (sigma2, u) in directions {
            if sigma2.is_nan() || sigma2 <= tiny {
                continue;
            }
            let sigma = sigma2.sqrt();
            let alpha = u.dot(e);
            // vᵢ = Jᵀ uᵢ / σᵢ; the term's joint change is σᵢ⁻¹ α vᵢ = α Jᵀuᵢ / σᵢ².
            let mut m = 0.0;
            let mut largest: f64 = 0.0;
            for j in columns {
                let v = j.dot(u) / sigma;
                m += v.abs() * j.length();
                largest = largest.max((alpha * v / sigma).abs());
            }
            let m = m / sigma;
            let gamma = if m > 1.0 { 1.0 / m } else { 1.0 } * SDLS_MAX_CHANGE;
            let scale = if largest > gamma {
                gamma / largest
            } else {
                1.0
            };
            for (t, j) in total.iter_mut().zip(columns) {
                *t += alpha * j.dot(u) / sigma2 * scale;
            }
        }
        let largest = total.iter().fold(0.0f64, |l, t| l.max(t.abs()));
        let scale = if largest > SDLS_MAX_CHANGE {
            SDLS_MAX_CHANGE / largest
        } else {
            1.0
        };
        let total = &self.deltas[..n];
        add_clamped(angles, &chain.links, settings.constraints, |i| {
            total[i] * scale
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::settings::Method;
    use super::super::{EndReason, RunStatus, SplitMix64};
    use super::*;
    use crate::arm_file::ArmFile;

    const CLASSIC: [Method; 4] = [Method::Ccd, Method::Fabrik, Method::Transpose, Method::Sdls];

    fn free_arm() -> Chain {
        let mut chain = ArmFile::builtin().chain();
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
        let chain = ArmFile::builtin().chain();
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
        let bound = super::super::out_of_reach(&chain, target);
        assert!(bound > 0.0);
        for method in Method::ALL {
            if method == Method::Report {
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
