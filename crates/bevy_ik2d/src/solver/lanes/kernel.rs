//! The lanes' iteration: a group of lanes (two vectors side by side) runs
//! [`Run`](crate::solver::Run)'s iteration for `LimitAware`, lane by lane, over the small lane
//! types [`F`] (a value in every lane) and [`M`] (a condition), whose operators are pulp's
//! vector operations, always inlined into the instruction set the dispatch chose.

use pulp::{Simd, WithSimd};

use super::{
    BLOCK, Block, CAPPED, MAX_LANE_JOINTS, MOVING, OUT_OF_REACH, REACHED, RESTART_CAPPED,
    RESTART_STALLED, RESTART_STILL, SEARCH, STALLED, STARTING,
};
use crate::solver::angle::{heading, nearest_turn};
use crate::solver::chain::{KERNEL_RANGE, Point};
use crate::solver::run::OPTIMAL_SHARE;
use crate::solver::settings::{
    MAX_BOOST, MAX_JOINT_STEP, MAX_TASK_STEP, MIN_BOOST, SINGULAR_REGION, STALL_IMPROVEMENT,
    STILL_MOTION, SolverSettings,
};

/// One block's iterations, for the instruction set `pulp` chose.
pub(super) struct Kernel<'a> {
    pub(super) block: &'a mut Block,
    pub(super) n: usize,
    pub(super) settings: &'a SolverSettings,
    pub(super) budget: u32,
}

impl WithSimd for Kernel<'_> {
    /// The lane-iterations run (a group's lanes, each iteration it ran).
    type Output = u64;

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> Self::Output {
        let group = S::F64_LANES * PAIR;
        debug_assert!(BLOCK.is_multiple_of(group));
        let Self {
            block,
            n,
            settings,
            budget,
        } = self;
        // The usual joint counts as constants, so that every loop over the joints unrolls.
        match n {
            3 => iterate_block(simd, block, 3, settings, budget),
            4 => iterate_block(simd, block, 4, settings, budget),
            5 => iterate_block(simd, block, 5, settings, budget),
            6 => iterate_block(simd, block, 6, settings, budget),
            n => iterate_block(simd, block, n, settings, budget),
        }
    }
}

/// Up to `budget` iterations of each group of lanes of `block`: returns the
/// lane-iterations run (a group's lanes, each iteration it ran).
#[inline(always)]
fn iterate_block<S: Simd>(
    simd: S,
    block: &mut Block,
    n: usize,
    settings: &SolverSettings,
    budget: u32,
) -> u64 {
    let group = S::F64_LANES * PAIR;
    let mut ran = 0;
    for g in 0..BLOCK / group {
        let lanes = Group { simd, g };
        let iterations = iterate_group(lanes, block, n, settings, budget);
        ran += u64::from(iterations) * group as u64;
    }
    ran
}

/// Vectors a group of lanes takes: every operation runs on both, so that the one's
/// latency is covered by the other's work (a run's iteration is one long chain of
/// dependent operations).
pub(super) const PAIR: usize = 2;

/// Which lanes of a block the kernel is on: `PAIR` vectors from `g`'s.
#[derive(Clone, Copy)]
struct Group<S: Simd> {
    simd: S,
    g: usize,
}

/// A value in every lane of a group.
#[derive(Clone, Copy)]
struct F<S: Simd>(S, [S::f64s; PAIR]);

/// A condition in every lane of a group.
#[derive(Clone, Copy)]
struct M<S: Simd>(S, [S::m64s; PAIR]);

macro_rules! pair {
    ($s:ident, $f:ident, $a:expr, $b:expr) => {
        [$s.$f($a[0], $b[0]), $s.$f($a[1], $b[1])]
    };
}

/// `a op b` lane by lane, for the lane type `$ty` (`F` or `M`).
macro_rules! operator {
    ($ty:ident, $trait:ident, $method:ident, $simd:ident) => {
        impl<S: Simd> std::ops::$trait for $ty<S> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                let s = self.0;
                $ty(s, pair!(s, $simd, self.1, other.1))
            }
        }
    };
}

/// `a op c` for a constant `c` in every lane.
macro_rules! by_constant {
    ($trait:ident, $method:ident) => {
        impl<S: Simd> std::ops::$trait<f64> for F<S> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: f64) -> Self {
                self.$method(F::splat(self.0, other))
            }
        }
    };
}

operator!(F, Add, add, add_f64s);
operator!(F, Sub, sub, sub_f64s);
operator!(F, Mul, mul, mul_f64s);
operator!(F, Div, div, div_f64s);
operator!(M, BitAnd, bitand, and_m64s);
operator!(M, BitOr, bitor, or_m64s);
by_constant!(Add, add);
by_constant!(Sub, sub);
by_constant!(Mul, mul);
by_constant!(Div, div);

impl<S: Simd> std::ops::Neg for F<S> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let s = self.0;
        F(s, [negate(s, self.1[0]), negate(s, self.1[1])])
    }
}

macro_rules! comparison {
    ($method:ident, $simd:ident) => {
        #[inline(always)]
        fn $method(self, other: Self) -> M<S> {
            let s = self.0;
            M(s, pair!(s, $simd, self.1, other.1))
        }
    };
}

impl<S: Simd> F<S> {
    #[inline(always)]
    fn splat(s: S, v: f64) -> Self {
        F(s, [s.splat_f64s(v); PAIR])
    }

    #[inline(always)]
    fn sqrt(self) -> Self {
        let s = self.0;
        F(s, [s.sqrt_f64s(self.1[0]), s.sqrt_f64s(self.1[1])])
    }

    #[inline(always)]
    fn abs(self) -> Self {
        let s = self.0;
        F(s, [abs(s, self.1[0]), abs(s, self.1[1])])
    }

    comparison!(lt, less_than_f64s);
    comparison!(le, less_than_or_equal_f64s);
    comparison!(gt, greater_than_f64s);
    comparison!(ge, greater_than_or_equal_f64s);
    comparison!(eq, equal_f64s);
}

impl<S: Simd> M<S> {
    #[inline(always)]
    fn none(s: S) -> Self {
        let zero = s.splat_f64s(0.0);
        M(s, [s.less_than_f64s(zero, zero); PAIR])
    }

    /// Whether any lane is set.
    #[inline(always)]
    fn any(self) -> bool {
        let s = self.0;
        s.first_true_m64s(s.or_m64s(self.1[0], self.1[1])) < S::F64_LANES
    }

    /// `if_true` where set, else `if_false`.
    #[inline(always)]
    fn pick(self, if_true: F<S>, if_false: F<S>) -> F<S> {
        let s = self.0;
        F(
            s,
            [
                select(s, self.1[0], if_true.1[0], if_false.1[0]),
                select(s, self.1[1], if_true.1[1], if_false.1[1]),
            ],
        )
    }

    /// And not `other`.
    #[inline(always)]
    fn but(self, other: Self) -> Self {
        self & !other
    }
}

impl<S: Simd> std::ops::Not for M<S> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        let s = self.0;
        M(s, [s.not_m64s(self.1[0]), s.not_m64s(self.1[1])])
    }
}

impl<S: Simd> Group<S> {
    /// The group's lanes, as indices into a block's values.
    #[inline(always)]
    fn range(self) -> std::ops::Range<usize> {
        let w = S::F64_LANES * PAIR;
        self.g * w..self.g * w + w
    }

    #[inline(always)]
    fn k(self, v: f64) -> F<S> {
        F::splat(self.simd, v)
    }

    /// The group's lanes of `values`.
    #[inline(always)]
    fn ld(self, values: &[f64; BLOCK]) -> F<S> {
        let w = S::F64_LANES;
        let at = self.g * w * PAIR;
        F(
            self.simd,
            [
                S::as_simd_f64s(&values[at..at + w]).0[0],
                S::as_simd_f64s(&values[at + w..at + 2 * w]).0[0],
            ],
        )
    }

    /// Stores `v` in the group's lanes of `values`.
    #[inline(always)]
    fn st(self, values: &mut [f64; BLOCK], v: F<S>) {
        let w = S::F64_LANES;
        let at = self.g * w * PAIR;
        S::as_mut_simd_f64s(&mut values[at..at + w]).0[0] = v.1[0];
        S::as_mut_simd_f64s(&mut values[at + w..at + 2 * w]).0[0] = v.1[1];
    }

    /// Stores `v` in the group's lanes of `values` where `mask` is set.
    #[inline(always)]
    fn st_where(self, values: &mut [f64; BLOCK], mask: M<S>, v: F<S>) {
        self.st_bits(values, opaque(mask), v);
    }

    /// Stores `v` in the group's lanes of `values` where `bits` ([`opaque`]) is set: for
    /// the stores of one mask, which takes it apart once.
    #[inline(always)]
    fn st_bits(self, values: &mut [f64; BLOCK], bits: [S::u64s; PAIR], v: F<S>) {
        let old = self.ld(values);
        self.st(values, merge(bits, v, old));
    }
}

/// `mask` as vectors of all-ones and all-zeros lanes the compiler cannot see through: a
/// select of a value loaded from where it is stored back is compiled to a masked store,
/// which AMD's cores run many times slower than a load, a blend and a store.
#[inline(always)]
fn opaque<S: Simd>(mask: M<S>) -> [S::u64s; PAIR] {
    let s = mask.0;
    let (ones, zeros) = (s.splat_u64s(!0), s.splat_u64s(0));
    std::hint::black_box([
        s.select_u64s(mask.1[0], ones, zeros),
        s.select_u64s(mask.1[1], ones, zeros),
    ])
}

/// `new` where `bits` ([`opaque`]) is set, else `old`: `old ^ ((old ^ new) & bits)`.
#[inline(always)]
fn merge<S: Simd>(bits: [S::u64s; PAIR], new: F<S>, old: F<S>) -> F<S> {
    let s = new.0;
    F(
        s,
        [
            merge_one(s, bits[0], new.1[0], old.1[0]),
            merge_one(s, bits[1], new.1[1], old.1[1]),
        ],
    )
}

#[inline(always)]
fn merge_one<S: Simd>(s: S, bits: S::u64s, new: S::f64s, old: S::f64s) -> S::f64s {
    let (old, new) = (s.transmute_u64s_f64s(old), s.transmute_u64s_f64s(new));
    s.transmute_f64s_u64s(s.xor_u64s(old, s.and_u64s(s.xor_u64s(old, new), bits)))
}

// pulp's provided `select_f64s`, `abs_f64s` and `neg_f64s` are only `#[inline]`: called
// out of line they leave the instruction set the dispatch chose and pass every vector
// through memory. These are the same bit operations, always inlined.

/// `if_true` where `mask` is set, else `if_false`.
#[inline(always)]
fn select<S: Simd>(simd: S, mask: S::m64s, if_true: S::f64s, if_false: S::f64s) -> S::f64s {
    simd.transmute_f64s_u64s(simd.select_u64s(
        mask,
        simd.transmute_u64s_f64s(if_true),
        simd.transmute_u64s_f64s(if_false),
    ))
}

/// |v|: the sign bit cleared.
#[inline(always)]
fn abs<S: Simd>(simd: S, v: S::f64s) -> S::f64s {
    let magnitude = simd.splat_u64s(!(1u64 << 63));
    simd.transmute_f64s_u64s(simd.and_u64s(simd.transmute_u64s_f64s(v), magnitude))
}

/// −v: the sign bit flipped.
#[inline(always)]
fn negate<S: Simd>(simd: S, v: S::f64s) -> S::f64s {
    let sign = simd.splat_u64s(1u64 << 63);
    simd.transmute_f64s_u64s(simd.xor_u64s(simd.transmute_u64s_f64s(v), sign))
}

/// sin and cos of every lane: [`sin_cos_kernel`](crate::solver::chain::sin_cos_kernel)'s operations lane by lane (the same
/// reduction, polynomials and quadrant swaps), so each lane's result is the scalar's.
#[inline(always)]
pub(super) fn sin_cos<S: Simd>(simd: S, x: S::f64s) -> (S::f64s, S::f64s) {
    use crate::solver::chain::kernel_constants::{C, PIO2_1, PIO2_2, PIO2_3, S as SC, SHIFTER};
    let k = |v: f64| simd.splat_f64s(v);
    let (add, sub, mul) = (
        |a, b| simd.add_f64s(a, b),
        |a, b| simd.sub_f64s(a, b),
        |a, b| simd.mul_f64s(a, b),
    );
    let shifted = add(mul(x, k(std::f64::consts::FRAC_2_PI)), k(SHIFTER));
    let q = sub(shifted, k(SHIFTER));
    let quadrant = simd.transmute_u64s_f64s(shifted);
    let r = sub(
        sub(sub(x, mul(q, k(PIO2_1))), mul(q, k(PIO2_2))),
        mul(q, k(PIO2_3)),
    );
    let z = mul(r, r);
    let sin = add(r, mul(mul(r, z), poly(simd, z, &SC)));
    let cos = add(
        sub(k(1.0), mul(k(0.5), z)),
        mul(mul(z, z), poly(simd, z, &C)),
    );
    let one = simd.splat_u64s(1);
    let two = simd.splat_u64s(2);
    let swap = simd.equal_u64s(simd.and_u64s(quadrant, one), one);
    let s = select(simd, swap, cos, sin);
    let c = select(simd, swap, sin, cos);
    let negate_s = simd.equal_u64s(simd.and_u64s(quadrant, two), two);
    let negate_c = simd.equal_u64s(simd.and_u64s(simd.add_u64s(quadrant, one), two), two);
    (
        select(simd, negate_s, negate(simd, s), s),
        select(simd, negate_c, negate(simd, c), c),
    )
}

/// c₀ + z(c₁ + z(c₂ + z(c₃ + z(c₄ + z c₅)))), in that order.
#[inline(always)]
fn poly<S: Simd>(simd: S, z: S::f64s, c: &[f64; 6]) -> S::f64s {
    let k = |v: f64| simd.splat_f64s(v);
    let mut p = simd.mul_f64s(z, k(c[5]));
    for &coefficient in c[1..5].iter().rev() {
        p = simd.mul_f64s(z, simd.add_f64s(k(coefficient), p));
    }
    simd.add_f64s(k(c[0]), p)
}

/// sin and cos of every lane of a group.
#[inline(always)]
fn sin_cos_all<S: Simd>(x: F<S>) -> (F<S>, F<S>) {
    let s = x.0;
    let (s0, c0) = sin_cos(s, x.1[0]);
    let (s1, c1) = sin_cos(s, x.1[1]);
    (F(s, [s0, s1]), F(s, [c0, c1]))
}

/// Each joint's Jacobian column (or pivot) in a group's lanes, x and y.
type Columns<S> = [(F<S>, F<S>); MAX_LANE_JOINTS];

/// The kinematics at the lanes' angles: each joint's pivot and Jacobian column, and the
/// tip. Where a heading is beyond the kernels' range (or NaN), `far` is set for its lane.
#[inline(always)]
fn kinematics<S: Simd>(
    lanes: Group<S>,
    block: &Block,
    n: usize,
    columns: &mut Columns<S>,
) -> (F<S>, F<S>, M<S>) {
    let mut heading = lanes.k(0.0);
    let mut px = lanes.ld(&block.runs.base_x);
    let mut py = lanes.ld(&block.runs.base_y);
    let range = lanes.k(KERNEL_RANGE);
    let mut inside = !M::none(lanes.simd);
    for (joint, column) in block.joints.iter().zip(columns.iter_mut()).take(n) {
        heading = heading + lanes.ld(&joint.angle);
        inside = inside & heading.abs().lt(range);
        let (sin, cos) = sin_cos_all(heading);
        *column = (px, py);
        let length = lanes.ld(&joint.length);
        px = px + -sin * length;
        py = py + cos * length;
    }
    // Each column (0, 0, 1) × (tip − pivot).
    for column in columns.iter_mut().take(n) {
        let (x, y) = *column;
        *column = (-(py - y), px - x);
    }
    (px, py, !inside)
}

/// Up to `budget` iterations of the lanes of the group: [`Run`](crate::solver::Run)'s iteration
/// for `LimitAware` (limits on, full steps, no goals beside the position), lane by lane.
#[inline(always)]
fn iterate_group<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    settings: &SolverSettings,
    budget: u32,
) -> u32 {
    let simd = lanes.simd;
    let k = |v: f64| lanes.k(v);
    let zero = k(0.0);
    let mut columns = [(zero, zero); MAX_LANE_JOINTS];
    let mut deltas = [zero; MAX_LANE_JOINTS];
    let give_up = if settings.restarts > 0 {
        SEARCH
    } else {
        f64::NAN
    };
    for ran in 0..budget {
        let status = lanes.ld(&block.runs.status);
        let starting = status.eq(k(STARTING));
        let mut active = status.eq(k(MOVING)) | starting;
        if !active.any() {
            return ran;
        }
        let begun = starting.any();
        if begun {
            begin(lanes, block, n, starting);
        }
        let (mut tip_x, mut tip_y, far) = kinematics(lanes, block, n, &mut columns);
        // A lane beyond the polynomial kernels' range is the single-chain solver's to run.
        if (active & far).any() {
            lanes.st_where(&mut block.runs.status, active & far, k(SEARCH));
            active = active.but(far);
        }
        let runs = &mut block.runs;
        let (target_x, target_y) = (lanes.ld(&runs.target_x), lanes.ld(&runs.target_y));
        let threshold = lanes.ld(&runs.threshold);
        let (dx, dy) = (tip_x - target_x, tip_y - target_y);
        let score = (dx * dx + dy * dy).sqrt();
        lanes.st_where(&mut runs.distance, active, score);
        if begun {
            // The start's error, as `Run::start` takes it: the first iteration's.
            for field in [
                &mut runs.best,
                &mut runs.attempt_best,
                &mut runs.window_best,
            ] {
                lanes.st_where(field, starting, score);
            }
        }
        // The best pose so far.
        let better = active & score.lt(lanes.ld(&runs.best));
        if better.any() {
            let better = opaque(better);
            lanes.st_bits(&mut runs.best, better, score);
            for joint in block.joints.iter_mut().take(n) {
                let angle = lanes.ld(&joint.angle);
                lanes.st_bits(&mut joint.best, better, angle);
            }
        }
        let runs = &mut block.runs;
        let attempt_best = lanes.ld(&runs.attempt_best);
        let attempt_best = score.lt(attempt_best).pick(score, attempt_best);
        lanes.st_where(&mut runs.attempt_best, active, attempt_best);
        // Met: reached.
        let met = active & score.le(threshold);
        lanes.st_where(&mut runs.status, met, k(REACHED));
        let mut going = active.but(met);
        // Out of reach and as near as any pose gets: done, at the best pose.
        let reach = lanes.ld(&runs.reach);
        let oor = lanes.ld(&runs.out_of_reach);
        if settings.stall_window > 0 {
            let optimal = oor.gt(threshold) & (score - oor).le((reach + oor) * OPTIMAL_SHARE);
            let end = going & optimal;
            if end.any() {
                end_lanes(lanes, block, n, end, OUT_OF_REACH);
                going = going.but(end);
            }
        }
        let runs = &mut block.runs;
        let iterations = lanes.ld(&runs.iterations);
        let capped = going & iterations.ge(k(f64::from(settings.max_iterations)));
        if capped.any() {
            over(lanes, block, n, capped, give_up, (CAPPED, RESTART_CAPPED));
            going = going.but(capped);
        }
        // Levenberg–Marquardt: a step that made things worse is undone, and the next from
        // the accepted pose more damped; else the pose is accepted and the damping eased.
        let runs = &mut block.runs;
        let reach2 = reach * reach;
        let min_boost = reach2 * MIN_BOOST;
        let boost = lanes.ld(&runs.boost);
        let worse = going & score.gt(lanes.ld(&runs.accepted));
        let kept = going.but(worse);
        // (boost · 10).max(MIN_BOOST · reach²), as `f64::max` for these finite values.
        let tenfold = boost * 10.0;
        let raised = tenfold.lt(min_boost).pick(min_boost, tenfold);
        let eased = boost.gt(min_boost).pick(boost / 3.0, zero);
        let kept_bits = opaque(kept);
        lanes.st_where(&mut runs.boost, worse, raised);
        lanes.st_bits(&mut runs.boost, kept_bits, eased);
        lanes.st_bits(&mut runs.accepted, kept_bits, score);
        if worse.any() {
            let worse_bits = opaque(worse);
            let accepted_distance = lanes.ld(&runs.accepted);
            lanes.st_bits(&mut runs.distance, worse_bits, accepted_distance);
            for joint in block.joints.iter_mut().take(n) {
                let accepted = lanes.ld(&joint.accepted);
                lanes.st_bits(&mut joint.angle, worse_bits, accepted);
            }
            let stuck = worse & raised.gt(reach2 * MAX_BOOST);
            if stuck.any() {
                over(lanes, block, n, stuck, give_up, (STALLED, RESTART_STALLED));
                going = going.but(stuck);
            }
            // The kinematics again at the accepted pose, for the lanes that went back. The
            // other lanes' angles are those of this iteration's kinematics (the lanes that
            // ended no longer step), so their columns and tips come out the same.
            (tip_x, tip_y, _) = kinematics(lanes, block, n, &mut columns);
        }
        if kept.any() {
            for joint in block.joints.iter_mut().take(n) {
                let angle = lanes.ld(&joint.angle);
                lanes.st_bits(&mut joint.accepted, kept_bits, angle);
            }
        }
        // The stall rule, over windows of `stall_window` iterations.
        let runs = &mut block.runs;
        if settings.stall_window > 0 {
            let window = lanes.ld(&runs.window) + 1.0;
            let full = going & window.ge(k(f64::from(settings.stall_window)));
            lanes.st_where(&mut runs.window, going, window);
            if full.any() {
                let attempt_best = lanes.ld(&runs.attempt_best);
                let window_best = lanes.ld(&runs.window_best);
                let stalled = full & attempt_best.gt(window_best * (1.0 - STALL_IMPROVEMENT));
                let next = full.but(stalled);
                lanes.st_where(&mut runs.window_best, next, attempt_best);
                lanes.st_where(&mut runs.window, next, zero);
                if stalled.any() {
                    over(
                        lanes,
                        block,
                        n,
                        stalled,
                        give_up,
                        (STALLED, RESTART_STALLED),
                    );
                    going = going.but(stalled);
                }
            }
        }
        if !going.any() {
            continue;
        }
        // The step. A first step towards a target out of reach takes the straight chain
        // pointing at it where the limits allow (lane by lane: it is rare).
        let runs = &block.runs;
        let first = going & lanes.ld(&runs.iterations).eq(zero) & oor.gt(threshold);
        let mut straight = M::none(simd);
        let mut motion = zero;
        if first.any() {
            (straight, motion) = straight_lanes(lanes, block, n, first);
        }
        let held_going = going.but(straight);
        if held_going.any() {
            let stepped = held_step(
                lanes,
                block,
                n,
                settings,
                held_going,
                (tip_x, tip_y),
                (&columns, &mut deltas),
            );
            motion = held_going.pick(stepped, motion);
        }
        let runs = &mut block.runs;
        let iterations = lanes.ld(&runs.iterations) + 1.0;
        lanes.st_where(&mut runs.iterations, going, iterations);
        let still = going & motion.lt(k(STILL_MOTION));
        if still.any() {
            over(lanes, block, n, still, give_up, (STALLED, RESTART_STILL));
        }
    }
    budget
}

/// The runs of the lanes of `mask` set up from their angles and targets, as
/// [`Run::start`](crate::solver::Solve::start) sets one up (the error at the start pose is the
/// first iteration's, taken there).
#[inline(always)]
fn begin<S: Simd>(lanes: Group<S>, block: &mut Block, n: usize, mask: M<S>) {
    let k = |v: f64| lanes.k(v);
    let bits = opaque(mask);
    for joint in block.joints.iter_mut().take(n) {
        let angle = lanes.ld(&joint.angle);
        lanes.st_bits(&mut joint.start, bits, angle);
        lanes.st_bits(&mut joint.best, bits, angle);
        lanes.st_bits(&mut joint.held, bits, k(0.0));
    }
    let runs = &mut block.runs;
    // `out_of_reach`: (d − reach).max(inner − d).max(0), d the base's distance to the target.
    let dx = lanes.ld(&runs.base_x) - lanes.ld(&runs.target_x);
    let dy = lanes.ld(&runs.base_y) - lanes.ld(&runs.target_y);
    let d = (dx * dx + dy * dy).sqrt();
    let beyond = d - lanes.ld(&runs.reach);
    let within = lanes.ld(&runs.inner) - d;
    let bound = beyond.lt(within).pick(within, beyond);
    let bound = bound.lt(k(0.0)).pick(k(0.0), bound);
    lanes.st_bits(&mut runs.out_of_reach, bits, bound);
    for (field, value) in [
        (&mut runs.iterations, 0.0),
        (&mut runs.boost, 0.0),
        (&mut runs.accepted, f64::INFINITY),
        (&mut runs.window, 0.0),
        (&mut runs.status, MOVING),
    ] {
        lanes.st_bits(field, bits, k(value));
    }
}

/// The lanes of `mask` end at their best pose with `code`.
#[inline(always)]
fn end_lanes<S: Simd>(lanes: Group<S>, block: &mut Block, n: usize, mask: M<S>, code: f64) {
    let bits = opaque(mask);
    for joint in block.joints.iter_mut().take(n) {
        let best = lanes.ld(&joint.best);
        lanes.st_bits(&mut joint.angle, bits, best);
    }
    let best = lanes.ld(&block.runs.best);
    lanes.st_bits(&mut block.runs.distance, bits, best);
    lanes.st_bits(&mut block.runs.status, bits, lanes.k(code));
}

/// The attempt of the lanes of `mask` is over: they go to the search with `restart` (where
/// `give_up` is [`SEARCH`]: the settings allow restarts) or end with `code`.
#[inline(always)]
fn over<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    mask: M<S>,
    give_up: f64,
    (code, restart): (f64, f64),
) {
    if give_up == SEARCH {
        lanes.st_where(&mut block.runs.status, mask, lanes.k(restart));
    } else {
        end_lanes(lanes, block, n, mask, code);
    }
}

/// The straight chain pointing at the target, for the lanes of `mask` whose limits allow
/// it: returns those lanes and each one's largest change.
#[inline(always)]
fn straight_lanes<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    mask: M<S>,
) -> (M<S>, F<S>) {
    let mut taken = [0.0f64; BLOCK];
    let mut motions = [0.0f64; BLOCK];
    let mut chosen = [0.0f64; BLOCK];
    lanes.st(&mut chosen, mask.pick(lanes.k(1.0), lanes.k(0.0)));
    for k in lanes.range() {
        if chosen[k] == 0.0 {
            continue;
        }
        let runs = &block.runs;
        let towards = Point::new(
            runs.target_x[k] - runs.base_x[k],
            runs.target_y[k] - runs.base_y[k],
        );
        let first = nearest_turn(heading(towards), block.joints[0].angle[k]);
        let pose = |j: usize| if j == 0 { first } else { 0.0 };
        let allowed = (0..n).all(|j| {
            let joint = &block.joints[j];
            joint.min[k] <= pose(j) && pose(j) <= joint.max[k]
        });
        if !allowed {
            continue;
        }
        let mut motion: f64 = 0.0;
        for j in 0..n {
            let joint = &mut block.joints[j];
            motion = motion.max((pose(j) - joint.angle[k]).abs());
            joint.angle[k] = pose(j);
        }
        taken[k] = 1.0;
        motions[k] = motion;
    }
    (lanes.ld(&taken).eq(lanes.k(1.0)), lanes.ld(&motions))
}

/// `LimitAware`'s active-set step for the lanes of `mask` (see
/// `methods::limit_aware::held_step`): returns each lane's largest change.
#[inline(always)]
#[allow(
    clippy::too_many_arguments,
    reason = "the kernel's state, passed apart for borrows"
)]
fn held_step<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    settings: &SolverSettings,
    mask: M<S>,
    (tip_x, tip_y): (F<S>, F<S>),
    (columns, deltas): (&Columns<S>, &mut [F<S>; MAX_LANE_JOINTS]),
) -> F<S> {
    let simd = lanes.simd;
    let k = |v: f64| lanes.k(v);
    let (zero, one) = (k(0.0), k(1.0));
    let runs = &block.runs;
    let reach = lanes.ld(&runs.reach);
    let boost = lanes.ld(&runs.boost);
    // The task step, bounded to MAX_TASK_STEP of the reach.
    let fraction = settings.step_fraction;
    let mut ex = (lanes.ld(&runs.target_x) - tip_x) * fraction;
    let mut ey = (lanes.ld(&runs.target_y) - tip_y) * fraction;
    let cap = reach * MAX_TASK_STEP;
    let e2 = ex * ex + ey * ey;
    let long = e2.gt(cap * cap * 0.99);
    if long.any() {
        let len = e2.sqrt();
        let over = long & len.gt(cap);
        let shrink = cap / len;
        ex = over.pick(ex * shrink, ex);
        ey = over.pick(ey * shrink, ey);
    }
    let reach2 = reach * reach;
    let region2 = reach2 * (SINGULAR_REGION * SINGULAR_REGION);
    let damping2 = reach2 * (settings.damping * settings.damping);
    let mut held = [M::none(simd); MAX_LANE_JOINTS];
    for (h, joint) in held.iter_mut().zip(&block.joints).take(n) {
        *h = lanes.ld(&joint.held).eq(one);
    }
    let mut scale = one;
    // Lanes whose held set still changes (the others' passes give what they gave).
    let mut open = mask;
    for _ in 0..=2 * n {
        // J Jᵀ over the free joints.
        let (mut a, mut b, mut c) = (zero, zero, zero);
        for j in 0..n {
            let (x, y) = columns[j];
            let free = !held[j];
            a = a + free.pick(x * x, zero);
            b = b + free.pick(x * y, zero);
            c = c + free.pick(y * y, zero);
        }
        // The adaptive damping: 0 away from singular poses.
        let mean = (a + c) * 0.5;
        let h = (a - c) * 0.5;
        let gap2 = h * h + b * b;
        let over = mean - region2;
        let near = over.lt(zero) | (over * over).lt(gap2);
        let smallest = mean - gap2.sqrt();
        let smallest = smallest.lt(zero).pick(zero, smallest);
        let share = one - smallest / region2;
        let share = share.lt(zero).pick(zero, share);
        let share = near.pick(share, zero);
        let lambda2 = damping2 * share + boost;
        // y = (J Jᵀ + λ² I)⁻¹ e, a millionth of the trace more where that is singular.
        let trace = a + c;
        let det = |l: F<S>| (a + l) * (c + l) - b * b;
        let d = det(lambda2);
        let singular = !d.eq(d) | d.le(trace * 1e-12 * trace);
        let lifted = lambda2 + (trace * 1e-6 + 1e-150);
        let lambda2 = singular.pick(lifted, lambda2);
        let d = singular.pick(det(lambda2), d);
        let (a2, c2) = (a + lambda2, c + lambda2);
        let inv = one / d;
        let yx = (c2 * ex - b * ey) * inv;
        let yy = (a2 * ey - b * ex) * inv;
        // Each joint's change, and the factor that bounds the largest free one.
        let mut largest = zero;
        let open_bits = opaque(open);
        for j in 0..n {
            let (x, y) = columns[j];
            deltas[j] = merge(open_bits, x * yx + y * yy, deltas[j]);
            let size = deltas[j].abs();
            let bigger = size.gt(largest).but(held[j]);
            largest = bigger.pick(size, largest);
        }
        let step = k(MAX_JOINT_STEP);
        let bounded = largest.gt(step).pick(step / largest, one);
        scale = open.pick(bounded, scale);
        // Hold the free joints the step would push past a limit; else free the held ones
        // it would move back inside.
        let mut changed = M::none(simd);
        let mut inside = [changed; MAX_LANE_JOINTS];
        for j in 0..n {
            let joint = &block.joints[j];
            let next = lanes.ld(&joint.angle) + deltas[j] * scale;
            inside[j] = lanes.ld(&joint.min).le(next) & next.le(lanes.ld(&joint.max));
            let hold = open & !held[j] & !inside[j];
            held[j] = held[j] | hold;
            changed = changed | hold;
        }
        let release = open.but(changed);
        let mut freed = M::none(simd);
        for j in 0..n {
            let free = release & held[j] & inside[j];
            held[j] = held[j].but(free);
            freed = freed | free;
        }
        open = open & (changed | freed);
        if !open.any() {
            break;
        }
    }
    // Each joint to its step, a held one to the limit it pushed against.
    let mut motion = zero;
    let mask_bits = opaque(mask);
    for j in 0..n {
        let joint = &mut block.joints[j];
        let angle = lanes.ld(&joint.angle);
        let (min, max) = (lanes.ld(&joint.min), lanes.ld(&joint.max));
        let next = angle + deltas[j] * scale;
        let clamped = next.lt(min).pick(min, next);
        let clamped = clamped.gt(max).pick(max, clamped);
        // A NaN step (never, with the lift above) would go to the value nearest 0 in range.
        let nan = !next.eq(next);
        let nearest = zero.lt(min).pick(min, zero);
        let nearest = nearest.gt(max).pick(max, nearest);
        let next = nan.pick(nearest, clamped);
        let change = (next - angle).abs();
        motion = change.gt(motion).pick(change, motion);
        lanes.st_bits(&mut joint.angle, mask_bits, next);
        lanes.st_bits(&mut joint.held, mask_bits, held[j].pick(one, zero));
    }
    motion
}
