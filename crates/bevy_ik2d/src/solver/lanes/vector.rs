//! The small lane types the kernel runs on: [`F`] (a value in every lane of a group) and
//! [`M`] (a condition), whose operators are pulp's vector operations, always inlined into the
//! instruction set the dispatch chose; a group's loads and stores; and sin/cos lane by lane.

use pulp::Simd;

use super::BLOCK;

/// Vectors a group of lanes takes: every operation runs on both, so that the one's
/// latency is covered by the other's work (a run's iteration is one long chain of
/// dependent operations).
pub(super) const PAIR: usize = 2;

/// Which lanes of a block the kernel is on: `PAIR` vectors from `g`'s.
#[derive(Clone, Copy)]
pub(super) struct Group<S: Simd> {
    pub(super) simd: S,
    pub(super) g: usize,
}

/// A value in every lane of a group.
#[derive(Clone, Copy)]
pub(super) struct F<S: Simd>(pub(super) S, pub(super) [S::f64s; PAIR]);

/// A condition in every lane of a group.
#[derive(Clone, Copy)]
pub(super) struct M<S: Simd>(pub(super) S, pub(super) [S::m64s; PAIR]);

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
        pub(super) fn $method(self, other: Self) -> M<S> {
            let s = self.0;
            M(s, pair!(s, $simd, self.1, other.1))
        }
    };
}

impl<S: Simd> F<S> {
    #[inline(always)]
    pub(super) fn splat(s: S, v: f64) -> Self {
        F(s, [s.splat_f64s(v); PAIR])
    }

    #[inline(always)]
    pub(super) fn sqrt(self) -> Self {
        let s = self.0;
        F(s, [s.sqrt_f64s(self.1[0]), s.sqrt_f64s(self.1[1])])
    }

    #[inline(always)]
    pub(super) fn abs(self) -> Self {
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
    pub(super) fn none(s: S) -> Self {
        let zero = s.splat_f64s(0.0);
        M(s, [s.less_than_f64s(zero, zero); PAIR])
    }

    /// Whether any lane is set.
    #[inline(always)]
    pub(super) fn any(self) -> bool {
        let s = self.0;
        s.first_true_m64s(s.or_m64s(self.1[0], self.1[1])) < S::F64_LANES
    }

    /// `if_true` where set, else `if_false`.
    #[inline(always)]
    pub(super) fn pick(self, if_true: F<S>, if_false: F<S>) -> F<S> {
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
    pub(super) fn but(self, other: Self) -> Self {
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
    pub(super) fn range(self) -> std::ops::Range<usize> {
        let w = S::F64_LANES * PAIR;
        self.g * w..self.g * w + w
    }

    #[inline(always)]
    pub(super) fn k(self, v: f64) -> F<S> {
        F::splat(self.simd, v)
    }

    /// The group's lanes of `values`.
    #[inline(always)]
    pub(super) fn ld(self, values: &[f64; BLOCK]) -> F<S> {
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
    pub(super) fn st(self, values: &mut [f64; BLOCK], v: F<S>) {
        let w = S::F64_LANES;
        let at = self.g * w * PAIR;
        S::as_mut_simd_f64s(&mut values[at..at + w]).0[0] = v.1[0];
        S::as_mut_simd_f64s(&mut values[at + w..at + 2 * w]).0[0] = v.1[1];
    }

    /// Stores `v` in the group's lanes of `values` where `mask` is set.
    #[inline(always)]
    pub(super) fn st_where(self, values: &mut [f64; BLOCK], mask: M<S>, v: F<S>) {
        self.st_bits(values, opaque(mask), v);
    }

    /// Stores `v` in the group's lanes of `values` where `bits` ([`opaque`]) is set: for
    /// the stores of one mask, which takes it apart once.
    #[inline(always)]
    pub(super) fn st_bits(self, values: &mut [f64; BLOCK], bits: [S::u64s; PAIR], v: F<S>) {
        let old = self.ld(values);
        self.st(values, merge(bits, v, old));
    }
}

/// `mask` as vectors of all-ones and all-zeros lanes the compiler cannot see through: a
/// select of a value loaded from where it is stored back is compiled to a masked store,
/// which AMD's cores run many times slower than a load, a blend and a store.
#[inline(always)]
pub(super) fn opaque<S: Simd>(mask: M<S>) -> [S::u64s; PAIR] {
    let s = mask.0;
    let (ones, zeros) = (s.splat_u64s(!0), s.splat_u64s(0));
    std::hint::black_box([
        s.select_u64s(mask.1[0], ones, zeros),
        s.select_u64s(mask.1[1], ones, zeros),
    ])
}

/// `new` where `bits` ([`opaque`]) is set, else `old`: `old ^ ((old ^ new) & bits)`.
#[inline(always)]
pub(super) fn merge<S: Simd>(bits: [S::u64s; PAIR], new: F<S>, old: F<S>) -> F<S> {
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
pub(super) fn merge_one<S: Simd>(s: S, bits: S::u64s, new: S::f64s, old: S::f64s) -> S::f64s {
    let (old, new) = (s.transmute_u64s_f64s(old), s.transmute_u64s_f64s(new));
    s.transmute_f64s_u64s(s.xor_u64s(old, s.and_u64s(s.xor_u64s(old, new), bits)))
}

// pulp's provided `select_f64s`, `abs_f64s` and `neg_f64s` are only `#[inline]`: called
// out of line they leave the instruction set the dispatch chose and pass every vector
// through memory. These are the same bit operations, always inlined.

/// `if_true` where `mask` is set, else `if_false`.
#[inline(always)]
pub(super) fn select<S: Simd>(
    simd: S,
    mask: S::m64s,
    if_true: S::f64s,
    if_false: S::f64s,
) -> S::f64s {
    simd.transmute_f64s_u64s(simd.select_u64s(
        mask,
        simd.transmute_u64s_f64s(if_true),
        simd.transmute_u64s_f64s(if_false),
    ))
}

/// |v|: the sign bit cleared.
#[inline(always)]
pub(super) fn abs<S: Simd>(simd: S, v: S::f64s) -> S::f64s {
    let magnitude = simd.splat_u64s(!(1u64 << 63));
    simd.transmute_f64s_u64s(simd.and_u64s(simd.transmute_u64s_f64s(v), magnitude))
}

/// −v: the sign bit flipped.
#[inline(always)]
pub(super) fn negate<S: Simd>(simd: S, v: S::f64s) -> S::f64s {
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
pub(super) fn poly<S: Simd>(simd: S, z: S::f64s, c: &[f64; 6]) -> S::f64s {
    let k = |v: f64| simd.splat_f64s(v);
    let mut p = simd.mul_f64s(z, k(c[5]));
    for &coefficient in c[1..5].iter().rev() {
        p = simd.mul_f64s(z, simd.add_f64s(k(coefficient), p));
    }
    simd.add_f64s(k(c[0]), p)
}

/// sin and cos of every lane of a group.
#[inline(always)]
pub(super) fn sin_cos_all<S: Simd>(x: F<S>) -> (F<S>, F<S>) {
    let s = x.0;
    let (s0, c0) = sin_cos(s, x.1[0]);
    let (s1, c1) = sin_cos(s, x.1[1]);
    (F(s, [s0, s1]), F(s, [c0, c1]))
}
