//! The step rules: how one iteration turns the error into joint updates — the damped right
//! inverse (constant or adaptive damping, Levenberg–Marquardt boost), clamping, and the
//! limit-aware active set that solves again without the joints held at a limit.

use super::chain::{Chain, Link, Point};
use super::run::Run;
use super::settings::{MAX_JOINT_STEP, MAX_TASK_STEP, SINGULAR_REGION, SolverSettings};

impl Run {
    /// The task step ΔE of this iteration, bounded for the adaptive methods.
    fn task_step(&self, settings: &SolverSettings, tip: Point, bounded: bool) -> Point {
        let e = (self.target - tip) * settings.step_fraction;
        let cap = MAX_TASK_STEP * self.reach;
        let len = e.length();
        if bounded && len > cap {
            e * (cap / len)
        } else {
            e
        }
    }

    /// λ² for this pose, Levenberg–Marquardt boost included: constant for `Report`,
    /// adaptive otherwise. (Squared throughout: no square root on the per-iteration path.)
    fn damping2(&self, settings: &SolverSettings, adaptive: bool, normal: Normal) -> f64 {
        if !adaptive {
            return settings.damping * settings.damping + self.boost;
        }
        adaptive_damping2(settings, self.reach, self.boost, normal)
    }

    /// `Report` and `Dls`: solve with every joint, then clamp. Returns the largest change.
    pub(super) fn clamped_step(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        tip: Point,
        adaptive: bool,
    ) -> f64 {
        let e = self.task_step(settings, tip, adaptive);
        let normal = Normal::of(&self.columns, None);
        let lambda2 = self.damping2(settings, adaptive, normal);
        self.damping2_used = lambda2;
        let y = normal.solve(lambda2, e);
        let scale = if adaptive {
            step_scale(
                self.columns
                    .iter()
                    .fold(0.0, |largest: f64, j| largest.max(j.dot(y).abs())),
            )
        } else {
            1.0
        };
        let columns = &self.columns;
        add_clamped(angles, &chain.links, settings.constraints, |i| {
            columns[i].dot(y) * scale
        })
    }

    /// `LimitAware`: joints that the step would push past a limit are held there and
    /// dropped from the Jacobian; the step is solved again with the rest. Held joints stay
    /// held into the next iteration until a step would move them back inside.
    pub(super) fn limit_aware_step(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        tip: Point,
    ) -> f64 {
        let e = self.task_step(settings, tip, true);
        let n = chain.len();
        let (reach, boost) = (self.reach, self.boost);
        // Equal-length views, so that the loops below index without bounds checks.
        let columns = &self.columns[..n];
        let held = &mut self.held[..n];
        let deltas = &mut self.deltas[..n];
        let angles = &mut angles[..n];
        let links = &chain.links[..n];
        let mut scale = 1.0;
        let mut lambda2 = 0.0;
        // The held set carries over from the last iteration (a joint at its limit usually
        // stays there). Each pass holds the free joints the step would push past a limit,
        // or else frees the held ones it would move back inside; 2n + 1 passes bound it.
        for _ in 0..=2 * n {
            let normal = Normal::of(columns, Some(held));
            lambda2 = adaptive_damping2(settings, reach, boost, normal);
            let y = normal.solve(lambda2, e);
            // Each joint's change, then the factor that bounds the largest free one.
            let mut largest: f64 = 0.0;
            for i in 0..n {
                let delta = columns[i].dot(y);
                deltas[i] = delta;
                if !held[i] && delta.abs() > largest {
                    largest = delta.abs();
                }
            }
            scale = step_scale(largest);
            let mut changed = false;
            for i in 0..n {
                if !held[i] && !links[i].limits.contains(angles[i] + deltas[i] * scale) {
                    held[i] = true;
                    changed = true;
                }
            }
            if !changed {
                for i in 0..n {
                    if held[i] && links[i].limits.contains(angles[i] + deltas[i] * scale) {
                        held[i] = false;
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        self.damping2_used = lambda2;
        let mut motion: f64 = 0.0;
        for i in 0..n {
            // A held joint goes to the limit it was pushing against and stays there.
            let next = links[i].limits.clamp(angles[i] + deltas[i] * scale);
            let change = (next - angles[i]).abs();
            if change > motion {
                motion = change;
            }
            angles[i] = next;
        }
        motion
    }
}

/// J Jᵀ over the joints not held: [[a, b], [b, c]].
#[derive(Clone, Copy, Debug)]
pub(super) struct Normal {
    a: f64,
    b: f64,
    c: f64,
}

impl Normal {
    pub(super) fn of(columns: &[Point], held: Option<&[bool]>) -> Self {
        let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
        for (i, j) in columns.iter().enumerate() {
            if held.is_some_and(|h| h[i]) {
                continue;
            }
            a += j.x * j.x;
            b += j.x * j.y;
            c += j.y * j.y;
        }
        Self { a, b, c }
    }

    /// The smaller eigenvalue if it is below `limit`, else `None`; the square root is taken
    /// only in the first case.
    fn smallest_eigenvalue_below(self, limit: f64) -> Option<f64> {
        let mean = 0.5 * (self.a + self.c);
        let h = 0.5 * (self.a - self.c);
        let gap2 = h * h + self.b * self.b;
        // mean − √gap2 < limit  ⇔  mean − limit < 0, or (mean − limit)² < gap2.
        let over = mean - limit;
        (over < 0.0 || over * over < gap2).then(|| (mean - gap2.sqrt()).max(0.0))
    }

    /// y = (J Jᵀ + λ² I)⁻¹ e. Where that is singular (the straight chain with λ = 0) a
    /// damping of one millionth of the trace is added, so the step stays finite.
    pub(super) fn solve(self, lambda2: f64, e: Point) -> Point {
        let trace = self.a + self.c;
        let mut lambda2 = lambda2;
        let mut det = (self.a + lambda2) * (self.c + lambda2) - self.b * self.b;
        if det.is_nan() || det <= 1e-12 * trace * trace {
            // 1e-150 rather than the smallest f64: its square (the determinant when the
            // trace is 0, every joint held with no damping) must not underflow to 0.
            lambda2 += 1e-6 * trace + 1e-150;
            det = (self.a + lambda2) * (self.c + lambda2) - self.b * self.b;
        }
        let (a, c) = (self.a + lambda2, self.c + lambda2);
        let inv = 1.0 / det;
        Point::new(
            (c * e.x - self.b * e.y) * inv,
            (a * e.y - self.b * e.x) * inv,
        )
    }
}

/// The adaptive λ² for a chain of `reach` at a pose whose J Jᵀ is `normal`: 0 away from
/// singular poses, growing to `settings.damping`² · reach² at a singular one; plus `boost`.
pub(super) fn adaptive_damping2(
    settings: &SolverSettings,
    reach: f64,
    boost: f64,
    normal: Normal,
) -> f64 {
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
pub(super) fn add_clamped(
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
pub(super) fn step_scale(largest: f64) -> f64 {
    if largest > MAX_JOINT_STEP {
        MAX_JOINT_STEP / largest
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm_file::ArmFile;

    fn report_arm() -> Chain {
        let mut chain = ArmFile::builtin().chain();
        for l in &mut chain.links {
            l.limits = crate::ik::Limits::FREE;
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
        // The limit-aware step with every joint held solves with J Jᵀ = 0; undamped, that
        // once gave NaN (0 · ∞), which clamping turned into a jump to the rest pose. Now
        // y is finite and along e, so each held joint's Jᵢ · y points the way it pushes.
        let e = Point::new(0.3, -0.2);
        let y = Normal {
            a: 0.0,
            b: 0.0,
            c: 0.0,
        }
        .solve(0.0, e);
        assert!(y.is_finite(), "{y:?}");
        assert!(y.dot(e) > 0.0, "{y:?}");
        assert!(
            (y.x * e.y - y.y * e.x).abs() <= 1e-12 * y.length() * e.length(),
            "{y:?}"
        );
    }
}
