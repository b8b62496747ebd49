//! Planar chains: points, links with limits, forward kinematics and the analytic Jacobian.

use std::ops::{Add, AddAssign, Mul, Sub};

/// The largest coordinate or length the crate takes, world units: a target, a base or a
/// reach beyond it is refused, so that no distance (whose square is taken) can overflow.
pub const MAX_COORDINATE: f64 = 1e12;

/// A point or vector in the plane, in world units (y up).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Point {
    /// Horizontal coordinate, world units, positive to the right.
    pub x: f64,
    /// Vertical coordinate, world units, positive up.
    pub y: f64,
}

/// The point in glam's `f32`, as Bevy takes it.
#[cfg(feature = "bevy")]
impl From<Point> for bevy::math::Vec2 {
    fn from(p: Point) -> Self {
        Self::new(p.x as f32, p.y as f32)
    }
}

/// A glam point widened to the solver's `f64`.
#[cfg(feature = "bevy")]
impl From<bevy::math::Vec2> for Point {
    fn from(v: bevy::math::Vec2) -> Self {
        Self::new(f64::from(v.x), f64::from(v.y))
    }
}

impl Point {
    /// The origin.
    pub const ZERO: Self = Self { x: 0.0, y: 0.0 };

    /// A point from its coordinates.
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    /// Euclidean length of the vector. (A plain square root: these are lengths of a few
    /// world units, far from overflow, and `hypot`'s care costs a third of an iteration.)
    pub fn length(self) -> f64 {
        (self.x * self.x + self.y * self.y).sqrt()
    }

    /// Euclidean distance to `other`.
    pub fn distance(self, other: Self) -> f64 {
        (self - other).length()
    }

    /// Dot product.
    pub fn dot(self, other: Self) -> f64 {
        self.x * other.x + self.y * other.y
    }

    /// The z of the cross product (`perp_dot`): positive where `other` lies
    /// counter-clockwise of `self`.
    pub fn cross(self, other: Self) -> f64 {
        self.x * other.y - self.y * other.x
    }

    /// Whether both coordinates are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

impl Add for Point {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y)
    }
}

impl AddAssign for Point {
    fn add_assign(&mut self, o: Self) {
        self.x += o.x;
        self.y += o.y;
    }
}

impl Sub for Point {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f64> for Point {
    type Output = Self;
    fn mul(self, s: f64) -> Self {
        Self::new(self.x * s, self.y * s)
    }
}

/// The range a joint angle may take, in radians, counter-clockwise positive. `min <= max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Smallest allowed angle, radians.
    pub min: f64,
    /// Largest allowed angle, radians.
    pub max: f64,
}

impl Limits {
    /// No limit at all.
    pub const FREE: Self = Self {
        min: f64::NEG_INFINITY,
        max: f64::INFINITY,
    };

    /// Limits from degrees, the unit people edit.
    pub fn from_degrees(min: f64, max: f64) -> Self {
        Self {
            min: min.to_radians(),
            max: max.to_radians(),
        }
    }

    /// `angle` moved into the range. A NaN angle becomes the value nearest 0 in range, so a
    /// bad number can never stick in the chain.
    pub fn clamp(self, angle: f64) -> f64 {
        // Plain comparisons rather than `f64::clamp` (whose check of min ≤ max every
        // `Limits` holds) or `max`/`min` (whose NaN care is done above): this is in every
        // iteration's innermost loop.
        if angle.is_nan() {
            return 0.0_f64.max(self.min).min(self.max);
        }
        let above_min = if angle < self.min { self.min } else { angle };
        if above_min > self.max {
            self.max
        } else {
            above_min
        }
    }

    /// Whether `angle` lies in the range.
    pub fn contains(self, angle: f64) -> bool {
        self.min <= angle && angle <= self.max
    }
}

/// One rigid link of a chain and the joint at its bottom end that turns it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link {
    /// Length from the joint (bottom centre) to the next joint (top centre), world units, > 0.
    pub length: f64,
    /// Range of the joint angle relative to the parent link, radians, counter-clockwise
    /// positive.
    pub limits: Limits,
}

/// A planar chain of links rooted at a fixed base point.
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    /// Position of the first joint (the bottom centre of the first link), world units.
    pub base: Point,
    /// The links from the base outwards.
    pub links: Vec<Link>,
}

impl Chain {
    /// The 5-link planar right arm of the arm-ik report: collar bone, upper arm, forearm,
    /// hand and finger complex in the length ratio 0.7 : 13.5 : 11 : 3.5 : 4, scaled to a
    /// straight reach of 3.9 from the base at (0.5, −1.2), under the report's limits
    /// (which it gives in degrees, clockwise positive: here radians, counter-clockwise).
    /// The arm the playground's built-in arm file describes, and the benchmark's.
    pub fn report_arm() -> Self {
        const RATIOS: [f64; 5] = [0.7, 13.5, 11.0, 3.5, 4.0];
        const REACH: f64 = 3.9;
        // Clockwise degrees, as the report lists them.
        const LIMITS_CW_DEG: [(f64, f64); 5] = [
            (-15.0, 15.0),
            (-100.0, 80.0),
            (-170.0, 0.0),
            (-90.0, 85.0),
            (-180.0, 30.0),
        ];
        let total: f64 = RATIOS.iter().sum();
        Self {
            base: Point::new(0.5, -1.2),
            links: RATIOS
                .iter()
                .zip(LIMITS_CW_DEG)
                .map(|(ratio, (min_cw, max_cw))| Link {
                    length: ratio / total * REACH,
                    limits: Limits {
                        min: -f64::to_radians(max_cw),
                        max: -f64::to_radians(min_cw),
                    },
                })
                .collect(),
        }
    }

    /// Number of links (and joints).
    pub fn len(&self) -> usize {
        self.links.len()
    }

    /// Whether the chain has no link.
    pub fn is_empty(&self) -> bool {
        self.links.is_empty()
    }

    /// The rest pose runs start from: the straight arm (every angle 0), each angle clamped
    /// into its limits when `constraints` is on.
    pub fn rest_pose(&self, constraints: bool) -> Vec<f64> {
        self.links
            .iter()
            .map(|l| {
                if constraints {
                    l.limits.clamp(0.0)
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Length of the straight chain, world units.
    pub fn reach(&self) -> f64 {
        self.links.iter().map(|l| l.length).sum()
    }

    /// Forward kinematics: the end effector (top centre of the last link) for `angles`.
    pub fn tip(&self, angles: &[f64]) -> Point {
        self.walk(angles, |_, _| ())
    }

    /// Forward kinematics writing every pivot: `pivots[i]` is the bottom centre of link `i`.
    /// Returns the end effector. `pivots` must be at least as long as the chain.
    pub fn pivots(&self, angles: &[f64], pivots: &mut [Point]) -> Point {
        self.walk(angles, |i, p| pivots[i] = p)
    }

    /// Forward kinematics, calling `at(i, pivot)` for each link's pivot; returns the end
    /// effector. Up to [`CHUNK`] headings are summed first and their sines and cosines then
    /// taken together, so that the polynomial kernels run side by side in vector registers
    /// and overlap instead of each waiting on the positions before it.
    #[inline]
    fn walk(&self, angles: &[f64], mut at: impl FnMut(usize, Point)) -> Point {
        let n = self.links.len().min(angles.len());
        let mut heading = 0.0;
        let mut p = self.base;
        let mut i = 0;
        while i < n {
            let m = (n - i).min(CHUNK);
            let mut h = [0.0; CHUNK];
            for (slot, &a) in h.iter_mut().zip(&angles[i..i + m]) {
                heading += a;
                *slot = heading;
            }
            // As few kernels as the chunk needs, each count's code straight-line.
            let (sin, cos) = match m.div_ceil(LANES) {
                1 => sin_cos_lanes::<LANES>(&h),
                2 => sin_cos_lanes::<{ 2 * LANES }>(&h),
                _ => sin_cos_lanes::<CHUNK>(&h),
            };
            for (k, link) in self.links[i..i + m].iter().enumerate() {
                at(i + k, p);
                p += Point::new(-sin[k], cos[k]) * link.length;
            }
            i += m;
        }
        p
    }

    /// The analytic Jacobian of the end effector: `columns[i]` = dE/dθᵢ.
    ///
    /// With counter-clockwise-positive angles the rotation axis is +z, so the column is
    /// (0, 0, 1) × (E − Pᵢ) = (−(E − Pᵢ).y, (E − Pᵢ).x): the report's formula, whose angles
    /// count clockwise about −z, mirrored. Returns E.
    pub fn jacobian(&self, angles: &[f64], pivots: &mut [Point], columns: &mut [Point]) -> Point {
        let tip = self.pivots(angles, pivots);
        for (pivot, column) in pivots.iter().zip(columns.iter_mut()) {
            let r = tip - *pivot;
            *column = Point::new(-r.y, r.x);
        }
        tip
    }

    /// Moves every angle into its joint's limits.
    pub fn clamp_to_limits(&self, angles: &mut [f64]) {
        for (link, a) in self.links.iter().zip(angles.iter_mut()) {
            *a = link.limits.clamp(*a);
        }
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
    pub(super) fn smallest_eigenvalue_below(self, limit: f64) -> Option<f64> {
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

/// The manipulability ellipse of a 2×n Jacobian given by its columns: the singular values
/// σ₁ ≥ σ₂ of J (how far the tip moves per radian of joint motion along the ellipse's
/// axes) and the angle of the σ₁ axis from +x, radians counter-clockwise. σ₂ = 0 at a
/// singular pose (the straight arm).
pub fn manipulability(columns: &[Point]) -> (f64, f64, f64) {
    let Normal { a, b, c } = Normal::of(columns, None);
    let mean = 0.5 * (a + c);
    let h = 0.5 * (a - c);
    let half_gap = (h * h + b * b).sqrt();
    let (big, small) = (mean + half_gap, (mean - half_gap).max(0.0));
    // The eigenvector of J Jᵀ for its larger eigenvalue.
    let angle = if b == 0.0 && a >= c {
        0.0
    } else if b == 0.0 {
        std::f64::consts::FRAC_PI_2
    } else {
        (big - a).atan2(b)
    };
    (big.sqrt(), small.sqrt(), angle)
}

/// How many headings one vector register holds: two f64s on x86-64's baseline (SSE2).
const LANES: usize = 2;

/// How many headings forward kinematics takes at once: three registers' worth, as many
/// joints as most chains have, whose kernels a core runs side by side.
const CHUNK: usize = 3 * LANES;

/// sin and cos of the first `L` of `x` (`L` ≤ [`CHUNK`]), the rest left 0, without libm
/// calls: a reduction by π/2 (Cody–Waite, three parts) and fdlibm's minimax kernels on
/// [−π/4, π/4], within an ulp or two of the standard library. Branch-free for
/// |x| < [`KERNEL_RANGE`] (every heading a chain turns through), so that the lanes run side
/// by side in vector registers; if any is beyond (or NaN), all go to the standard library.
#[inline(always)]
fn sin_cos_lanes<const L: usize>(x: &[f64; CHUNK]) -> ([f64; CHUNK], [f64; CHUNK]) {
    let mut sin = [0.0; CHUNK];
    let mut cos = [0.0; CHUNK];
    if x[..L].iter().all(|v| v.abs() < KERNEL_RANGE) {
        for k in 0..L {
            (sin[k], cos[k]) = sin_cos_kernel(x[k]);
        }
    } else {
        for k in 0..L {
            (sin[k], cos[k]) = x[k].sin_cos();
        }
    }
    (sin, cos)
}

/// |x| below which [`sin_cos_kernel`] is accurate (its reduction loses nothing there).
pub(super) const KERNEL_RANGE: f64 = 1.0e6;

/// fdlibm's constants for [`sin_cos_kernel`], which the lane kernels share.
#[allow(
    clippy::excessive_precision,
    reason = "the constants as fdlibm publishes them; each rounds to the f64 it names"
)]
pub(super) mod kernel_constants {
    // fdlibm's π/2 in three parts, each with trailing zero bits so that q·part is exact.
    pub(in crate::solver) const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
    pub(in crate::solver) const PIO2_2: f64 = 6.077_100_506_303_965_976_6e-11;
    pub(in crate::solver) const PIO2_3: f64 = 2.022_266_248_711_166_455_8e-21;
    // fdlibm's __kernel_sin and __kernel_cos coefficients.
    pub(in crate::solver) const S: [f64; 6] = [
        -1.666_666_666_666_663_243_48e-1,
        8.333_333_333_322_489_461_36e-3,
        -1.984_126_982_985_794_931_69e-4,
        2.755_731_370_707_006_767_89e-6,
        -2.505_076_025_340_686_341_92e-8,
        1.589_690_995_211_550_118_47e-10,
    ];
    pub(in crate::solver) const C: [f64; 6] = [
        4.166_666_666_666_660_190_37e-2,
        -1.388_888_888_887_410_957_49e-3,
        2.480_158_728_947_672_941_2e-5,
        -2.755_731_435_139_066_330_9e-7,
        2.087_572_321_298_174_827_98e-9,
        -1.135_964_755_778_819_482_94e-11,
    ];
    /// 1.5·2⁵²: adding and subtracting it rounds to the nearest integer.
    pub(in crate::solver) const SHIFTER: f64 = 6_755_399_441_055_744.0;
}

/// The branch-free part of [`sin_cos_lanes`], for |x| < [`KERNEL_RANGE`].
#[inline(always)]
pub(super) fn sin_cos_kernel(x: f64) -> (f64, f64) {
    use kernel_constants::{C, PIO2_1, PIO2_2, PIO2_3, S, SHIFTER};
    // Round to nearest by adding and subtracting 1.5·2⁵²: branch-free, and without the
    // libm call that `round` is on x86-64's baseline. The sum's low mantissa bits are q
    // modulo 2⁵¹, so its two lowest give the quadrant.
    let shifted = x * std::f64::consts::FRAC_2_PI + SHIFTER;
    let q = shifted - SHIFTER;
    let quadrant = shifted.to_bits();
    let r = ((x - q * PIO2_1) - q * PIO2_2) - q * PIO2_3;
    let z = r * r;
    let sin = r + r * z * (S[0] + z * (S[1] + z * (S[2] + z * (S[3] + z * (S[4] + z * S[5])))));
    let cos = 1.0 - 0.5 * z
        + z * z * (C[0] + z * (C[1] + z * (C[2] + z * (C[3] + z * (C[4] + z * C[5])))));
    // (sin x, cos x) is (sin r, cos r) for quadrant 0, (cos r, −sin r) for 1, (−sin r,
    // −cos r) for 2, (−cos r, sin r) for 3: a swap on bit 0, then sign flips, done on the
    // bits so that no lane branches.
    let swap = 0u64.wrapping_sub(quadrant & 1);
    let (sin, cos) = (sin.to_bits(), cos.to_bits());
    let s = (sin & !swap) | (cos & swap);
    let c = (cos & !swap) | (sin & swap);
    let s_sign = (quadrant & 2) << 62;
    let c_sign = (quadrant.wrapping_add(1) & 2) << 62;
    (f64::from_bits(s ^ s_sign), f64::from_bits(c ^ c_sign))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm() -> Chain {
        let ratios = [0.7, 13.5, 11.0, 3.5, 4.0];
        let scale = 3.9 / ratios.iter().sum::<f64>();
        Chain {
            base: Point::new(0.5, -1.2),
            links: ratios
                .iter()
                .map(|r| Link {
                    length: r * scale,
                    limits: Limits::FREE,
                })
                .collect(),
        }
    }

    #[test]
    fn sin_cos_lanes_match_the_standard_library() {
        // Every quadrant, both signs, the quadrant edges and far beyond any chain's
        // headings; then the standard library's own range (≥ KERNEL_RANGE) and NaN.
        let mut worst: f64 = 0.0;
        let mut check = |x: [f64; LANES]| {
            let mut chunk = [0.0; CHUNK];
            chunk[..LANES].copy_from_slice(&x);
            let (s, c) = sin_cos_lanes::<LANES>(&chunk);
            for k in 0..LANES {
                let (s0, c0) = x[k].sin_cos();
                if s0.is_nan() {
                    assert!(s[k].is_nan() && c[k].is_nan(), "{x:?}");
                    continue;
                }
                worst = worst.max((s[k] - s0).abs()).max((c[k] - c0).abs());
            }
        };
        for i in -200_000..200_000 {
            let x = f64::from(i) * 1.3e-4;
            check([x, -x * 7.77]);
        }
        for k in -64..64 {
            let edge = f64::from(k) * std::f64::consts::FRAC_PI_4;
            check([edge, edge.next_up()]);
        }
        check([123_456.789, -999_999.0]);
        check([2.0e6, 0.5]);
        check([f64::NAN, 1.0]);
        check([f64::INFINITY, -1.0]);
        assert!(worst <= 4.0 * f64::EPSILON, "largest difference {worst:e}");
    }

    #[test]
    fn forward_kinematics_matches_the_plain_sum_for_every_chunk_size() {
        // Chains of 1 to 14 links cover one, two and three kernel pairs a chunk and chunks
        // after the first; each pivot against the sum of the standard library's headings.
        let mut rng = crate::solver::SplitMix64::new(21);
        for n in 1..=14 {
            let chain = Chain {
                base: Point::new(0.3, -0.4),
                links: (0..n)
                    .map(|_| Link {
                        length: rng.range(0.1, 2.0),
                        limits: Limits::FREE,
                    })
                    .collect(),
            };
            for _ in 0..50 {
                let angles: Vec<f64> = (0..n).map(|_| rng.range(-4.0, 4.0)).collect();
                let mut pivots = vec![Point::ZERO; n];
                let tip = chain.pivots(&angles, &mut pivots);
                let (mut p, mut heading) = (chain.base, 0.0);
                for (i, (link, a)) in chain.links.iter().zip(&angles).enumerate() {
                    assert!(pivots[i].distance(p) < 1e-12, "{n} links, pivot {i}");
                    heading += a;
                    let (s, c) = f64::sin_cos(heading);
                    p += Point::new(-s, c) * link.length;
                }
                assert!(tip.distance(p) < 1e-12, "{n} links: {tip:?} vs {p:?}");
            }
        }
    }

    #[test]
    fn rest_pose_points_straight_up() {
        let tip = arm().tip(&[0.0; 5]);
        assert!((tip.x - 0.5).abs() < 1e-12, "{tip:?}");
        assert!((tip.y - 2.7).abs() < 1e-12, "{tip:?}");
    }

    #[test]
    fn positive_angle_turns_counter_clockwise() {
        let chain = arm();
        let tip = chain.tip(&[std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0]);
        // Counter-clockwise from up is towards −x, as `Quat::from_rotation_z` turns +y.
        assert!((tip.x - (0.5 - 3.9)).abs() < 1e-12, "{tip:?}");
        assert!((tip.y + 1.2).abs() < 1e-12, "{tip:?}");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let chain = arm();
        let angles = [0.1, -0.7, -1.2, 0.4, -0.3];
        let mut pivots = [Point::ZERO; 5];
        let mut columns = [Point::ZERO; 5];
        chain.jacobian(&angles, &mut pivots, &mut columns);
        let h = 1e-6;
        for i in 0..5 {
            let mut plus = angles;
            let mut minus = angles;
            plus[i] += h;
            minus[i] -= h;
            let numeric = (chain.tip(&plus) - chain.tip(&minus)) * (0.5 / h);
            assert!(
                numeric.distance(columns[i]) < 1e-6,
                "column {i}: analytic {:?} numeric {numeric:?}",
                columns[i]
            );
        }
    }

    #[test]
    fn manipulability_is_flat_at_the_straight_pose_and_round_when_folded() {
        let chain = arm();
        let mut pivots = [Point::ZERO; 5];
        let mut columns = [Point::ZERO; 5];
        chain.jacobian(&[0.0; 5], &mut pivots, &mut columns);
        let (big, small, angle) = manipulability(&columns);
        // Straight up: the tip can only move sideways.
        assert!(small < 1e-9 && big > 1.0, "{big} {small}");
        assert!(angle.abs() < 1e-9, "{angle}");
        // The singular values are those of J: J Jᵀ's eigenvalues are their squares.
        chain.jacobian(&[0.1, -0.7, -1.2, 0.4, -0.3], &mut pivots, &mut columns);
        let (big, small, angle) = manipulability(&columns);
        let axis = Point::new(angle.cos(), angle.sin());
        let stretch: f64 = columns
            .iter()
            .map(|j| j.dot(axis).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!((stretch - big).abs() < 1e-9, "{stretch} vs {big}");
        assert!(small > 0.1 && small <= big);
    }

    #[test]
    fn clamp_handles_nan_and_bounds() {
        let l = Limits::from_degrees(-15.0, 15.0);
        assert_eq!(l.clamp(1.0), 15f64.to_radians());
        assert_eq!(l.clamp(-1.0), (-15f64).to_radians());
        assert_eq!(l.clamp(f64::NAN), 0.0);
        let positive = Limits::from_degrees(10.0, 20.0);
        assert_eq!(positive.clamp(f64::NAN), 10f64.to_radians());
    }
}
