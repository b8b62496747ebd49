//! Restarts: the pseudo-random in-limit poses a stalled `limit-aware` run tries next, and
//! the seeded generator the crate uses wherever it needs one (restarts, the benchmark's
//! targets).

use super::chain::{Chain, Point};

/// A pseudo-random in-limit pose for restart number `k`, the same for the same target and
/// `k` (so runs are reproducible). Unlimited joints draw from [−π, π].
pub(super) fn restart_pose(
    chain: &Chain,
    target: Point,
    k: u32,
    constraints: bool,
    angles: &mut [f64],
) {
    let mut rng = SplitMix64::new(
        target.x.to_bits() ^ target.y.to_bits().rotate_left(29) ^ (u64::from(k) << 48),
    );
    for (angle, link) in angles.iter_mut().zip(&chain.links) {
        let unit = rng.next_f64();
        let (lo, hi) = if constraints {
            (
                link.limits.min.max(-std::f64::consts::PI),
                link.limits.max.min(std::f64::consts::PI),
            )
        } else {
            (-std::f64::consts::PI, std::f64::consts::PI)
        };
        *angle = if lo <= hi {
            lo + unit * (hi - lo)
        } else {
            link.limits.clamp(0.0)
        };
    }
}

/// SplitMix64 (Steele, Lea and Flood): a tiny seeded generator whose every seed, 0 included,
/// gives a well-mixed stream. Reproducible, not cryptographic.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator seeded with `seed`.
    pub const fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A number in [0, 1), uniform to 53 bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A number in [`lo`, `hi`).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}
